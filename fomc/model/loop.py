"""Plant + controller + disturbance -> one commensurate Caputo system the engine marches.

State vector (one trajectory): ``[x_1..x_n, controller states...]``; aux signals recorded on the
grid: ``[u, S]`` (u is the applied control after gating and saturation, S the sliding variable or
NaN for controllers without one). The parameter row is a :class:`~fomc.model.params.Layout` of
declared blocks, in order: ``theta`` (the plant's true parameters, by name), ``constants`` (its
known constants, by name), ``disturbance`` (:data:`fomc.model.disturbance.BLOCK`), ``loop``
(:data:`LOOP`: delay_steps, period, t_on, u_max) and the controller's own blocks. Every kernel
reads a field through ``layout.at(block, field)``; nothing here or elsewhere counts columns.

    D^a x_i = x_{i+1},   D^a x_n = f(t,x) + F(t,x)^T theta + d(t) + g(t,x) u(t)
    u(t) = [t >= t_on] sat_{u_max}(law(t, x, x(t - T), ...)), controller states gated alike.

Gating the controller's right-hand sides by [t >= t_on] is exactly the integrals and adaptation laws
with lower terminal t_on, while the plant keeps its memory from 0 (NOTES.md). The delay is a whole
number of steps: ``delay_steps = round(T / dt)`` and the step actually used is ``T / delay_steps``
(:func:`adjusted_step`).

What to watch of a run (the in-kernel metrics of :mod:`fomc.metrics.in_kernel`) is not part of
the loop: :func:`run_loop` takes an ``observe`` object (:class:`LoopObserver`) and hands its
observer to the engine beside the problem, so the problem and its kernel's right-hand side are
the same whether a run is observed or not.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
import taichi as ti

from fomc.engine.problem import FractionalProblem, past_value
from fomc.grid import adjusted_step  # (also re-exported: callers import it from here)
from fomc.model import disturbance as disturbance_module
from fomc.model.controllers.base import Controller
from fomc.model.params import Block, Layout
from fomc.model.plants.base import Plant

U_CHANNEL, S_CHANNEL = 0, 1
NO_SATURATION = -1.0


def switch_on_time(settings: Controller, plant: Plant, period: float) -> float:
    """``settings.t_on``, or the plant's default ``plant.defaults.t_on_periods`` periods T."""
    if settings.t_on is not None:
        return float(settings.t_on)
    return plant.defaults.t_on(period)


#: The loop's own block: the delay T in whole steps and in seconds, the switch-on time [s] and
#: the saturation bound (:data:`NO_SATURATION`: none).
LOOP = Block("loop", "delay_steps", "period", "t_on", "u_max")


def loop_blocks(plant: Plant, controller: type[Controller]) -> list[Block]:
    """The blocks of the parameter row of ``plant`` under ``controller``, in row order."""
    return [
        Block("theta", *plant.theta_names),
        Block("constants", *plant.constant_names),
        disturbance_module.BLOCK,
        LOOP,
        *controller.blocks(plant),
    ]


@dataclass
class LoopLayout:
    """The parameter row of a closed loop (:attr:`params`, a :class:`Layout`) and the Taichi
    readers a control law builds on."""

    plant: Plant
    n_extra: int
    params: Layout

    @property
    def n_state(self) -> int:
        return self.plant.n + self.n_extra

    @property
    def width(self) -> int:
        return self.params.width

    @property
    def n_channels(self) -> int:
        """Channels of the history: the states, then u and S; a controller's tables follow."""
        return self.n_state + S_CHANNEL + 1

    def at(self, block: str | Block, field: str | None = None) -> int:
        """Column of ``block.field`` (a compile-time constant for a ``ti.func``)."""
        return self.params.at(block, field)

    def row(self, values: dict[str, Any]) -> np.ndarray:
        return self.params.row(values)

    # Taichi readers, specialised to this layout (offsets are compile-time constants).
    def readers(self) -> tuple[Callable, Callable, Callable, Callable]:
        """``(constants, delay, delayed, delayed_input)`` as ``ti.func``s:

        - ``constants(traj, params) -> ti.Vector(n_c)``: the plant's known constants;
        - ``delay(traj, params) -> (delay_steps: i32, T: f64)``;
        - ``delayed(past, traj, step, delay_steps, channel) -> f64``: a state channel at t - T
          (channels before 0 read the initial value, NOTES.md: theta_hat(t - T) = theta_hat(0));
        - ``delayed_input(past, traj, step, delay_steps) -> f64``: the applied u(t - T), zero
          before t_on + T.
        """
        n_c = len(self.plant.constants)
        constants_at = self.at("constants")
        delay_steps_at, period_at = self.at(LOOP, "delay_steps"), self.at(LOOP, "period")
        u_channel = self.n_state + U_CHANNEL
        vector_c = ti.types.vector(max(n_c, 1), ti.f64)

        @ti.func
        def constants(traj, params: ti.template()):
            c = vector_c(0.0)
            for i in ti.static(range(n_c)):
                c[i] = params[traj, constants_at + i]
            return c

        @ti.func
        def delay(traj, params: ti.template()):
            return ti.i32(params[traj, delay_steps_at]), params[traj, period_at]

        @ti.func
        def delayed(past: ti.template(), traj, step, delay_steps, channel: ti.template()):
            return past_value(past, traj, channel, step - delay_steps)

        @ti.func
        def delayed_input(past: ti.template(), traj, step, delay_steps):
            return past_value(past, traj, u_channel, step - delay_steps)

        return constants, delay, delayed, delayed_input


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """A compiled-once closed loop: the engine problem and the layout of its parameter rows."""

    plant: Plant
    controller: type[Controller]
    period: float
    problem: FractionalProblem
    layout: LoopLayout

    def params_row(
        self,
        settings: Controller,
        *,
        theta,
        constants,
        disturbance,
        dt: float,
        context=None,
        encoded: dict | None = None,
    ) -> np.ndarray:
        """One trajectory's parameter row. ``dt`` must already be the adjusted step.
        ``encoded``: a cache of the controller's blocks (its ``encode``, a gain design for the
        linear law) by its settings less ``t_on`` and ``u_max``, which are the loop block's: rows
        whose settings differ only in those share one encoding (a controller's ``encode`` must not
        read them)."""
        _, delay_steps = adjusted_step(self.period, dt)  # round(T / dt): T on the grid
        t_on = switch_on_time(settings, self.plant, self.period)
        u_max = NO_SATURATION if settings.u_max is None else settings.u_max
        values = {
            "theta": theta,
            "constants": constants,
            "disturbance": disturbance.row(),
            "loop": {
                "delay_steps": delay_steps,
                "period": delay_steps * dt,
                "t_on": t_on,
                "u_max": u_max,
            },
        }
        if encoded is None:
            values.update(settings.encode(self.plant, context))
        else:
            key = replace(settings, t_on=None, u_max=None)
            if key not in encoded:
                encoded[key] = settings.encode(self.plant, context)
            values.update(encoded[key])
        return self.layout.row(values)

    def columns(self, block: str | Block, field: str | None = None) -> slice:
        """Where ``block`` (or one field of it) sits in the parameter row."""
        return self.layout.params.columns(block, field)

    def initial_state(self, settings: Controller, x0) -> np.ndarray:
        return np.array([*np.asarray(x0, dtype=np.float64), *settings.initial_extra(self.plant)])


class LoopObserver(Protocol):
    """What :func:`run_loop` needs of an ``observe`` argument (see :mod:`fomc.metrics.in_kernel`
    for the one fomc has): the engine observer for a loop, and its per-trajectory settings rows
    for the B trajectories about to run (``each``: their controller settings)."""

    def observer(self, loop: ClosedLoop): ...

    def settings_rows(
        self, loop: ClosedLoop, each: Sequence[Controller], *, dt: float, n_steps: int
    ) -> np.ndarray: ...


_loops: dict[tuple[str, str, float], ClosedLoop] = {}


def closed_loop(
    plant: Plant, controller: type[Controller], period: float | None = None
) -> ClosedLoop:
    """The closed loop of ``plant`` under ``controller`` with UPO period ``period`` (default the
    plant's), built once per (plant, controller, period): the period sizes the history ring."""
    period = float(plant.period if period is None else period)
    key = (plant.name, controller.name, period)
    if key not in _loops:
        _loops[key] = _build(plant, controller, period)
    return _loops[key]


def _build(plant: Plant, controller: type[Controller], period: float) -> ClosedLoop:
    n, m = plant.n, plant.m
    extra_names = controller.state_names(plant)
    n_extra = len(extra_names)
    layout = LoopLayout(plant=plant, n_extra=n_extra, params=Layout(loop_blocks(plant, controller)))
    theta_at = layout.at("theta")
    t_on_at, u_max_at = layout.at(LOOP, "t_on"), layout.at(LOOP, "u_max")

    n_total = n + n_extra
    vector_total = ti.types.vector(n_total, ti.f64)
    vector_x = ti.types.vector(n, ti.f64)
    vector_theta = ti.types.vector(m, ti.f64)
    constants, _, _, _ = layout.readers()
    law = controller.build_law(plant, layout)
    tables = controller.build_tables(plant, layout) or (0, None)
    disturbance = disturbance_module.disturbance_function(layout.at(disturbance_module.BLOCK))
    known, regressor, gain, admissible = plant.known, plant.regressor, plant.gain, plant.admissible
    has_admissible = admissible is not None

    @ti.func
    def applied(t, y, traj, step, params: ti.template(), past: ti.template()):
        """[u, S, D^a extras] with u gated on t >= t_on and saturated, extras gated."""
        out = law(t, y, traj, step, params, past)
        if t < params[traj, t_on_at]:
            out[0] = 0.0
            for j in ti.static(range(n_extra)):
                out[2 + j] = 0.0
        u_max = params[traj, u_max_at]
        if u_max > 0.0:
            out[0] = ti.min(ti.max(out[0], -u_max), u_max)
        return out

    @ti.func
    def right_side(t, y, traj, params: ti.template(), control):
        x = vector_x(0.0)
        for i in ti.static(range(n)):
            x[i] = y[i]
        theta = vector_theta(0.0)
        for j in ti.static(range(m)):
            theta[j] = params[traj, theta_at + j]
        c = constants(traj, params)
        result = vector_total(0.0)
        for i in ti.static(range(n - 1)):
            result[i] = y[i + 1]
        result[n - 1] = (
            known(t, x, c)
            + regressor(t, x, c).dot(theta)
            + disturbance(t, traj, params)
            + gain(t, x, c) * control[0]
        )
        for j in ti.static(range(n_extra)):
            result[n + j] = control[2 + j]
        return result

    @ti.func
    def rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
        return right_side(t, y, traj, params, applied(t, y, traj, step, params, past))

    @ti.func
    def aux(t, y, traj, step, params: ti.template(), past: ti.template()):
        control = applied(t, y, traj, step, params, past)
        return ti.Vector([control[0], control[1]], dt=ti.f64)

    @ti.func
    def rhs_aux(t, y, traj, step, params: ti.template(), past: ti.template()):
        # the control law once for both: it is most of the work of either
        control = applied(t, y, traj, step, params, past)
        signals = ti.Vector([control[0], control[1]], dt=ti.f64)
        return right_side(t, y, traj, params, control), signals

    state_check = None
    if has_admissible:

        @ti.func
        def state_check(t, y, traj, params: ti.template()) -> ti.i32:
            x = vector_x(0.0)
            for i in ti.static(range(n)):
                x[i] = y[i]
            return admissible(x)

    problem = FractionalProblem(
        name=f"{plant.name}+{controller.name}",
        n_state=n_total,
        n_params=layout.width,
        rhs=rhs,
        state_names=(*plant.state_names, *extra_names),
        param_names=layout.params.labels(),
        max_delay=period,
        n_aux=2,
        aux=aux,
        aux_names=("u", "S"),
        rhs_aux=rhs_aux,
        state_check=state_check,
        n_tabulated=tables[0],
        tabulate=tables[1],
        description=f"{plant.description}, controller {controller.name}",
    )
    return ClosedLoop(
        plant=plant, controller=controller, period=period, problem=problem, layout=layout
    )


def run_loop(
    plant: Plant,
    settings: Controller | Sequence[Controller],
    *,
    initial_states,
    alpha: float,
    dt: float,
    t_end: float,
    theta=None,
    constants=None,
    disturbances=None,
    period: float | None = None,
    context=None,
    save_every: int = 1,
    state_bound: float = 1e6,
    memory="full",
    observe: LoopObserver | None = None,
    arch: str | None = None,
):
    """March B closed loops of ``plant`` from t = 0 in one engine call; returns the Solution.

    ``settings``: one controller's settings for all, or B of them (one class). ``initial_states``:
    (B, n) plant states x(0) (controller states start from the settings). ``theta``: (m,) or
    (B, m) true parameters (default nominal); ``constants``: (n_c,) or (B, n_c) known constants
    (default the plant's); ``disturbances``: one :class:`~fomc.model.disturbance.Disturbance`, a
    list of B, or None (no disturbance). ``dt`` must be the adjusted step (:func:`adjusted_step`).
    ``memory``: the engine's memory strategy (``"full"``, ``{"kind": "compressed", "tolerance":
    1e-10}``, ...; see :func:`fomc.engine.memory_strategy`). ``disturbances`` may also be a
    (B, block) array of :meth:`~fomc.model.disturbance.Disturbance.row` rows.
    ``observe``: what to watch as the loops run (:class:`LoopObserver`; fomc's is
    :class:`fomc.metrics.in_kernel.LoopMetrics`, whose values land in ``Solution.observed``);
    None: nothing beyond the saved grid.
    """
    from fomc.engine import solve
    from fomc.engine.pece import validate_grid

    x0 = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
    batch = x0.shape[0]
    each = list(settings) if isinstance(settings, Sequence) else [settings] * batch
    if len(each) != batch or len({type(s) for s in each}) != 1:
        raise ValueError(f"settings: one controller class, 1 or {batch} settings")
    loop = closed_loop(plant, type(each[0]), period)
    n_steps = validate_grid(alpha, dt, t_end)

    def rows_of(value, default, width):
        value = default if value is None else value
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (batch, width))

    # the controller's blocks (a gain design for the linear law) once per distinct settings
    # apart from the switch-on and saturation (a sampled control_on: one design, not one each)
    templates, encoded = {}, {}
    for unique in dict.fromkeys(each):
        unique.check(plant, alpha)
        templates[unique] = loop.params_row(
            unique, theta=plant.theta, constants=plant.constants,
            disturbance=disturbance_module.Disturbance(), dt=dt, context=context, encoded=encoded,
        )  # fmt: skip
    rows = np.stack([templates[s] for s in each])
    rows[:, loop.columns("theta")] = rows_of(theta, plant.theta, plant.m)
    rows[:, loop.columns("constants")] = rows_of(constants, plant.constants, len(plant.constants))
    if disturbances is None or isinstance(disturbances, disturbance_module.Disturbance):
        disturbances = [disturbances or disturbance_module.Disturbance()] * batch
    if not isinstance(disturbances, np.ndarray):
        disturbances = np.array([d.row() for d in disturbances])
    rows[:, loop.columns(disturbance_module.BLOCK)] = disturbances
    initial = np.stack([loop.initial_state(each[b], x0[b]) for b in range(batch)])
    observer = settings_rows = None
    if observe is not None:
        observer = observe.observer(loop)
        settings_rows = observe.settings_rows(loop, each, dt=dt, n_steps=n_steps)
    return solve(
        loop.problem,
        initial,
        rows,
        alpha=alpha,
        dt=dt,
        t_end=t_end,
        save_every=save_every,
        state_bound=state_bound,
        memory=memory,
        observer=observer,
        observer_settings=settings_rows,
        arch=arch,
    )
