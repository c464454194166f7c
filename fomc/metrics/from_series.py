"""Per-trajectory performance metrics of a closed loop: convergence times, steady-state errors,
control effort, final estimates. Inputs are full-resolution arrays on the engine's grid.

- delay error:     ||x(t) - x(t - T)||_2   (what Theorem 1 drives to 0, eq. error_convergence;
  undefined, NaN, for t < T)
- tracking error:  ||x(t) - x*(t)||_2                   (distance to the target UPO)
- convergence time of an error: the first grid time t >= t_on after which the error stays below
  ``tolerance`` up to the end, and at least over the whole steady window (NaN when it never does,
  when it only dips below just before the horizon, or when the trajectory stopped early);
  reported as absolute time and as time after switch-on; :func:`missing_time_reason` says why
  one is NaN;
- steady window: the last ``steady_steps`` grid points (or ``steady_periods`` periods,
  ``steady_periods * delay_steps`` points); over it the RMS and the maximum of each error (the
  points with t < T skipped for the delay error). The maximum is what the convergence rule
  tests: with a window after t_on, a time is finite exactly when the maximum is below the
  tolerance;
- control effort: RMS of u over [t_on, end] and peak |u|.

A trajectory that stopped before the horizon (``stopped_at``) has NaN for every metric, as in a
study's table (:mod:`fomc.metrics.in_kernel`, which computes the same metrics inside the kernel).
"""

import math

import numpy as np


def convergence_time(
    t: np.ndarray, error: np.ndarray, tolerance: float, t_on: float, dwell: int = 1
) -> float:
    """First t >= t_on after which ``error`` stays < ``tolerance`` until the end, for at least the
    last ``dwell`` grid points; NaN if never (an error that dips below the tolerance just before
    the horizon has not converged)."""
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
    """Why :func:`convergence_time` (with the same arguments) is NaN, as a sentence; None when it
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

    Keys: ``delay_error_convergence_time`` and ``_after_on``, ``delay_error_steady_rms``,
    ``periodicity_error_max``, ``periodicity_time_missing_reason``, ``u_rms``, ``u_peak``,
    ``u_steady_rms`` and, with a reference, ``tracking_convergence_time`` and ``_after_on``,
    ``tracking_steady_rms``, ``steady_state_error_max``, ``convergence_time_missing_reason``
    (None when the time is there). ``stopped_at``: the time [s] the trajectory stopped, None if
    it reached the horizon. The steady window: ``steady_steps`` grid points, or
    ``steady_periods`` periods."""
    delay = delay_error(x, delay_steps)
    # converged: below the tolerance over the steady window
    dwell = steady_steps if steady_steps is not None else steady_periods * delay_steps
    window = slice(max(0, t.shape[0] - dwell), t.shape[0])
    on = t >= t_on - 1e-12
    out = {
        "delay_error_convergence_time": convergence_time(t, delay, tolerance, t_on, dwell),
        "delay_error_steady_rms": _rms(delay[window]),
        "periodicity_error_max": _max(delay[window]),
        "periodicity_time_missing_reason": missing_time_reason(
            t, delay, tolerance, t_on, dwell, stopped_at
        ),
        "u_rms": _rms(u[on]),
        "u_peak": _max(np.abs(u[on])),
        "u_steady_rms": _rms(u[window]),
    }
    if reference is not None:
        tracking = np.linalg.norm(x - reference, axis=1)
        out["tracking_convergence_time"] = convergence_time(t, tracking, tolerance, t_on, dwell)
        out["tracking_steady_rms"] = _rms(tracking[window])
        out["steady_state_error_max"] = _max(tracking[window])
        out["convergence_time_missing_reason"] = missing_time_reason(
            t, tracking, tolerance, t_on, dwell, stopped_at
        )
    if stopped_at is not None:  # as in the table: a stopped trajectory has no metrics
        for key, value in out.items():
            if isinstance(value, float):
                out[key] = math.nan
    for key in ("delay_error_convergence_time", "tracking_convergence_time"):
        if key in out:
            out[key.replace("_time", "_after_on")] = out[key] - t_on
    return out


def _rms(values: np.ndarray) -> float:
    """RMS of the finite values (NaN marks an undefined error), NaN if there are none."""
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def _max(values: np.ndarray) -> float:
    """Maximum of the finite values, NaN if there are none."""
    values = values[np.isfinite(values)]
    return float(np.max(values)) if values.size else math.nan
