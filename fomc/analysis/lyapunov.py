"""The largest Lyapunov exponent from many independent windows, with an interval from their spread.

Benettin's algorithm follows one trajectory and a perturbation of it, and every window of length
tau it records ln(d(tau) / d0) and *renormalises*: the perturbation is scaled back to d0 and the
march goes on. Its estimate is the mean of the windows' log growth over their length. A Caputo
system cannot be renormalised mid-run: its state at t is x(t) and the whole past x([0, t]), and the
engine has no way to scale the past of the perturbed copy. :func:`lyapunov_exponent` therefore runs
the windows *side by side* instead of one after the other:

1. **Starts on the attractor**: ``bases`` trajectories from x(0) + ``spread`` z_b (z_b a standard
   normal draw from (seed, b)) are marched over ``seed_time``; chaos spreads them over the
   attractor and their final states are the windows' starts (one engine call).
2. **The windows** (a second, single engine call): each start b is a base trajectory and
   ``partners`` copies displaced by ``separation`` in directions drawn from (seed, b, j), all of
   them marched from t = 0 over ``window``. A fresh small perturbation at each window's start is
   Benettin's renormalisation; taking the windows from independent bases instead of from one
   trajectory in sequence is the same ergodic average.
3. **The slope**: per base, the mean over its partners of ln(d(t) / separation), fitted by least
   squares on t over [``fit_start``, t_end_b]: ``fit_start`` skips the alignment of the random
   direction with the growing one, t_end_b is ``window`` or the first saved time any partner of
   the base reaches ``saturation`` x the attractor's size (the median over bases of the RMS
   distance of a base from its mean over the window; at least 1e3 x ``separation``): the end of
   the linear growth range.
   A base whose fit range is shorter than a forcing period is not used (counted in ``saturated``).
4. **The interval**: the exponent is the mean of the per-base slopes; its interval is Student's t
   interval of that mean over the bases (they are independent trajectories), at ``confidence``.

At a = 1 the windows' starts are points of the attractor and the result is Benettin's exponent
(tests/test_lyapunov.py checks it against scipy's solve_ivp with the variational equations and
QR renormalisation). At a < 1 each window is a Caputo trajectory started with no past at a point
of the attractor: the number measures the finite-time growth of such trajectories over
[fit_start, t_end_b] from their start, the quantity a controller switched on at some time meets;
it is not the exponent of a renormalised single trajectory (which does not exist in this form).
"""

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from fomc.analysis.intervals import DEFAULT_MEMORY, t_interval
from fomc.errors import FomcInputError
from fomc.io.json_output import plain
from fomc.model.plants.base import Plant, named_values
from fomc.model.setup import default_dt
from fomc.validate import check_number


@dataclass(frozen=True)
class LyapunovEstimate:
    """The mean largest exponent over independent windows and the t interval of that mean."""

    exponent: float  # mean of the per-base slopes [1/s]
    interval: tuple[float, float]  # Student's t interval of the mean [1/s]
    confidence: float
    standard_error: float  # [1/s]
    spread: float  # standard deviation of the per-base slopes [1/s]
    slopes: tuple[float, ...]  # per base used [1/s]
    growth: float  # mean e-folds of ln(d / separation) over a base's fit range
    fit_start: float  # [s]
    fit_end: float  # median end of the fit ranges [s]
    bases: int  # requested
    used: int  # bases with a fit range of at least a forcing period
    saturated: int  # bases whose partners saturated before fit_start + a forcing period
    stopped: int  # bases with a stopped trajectory (seed run or window)
    partners: int
    separation: float
    window: float  # [s]
    seed_time: float  # [s]
    attractor_size: float  # median over bases of the RMS distance from their mean
    method: str = "independent windows from points of the attractor (see fomc.analysis.lyapunov)"
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return plain(asdict(self))

    def describe(self) -> str:
        low, high = self.interval
        return (
            f"lambda = {self.exponent:.3g} 1/s, {100 * self.confidence:.0f} % interval "
            f"[{low:.3g}, {high:.3g}] over {self.used} independent windows "
            f"(per-window spread {self.spread:.2g}, {self.growth:.1f} e-folds fitted over "
            f"[{self.fit_start:.3g}, {self.fit_end:.3g}] s)"
        )


def unit_directions(n: int, count: int, seed: int, index: int) -> np.ndarray:
    """``count`` unit vectors in R^n, drawn from (seed, index) only (isotropic)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, 1]))
    z = rng.standard_normal((count, n))
    return z / np.linalg.norm(z, axis=1, keepdims=True)


def lyapunov_exponent(
    plant: Plant,
    *,
    alpha: float,
    constants: Any = None,
    theta: Any = None,
    initial_state: Any = None,
    dt: float | None = None,
    period: float | None = None,
    bases: int = 32,
    partners: int = 2,
    separation: float = 1e-8,
    spread: float = 1e-3,
    seed_time: float = 200.0,
    window: float = 60.0,
    fit_start: float | None = None,
    saturation: float = 0.1,
    confidence: float = 0.95,
    seed: int = 20261215,
    memory: Any = None,
    starts: Any = None,
) -> LyapunovEstimate:
    """Largest Lyapunov exponent of the open loop (u = 0, d = 0) of ``plant``, by the method of
    the module docstring. ``starts`` (B, n): the windows' starts, given (then no seed run).
    ``fit_start``: default one forcing period. ``dt`` is adjusted so that a forcing period is a
    whole number of steps (:func:`fomc.analysis.chaos.forcing_period`, ``period``)."""
    from fomc.analysis.chaos import _grid, _run_open_loop, forcing_period

    alpha = check_number("alpha", alpha, low=0.0, low_open=True, high=1.0,
                         allowed="0 < alpha <= 1")
    if not (isinstance(bases, int) and bases >= 2):
        raise FomcInputError("bases", bases, "an integer >= 2")
    if not (isinstance(partners, int) and partners >= 1):
        raise FomcInputError("partners", partners, "an integer >= 1")
    separation = check_number("separation", separation, low=1e-14, high=1e-3,
                              allowed="1e-14 <= separation <= 1e-3")
    confidence = check_number("confidence", confidence, low=0.5, high=0.999,
                              allowed="0.5 <= confidence <= 0.999")
    constants = named_values("constants", plant.constant_names, plant.constants, constants)
    theta = named_values("theta", plant.theta_names, plant.theta, theta)
    t_f = forcing_period(plant, constants, period)
    dt_used, steps_per_period, save_every = _grid(t_f, default_dt(plant) if dt is None else dt)
    if fit_start is not None:
        fit_start = check_number("fit_start", fit_start, low=0.0, high=1e9, allowed=">= 0")
    fit_start = t_f if fit_start is None else fit_start
    window = check_number("window", window, low=fit_start + t_f, high=1e9,
                          allowed=f">= fit_start + {t_f:.4g} s")
    memory = DEFAULT_MEMORY if memory is None else memory
    n = plant.n
    stopped_seed = np.zeros(bases, dtype=bool)
    if starts is None:
        x0 = np.array(plant.initial_state if initial_state is None else initial_state, float)
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            raise FomcInputError("initial_state", initial_state, f"{n} finite numbers")
        seed_time = check_number("seed_time", seed_time, low=dt_used, high=1e9,
                                 allowed="a time > dt")
        offsets = np.stack([
            np.random.default_rng(np.random.SeedSequence([seed, b, 0])).standard_normal(n)
            for b in range(bases)
        ])  # fmt: skip
        run = _run_open_loop(plant, x0[None] + spread * offsets, theta, constants, alpha=alpha,
                             dt=dt_used, t_end=seed_time, save_every=steps_per_period,
                             memory=memory)  # fmt: skip
        points = run.y[:, -1, :n]
        stopped_seed = (run.status != 0) | ~np.all(np.isfinite(points), axis=1)
        points = np.where(stopped_seed[:, None], points[~stopped_seed][:1] if (~stopped_seed).any()
                          else 0.0, points)  # fmt: skip
    else:
        points = np.array(starts, dtype=float)
        if points.ndim != 2 or points.shape[1] != n or not np.all(np.isfinite(points)):
            raise FomcInputError("starts", "an array", f"(bases, {n}) finite numbers")
        bases = points.shape[0]  # seed_time: recorded only (how the starts were reached)
        stopped_seed = np.zeros(bases, dtype=bool)

    group = partners + 1
    initial = np.repeat(points, group, axis=0)
    for b in range(bases):
        initial[b * group + 1 : (b + 1) * group] += separation * unit_directions(
            n, partners, seed, b
        )
    solution = _run_open_loop(plant, initial, theta, constants, alpha=alpha, dt=dt_used,
                              t_end=window, save_every=save_every, memory=memory)  # fmt: skip
    t = solution.t
    y = solution.y[:, :, :n].reshape(bases, group, t.size, n)
    ok = (solution.status == 0).reshape(bases, group).all(axis=1) & ~stopped_seed
    gaps = np.linalg.norm(y[:, 1:] - y[:, :1], axis=3)  # (bases, partners, S)
    # the attractor's size: the bases' motion over the window (median over bases of the RMS
    # distance from their mean); the saturation level is at least 1e3 x the separation
    motion = [np.sqrt(np.sum(np.var(y[b, 0], axis=0))) for b in np.nonzero(ok)[0]]
    size = max(float(np.median(motion)) if motion else 1.0, 1e-6)
    level = max(saturation * size, 1e3 * separation)
    slopes, growths, ends, saturated = [], [], [], 0
    for b in np.nonzero(ok)[0]:
        above = np.nonzero(np.any(gaps[b] >= level, axis=0))[0]
        end = t[above[0] - 1] if above.size else t[-1]
        use = (t >= fit_start - 1e-12) & (t <= end + 1e-12)
        if end - fit_start < t_f - 1e-9 or use.sum() < 3:
            saturated += 1
            continue
        curve = np.mean(np.log(gaps[b][:, use] / separation), axis=0)
        slopes.append(float(np.polyfit(t[use], curve, 1)[0]))
        growths.append(float(curve[-1] - curve[0]))
        ends.append(float(end))
    nan = float("nan")
    if slopes:
        mean, half, error = t_interval(np.array(slopes), confidence)
        spread_slopes = float(np.std(slopes, ddof=1)) if len(slopes) > 1 else nan
    else:
        mean = half = error = spread_slopes = nan
    return LyapunovEstimate(
        exponent=mean, interval=(mean - half, mean + half), confidence=confidence,
        standard_error=error, spread=spread_slopes, slopes=tuple(slopes),
        growth=float(np.mean(growths)) if growths else nan, fit_start=float(fit_start),
        fit_end=float(np.median(ends)) if ends else nan, bases=bases, used=len(slopes),
        saturated=saturated, stopped=int(bases - ok.sum()), partners=partners,
        separation=separation, window=float(t[-1]), seed_time=float(seed_time),
        attractor_size=size,
        settings=dict(alpha=alpha, dt=dt_used, spread=spread, saturation=saturation, seed=seed,
                      memory=solution.memory if hasattr(solution, "memory") else str(memory),
                      save_every=save_every),
    )  # fmt: skip
