"""Per-trajectory performance metrics of a closed loop computed from its stored series, for
``fomc simulate``: the metrics a study computes inside the kernel (:mod:`fomc.metrics.in_kernel`),
under the same names, units and definitions (the vocabulary: :mod:`fomc.metrics`). Inputs are
full-resolution arrays on the engine's grid.

- periodicity error: ||x(t) - x(t - T)||_2 (what Theorem 1 drives to 0, eq. error_convergence;
  undefined, NaN, for t < T): :func:`delay_error`;
- tracking error:    ||x(t) - x*(t)||_2 (distance to the target UPO);
- ``convergence_time`` (tracking error), ``periodicity_time`` (periodicity error): the first grid
  time t >= t_on after which the error stays below ``tolerance`` up to the end, and at least over
  the whole steady window (:func:`first_time_below`), in seconds after switch-on (minus t_on);
  NaN when it never does, when it only dips below just before the horizon, or when the
  trajectory stopped early; :func:`missing_time_reason` says why one is NaN;
- steady window: the last ``steady_steps`` grid points (or ``steady_periods`` periods,
  ``steady_periods * delay_steps`` points); over it the RMS (``steady_state_error``,
  ``periodicity_error``) and the maximum (``steady_state_error_max``, ``periodicity_error_max``)
  of each error (the points with t < T
  skipped for the periodicity error). The maximum is what the convergence rule tests: with a
  window after t_on, a time is finite exactly when the maximum is below the tolerance;
- control effort: ``control_rms`` and ``control_peak`` (max |u|) over [t_on, end],
  ``control_steady_rms`` over the steady window; ``state_peak``: max |x_i| over the run.

A trajectory that stopped before the horizon (``stopped_at``) has NaN for every metric but
``state_peak``, as in a study's table.
"""

import math

import numpy as np


def first_time_below(
    t: np.ndarray, error: np.ndarray, tolerance: float, t_on: float, dwell: int = 1
) -> float:
    """First grid time t >= t_on (from t = 0) after which ``error`` stays < ``tolerance`` until the
    end, for at least the last ``dwell`` grid points; NaN if never (an error that dips below the
    tolerance just before the horizon has not converged). Minus t_on, the vocabulary's
    ``*_time``."""
    start = _final_stretch_start(t, error, tolerance, t_on)
    if start is None or t.shape[0] - start < dwell:
        return math.nan
    return float(t[start])


def missing_time_reason(
    t: np.ndarray,
    error: np.ndarray,
    tolerance: float,
    t_on: float,
    dwell: int = 1,
    stopped_at: float | None = None,
) -> str | None:
    """Why :func:`first_time_below` (with the same arguments) is NaN, as a sentence; None when it
    is a time. ``stopped_at``: the time [s] a trajectory that did not reach the horizon stopped."""
    if stopped_at is not None:
        return f"the trajectory stopped at t = {stopped_at:.6g} s, before the horizon"
    after_on = t >= t_on - 1e-12
    if not after_on.any():
        return f"the controller switches on at t = {t_on:.6g} s, after the horizon"
    below = error < tolerance  # NaN (undefined) is not below
    if not below[after_on].any():
        return f"the error was never below the tolerance {tolerance:g} after switch-on"
    if not below[-1]:
        return (
            f"the error is {error[-1]:.3g} at the end (t = {t[-1]:.6g} s), not below the "
            f"tolerance {tolerance:g}"
        )
    start = _final_stretch_start(t, error, tolerance, t_on)
    held = t.shape[0] - start
    if held >= dwell:
        return None
    dt = float(t[1] - t[0])
    return (
        f"the error was below the tolerance {tolerance:g} from t = {t[start]:.6g} s to the end "
        f"({held * dt:.4g} s), but it must stay below over the whole steady window "
        f"({dwell * dt:.4g} s): the horizon is {(dwell - held) * dt:.4g} s too short "
        f"(t_end >= {t[-1] + (dwell - held) * dt:.6g} s)"
    )


def _final_stretch_start(t, error, tolerance, t_on) -> int | None:
    """Index of the first grid point of the final stretch at or after t_on over which ``error``
    is below ``tolerance`` (NaN counts as above); None when the last point is not below."""
    above = ~(error < tolerance)
    above &= t >= t_on - 1e-12
    after_on = np.flatnonzero(t >= t_on - 1e-12)
    if after_on.size == 0 or above[-1]:
        return None
    last_above = np.flatnonzero(above)
    return int(after_on[0] if last_above.size == 0 else last_above[-1] + 1)


def delay_error(x: np.ndarray, delay_steps: int) -> np.ndarray:
    """||x(t) - x(t - T)||_2 on the grid, shape (N,); NaN for the first ``delay_steps`` points."""
    error = np.full(x.shape[0], np.nan)
    error[delay_steps:] = np.linalg.norm(x[delay_steps:] - x[:-delay_steps], axis=1)
    return error


def trajectory_metrics(
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    *,
    delay_steps: int,
    reference: np.ndarray | None,
    t_on: float,
    tolerance: float,
    steady_periods: int | None = None,
    steady_steps: int | None = None,
    stopped_at: float | None = None,
) -> dict[str, float | str | None]:
    """Metrics of one trajectory: ``t`` (N,), ``x`` (N, n), ``u`` (N,), ``reference`` (N, n).

    Keys, those of :func:`fomc.metrics.in_kernel.summarize` (see the module docstring):
    ``periodicity_time``, ``periodicity_error``, ``periodicity_error_max``, ``control_rms``,
    ``control_peak``, ``control_steady_rms``, ``state_peak`` and, with a reference,
    ``convergence_time``, ``steady_state_error``, ``steady_state_error_max``; times in s after
    switch-on. With each time its ``*_missing_reason`` (None when the time is there).
    ``stopped_at``: the time [s] the trajectory stopped, None if it reached the horizon. The
    steady window: ``steady_steps`` grid points, or ``steady_periods`` periods."""
    delay = delay_error(x, delay_steps)
    # converged: below the tolerance over the steady window
    dwell = steady_steps if steady_steps is not None else steady_periods * delay_steps
    window = slice(max(0, t.shape[0] - dwell), t.shape[0])
    on = t >= t_on - 1e-12
    out = {
        "periodicity_time": first_time_below(t, delay, tolerance, t_on, dwell) - t_on,
        "periodicity_error": _rms(delay[window]),
        "periodicity_error_max": _max(delay[window]),
        "control_rms": _rms(u[on]),
        "control_peak": _max(np.abs(u[on])),
        "control_steady_rms": _rms(u[window]),
    }
    reasons = {
        "periodicity_time_missing_reason": missing_time_reason(
            t, delay, tolerance, t_on, dwell, stopped_at
        )
    }
    if reference is not None:
        tracking = np.linalg.norm(x - reference, axis=1)
        out["convergence_time"] = first_time_below(t, tracking, tolerance, t_on, dwell) - t_on
        out["steady_state_error"] = _rms(tracking[window])
        out["steady_state_error_max"] = _max(tracking[window])
        reasons["convergence_time_missing_reason"] = missing_time_reason(
            t, tracking, tolerance, t_on, dwell, stopped_at
        )
    if stopped_at is not None:  # as in the table: a stopped trajectory has no metrics
        out = dict.fromkeys(out, math.nan)
    out["state_peak"] = _max(np.abs(x))  # how far it went, stopped or not
    return {**out, **reasons}


def _rms(values: np.ndarray) -> float:
    """RMS of the finite values (NaN marks an undefined error), NaN if there are none."""
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _max(values: np.ndarray) -> float:
    """Maximum of the finite values, NaN if there are none."""
    values = values[np.isfinite(values)]
    return float(np.max(values)) if values.size else math.nan
