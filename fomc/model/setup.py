"""One closed-loop run, resolved: every default filled in and every bound checked, in one place.

A :class:`LoopSetup` is what a run of one plant under its controllers is, with nothing left to a
default: the plant and scenario, the order, the UPO period T, the requested and the adjusted step
(T / round(T / dt), so that x(t - T) is on the grid), the delay in steps, the horizon and its step
count, the switch-on time, the known constants, the true and the nominal theta, x(0), the
disturbance, each controller's settings with its defaults filled in (the plant's paper values,
its switch-on), the steady window in grid steps, the tolerance, the orbit search's choices and the
engine's memory. :func:`resolve_setup` makes one from the user's partial choices, checking each
against the bounds of :mod:`fomc.validate` and raising a :class:`~fomc.errors.FomcInputError`
that names the field (``alpha``, ``constants.omega``, ``dt``, ``adaptive.mu``, ...).

Every command that runs a closed loop is a thin source of one: ``fomc simulate`` and its replay of
a study row (:func:`fomc.study.replay.replay_config`), ``fomc upo``, ``fomc bench``. A study file
is validated by :mod:`fomc.study.config`, which collects every mistake at once under its dotted
paths instead of stopping at the first; it resolves its cells through the same pieces, one
function each, defined here:

- :func:`default_dt`: the requested step where none is given (the plant's ``defaults.dt``);
- :meth:`~fomc.model.plants.base.PlantDefaults.t_on` (read by
  :func:`fomc.model.loop.switch_on_time`) and :func:`default_control_on`: the switch-on where none
  is given, ``defaults.t_on_periods`` periods T, in seconds and as a study's time text ``"4T"``;
- :func:`scenario_period`: the scenario's T, following the forcing when the constants move it;
- :func:`fomc.grid.adjusted_step` and :func:`fomc.grid.step_count`: the step and the step counts;
- :func:`filled_controller`: a controller's settings with the plant's defaults and its switch-on
  filled in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from fomc.errors import FomcInputError
from fomc.model.controllers.base import Controller
from fomc.model.disturbance import Disturbance
from fomc.model.plants.base import Plant, Scenario

#: The scenario a run uses where none is named (every registered plant has one).
DEFAULT_SCENARIO = "paper"
#: The convergence tolerance on the tracking and periodicity errors (a study's and fomc
#: simulate's default).
DEFAULT_TOLERANCE = 0.05
#: The steady window in periods T where none is given (a study's ``metrics.steady_window``
#: default ``"3T"``; fomc simulate's own default is 5 periods: its SimulationConfig).
DEFAULT_STEADY_PERIODS = 3
#: The orbit search's choices where none are given.
DEFAULT_ORBIT_RULE = "shadowed"
DEFAULT_HARMONICS = 32
#: The harmonics the orbit search accepts (:func:`fomc.orbits.search.find_orbits`); a study
#: allows fewer (:mod:`fomc.study.config`).
HARMONICS_RANGE = (4, 256)


def default_dt(plant: Plant) -> float:
    """The requested step [s] where none is given: the plant's ``defaults.dt``."""
    return plant.defaults.dt


def default_control_on(plant: Plant) -> str:
    """The switch-on where none is given, as a study's time text: ``"4T"`` for
    ``defaults.t_on_periods = 4`` (read as ``4 * T``: exactly ``plant.defaults.t_on(T)``)."""
    return f"{plant.defaults.t_on_periods}T"


def scenario_period(plant: Plant, scenario: Scenario, constants: Sequence[float]) -> float:
    """The scenario's UPO period T, following the forcing when ``constants`` move it: T stays
    the same number of forcing periods (the scenario's T when the forcing frequency is its own).
    ``constants`` must hold a forcing frequency > 0 (checked before)."""
    period = scenario.period
    forcing_period = plant.forcing_period(constants)
    if forcing_period is not None:
        period *= forcing_period / plant.forcing_period(scenario.constants)
    return period


def filled_controller(settings: Controller, plant: Plant, period: float) -> Controller:
    """``settings`` with every default filled in: the plant's paper values (the controller's
    ``resolved(plant)``, where it has one) and the switch-on (its own ``t_on``, else
    :func:`fomc.model.loop.switch_on_time`'s default). Filling twice changes nothing."""
    from fomc.model.loop import switch_on_time

    resolved = getattr(settings, "resolved", None)
    filled = resolved(plant) if callable(resolved) else settings
    return replace(filled, t_on=switch_on_time(settings, plant, period))


@dataclass(frozen=True)
class LoopSetup:
    """One closed-loop run with every default filled in (see the module docstring).

    Times in seconds. ``dt_requested``: the step asked for; ``dt`` = T / ``delay_steps``, the step
    used; ``steps``: :func:`fomc.grid.step_count` of ``t_end``; ``t_on``: the switch-on of a
    controller that names none (each controller's own is in its settings); ``theta``: the true
    plant's, ``nominal_theta``: what the model-based parts (the UPO, the linear controller)
    assume; ``steady_steps``: grid points of the steady window (the last ones of the horizon),
    which need not be whole periods; ``memory``: the engine's memory strategy as given."""

    plant: Plant
    scenario: Scenario
    alpha: float
    period: float
    dt_requested: float
    dt: float
    delay_steps: int
    steps: int
    t_end: float
    t_on: float
    constants: tuple[float, ...]
    theta: tuple[float, ...]
    nominal_theta: tuple[float, ...]
    x0: tuple[float, ...]
    disturbance: Disturbance
    controllers: tuple[Controller, ...]
    steady_steps: int
    tolerance: float
    orbit_rule: str
    harmonics: int
    memory: Any

    @property
    def steady_window(self) -> float:
        """The steady window [s]: ``steady_steps`` steps of dt."""
        return self.steady_steps * self.dt

    def controller(self, name: str) -> Controller:
        """The filled-in settings of the controller ``name``."""
        for settings in self.controllers:
            if settings.name == name:
                return settings
        raise FomcInputError("controller", name, ", ".join(c.name for c in self.controllers))

    def resolved(self) -> dict[str, Any]:
        """The setup as JSON-able data (``fomc simulate``'s ``metrics.json`` ``scenario``)."""
        plant = self.plant
        return {
            "system": plant.name,
            "scenario": self.scenario.name,
            "alpha": self.alpha,
            "period": self.period,
            "dt": self.dt,
            "dt_requested": self.dt_requested,
            "delay_steps": self.delay_steps,
            "steps": self.steps,
            "t_end": self.t_end,
            "t_on": self.controllers[0].t_on if self.controllers else self.t_on,
            "constants": dict(zip(plant.constant_names, self.constants, strict=True)),
            "theta": dict(zip(plant.theta_names, self.theta, strict=True)),
            "nominal_theta": dict(zip(plant.theta_names, self.nominal_theta, strict=True)),
            "initial_state": self.x0,
            "disturbance": {"bias": self.disturbance.bias, "tones": self.disturbance.tones},
            "disturbance_bound": self.disturbance.bound,
            "tolerance": self.tolerance,
            "steady_steps": self.steady_steps,
            "steady_window": self.steady_window,
            "orbit_rule": self.orbit_rule,
            "harmonics": self.harmonics,
            "controllers": {c.name: c.settings() for c in self.controllers},
        }


def _whole(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise FomcInputError(name, value, "an integer >= 1")
    return value


def resolve_setup(
    system: str | Plant = "duffing",
    *,
    scenario: str = DEFAULT_SCENARIO,
    alpha: float | None = None,
    period: float | None = None,
    constants: Any = None,
    theta: Any = None,
    nominal_theta: Any = None,
    initial_state: Any = None,
    disturbance: Disturbance | None = None,
    dt: float | None = None,
    t_end: float | None = None,
    t_on: float | None = None,
    controllers: Sequence[Controller] = (),
    tolerance: float = DEFAULT_TOLERANCE,
    steady_periods: int | None = None,
    steady_steps: int | None = None,
    orbit_rule: str = DEFAULT_ORBIT_RULE,
    harmonics: int = DEFAULT_HARMONICS,
    memory: Any = "full",
) -> LoopSetup:
    """The :class:`LoopSetup` of the user's choices (None: the default), or a
    :class:`FomcInputError` naming the first field out of its bounds. Starts no Taichi and
    computes nothing long.

    Defaults: ``alpha`` and ``constants`` the scenario's; ``period`` the scenario's, following the
    forcing (:func:`scenario_period`); ``theta``, ``nominal_theta``, ``initial_state`` the plant's;
    ``disturbance`` and ``dt`` the plant's defaults; ``t_end`` one period (a setup for the orbit
    search only, as ``fomc upo``'s); ``t_on`` ``defaults.t_on_periods`` periods; the steady window
    ``steady_steps`` grid points, else ``steady_periods`` periods, else
    :data:`DEFAULT_STEADY_PERIODS`. ``constants`` and ``theta`` may be mappings of overrides by
    name. The bounds are a study's (:mod:`fomc.validate`): the order, the steps of the horizon and
    of a period, the forcing frequency, the state bound."""
    from fomc import validate as limits
    from fomc.engine import memory_strategy
    from fomc.grid import adjusted_step, step_count
    from fomc.model.plants import get_plant
    from fomc.model.plants.base import named_values
    from fomc.validate import check_number, check_vector, parse_orbit_rule

    plant = get_plant(system) if isinstance(system, str) else system
    chosen = plant.scenario(scenario)
    alpha = chosen.alpha if alpha is None else alpha
    alpha = check_number("alpha", alpha, low=limits.MIN_ALPHA, high=1.0)
    constants = named_values("constants", plant.constant_names, chosen.constants, constants)
    for name, value in zip(plant.constant_names, constants, strict=True):
        check_number(f"constants.{name}", value, low=-limits.MAX_STATE, high=limits.MAX_STATE)
    if plant.forcing_constant is not None:  # first: the forcing period divides by it
        name = plant.forcing_constant
        check_number(f"constants.{name}", constants[plant.constant_names.index(name)],
                     low=limits.FORCING_RANGE[0], high=limits.FORCING_RANGE[1])  # fmt: skip
    forcing_period = plant.forcing_period(constants)
    period = check_number(
        "period", scenario_period(plant, chosen, constants) if period is None else period,
        low=0.0, low_open=True, high=limits.MAX_SECONDS,
    )  # fmt: skip
    if forcing_period is not None:
        multiple = period / forcing_period
        k = round(multiple)
        if not (1 <= k <= limits.MAX_FORCING_PERIODS and abs(multiple - k) <= 1e-3 * k):
            raise FomcInputError(
                "period", period,
                f"k forcing periods 2 pi / {plant.forcing_constant} = {forcing_period:.6g} s with "
                f"k = 1 .. {limits.MAX_FORCING_PERIODS} (a forced system's periodic orbits)",
            )  # fmt: skip
    if isinstance(theta, Mapping):  # overrides by name
        theta = named_values("theta", plant.theta_names, plant.theta, theta)
    theta = check_vector("theta", plant.theta if theta is None else theta, plant.m,
                         high=limits.MAX_STATE)  # fmt: skip
    nominal = check_vector(
        "nominal_theta", plant.theta if nominal_theta is None else nominal_theta, plant.m,
        high=limits.MAX_STATE,
    )  # fmt: skip
    x0 = check_vector(
        "initial_state", plant.initial_state if initial_state is None else initial_state,
        plant.n, high=limits.MAX_STATE,
    )  # fmt: skip
    if disturbance is None:
        disturbance = plant.defaults.disturbance
    if not isinstance(disturbance, Disturbance):
        raise FomcInputError("disturbance", disturbance, "a Disturbance (bias and tones)")
    dt_requested = check_number(
        "dt", default_dt(plant) if dt is None else dt,
        low=period / limits.MAX_STEPS_PER_PERIOD, high=period,
    )  # fmt: skip
    dt, delay_steps = adjusted_step(period, dt_requested)
    t_end = check_number(
        "t_end", period if t_end is None else t_end, low=dt, high=limits.MAX_STEPS * dt
    )
    steps = step_count(t_end, dt)
    memory_kind = memory.get("kind") if isinstance(memory, dict) else memory
    limits.check_steps("t_end", t_end, steps, dt, full_memory=memory_kind == "full")
    tolerance = check_number("tolerance", tolerance, low=0.0, low_open=True,
                             high=limits.MAX_STATE)  # fmt: skip
    if steady_steps is not None:
        steady_steps = _whole("steady_steps", steady_steps)
    else:
        periods = DEFAULT_STEADY_PERIODS if steady_periods is None else steady_periods
        steady_steps = _whole("steady_periods", periods) * delay_steps
    parse_orbit_rule(orbit_rule, "orbit_rule")
    low, high = HARMONICS_RANGE  # find_orbits' range (it checks again, after the engine starts)
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or not (
        low <= harmonics <= high
    ):
        raise FomcInputError("harmonics", harmonics, f"an integer in [{low}, {high}]")
    controllers = tuple(controllers)
    if len({c.name for c in controllers}) != len(controllers):
        raise FomcInputError(
            "controllers", [c.name for c in controllers], "each controller at most once"
        )
    for c in controllers:  # a switch-on of its own: a time inside the horizon, as in a study
        if c.t_on is not None:
            check_number(f"{c.name}.t_on", c.t_on, low=0.0, high=t_end - dt)
    if t_on is not None:  # the switch-on of every controller that names none: like the
        # default, it may lie past the horizon (a run that never switches on)
        t_on = check_number("t_on", t_on, low=0.0, high=limits.MAX_SECONDS)
        controllers = tuple(c if c.t_on is not None else replace(c, t_on=t_on)
                            for c in controllers)  # fmt: skip
    else:
        t_on = plant.defaults.t_on(period)
    controllers = tuple(filled_controller(c, plant, period) for c in controllers)
    for c in controllers:
        c.check(plant, alpha)  # the order matters to Matignon's condition on eta
    memory_strategy(memory)  # a bad memory setting fails here, before the orbit search
    return LoopSetup(
        plant=plant, scenario=chosen, alpha=alpha, period=period, dt_requested=dt_requested,
        dt=dt, delay_steps=delay_steps, steps=steps, t_end=t_end, t_on=t_on,
        constants=tuple(constants), theta=theta, nominal_theta=nominal, x0=x0,
        disturbance=disturbance, controllers=controllers, steady_steps=steady_steps,
        tolerance=tolerance, orbit_rule=orbit_rule, harmonics=harmonics, memory=memory,
    )  # fmt: skip


__all__ = [
    "DEFAULT_HARMONICS", "DEFAULT_ORBIT_RULE", "DEFAULT_SCENARIO", "DEFAULT_STEADY_PERIODS",
    "DEFAULT_TOLERANCE", "LoopSetup", "default_control_on", "default_dt", "filled_controller",
    "resolve_setup", "scenario_period",
]  # fmt: skip
