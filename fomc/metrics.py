"""Per-trajectory performance metrics of a closed loop: convergence times, steady-state errors,
control effort, final estimates. Inputs are full-resolution arrays on the engine's grid.

- delay error:     ||x(t) - x(t - T)||_2   (what Theorem 1 drives to 0, eq. error_convergence)
- tracking error:  ||x(t) - x*(t)||_2                   (distance to the target UPO)
- convergence time of an error: the first grid time t >= t_on after which the error stays below
  ``tolerance`` up to the end, and at least over the whole steady window (NaN when it never does,
  when it only dips below just before the horizon, or when the trajectory stopped early);
  reported as absolute time and as time after switch-on;
- steady-state RMS: root mean square over the last ``steady_periods`` periods;
- control effort: RMS of u over [t_on, end] and peak |u|.
"""

import math

import numpy as np


def convergence_time(
    t: np.ndarray, error: np.ndarray, tolerance: float, t_on: float, dwell: int = 1
) -> float:
    """First t >= t_on after which ``error`` stays < ``tolerance`` until the end, for at least the
    last ``dwell`` grid points; NaN if never (an error that dips below the tolerance just before
    the horizon has not converged)."""
    above = ~(error < tolerance)  # NaN counts as above
    above &= t >= t_on - 1e-12
    after_on = np.flatnonzero(t >= t_on - 1e-12)
    if after_on.size == 0 or above[-1]:
        return math.nan
    last_above = np.flatnonzero(above)
    index = after_on[0] if last_above.size == 0 else last_above[-1] + 1
    if t.shape[0] - index < dwell:
        return math.nan
    return float(t[index])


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
    steady_periods: int,
) -> dict[str, float]:
    """Metrics of one trajectory: ``t`` (N,), ``x`` (N, n), ``u`` (N,), ``reference`` (N, n)."""
    delay = delay_error(x, delay_steps)
    dwell = steady_periods * delay_steps  # converged: below the tolerance over the steady window
    window = slice(max(0, t.shape[0] - dwell), t.shape[0])
    on = t >= t_on - 1e-12
    out = {
        "delay_error_convergence_time": convergence_time(t, delay, tolerance, t_on, dwell),
        "delay_error_steady_rms": _rms(delay[window]),
        "u_rms": _rms(u[on]),
        "u_peak": float(np.nanmax(np.abs(u[on]))) if on.any() else math.nan,
        "u_steady_rms": _rms(u[window]),
    }
    if reference is not None:
        tracking = np.linalg.norm(x - reference, axis=1)
        out["tracking_convergence_time"] = convergence_time(t, tracking, tolerance, t_on, dwell)
        out["tracking_steady_rms"] = _rms(tracking[window])
        out["tracking_steady_max"] = float(np.nanmax(tracking[window]))
    for key in ("delay_error_convergence_time", "tracking_convergence_time"):
        if key in out:
            out[key.replace("_time", "_after_on")] = out[key] - t_on
    return out


def _rms(values: np.ndarray) -> float:
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan
