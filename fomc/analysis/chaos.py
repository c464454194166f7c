"""Is the open loop chaotic at these parameters? A verdict with a reason, and bifurcation diagrams.

:func:`chaos_test` marches, in one batch on the engine, a reference trajectory from x(0) and
``pairs`` copies displaced by ``separation`` in evenly spread directions of the (x1, x2) plane, all
from t = 0 (a Caputo system remembers its whole past, so a trajectory cannot be restarted from a
mid state, and the usual renormalised two-trajectory Lyapunov algorithm does not apply). It then
combines three indicators, each of which a person can check against the numbers it reports:

1. **Largest Lyapunov exponent (finite time)**: for each pair, the slope of ln |x_pert - x_ref|
   against t, least squares over the linear growth window [0, t_sat], t_sat the first time the
   separation reaches ``saturation`` times the attractor's size (or the final time when it never
   does). The reported value is the median over pairs, the spread their standard deviation, and
   ``growth`` the e-folds the median pair grew by before saturation.
2. **The 0-1 test for chaos** (Gottwald & Melbourne 2004, 2009: the correlation method with the
   oscillatory term removed, K the median over 100 fixed values of c in (pi/5, 4 pi/5)) on x1
   of every trajectory after the transient; K is the median over trajectories. x1 is sampled
   every quarter of its mean oscillation period (twice the mean time between sign changes of
   x2), rounded to T_f / m or a whole number of T_f; finer sampling is oversampling, which drives
   K towards 0 even for chaos (the fractional Duffing at a = 0.96: K = 0.93 at T_f / 4, 0.34 at
   T_f / 8, -0.03 at T_f / 16 over [300, 600] s), and with fewer than ``min_samples`` points
   the sampling is made finer (a short series gives spurious K near 1).
3. **The Poincare section**: the stroboscopic samples (x1, x2)(k T_f) after the transient are
   tested for a period p <= ``max_period`` (repeat to ``period_tolerance`` of the section's
   size, at least 1e-4, over the last half of the window).

The open loop is called chaotic when all three agree: lambda > ``lyapunov_threshold`` with at
least ``min_growth`` e-folds of growth, K >= ``k_threshold``, and no period. Separations that grow
at first and a section that is periodic later are *transient chaos*, reported as such: the paper's
fractional Duffing at a = 0.98 (w = 1, x(0) = [0.15, 0.1]) does this, with separations growing at
0.18 1/s for ~90 s and a period-3 orbit from t ~ 250 s on; at a = 0.96 it is chaotic. Because the
perturbation can only be applied at t = 0, lambda measures the early (possibly transient) motion
and the section and K judge the motion after ``transient``: keep ``transient`` long.

:func:`bifurcation` samples x1 stroboscopically at each value's forcing period after a transient,
all values of a constant or theta entry in one batch (alpha cannot vary within a batch: one run per
value). The ``fomc chaos`` command is :mod:`fomc.cli.chaos`.
"""

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fomc.analysis.intervals import DEFAULT_MEMORY, t_interval
from fomc.engine.status import Status, describe
from fomc.errors import FomcInputError
from fomc.io.json_output import plain, write_atomic, write_json
from fomc.model.plants.base import Plant, named_values
from fomc.model.setup import default_dt

if TYPE_CHECKING:
    import pandas as pd

#: names of a plant's forcing frequency among its constants [rad/s]
FREQUENCY_NAMES = ("omega", "w")


# --------------------------------------------------------------------------------------- inputs


def _finite(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise FomcInputError(name, value, "a finite number") from None
    if not math.isfinite(number):
        raise FomcInputError(name, value, "a finite number")
    return number


def forcing_period(plant: Plant, constants: Sequence[float], period: float | None = None) -> float:
    """2 pi / (the plant's forcing frequency ``omega`` or ``w``), else ``period`` or the plant's."""
    if period is not None:
        period = _finite("period", period)
        if period <= 0:
            raise FomcInputError("period", period, "a number > 0")
        return period
    if plant.forcing_constant is not None:
        frequency = constants[plant.constant_names.index(plant.forcing_constant)]
        if not frequency > 0:
            raise FomcInputError(
                plant.forcing_constant, frequency, "a forcing frequency > 0 [rad/s]"
            )
        return plant.forcing_period(constants)
    return float(plant.period)


def _grid(period: float, dt: float, per_period: int = 16) -> tuple[float, int, int]:
    """``(dt_used, steps_per_period, save_every)``: dt_used puts t = k T_f on the grid (a whole
    number of steps a period, a multiple of ``per_period`` when that changes dt by <= 3 %) and
    ``save_every`` (a divisor of steps_per_period) keeps about ``per_period`` samples a period."""
    dt = _finite("dt", dt)
    if dt <= 0:
        raise FomcInputError("dt", dt, "a number > 0")
    steps = max(1, round(period / dt))
    if steps >= 16 * per_period:
        steps = per_period * round(steps / per_period)
        return period / steps, steps, steps // per_period
    return period / steps, steps, 1


def _run_open_loop(plant: Plant, initial, thetas, constants, **solve_options):
    """The open loop (u = 0, d = 0), one row of ``initial``, ``thetas``, ``constants`` each."""
    from fomc.model.controllers.none import OpenLoop
    from fomc.model.loop import run_loop

    # the open loop reads no delay, so the loop's period (the plant's) is moot
    return run_loop(
        plant, OpenLoop(), initial_states=initial, theta=thetas, constants=constants,
        **solve_options,
    )  # fmt: skip


# ------------------------------------------------------------------------------ the 0-1 test


@dataclass(frozen=True)
class ZeroOneTest:
    """The 0-1 test's K (median over c) and the K_c it is the median of."""

    k: float
    k_c: tuple[float, ...]
    n_samples: int


def zero_one_test(
    series: Any, *, n_c: int = 100, seed: int = 20261214, cut: float = 0.1
) -> ZeroOneTest:
    """Gottwald-Melbourne 0-1 test (the correlation method, with the oscillatory term V_osc
    removed; Gottwald & Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129-145).

    ``series`` phi_1..phi_N; for each c drawn uniformly in (pi/5, 4 pi/5) (a fixed draw):
    p_c(n) = sum_{j<=n} phi_j cos(j c), q_c(n) likewise with sin; the mean square displacement
    M_c(n), n = 1..N/10, minus V_osc(n) = (E phi)^2 (1 - cos nc) / (1 - cos c), correlated with n.
    K near 1: diffusive (p, q) motion, chaos; near 0: bounded motion, regular dynamics.
    """
    phi = np.asarray(series, dtype=np.float64).ravel()
    if phi.size < 20 or not np.all(np.isfinite(phi)):
        raise FomcInputError("series", f"{phi.size} samples", "at least 20 finite samples")
    n_total = phi.size
    n_cut = max(3, int(cut * n_total))
    scale = np.std(phi)
    if scale == 0.0:  # a constant series is the most regular there is
        return ZeroOneTest(k=0.0, k_c=(0.0,) * n_c, n_samples=n_total)
    phi = phi / scale
    c = np.random.default_rng(seed).uniform(math.pi / 5, 4 * math.pi / 5, n_c)
    j = np.arange(1, n_total + 1)
    angle = np.outer(c, j)
    p = np.cumsum(phi * np.cos(angle), axis=1)
    q = np.cumsum(phi * np.sin(angle), axis=1)
    lags = np.arange(1, n_cut + 1)
    msd = np.empty((n_c, n_cut))
    for index, n in enumerate(lags):
        dp = p[:, n:] - p[:, :-n]
        dq = q[:, n:] - q[:, :-n]
        msd[:, index] = np.mean(dp * dp + dq * dq, axis=1)
    v_osc = np.mean(phi) ** 2 * np.outer(1 / (1 - np.cos(c)), 1) * (1 - np.cos(np.outer(c, lags)))
    d = msd - v_osc
    k_c = np.array([_correlation(lags, row) for row in d])
    return ZeroOneTest(k=float(np.median(k_c)), k_c=tuple(float(v) for v in k_c), n_samples=n_total)


def _correlation(x: np.ndarray, y: np.ndarray) -> float:
    sx, sy = np.std(x), np.std(y)
    if sx == 0 or sy == 0:
        return 0.0
    return float(np.mean((x - x.mean()) * (y - y.mean())) / (sx * sy))


@dataclass(frozen=True)
class ZeroOneVerdict:
    """The 0-1 test over independent trajectories: K of each, their spread, and a verdict of three.

    ``verdict``: "chaotic" when the central ``coverage`` of the K values (from the
    (1 - coverage) / 2 to the (1 + coverage) / 2 quantile) lies at or above ``threshold``,
    "regular" when it lies below, "undecided" when it straddles the threshold (or too few
    trajectories reached the end); ``reason`` says which, with the numbers."""

    verdict: str  # "chaotic", "regular", "undecided"
    reason: str
    k_values: tuple[float, ...]  # per trajectory that reached the end
    k_median: float
    k_mean: float
    k_mean_interval: tuple[float, float]  # Student's t interval of the mean, 95 %
    k_range: tuple[float, float]  # the central `coverage` of the K values
    coverage: float
    threshold: float
    trajectories: int
    stopped: int
    n_samples: int  # per series (0 when the series were given)
    sample_interval: float  # [s] (nan when the series were given)
    settings: dict[str, Any] = field(default_factory=dict)
    starts: Any = field(default=None, repr=False, compare=False)  # states at the transient

    def to_dict(self) -> dict[str, Any]:
        return plain({k: v for k, v in asdict(self).items() if k != "starts"})


def zero_one_verdict(
    k_values: Any,
    *,
    threshold: float = 0.5,
    coverage: float = 0.8,
    stopped: int = 0,
    n_samples: int = 0,
    sample_interval: float = float("nan"),
    min_trajectories: int = 5,
    settings: dict | None = None,
    starts: Any = None,
    caveat: str | None = None,
) -> ZeroOneVerdict:
    """Three verdicts from the K of independent trajectories (:class:`ZeroOneVerdict`'s rule).
    ``caveat``: why the series cannot be trusted (then "undecided", whatever K says)."""

    ks = np.asarray(k_values, dtype=np.float64).ravel()
    ks = ks[np.isfinite(ks)]
    if not 0 < coverage < 1:
        raise FomcInputError("coverage", coverage, "0 < coverage < 1")
    nan = float("nan")
    if ks.size:
        low, high = (float(q) for q in np.quantile(ks, [(1 - coverage) / 2, (1 + coverage) / 2]))
        mean, half, _ = t_interval(ks, 0.95) if ks.size > 1 else (float(ks[0]), nan, nan)
        median = float(np.median(ks))
    else:
        low = high = mean = half = median = nan
    share = f"{100 * coverage:.0f} %"
    spread = (f"K over {ks.size} trajectories: median {median:.2f}, central {share} "
              f"[{low:.2f}, {high:.2f}]")  # fmt: skip
    if ks.size < min_trajectories:
        verdict = "undecided"
        reason = (f"only {ks.size} trajectories reached the end ({stopped} stopped), fewer than "
                  f"{min_trajectories}: no verdict from the 0-1 test")  # fmt: skip
    elif caveat:
        verdict = "undecided"
        reason = f"{spread}, but {caveat}: undecided"
    elif low >= threshold:
        verdict = "chaotic"
        reason = f"{spread}, all of it >= {threshold:g}: chaotic"
    elif high < threshold:
        verdict = "regular"
        reason = f"{spread}, all of it < {threshold:g}: regular"
    else:
        verdict = "undecided"
        reason = (f"{spread} straddles the threshold {threshold:g}: undecided (a longer series, "
                  f"another sampling or another instrument must decide)")  # fmt: skip
    return ZeroOneVerdict(
        verdict=verdict, reason=reason, k_values=tuple(float(k) for k in ks), k_median=median,
        k_mean=mean, k_mean_interval=(mean - half, mean + half), k_range=(low, high),
        coverage=coverage, threshold=threshold, trajectories=int(ks.size), stopped=stopped,
        n_samples=n_samples, sample_interval=sample_interval, settings=settings or {},
        starts=starts,
    )  # fmt: skip


def zero_one_spread(
    plant: Plant,
    *,
    alpha: float,
    constants: Any = None,
    theta: Any = None,
    initial_state: Any = None,
    dt: float | None = None,
    t_end: float = 600.0,
    transient: float = 300.0,
    trajectories: int = 16,
    spread: float = 1e-3,
    seed: int = 20261215,
    threshold: float = 0.5,
    coverage: float = 0.8,
    min_samples: int = 100,
    period: float | None = None,
    memory: Any = None,
) -> ZeroOneVerdict:
    """The 0-1 test on ``trajectories`` open-loop trajectories from x(0) + ``spread`` z_b (z_b a
    standard normal draw from (seed, b), the starts of :func:`fomc.analysis.lyapunov.
    lyapunov_exponent`'s seed run), in one engine call; x1 over [transient, t_end] sampled as in
    :func:`chaos_test` (a quarter of the mean oscillation period, over all trajectories); the
    verdict of :func:`zero_one_verdict`. ``starts`` of the result: the states at the first
    forcing period >= ``transient`` (windows' starts for the Lyapunov estimate)."""
    alpha = _finite("alpha", alpha)
    if not 0 < alpha <= 1:
        raise FomcInputError("alpha", alpha, "0 < alpha <= 1")
    if not (isinstance(trajectories, int) and trajectories >= 2):
        raise FomcInputError("trajectories", trajectories, "an integer >= 2")
    constants = named_values("constants", plant.constant_names, plant.constants, constants)
    theta = named_values("theta", plant.theta_names, plant.theta, theta)
    x0 = np.array(plant.initial_state if initial_state is None else initial_state, dtype=float)
    if x0.shape != (plant.n,) or not np.all(np.isfinite(x0)):
        raise FomcInputError("initial_state", initial_state, f"{plant.n} finite numbers")
    t_end, transient = _finite("t_end", t_end), _finite("transient", transient)
    t_f = forcing_period(plant, constants, period)
    if not 0 <= transient <= t_end - 4 * t_f:
        raise FomcInputError("transient", transient,
                             "0 <= transient <= t_end - 4 forcing periods")  # fmt: skip
    dt_used, steps_per_period, save_every = _grid(t_f, default_dt(plant) if dt is None else dt)
    per_period = steps_per_period // save_every
    offsets = np.stack([
        np.random.default_rng(np.random.SeedSequence([seed, b, 0])).standard_normal(plant.n)
        for b in range(trajectories)
    ])  # fmt: skip
    solution = _run_open_loop(
        plant, x0[None] + spread * offsets, theta, constants, alpha=alpha, dt=dt_used,
        t_end=t_end, save_every=save_every, memory=DEFAULT_MEMORY if memory is None else memory,
    )  # fmt: skip
    t, x = solution.t, solution.y[:, :, : plant.n]
    ok = (solution.status == Status.OK) & np.all(np.isfinite(x[:, -1]), axis=1)
    first = math.ceil((transient - 1e-9) / t_f) * per_period
    velocity = plant.n - 1 if plant.n > 1 else 0
    periods = [_oscillation_period(t[first:], x[b, first:, velocity]) for b in np.nonzero(ok)[0]]
    oscillation = float(np.nanmedian(periods)) if np.isfinite(periods).any() else float("nan")
    stride = _stride(oscillation / 4, t_f, per_period)
    available = x.shape[1] - first
    caveat = None
    if available // stride < min_samples:
        finer = [
            d for d in range(stride, 0, -1) if stride % d == 0 and available // d >= min_samples
        ]
        wanted, stride = stride, finer[0] if finer else 1
        # finer sampling is oversampling, which drives K towards 0 even for chaos
        caveat = (f"[{transient:g}, {t_end:g}] s holds {available // wanted} samples a quarter of "
                  f"the oscillation period apart, fewer than {min_samples}, and the series "
                  f"sampled finer is oversampled (K falls towards 0 even for chaos): a longer "
                  f"horizon is needed")  # fmt: skip
    ks = [zero_one_test(x[b, first::stride, 0]).k for b in np.nonzero(ok)[0]]
    return zero_one_verdict(
        ks, threshold=threshold, coverage=coverage, stopped=int((~ok).sum()),
        n_samples=int(x[0, first::stride, 0].size), sample_interval=stride * save_every * dt_used,
        settings=dict(alpha=alpha, dt=dt_used, t_end=float(t[-1]), transient=transient,
                      spread=spread, seed=seed, oscillation_period=oscillation,
                      memory=solution.memory),
        starts=x[:, first, :], caveat=caveat,
    )  # fmt: skip


# ------------------------------------------------------------------------- Poincare sections


def section_period(
    points: Any, *, max_period: int = 12, tolerance: float = 0.01, atol: float = 1e-4
) -> int | None:
    """The least p <= ``max_period`` with |P_{k+p} - P_k| <= max(``tolerance`` x the section's
    size, ``atol``) for every k in the last half of ``points`` (K, dim); None when none does.

    The absolute floor ``atol`` makes a section that has shrunk to a point (an equilibrium, or a
    tiny period-1 orbit, approached at the slow algebraic rate of fractional systems) period 1."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim == 1:
        points = points[:, None]
    tail = points[points.shape[0] // 2 :]
    allowed = max(tolerance * float(np.max(np.ptp(points, axis=0))), atol)
    for p in range(1, max_period + 1):
        if tail.shape[0] < 2 * p + 2:
            return None
        if np.max(np.abs(tail[p:] - tail[:-p])) <= allowed:
            return p
    return None


# ---------------------------------------------------------------------------------- Lyapunov


@dataclass(frozen=True)
class DivergenceFit:
    """Finite-time largest Lyapunov exponent from the separation of nearby pairs."""

    slope: float  # median over pairs [1/s]
    spread: float  # standard deviation over pairs [1/s]
    slopes: tuple[float, ...]
    growth: float  # e-folds of the median pair's separation over its window
    window_end: float  # median t_sat [s]
    saturated: bool  # did the median pair reach the saturation level?


def divergence_fit(
    t: np.ndarray, separation: np.ndarray, saturation_level: float, fit_start: float = 0.0
) -> DivergenceFit:
    """Slopes of ln separation (pairs, S) on t over [fit_start, t_sat] for each pair."""
    slopes, growths, ends, saturated = [], [], [], []
    for row in separation:
        ok = np.isfinite(row) & (row > 0)
        above = np.nonzero(ok & (row >= saturation_level))[0]
        stop = int(above[0]) if above.size else int(np.nonzero(ok)[0][-1])
        use = np.nonzero(ok[: stop + 1] & (t[: stop + 1] >= fit_start))[0]
        if use.size < 3:
            continue
        log_d = np.log(row[use])
        slope = float(np.polyfit(t[use], log_d, 1)[0])
        slopes.append(slope)
        growths.append(float(np.max(log_d) - log_d[0]))
        ends.append(float(t[stop]))
        saturated.append(bool(above.size))
    if not slopes:
        nan = float("nan")
        return DivergenceFit(nan, nan, (), nan, nan, False)
    order = np.argsort(slopes)
    middle = int(order[len(order) // 2])
    return DivergenceFit(
        slope=float(np.median(slopes)),
        spread=float(np.std(slopes, ddof=1)) if len(slopes) > 1 else 0.0,
        slopes=tuple(slopes),
        growth=growths[middle],
        window_end=float(np.median(ends)),
        saturated=bool(np.mean(saturated) >= 0.5),
    )


# ------------------------------------------------------------------------------- the verdict


@dataclass(frozen=True)
class ChaosVerdict:
    """The answer of :func:`chaos_test`, with every number its ``reason`` quotes."""

    system: str
    alpha: float
    constants: dict[str, float]
    theta: dict[str, float]
    initial_state: tuple[float, ...]
    dt: float
    t_end: float
    transient: float
    forcing_period: float
    chaotic: bool
    verdict: str  # "chaotic", "periodic", "transient chaos", "regular", "inconclusive", "stopped"
    reason: str
    lyapunov: float  # [1/s]
    lyapunov_spread: float
    lyapunov_slopes: tuple[float, ...]
    lyapunov_growth: float  # e-folds before saturation
    saturation_time: float  # [s]
    k: float  # 0-1 test, median over c (and over the trajectories that reached t_end)
    k_values: tuple[float, ...]  # per trajectory
    k_samples: int
    k_sample_interval: float  # [s]
    oscillation_period: float  # mean period of x1 after the transient (x2 sign changes) [s]
    section_period: int | None  # p of a period-p orbit of the stroboscopic map, None if none
    x1_range: tuple[float, float]  # after the transient
    status_counts: dict[str, int]
    stopped_at: float | None  # when the reference stopped (status != OK), else None
    settings: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return plain(asdict(self))

    def to_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_json(path, self.to_dict())


def chaos_test(
    plant: Plant,
    *,
    alpha: float,
    constants: Any = None,
    theta: Any = None,
    initial_state: Any = None,
    dt: float | None = None,
    t_end: float = 600.0,
    transient: float = 300.0,
    separation: float = 1e-8,
    pairs: int = 3,
    period: float | None = None,
    saturation: float = 0.1,
    lyapunov_threshold: float = 0.01,
    min_growth: float = 5.0,
    k_threshold: float = 0.5,
    max_period: int = 12,
    period_tolerance: float = 0.01,
    min_samples: int = 100,
) -> ChaosVerdict:
    """Is the open loop of ``plant`` (u = 0, d = 0) chaotic from ``initial_state``?

    ``constants``/``theta``: None (the plant's), a full sequence, or a mapping of overrides by
    name. ``period``: the forcing period T_f [s] (default 2 pi / omega or 2 pi / w). ``dt`` (default
    the plant's, :func:`fomc.model.setup.default_dt`) is adjusted so that T_f is a whole number of
    steps. Everything runs from t = 0 in one batch of
    ``pairs + 1`` trajectories; indicators use [transient, t_end]. See the module docstring.
    """
    alpha = _finite("alpha", alpha)
    if not 0 < alpha <= 1:
        raise FomcInputError("alpha", alpha, "0 < alpha <= 1")
    constants = named_values("constants", plant.constant_names, plant.constants, constants)
    theta = named_values("theta", plant.theta_names, plant.theta, theta)
    x0 = np.array(plant.initial_state if initial_state is None else initial_state, dtype=float)
    if x0.shape != (plant.n,) or not np.all(np.isfinite(x0)):
        raise FomcInputError("initial_state", initial_state, f"{plant.n} finite numbers")
    t_end, transient = _finite("t_end", t_end), _finite("transient", transient)
    if not 0 <= transient < t_end:
        raise FomcInputError("transient", transient, f"0 <= transient < t_end = {t_end}")
    if not (isinstance(pairs, int) and pairs >= 2):
        raise FomcInputError("pairs", pairs, "an integer >= 2")
    separation = _finite("separation", separation)
    if not 0 < separation < 1e-2:
        raise FomcInputError("separation", separation, "0 < separation < 1e-2")
    t_f = forcing_period(plant, constants, period)
    dt_used, steps_per_period, save_every = _grid(t_f, default_dt(plant) if dt is None else dt)
    per_period = steps_per_period // save_every
    if t_end - transient < 4 * t_f:
        raise FomcInputError(
            "t_end", t_end, f"at least transient + 4 forcing periods = {transient + 4 * t_f:.4g} s"
        )

    # reference + `pairs` displaced copies, directions spread over a half turn of (x1, x2)
    angles = np.pi * np.arange(pairs) / pairs
    initial = np.repeat(x0[None, :], pairs + 1, axis=0)
    initial[1:, 0] += separation * np.cos(angles)
    initial[1:, 1 % plant.n] += separation * np.sin(angles)
    solution = _run_open_loop(
        plant, initial, theta, constants, alpha=alpha, dt=dt_used, t_end=t_end,
        save_every=save_every,
    )  # fmt: skip
    t, x = solution.t, solution.y[:, :, : plant.n]
    counts = solution.status_counts()
    base = dict(
        system=plant.name, alpha=alpha,
        constants=dict(zip(plant.constant_names, constants, strict=True)),
        theta=dict(zip(plant.theta_names, theta, strict=True)),
        initial_state=tuple(float(v) for v in x0),
        dt=dt_used, t_end=float(solution.t_end), transient=transient, forcing_period=t_f,
        status_counts=counts,
        settings=dict(
            separation=separation, pairs=pairs, saturation=saturation,
            lyapunov_threshold=lyapunov_threshold, min_growth=min_growth, k_threshold=k_threshold,
            max_period=max_period, period_tolerance=period_tolerance, min_samples=min_samples,
            save_every=save_every,
        ),
    )  # fmt: skip
    nan = float("nan")
    if solution.status[0] != Status.OK:
        stopped = float((solution.steps_completed[0] + 1) * dt_used)  # the step it failed
        code = describe(int(solution.status[0]))
        meaning = Status[code].message if code in Status.__members__ else "a problem-specific code"
        return ChaosVerdict(
            **base, chaotic=False, verdict="stopped",
            reason=(
                f"the trajectory stopped at the step to t = {stopped:.4g} s, status {code} "
                f"({meaning}): no verdict"
            ),
            lyapunov=nan, lyapunov_spread=nan, lyapunov_slopes=(), lyapunov_growth=nan,
            saturation_time=nan, k=nan, k_values=(), k_samples=0, k_sample_interval=nan,
            oscillation_period=nan,
            section_period=None, x1_range=(nan, nan), stopped_at=stopped,
        )  # fmt: skip

    ok = solution.status == Status.OK
    tail = t >= transient - 1e-9
    size = float(np.sqrt(np.sum(np.var(x[0, tail], axis=0))))
    size = max(size, 1e-6)
    partners = np.nonzero(ok[1:])[0] + 1
    gaps = np.linalg.norm(x[partners] - x[0][None], axis=2)
    fit = divergence_fit(t, gaps, saturation * size, fit_start=0.0)

    # stroboscopic section x(k T_f) and the 0-1 test series
    first = math.ceil((transient - 1e-9) / t_f) * per_period
    section = x[0, first::per_period]
    p = section_period(section, max_period=max_period, tolerance=period_tolerance)
    # the 0-1 series: x1 every quarter of the mean oscillation period (from the sign changes of
    # x2), as a whole fraction or multiple of T_f: finer sampling is oversampling and drives K to 0
    oscillation = _oscillation_period(t[first:], x[0, first:, plant.n - 1 if plant.n > 1 else 0])
    stride = _stride(oscillation / 4, t_f, per_period)
    available = x.shape[1] - first
    if available // stride < min_samples:  # too short a series for the test: sample finer
        finer = [
            d for d in range(stride, 0, -1) if stride % d == 0 and available // d >= min_samples
        ]
        stride = finer[0] if finer else 1
    k_values = [zero_one_test(x[b, first::stride, 0]).k for b in np.nonzero(ok)[0]]
    k = float(np.median(k_values))
    x1_low, x1_high = float(np.min(x[0, tail, 0])), float(np.max(x[0, tail, 0]))
    sampled = x[0, first::stride, 0].size

    lyap_positive = fit.slope > lyapunov_threshold and fit.growth >= min_growth
    k_chaotic = k >= k_threshold
    lam = _pm(fit.slope, fit.spread)
    numbers = f"K = {k:.2f}, lambda = {lam} 1/s"
    if p is not None and lyap_positive:
        verdict = "transient chaos"
        reason = (
            f"nearby trajectories separate at lambda = {lam} 1/s ({fit.growth:.0f} e-folds by "
            f"t = {fit.window_end:.0f} s), but the trajectory then settles on a period-{p} orbit "
            f"of the stroboscopic map (after t = {transient:g} s): K = {k:.2f}: transient chaos, "
            f"not chaotic"
        )
    elif p is not None:
        verdict = "periodic"
        reason = (
            f"trajectory settles on a period-{p} orbit (section at T_f = {t_f:.4g} s, x1 in "
            f"[{x1_low:.3g}, {x1_high:.3g}] after the transient): {numbers}"
        )
    elif lyap_positive and k_chaotic:
        verdict = "chaotic"
        reason = (
            f"largest Lyapunov exponent {lam} 1/s > 0 ({fit.growth:.0f} e-folds) and 0-1 test "
            f"K = {k:.2f}, no period <= {max_period} in the section: chaotic"
        )
    elif not lyap_positive and not k_chaotic:
        verdict = "regular"
        reason = (
            f"no period <= {max_period} in the section but nearby trajectories do not separate "
            f"and the 0-1 test says regular (quasi-periodic or long period): {numbers}"
        )
    else:
        verdict = "inconclusive"
        reason = (
            f"the indicators disagree: lambda = {lam} 1/s ({fit.growth:.0f} e-folds), "
            f"0-1 test K = {k:.2f}, no period <= {max_period}: not called chaotic"
        )
    return ChaosVerdict(
        **base, chaotic=verdict == "chaotic", verdict=verdict, reason=reason,
        lyapunov=fit.slope, lyapunov_spread=fit.spread, lyapunov_slopes=fit.slopes,
        lyapunov_growth=fit.growth, saturation_time=fit.window_end, k=k,
        k_values=tuple(k_values), k_samples=sampled,
        k_sample_interval=stride * save_every * dt_used, oscillation_period=oscillation,
        section_period=p, x1_range=(x1_low, x1_high), stopped_at=None,
    )  # fmt: skip


def _oscillation_period(t: np.ndarray, velocity: np.ndarray) -> float:
    """Twice the mean time between sign changes of ``velocity`` (nan when it has < 2)."""
    signs = np.signbit(velocity - 0.0)
    changes = np.nonzero(signs[1:] != signs[:-1])[0]
    if changes.size < 2:
        return float("nan")
    return 2.0 * float(t[changes[-1]] - t[changes[0]]) / (changes.size - 1)


def _stride(interval: float, t_f: float, per_period: int) -> int:
    """Saved samples per 0-1 sample: ``interval`` as T_f / m (m a divisor of per_period, nearest
    in ratio) when shorter than T_f, else as a whole number of periods."""
    if not math.isfinite(interval):
        return per_period
    if interval >= t_f:
        return per_period * max(1, round(interval / t_f))
    divisors = [m for m in range(1, per_period + 1) if per_period % m == 0]
    m = min(divisors, key=lambda d: abs(math.log(d * interval / t_f)))
    return per_period // m


def _pm(value: float, spread: float) -> str:
    return f"{value:.3g} ± {spread:.2g}"


# ----------------------------------------------------------------------------- bifurcation


@dataclass(frozen=True)
class BifurcationResult:
    """x1 sampled stroboscopically, x1(t_k), t_k = k T_f(value) in [transient, t_end], for each
    parameter value (and each initial state): ``samples`` (values, initial states, points), NaN
    where a trajectory stopped or had no sample. Data only: the diagram is drawn by
    :func:`fomc.plots.chaos.plot_bifurcation`."""

    system: str
    parameter: str
    values: np.ndarray  # (V,)
    alpha: float | None  # None when the parameter is alpha
    constants: dict[str, float]
    theta: dict[str, float]
    initial_states: np.ndarray  # (I, n)
    samples: np.ndarray  # (V, I, P) x1 at the section times
    times: np.ndarray  # (V, P) section times [s], NaN-padded
    forcing_periods: np.ndarray  # (V,)
    status: tuple[tuple[str, ...], ...]  # (V, I) status names
    transient: float
    t_end: float
    dt: float

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.samples.shape

    def to_pandas(self) -> "pd.DataFrame":
        """Long table: parameter value, initial state index, section index k, t, x1, status."""
        n_values, n_initial, n_points = self.samples.shape
        value = np.repeat(self.values, n_initial * n_points)
        initial = np.tile(np.repeat(np.arange(n_initial), n_points), n_values)
        k = np.tile(np.arange(n_points), n_values * n_initial)
        t = np.repeat(self.times, n_initial, axis=0).ravel()
        status = np.repeat(np.array(self.status, dtype=object).ravel(), n_points)
        import pandas as pd  # here, not at the top: the parser imports this module (fomc validate)

        frame = pd.DataFrame({
            self.parameter: value, "initial": initial, "k": k, "t": t,
            "x1": self.samples.ravel(), "status": status,
        })  # fmt: skip
        return frame[np.isfinite(frame["t"])].reset_index(drop=True)

    def to_csv(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        frame = self.to_pandas()
        return write_atomic(path, lambda temporary: frame.to_csv(temporary, index=False))


def parameter_names(plant: Plant) -> tuple[str, ...]:
    """What :func:`bifurcation` (and ``--set``/``--sweep``) may vary: constants, theta, alpha."""
    return (*plant.constant_names, *plant.theta_names, "alpha")


def bifurcation(
    plant: Plant,
    parameter: str,
    values: Any,
    *,
    alpha: float,
    constants: Any = None,
    theta: Any = None,
    initial_state: Any = None,
    dt: float | None = None,
    t_end: float = 400.0,
    transient: float = 250.0,
    period: float | None = None,
    max_points: int = 100,
) -> BifurcationResult:
    """Stroboscopic bifurcation diagram of x1 against ``parameter`` (a constant, a theta entry, or
    "alpha"), sampled at each value's forcing period after ``transient``; the last ``max_points``
    section points are kept. All values (x all initial states, (I, n) or (n,)) run in one batch,
    from t = 0; alpha cannot vary within a batch, so an alpha sweep runs one batch per value.
    ``dt``: the requested step (default the plant's, :func:`fomc.model.setup.default_dt`)."""
    names = parameter_names(plant)
    dt = default_dt(plant) if dt is None else dt
    if parameter not in names:
        raise FomcInputError("parameter", parameter, ", ".join(names))
    values = np.array(values, dtype=np.float64, ndmin=1)
    if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
        raise FomcInputError("values", values.tolist(), "one or more finite numbers")
    constants = named_values("constants", plant.constant_names, plant.constants, constants)
    theta = named_values("theta", plant.theta_names, plant.theta, theta)
    x0 = np.array(plant.initial_state if initial_state is None else initial_state, dtype=float)
    x0 = np.atleast_2d(x0)
    if x0.shape[1] != plant.n or not np.all(np.isfinite(x0)):
        raise FomcInputError("initial_state", initial_state, f"rows of {plant.n} finite numbers")
    t_end, transient = _finite("t_end", t_end), _finite("transient", transient)
    if not 0 <= transient < t_end:
        raise FomcInputError("transient", transient, f"0 <= transient < t_end = {t_end}")
    if parameter == "alpha":
        if not np.all((values > 0) & (values <= 1)):
            raise FomcInputError("alpha", values.tolist(), "values in 0 < alpha <= 1")
    else:
        alpha = _finite("alpha", alpha)
        if not 0 < alpha <= 1:
            raise FomcInputError("alpha", alpha, "0 < alpha <= 1")
    const_rows = np.tile(constants, (values.size, 1))
    theta_rows = np.tile(theta, (values.size, 1))
    if parameter in plant.constant_names:
        const_rows[:, plant.constant_names.index(parameter)] = values
    elif parameter in plant.theta_names:
        theta_rows[:, plant.theta_names.index(parameter)] = values
    periods = np.array([forcing_period(plant, c, period) for c in const_rows])
    if t_end - transient < periods.max():
        least = transient + periods.max()
        raise FomcInputError("t_end", t_end, f"at least transient + a forcing period = {least:.4g}")
    common = bool(np.allclose(periods, periods[0], rtol=1e-12))
    if common:
        dt_used, steps, save_every = _grid(periods[0], dt)
    else:  # no common grid: save >= 64 points a shortest period, interpolate to k T_f
        dt_used = _finite("dt", dt)
        if dt_used <= 0:
            raise FomcInputError("dt", dt, "a number > 0")
        save_every = max(1, int(periods.min() / 64 / dt_used))

    n_initial = x0.shape[0]
    thetas = np.repeat(theta_rows, n_initial, axis=0)
    constant_rows = np.repeat(const_rows, n_initial, axis=0)
    grid = dict(dt=dt_used, t_end=t_end, save_every=save_every)
    if parameter == "alpha":
        runs = []
        for index, value in enumerate(values):
            part = slice(index * n_initial, (index + 1) * n_initial)
            runs.append(
                _run_open_loop(plant, x0, thetas[part], constant_rows[part], alpha=float(value),
                               **grid)
            )  # fmt: skip
        x1 = np.concatenate([r.y[:, :, 0] for r in runs])
        codes = np.concatenate([r.status for r in runs])
        t_grid = runs[0].t
    else:
        run = _run_open_loop(plant, np.tile(x0, (values.size, 1)), thetas, constant_rows,
                             alpha=alpha, **grid)  # fmt: skip
        x1, codes, t_grid = run.y[:, :, 0], run.status, run.t

    final = t_grid[-1]
    n_points = max(
        1, min(max_points, max(int(np.floor(final / p + 1e-9)) - math.ceil(transient / p - 1e-9) + 1
                                for p in periods))
    )  # fmt: skip
    samples = np.full((values.size, n_initial, n_points), np.nan)
    times = np.full((values.size, n_points), np.nan)
    for v, p in enumerate(periods):
        k_last = int(np.floor(final / p + 1e-9))
        k_first = max(math.ceil(transient / p - 1e-9), k_last - n_points + 1)
        t_k = p * np.arange(k_first, k_last + 1)
        times[v, : t_k.size] = t_k
        for i in range(n_initial):
            samples[v, i, : t_k.size] = _interpolate(t_grid, x1[v * n_initial + i], t_k)
    status = tuple(
        tuple(describe(int(codes[v * n_initial + i])) for i in range(n_initial))
        for v in range(values.size)
    )
    return BifurcationResult(
        system=plant.name, parameter=parameter, values=values,
        alpha=None if parameter == "alpha" else alpha,
        constants=dict(zip(plant.constant_names, constants, strict=True)),
        theta=dict(zip(plant.theta_names, theta, strict=True)), initial_states=x0, samples=samples,
        times=times, forcing_periods=periods, status=status, transient=transient,
        t_end=float(final), dt=dt_used,
    )  # fmt: skip


def _interpolate(t: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """4-point Lagrange interpolation of y(t) on the uniform grid ``t`` at times ``at`` (exact at
    grid points); NaN where the neighbourhood holds NaN (a stopped trajectory)."""
    h = t[1] - t[0]
    position = at / h
    nearest = np.rint(position)
    on_grid = np.abs(position - nearest) < 1e-6
    base = np.clip(np.floor(position).astype(int) - 1, 0, t.size - 4)
    s = position - base
    window = y[base[:, None] + np.arange(4)]
    weights = np.stack([
        -(s - 1) * (s - 2) * (s - 3) / 6, s * (s - 2) * (s - 3) / 2,
        -s * (s - 1) * (s - 3) / 2, s * (s - 1) * (s - 2) / 6,
    ], axis=1)  # fmt: skip
    value = np.sum(window * weights, axis=1)
    exact = np.clip(nearest.astype(int), 0, t.size - 1)
    return np.where(on_grid, y[exact], value)
