"""Is a periodic solution stable? The growth of its perturbations per period, over many directions.

:func:`orbit_stability` marches, in one engine call, a base loop started on x*(0) (the control
on from t = 0) and copies of it displaced by ``separation`` in many directions of the plant's
state: +-e_i for each coordinate i (central differences) and ``directions`` random unit vectors
drawn from (seed, j). For each copy, D_j(k) is the largest ||x_j(t) - x_base(t)|| over period k
(the plant's states); its growth per period is D_j(k + 1) / D_j(k). Periods are used from
``skip`` + 1 on (the first ones align the perturbation with its slowest-decaying or fastest-growing
direction) and only while every D_j stays below ``linear_limit`` (the linear range) and the base is
on a periodic solution (within ``orbit_tolerance`` of ``orbit``, or T-periodic to that
tolerance). Then:

- ``growth``: the per-period factor exp(b) of the worst direction, b the least-squares slope of
  ln D_j(k) on k over the periods used (the largest over the directions); ``interval``: exp of
  b +- t s_b (95 %, s_b the slope's standard error from the residuals: how well one factor a
  period describes the periods used, not a sampling interval of independent draws);
  ``direction_range``: the smallest and largest per-direction factors.
- ``classification``: "contracting" when the interval lies below 1 - ``neutral_tolerance``,
  "expanding" when above 1 + ``neutral_tolerance``, "neutral" otherwise (the reason says which).
- ``multipliers``: the eigenvalues of the one-period map of the plant's state, M[:, i] =
  (x_{+e_i}(T) - x_{-e_i}(T)) / (2 separation). At a = 1 with a loop that has no memory of its own
  (the open loop, the linear controller) these are the Floquet (monodromy) multipliers
  (tests/test_floquet.py checks them against scipy's variational equations). With a Caputo memory
  (a < 1), a delay (Pyragas) or controller states (adaptive) the state at T does not determine the
  future, so M is the one-period response to an initial displacement only; ``growth`` over many
  periods is then the measure that means something.

A Caputo trajectory started at x*(0) lacks the orbit's past, so the base itself departs from the
orbit (for an unstable open-loop orbit: it leaves it); ``base_distance`` (the base's largest
distance from ``orbit`` over the last period used, when an orbit is given) says how far the
periods measured are from the orbit. When fewer than two periods after the first ``skip`` can be
compared: "expanding" if the perturbations left the linear range, or if the base, within
``orbit_tolerance`` of x* over period 1, left it (the orbit repels it); at a = 1 without memory
the Floquet multipliers decide; otherwise "neutral", with the reason "no verdict".
"""

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from fomc.errors import FomcInputError
from fomc.io.json_output import plain
from fomc.model.plants.base import Plant, named_values
from fomc.model.setup import default_dt
from fomc.validate import check_number

CLASSES = ("contracting", "neutral", "expanding")
#: controllers with neither a delay nor states of their own
MEMORYLESS = ("none", "linear")


@dataclass(frozen=True)
class OrbitStability:
    """The answer of :func:`orbit_stability`, with the numbers its ``reason`` quotes."""

    controller: str
    alpha: float
    period: float  # [s]
    classification: str  # "contracting", "neutral", "expanding"
    reason: str
    growth: float  # per period, worst direction
    interval: tuple[float, float]
    direction_range: tuple[float, float]
    per_direction: tuple[float, ...]
    periods_used: tuple[int, int]  # (first, last) period k of the fit of ln D(k) on k
    multipliers: tuple[complex, ...]  # of the one-period map (see the module docstring)
    monodromy: bool  # True: the multipliers are the loop's Floquet multipliers
    base_distance: float  # the base's largest distance from the orbit over the last period used
    base_periodicity: float  # max ||x_base(t) - x_base(t - T)|| over the last period used
    directions: int
    separation: float
    dt: float
    status_counts: dict[str, int]
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def spectral_radius(self) -> float:
        return float(max(abs(m) for m in self.multipliers)) if self.multipliers else math.nan

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["multipliers"] = [[float(m.real), float(m.imag)] for m in self.multipliers]
        return plain(out)


def orbit_stability(
    plant: Plant,
    settings: Any = None,
    *,
    initial_state: Any,
    alpha: float,
    period: float | None = None,
    theta: Any = None,
    constants: Any = None,
    context: Any = None,
    orbit: Any = None,
    dt: float | None = None,
    periods: int = 8,
    skip: int = 1,
    directions: int = 16,
    separation: float = 1e-7,
    linear_limit: float = 1e-3,
    orbit_tolerance: float = 0.05,
    neutral_tolerance: float = 0.01,
    seed: int = 20261215,
    memory: Any = "full",
) -> OrbitStability:
    """Growth of perturbations of the loop (``plant`` + ``settings``, default the open loop; no
    disturbance; the control on from t = 0) started on ``initial_state`` = x*(0), per period T
    (default the plant's), over ``periods`` periods; see the module docstring. ``context``: what
    model-based controllers need (:class:`fomc.model.controllers.base.Context`); ``orbit`` (an
    :class:`fomc.orbits.Orbit`, optional): the base's distance from it is reported."""
    from fomc.grid import adjusted_step
    from fomc.model.controllers.none import OpenLoop
    from fomc.model.loop import run_loop

    settings = OpenLoop() if settings is None else settings
    if hasattr(settings, "t_on"):
        settings = replace(settings, t_on=0.0)
    alpha = check_number("alpha", alpha, low=0.0, low_open=True, high=1.0,
                         allowed="0 < alpha <= 1")
    if not (isinstance(periods, int) and isinstance(skip, int) and 0 <= skip < periods - 1):
        raise FomcInputError("periods", periods, "an integer > skip + 1")
    if not (isinstance(directions, int) and directions >= 0):
        raise FomcInputError("directions", directions, "an integer >= 0")
    if not 0 < separation < linear_limit:
        raise FomcInputError("separation", separation, f"0 < separation < {linear_limit:g}")
    period = float(plant.period if period is None else period)
    theta = named_values("theta", plant.theta_names, plant.theta, theta)
    constants = named_values("constants", plant.constant_names, plant.constants, constants)
    n = plant.n
    x0 = np.asarray(initial_state, dtype=np.float64).ravel()
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise FomcInputError("initial_state", initial_state, f"{n} finite numbers")
    dt_used, steps = adjusted_step(period, default_dt(plant) if dt is None else dt)
    save_every = max(d for d in range(1, steps + 1) if steps % d == 0 and steps // d >= 32)
    per_period = steps // save_every

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0, 2]))
    random = rng.standard_normal((directions, n))
    random /= np.linalg.norm(random, axis=1, keepdims=True)
    axes = np.concatenate([np.eye(n), -np.eye(n)])
    displacement = np.concatenate([np.zeros((1, n)), axes, random]) * separation
    solution = run_loop(
        plant, settings, initial_states=x0[None] + displacement, alpha=alpha, dt=dt_used,
        t_end=periods * period, theta=theta, constants=constants, period=period,
        context=context, save_every=save_every, memory=memory,
    )  # fmt: skip
    x = solution.y[:, :, :n]
    counts = solution.status_counts()
    k_max = (x.shape[1] - 1) // per_period
    gaps = np.linalg.norm(x[1:] - x[:1], axis=2)  # (copies, S)
    # D_j(k): the largest gap over period k = 1..k_max (saved points ((k - 1) T, k T])
    blocks = gaps[:, 1 : k_max * per_period + 1].reshape(gaps.shape[0], k_max, per_period)
    largest = np.max(blocks, axis=2)
    finite = np.all(np.isfinite(largest), axis=0)
    size = max(1.0, float(np.max(np.abs(x[0][np.all(np.isfinite(x[0]), axis=1)]))))
    in_range = finite & (np.max(largest, axis=0) <= linear_limit * size)
    # the base on a periodic solution in period k: within orbit_tolerance of x* (when given) or
    # T-periodic to it (||x(t) - x(t - T)|| over period k, k >= 2)
    base = x[0, 1 : k_max * per_period + 1].reshape(k_max, per_period, n)
    near = np.zeros(k_max, dtype=bool)
    if orbit is not None:
        reference = orbit(solution.t[1 : k_max * per_period + 1])[:, :n].reshape(base.shape)
        near |= np.max(np.linalg.norm(base - reference, axis=2), axis=1) <= orbit_tolerance
    if k_max > 1:
        repeat = np.max(np.linalg.norm(base[1:] - base[:-1], axis=2), axis=1)
        near[1:] |= repeat <= orbit_tolerance
    first = skip + 1
    # periods first..last are used: all of 1..last in the linear range, first..last on the solution
    ok = in_range & np.concatenate([np.ones(first - 1, dtype=bool), near[first - 1 :]])
    last = int(np.argmin(ok)) if not ok.all() else k_max
    # memoryless loops: the state at T alone determines the future
    monodromy = alpha == 1.0 and settings.name in MEMORYLESS
    nan = float("nan")
    multipliers: tuple[complex, ...] = ()
    t_index = per_period  # t = T
    if np.all(np.isfinite(x[1 : 2 * n + 1, t_index])):
        one_period = (x[1 : n + 1, t_index] - x[n + 1 : 2 * n + 1, t_index]).T / (2 * separation)
        multipliers = tuple(complex(m) for m in sorted(np.linalg.eigvals(one_period), key=abs,
                                                       reverse=True))  # fmt: skip
    memoryless = "the Floquet multipliers" if monodromy else "of the one-period map"
    if last - first < 1:
        growth, low, high, spread = nan, nan, nan, (nan, nan)
        per_direction: tuple[float, ...] = ()
        radius = max(abs(m) for m in multipliers) if multipliers else nan
        mu = f"the one-period map's largest multiplier has |mu| = {radius:.4g}"
        compared = (f"by period {last + 1}, before two periods after the first {skip} could be "
                    f"compared")  # fmt: skip
        if last < k_max and not in_range[last]:
            classification = "expanding"
            reason = (f"the perturbations left the linear range (> {linear_limit:g}) {compared}: "
                      f"expanding ({mu})")  # fmt: skip
        elif monodromy:
            classification = "expanding" if radius > 1 + neutral_tolerance else (
                "contracting" if radius < 1 - neutral_tolerance else "neutral")  # fmt: skip
            reason = (f"the base left the periodic solution {compared}; {mu}, a Floquet "
                      f"multiplier here: {classification}")  # fmt: skip
        elif near[0]:
            classification = "expanding"
            reason = (f"the base, within {orbit_tolerance:g} of x* over period 1, left it "
                      f"{compared}: the orbit repels it: expanding ({mu})")  # fmt: skip
        else:
            classification = "neutral"
            reason = (f"no verdict (neutral): the base was not within {orbit_tolerance:g} of x* "
                      f"over period 1 (a Caputo start lacks the orbit's past) and not on a "
                      f"T-periodic solution {compared} ({mu})")  # fmt: skip
    else:
        k = np.arange(first, last + 1, dtype=np.float64)  # periods first..last
        logs = np.log(largest[:, first - 1 : last])
        slopes, errors = _slopes(k, logs)
        per = np.exp(slopes)
        worst = int(np.argmax(per))
        growth = float(per[worst])
        half = _t_quantile(k.size - 2) * errors[worst] if k.size > 2 else 0.0
        low, high = math.exp(slopes[worst] - half), math.exp(slopes[worst] + half)
        spread = (float(per.min()), float(per.max()))
        per_direction = tuple(float(v) for v in per)
        band = f"[{low:.6g}, {high:.6g}]"
        words = (f"perturbations in {per.size} directions change by x{growth:.6g} a period at "
                 f"worst (95 % interval {band}, ln D(k) fitted on k = {first}..{last}, directions "
                 f"x{spread[0]:.6g} to x{spread[1]:.6g})")  # fmt: skip
        if high < 1 - neutral_tolerance:
            classification = "contracting"
            reason = f"{words}: below 1 - {neutral_tolerance:g}: contracting"
        elif low > 1 + neutral_tolerance:
            classification = "expanding"
            reason = f"{words}: above 1 + {neutral_tolerance:g}: expanding"
        else:
            classification = "neutral"
            reason = f"{words}: within {neutral_tolerance:g} of 1 or straddling it: neutral"
    if multipliers:
        reason += "; multipliers " + memoryless + ": " + ", ".join(_complex(m) for m in multipliers)
    end = max(1, min(last, k_max))
    window = slice((end - 1) * per_period, end * per_period + 1)
    t = solution.t[window]
    base = x[0, window]
    base_distance = nan
    if orbit is not None:
        base_distance = float(np.max(np.linalg.norm(base - orbit(t)[:, :n], axis=1)))
    back = x[0, (end - 2) * per_period : (end - 1) * per_period + 1] if end >= 2 else None
    base_periodicity = float(np.max(np.linalg.norm(base - back, axis=1))) if back is not None \
        else nan  # fmt: skip
    return OrbitStability(
        controller=settings.name, alpha=alpha, period=period, classification=classification,
        reason=reason, growth=growth, interval=(low, high), direction_range=spread,
        per_direction=per_direction, periods_used=(first, max(first, last)),
        multipliers=multipliers, monodromy=monodromy, base_distance=base_distance,
        base_periodicity=base_periodicity, directions=int(displacement.shape[0] - 1),
        separation=separation, dt=dt_used, status_counts=counts,
        settings=dict(periods=periods, skip=skip, linear_limit=linear_limit,
                      neutral_tolerance=neutral_tolerance, seed=seed, save_every=save_every,
                      memory=solution.memory),
    )  # fmt: skip


def _slopes(k: np.ndarray, logs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares slopes of each row of ``logs`` on ``k`` and their standard errors."""
    centred = k - k.mean()
    sxx = float(np.sum(centred**2))
    slopes = (logs - logs.mean(axis=1, keepdims=True)) @ centred / sxx
    if k.size <= 2:
        return slopes, np.zeros_like(slopes)
    fitted = logs.mean(axis=1, keepdims=True) + slopes[:, None] * centred[None]
    residual = np.sum((logs - fitted) ** 2, axis=1) / (k.size - 2)
    return slopes, np.sqrt(residual / sxx)


def _t_quantile(dof: int) -> float:
    from scipy.stats import t as student

    return float(student.ppf(0.975, dof))


def _complex(value: complex) -> str:
    if abs(value.imag) < 1e-12 * max(1.0, abs(value)):
        return f"{value.real:.5g}"
    return f"{value.real:.4g}{value.imag:+.4g}i"


#: the closed loops :func:`stability_of_search` measures on the target, with (periods, skip):
#: Pyragas converges slowly (its growth is about x0.95 a period on the paper's Duffing), so its
#: perturbations are followed longer before the fit
CLOSED_LOOPS = {"pyragas": (40, 20), "linear": (40, 20), "adaptive": (40, 20)}


def stability_of_search(
    plant: Plant, search: Any, *, dt: float | None = None, memory: Any = None,
    closed_loops: Any = None,
) -> list[OrbitStability]:
    """The open loop's stability on every orbit of ``search`` (an
    :class:`fomc.orbits.search.OrbitSearch`: 12 periods, the first skipped), then each closed loop
    of ``closed_loops`` (default :data:`CLOSED_LOOPS`, default settings, no disturbance, the true
    theta the search's) on its target, if it has one."""
    from fomc.analysis.intervals import DEFAULT_MEMORY
    from fomc.model.controllers import controller_class
    from fomc.model.controllers.base import Context

    memory = DEFAULT_MEMORY if memory is None else memory
    common = dict(alpha=search.alpha, period=search.period, theta=search.theta,
                  constants=search.constants, dt=search.dt if dt is None else dt,
                  memory=memory)  # fmt: skip
    results = []
    for found in search.orbits:
        start = found.orbit(np.array([0.0]))[0, : plant.n]
        results.append(orbit_stability(plant, initial_state=start, orbit=found.orbit, periods=12,
                                       skip=1, **common))  # fmt: skip
    if search.target_index is not None:
        target = search.orbits[search.target_index].orbit
        context = Context(orbit=target, alpha=search.alpha, nominal_theta=search.theta,
                          constants=search.constants)  # fmt: skip
        start = target(np.array([0.0]))[0, : plant.n]
        loops = CLOSED_LOOPS if closed_loops is None else closed_loops
        for name, (periods, skip) in loops.items():
            results.append(orbit_stability(
                plant, controller_class(name)(), initial_state=start, orbit=target,
                context=context, periods=periods, skip=skip, directions=8, **common,
            ))  # fmt: skip
    return results


def stability_table(search: Any, results: list[OrbitStability]) -> str:
    """The lines ``fomc upo`` prints: a row per orbit (open loop), then per closed loop."""
    lines = ["orbit stability (growth of perturbations per period, worst of the directions; "
             "fomc.analysis.floquet):",
             "  #  loop      class        growth/period  95 % interval      multipliers "
             "(one-period map)    base: distance to x*, periodicity"]  # fmt: skip
    for index, result in enumerate(results):
        where = f"{index:2d}" if index < len(search.orbits) else f"*{search.target_index}"
        multipliers = ", ".join(_complex(m) for m in result.multipliers)
        low, high = result.interval
        lines.append(
            f" {where}  {result.controller:8s}  {result.classification:11s}  "
            f"{result.growth:13.6g}  [{low:.6g}, {high:.6g}]  {multipliers:28s}  "
            f"{result.base_distance:.2e}, {result.base_periodicity:.2e}"
        )
    lines.append("(*: the target, held by each closed loop from x*(0), control on from t = 0, "
                 "no disturbance. multipliers are Floquet multipliers only at a = 1 for a loop "
                 "without memory)")  # fmt: skip
    return "\n".join(lines)
