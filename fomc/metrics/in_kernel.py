"""A closed loop's metrics computed inside the kernel as it runs: no time series is kept.

The names, units and definitions are the vocabulary's (:mod:`fomc.metrics`), those of
:mod:`fomc.metrics.from_series` (which computes them from stored series, for ``fomc simulate``);
``tests/test_loop_metrics.py`` checks that both agree on the same runs:

- periodicity error ||x(t) - x(t - T)||_2 over the plant states (undefined for t < T: counted as
  above the tolerance), tracking error ||x(t) - x*(t)||_2 to a reference orbit; "below the
  tolerance" is ``error < tolerance`` on the error itself (not its square), as in
  fomc.metrics.from_series;
- ``*_time``: the first grid time t >= t_on after which the error stays below the tolerance until
  t_end, over at least the last ``dwell`` grid points (NaN otherwise, or if the trajectory
  stopped). :func:`summarize` gives it from t = 0; the vocabulary's ``convergence_time`` and
  ``periodicity_time`` (the table's columns, metrics.json's keys) are that minus t_on, the
  subtraction done by :func:`fomc.study.run.run_chunk`;
- ``steady_state_error``, ``periodicity_error``: RMS over the steady window (the last
  ``steady_steps`` grid points, steps n_steps + 1 - steady_steps .. n_steps); ``*_max``: the
  maximum over the same points. Both skip the points of the window with t < T, where the
  periodicity error is undefined (NaN if that leaves none). With ``dwell`` = ``steady_steps`` and a
  window that starts at or after t_on (and T), a time is finite exactly when the maximum is
  below the tolerance: the maximum is the quantity the convergence rule uses, the RMS is not;
- ``control_rms``, ``control_peak``: over t >= t_on; ``control_steady_rms`` over the window;
- ``state_peak``: max |x_i| over the run (how far a trajectory went before it stopped).

Per step the observer reads x(t - T) and u(t) from the history ring and the reference orbit from
its table of one period (the engine evaluates the series on those grid steps once per trajectory:
:mod:`fomc.engine.observer`; the series itself where the orbit does not repeat after T) and
updates thirteen running values (:data:`OBSERVED`). It is an engine
:class:`~fomc.engine.observer.Observer` handed to the run beside the closed loop
(:class:`LoopMetrics`, the ``observe`` argument of :func:`fomc.model.loop.run_loop`); its own
settings rows hold the :data:`SETTINGS` block and the reference orbit
(:func:`fomc.model.orbit_series.block`).
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from fomc.engine.observer import Observer
from fomc.engine.problem import past_value, periodic_value
from fomc.model import orbit_series as series
from fomc.model.loop import LOOP, ClosedLoop, switch_on_time
from fomc.model.params import Block, Layout

OBSERVED = (
    ("periodicity_last_above", -1.0),  # last step >= on_step with the error >= tolerance
    ("tracking_last_above", -1.0),
    ("steady_periodicity_sq", 0.0),
    ("steady_periodicity_count", 0.0),
    ("steady_tracking_sq", 0.0),
    ("steady_periodicity_max", 0.0),  # max of the error (not squared) over the steady window
    ("steady_tracking_max", 0.0),
    ("steady_control_sq", 0.0),
    ("steady_count", 0.0),
    ("control_sq", 0.0),
    ("control_count", 0.0),
    ("control_peak", 0.0),
    ("state_peak", 0.0),
)
NAMES = tuple(name for name, _ in OBSERVED)
INITIAL = tuple(value for _, value in OBSERVED)
#: The observer's own settings per trajectory: the tolerance on both errors, the first grid step
#: with t >= t_on, the first step of the steady window, and whether a reference orbit is given.
SETTINGS = Block("metrics", "tolerance", "on_step", "steady_start_step", "has_reference")


@dataclass(frozen=True)
class MetricSettings:
    """``tolerance`` on both errors; ``steady_steps`` grid points in the steady window."""

    tolerance: float
    steady_steps: int


def on_step(t_on: float, dt: float) -> int:
    """The first grid step with t >= t_on."""
    return max(0, math.ceil((t_on - 1e-12) / dt - 1e-9))


def settings_layout(n: int) -> Layout:
    """The observer's settings row for a plant of ``n`` states: :data:`SETTINGS`, then the
    reference orbit's series."""
    return Layout([SETTINGS, series.block("reference", n)])


@dataclass(frozen=True)
class LoopMetrics:
    """The in-kernel metrics as the ``observe`` argument of :func:`fomc.model.loop.run_loop`:
    ``settings`` (tolerance, steady window) and ``reference``, the orbit of the tracking error
    for every trajectory, a list of B orbits (each trajectory's own; None where it has none), or
    None (no tracking error)."""

    settings: MetricSettings
    reference: object = None

    def observer(self, loop: ClosedLoop) -> Observer:
        return observer_for(loop)

    def settings_rows(self, loop: ClosedLoop, each, *, dt: float, n_steps: int) -> np.ndarray:
        """(B, width) rows of :func:`settings_layout` for the B trajectories of ``each``."""
        layout = settings_layout(loop.plant.n)
        references = self.reference
        if not isinstance(references, (list, tuple)):
            references = [references] * len(each)
        if len(references) != len(each):
            raise ValueError(f"reference: one orbit (or None) per trajectory, {len(each)}")
        steady_start = max(0, n_steps + 1 - self.settings.steady_steps)
        encoded = {}  # the series once per distinct orbit, the rest once per switch-on time
        rows = np.empty((len(each), layout.width))
        for b, (settings, orbit) in enumerate(zip(each, references, strict=True)):
            key = (settings, id(orbit))
            if key not in encoded:
                t_on = switch_on_time(settings, loop.plant, loop.period)
                encoded[key] = layout.row({
                    "metrics": {
                        "tolerance": self.settings.tolerance,
                        "on_step": on_step(t_on, dt),
                        "steady_start_step": steady_start,
                        "has_reference": 0.0 if orbit is None else 1.0,
                    },
                    "reference": series.encode(orbit, loop.plant.n),
                })  # fmt: skip
            rows[b] = encoded[key]
        return rows


_observers: dict[ClosedLoop, Observer] = {}


def observer_for(loop: ClosedLoop) -> Observer:
    """The metrics observer of ``loop`` (built once per loop)."""
    if loop not in _observers:
        n = loop.plant.n
        reference = series.series_function(n, settings_layout(n).at("reference"))

        @ti.func
        def tabulate(t, traj, params: ti.template(), settings: ti.template()):
            return reference(t, traj, settings)

        _observers[loop] = Observer(
            name=f"metrics of {loop.problem.name}",
            observe=_build_observe(loop),
            initial=INITIAL,
            names=NAMES,
            n_settings=settings_layout(n).width,
            n_tabulated=n,  # the reference orbit over one period (engine/observer.py)
            tabulate=tabulate,
        )
    return _observers[loop]


def _build_observe(loop: ClosedLoop):
    """``observe(t, y, traj, step, params, past, observed, settings)`` for ``loop``: its plant's
    ``n`` states are the first of the state vector, the u channel first after all states."""
    n = loop.plant.n
    layout = settings_layout(n)
    x_star = series.series_function(n, layout.at("reference"))
    w0_at = layout.at("reference", "w0")
    # the reference's table (observer_for) follows the problem's channels and tables
    table_at = loop.problem.n_channels + loop.problem.n_tabulated
    u_channel = loop.layout.n_state
    delay_steps_at = loop.layout.at(LOOP, "delay_steps")
    period_at = loop.layout.at(LOOP, "period")
    tolerance_at, on_step_at = layout.at(SETTINGS, "tolerance"), layout.at(SETTINGS, "on_step")
    steady_start_at = layout.at(SETTINGS, "steady_start_step")
    has_reference_at = layout.at(SETTINGS, "has_reference")
    (
        periodicity_last, tracking_last, steady_periodicity, steady_periodicity_count,
        steady_tracking, steady_periodicity_max, steady_tracking_max, steady_control, steady_count,
        control_sq, control_count, control_peak, state_peak_at,
    ) = range(len(NAMES))  # fmt: skip

    @ti.func
    def observe(
        t,
        y,
        traj,
        step,
        params: ti.template(),
        past: ti.template(),
        observed: ti.template(),
        settings: ti.template(),
    ):
        tolerance = settings[traj, tolerance_at]
        first_on = ti.i32(settings[traj, on_step_at])
        steady_start = ti.i32(settings[traj, steady_start_at])
        has_reference = settings[traj, has_reference_at] > 0.5
        delay_steps = ti.i32(params[traj, delay_steps_at])
        periodicity_sq = 0.0
        for i in ti.static(range(n)):
            gap = y[i] - past_value(past, traj, i, step - delay_steps)
            periodicity_sq += gap * gap
        periodicity_defined = step >= delay_steps
        tracking_sq = 0.0
        if has_reference:
            target = ti.Vector.zero(ti.f64, n)
            if series.repeats_every(settings[traj, w0_at], params[traj, period_at]):
                # t = step dt: the reference at step mod T/dt, from its table of one period
                for i in ti.static(range(n)):
                    target[i] = periodic_value(past, traj, table_at + i, step, delay_steps)
            else:
                target = x_star(t, traj, settings)
            for i in ti.static(range(n)):
                tracking_sq += (y[i] - target[i]) ** 2
        u = past_value(past, traj, u_channel, step)
        # compare the errors, not their squares, with the tolerance: then "converged" and "the
        # maximum over the steady window is below the tolerance" are one test, to the last bit
        periodicity = ti.sqrt(periodicity_sq)
        tracking = ti.sqrt(tracking_sq)
        if step >= first_on:
            above = 1
            if periodicity_defined:
                if periodicity < tolerance:
                    above = 0
            if above == 1:
                observed[traj, periodicity_last] = step
            if has_reference:
                if tracking >= tolerance:  # (a NaN state has stopped the trajectory)
                    observed[traj, tracking_last] = step
            observed[traj, control_sq] += u * u
            observed[traj, control_count] += 1.0
            peak = observed[traj, control_peak]
            observed[traj, control_peak] = ti.max(peak, ti.abs(u))
        if step >= steady_start:
            if periodicity_defined:
                observed[traj, steady_periodicity] += periodicity_sq
                observed[traj, steady_periodicity_count] += 1.0
                largest = observed[traj, steady_periodicity_max]
                observed[traj, steady_periodicity_max] = ti.max(largest, periodicity)
            observed[traj, steady_tracking] += tracking_sq
            largest_tracking = observed[traj, steady_tracking_max]
            observed[traj, steady_tracking_max] = ti.max(largest_tracking, tracking)
            observed[traj, steady_control] += u * u
            observed[traj, steady_count] += 1.0
        state_peak = observed[traj, state_peak_at]
        for i in ti.static(range(n)):
            state_peak = ti.max(state_peak, ti.abs(y[i]))
        observed[traj, state_peak_at] = state_peak

    return observe


def _convergence_time(last_above, first_on: int, n_steps: int, dt: float, dwell: int):
    start = np.where(last_above < first_on, first_on, last_above + 1.0)  # first step below for good
    # below over the last `dwell` grid points at least (steps start .. n_steps)
    return np.where(n_steps + 1 - start >= dwell, start * dt, np.nan)


def summarize(
    solution, *, dt: float, t_on: float, has_reference, dwell: int = 1
) -> dict[str, np.ndarray]:
    """Per-trajectory metrics (arrays of shape (B,)) from a run's observed values, named as in a
    study's table: ``periodicity_time``, ``periodicity_error`` (RMS), ``periodicity_error_max``,
    ``control_rms``, ``control_peak``, ``control_steady_rms``, ``state_peak`` and, where a
    trajectory has a reference, ``convergence_time``, ``steady_state_error`` (RMS),
    ``steady_state_error_max`` (see the module docstring). The two times are in s after the
    switch-on ``t_on`` [s], as the vocabulary (and
    :func:`fomc.metrics.from_series.trajectory_metrics`) has them.

    NaN for every trajectory that did not reach the final time (``state_peak`` excepted).
    ``has_reference``: whether the tracking error had a reference, for all (bool) or per
    trajectory ((B,) bool); NaN where it had none. ``dwell``: grid points the error must stay
    below the tolerance at the end to count as converged (the steady window in a study)."""
    values = {name: solution.observed[:, index] for index, name in enumerate(NAMES)}
    done = solution.status == 0
    n_steps = solution.n_steps
    first_on = on_step(t_on, dt)

    def rms(total, count):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, np.sqrt(total / np.maximum(count, 1)), np.nan)

    out = {
        "periodicity_time": _convergence_time(
            values["periodicity_last_above"], first_on, n_steps, dt, dwell
        )
        - t_on,
        "periodicity_error": rms(
            values["steady_periodicity_sq"], values["steady_periodicity_count"]
        ),
        "periodicity_error_max": np.where(
            values["steady_periodicity_count"] > 0, values["steady_periodicity_max"], np.nan
        ),
        "control_rms": rms(values["control_sq"], values["control_count"]),
        "control_peak": np.where(values["control_count"] > 0, values["control_peak"], np.nan),
        "control_steady_rms": rms(values["steady_control_sq"], values["steady_count"]),
    }
    referenced = np.broadcast_to(np.asarray(has_reference, dtype=bool), done.shape)
    if referenced.any():
        out["convergence_time"] = np.where(
            referenced,
            _convergence_time(values["tracking_last_above"], first_on, n_steps, dt, dwell) - t_on,
            np.nan,
        )
        out["steady_state_error"] = np.where(
            referenced, rms(values["steady_tracking_sq"], values["steady_count"]), np.nan
        )
        out["steady_state_error_max"] = np.where(
            referenced & (values["steady_count"] > 0), values["steady_tracking_max"], np.nan
        )
    for name in out:
        out[name] = np.where(done, out[name], np.nan)
    out["state_peak"] = values["state_peak"]
    return out
