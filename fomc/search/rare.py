"""Failure probabilities too small for plain Monte Carlo: subset simulation (:func:`rare`), with
crude Monte Carlo (:func:`crude_monte_carlo`) as the fallback and the cross-check.

    import fomc
    result = fomc.rare("studies/duffing_robustness.toml", controller="linear",
                       failure="steady_state_error > 0.1", cell=5, seed=1)
    print(result.probability, result.cov, result.closed_loops)

Subset simulation (Au & Beck 2001, Probabilistic Engineering Mechanics 16: 263-277) writes the
failure F = {margin > 0} (the expression's margin, :mod:`fomc.search.failure`) as nested events
F_1 > F_2 > ... > F, F_i = {margin >= b_i}, so that P(F) = P(F_1) P(F_2 | F_1) ... is a product of
probabilities near p0 = 0.1, each estimated from n scenarios:

1. level 0: n independent scenarios, z ~ N(0, I) in standard-normal space, each quantity
   law.ppf(Phi(z_j)) (:meth:`fomc.search.space.SearchSpace.from_normal`);
2. b_1 is the (1 - p0) quantile of their margins; the p0 n scenarios above it are the seeds of
   p0 n Markov chains of length 1 / p0 whose stationary law is N(0, I) given F_1: the modified
   (component-wise) Metropolis step of Au & Beck, a N(0, spread^2) proposal per component
   accepted by the ratio of standard-normal densities, the candidate kept only if it is in F_1;
   the chains advance together, one batch (one :func:`fomc.evaluate`) per step;
3. repeat until at least p0 n of a level's scenarios fail: P = p0^(m) x (failures / n).

The coefficient of variation is Au & Beck's: delta_i^2 = (1 - p_i) / (n p_i) (1 + gamma_i), with
gamma_i from the correlation of the failure indicators along each chain (0 at level 0), and
delta^2 = sum delta_i^2 (the levels taken as uncorrelated: the usual, slightly optimistic,
approximation; the tests check the coverage it gives). Reproducible: every random number comes
from a generator keyed by (seed, level, step), none from the evaluation, whose rows do not depend
on how the engine chunks them; a run that stops (diverges) is a failure with margin +inf.

When the margin cannot rank the scenarios (fewer than p0 n + 1 distinct values at level 0, e.g.
a failure that is only ``diverged``) no intermediate level can be set: the method falls back to
crude Monte Carlo with the scenarios still in the budget, and says so.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.io.json_output import plain
from fomc.search import failure as failure_expression
from fomc.search.falsify import _budget, _model, _seed, model_description
from fomc.search.space import SearchSpace

log = logging.getLogger(__name__)

#: z-value of a two-sided 95 % interval.
Z95 = 1.959963984540054


@dataclass
class RareResult:
    """A failure probability and how well it is known. ``probability``; ``cov``: its coefficient
    of variation (standard deviation / mean, estimated); ``interval``: an approximate 95 %
    interval (subset simulation: lognormal with that CoV; crude Monte Carlo: Wilson);
    ``levels``: per level its threshold b_i of the margin, the conditional probability p_i, its
    CoV delta_i, the chains' gamma_i and the closed loops used so far; ``failures``: failed
    scenarios at the last level; ``closed_loops``: scenarios evaluated; ``crude_equivalent``: the
    closed loops crude Monte Carlo needs for the same CoV, (1 - P) / (P cov^2)."""

    failure: str
    method: str
    probability: float
    cov: float
    interval: tuple[float, float]
    levels: pd.DataFrame
    failures: int
    closed_loops: int
    seed: int
    samples_per_level: int
    p0: float
    notes: list = field(default_factory=list)
    model: str = ""

    @property
    def crude_equivalent(self) -> float:
        p, cov = self.probability, self.cov
        if not (p > 0 and cov > 0 and math.isfinite(cov)):
            return math.nan
        return (1.0 - p) / (p * cov * cov)

    def __repr__(self) -> str:
        low, high = self.interval
        return (
            f"<RareResult ({self.method}) P({self.failure}) = {self.probability:.4g}, CoV "
            f"{self.cov:.3g}, 95 % interval [{low:.3g}, {high:.3g}], {self.closed_loops} "
            f"closed loops>"
        )

    def to_dict(self) -> dict:
        def number(v):
            return plain(float(v))

        return {
            "method": self.method,
            "failure": self.failure,
            "model": self.model,
            "probability": number(self.probability),
            "cov": number(self.cov),
            "interval_95": [number(v) for v in self.interval],
            "failures": self.failures,
            "closed_loops": self.closed_loops,
            "samples_per_level": self.samples_per_level,
            "p0": self.p0,
            "seed": self.seed,
            "crude_equivalent": number(self.crude_equivalent),
            "levels": [
                {k: number(v) if isinstance(v, float) else int(v) for k, v in row.items()}
                for row in self.levels.to_dict("records")
            ],
            "notes": self.notes,
        }


def _lognormal_interval(p: float, cov: float) -> tuple[float, float]:
    if not (p > 0 and math.isfinite(cov)):
        return (0.0, math.nan) if p == 0 else (math.nan, math.nan)
    s = math.sqrt(math.log1p(cov * cov))
    return p * math.exp(-Z95 * s), p * math.exp(Z95 * s)


def _wilson(failures: int, n: int) -> tuple[float, float]:
    p, z2 = failures / n, Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


class _Evaluator:
    def __init__(self, model, space, expression) -> None:
        self.model, self.space, self.expression = model, space, expression
        self.used = 0

    def __call__(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(z) == 0:
            return np.zeros(0), np.zeros(0, dtype=bool)
        rows = self.model.evaluate(self.space.from_normal(z))
        self.used += len(z)
        margin = self.expression.margin(rows)
        holds = self.expression.holds(rows)
        return np.where(np.isnan(margin), -math.inf, margin), holds


def _gamma(indicator: np.ndarray) -> float:
    """Au & Beck's gamma from the indicators of Nc chains of length Ns (shape (Nc, Ns))."""
    chains, length = indicator.shape
    n = chains * length
    p = indicator.mean()
    r0 = p * (1.0 - p)
    if r0 <= 0.0 or length < 2:
        return 0.0
    gamma = 0.0
    for k in range(1, length):
        r = float((indicator[:, :-k] * indicator[:, k:]).sum()) / (n - k * chains) - p * p
        gamma += 2.0 * (1.0 - k / length) * (r / r0)
    return max(gamma, 0.0)


def _check(n, p0, spread, max_levels):
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 10 <= n <= 10**7:
        raise FomcInputError("samples", n, "an integer in 10 .. 10^7 (scenarios per level)")
    if (
        not (isinstance(p0, float) and 0.0 < p0 <= 0.5)
        or abs(n * p0 - round(n * p0)) > 1e-9
        or round(1 / p0) * round(n * p0) != n
    ):
        raise FomcInputError(
            "p0",
            p0,
            "a level probability in (0, 0.5] with 1 / p0 and "
            "samples x p0 whole numbers (0.1, 0.2, 0.25, 0.5)",
        )
    if not (isinstance(spread, float | int) and 0.0 < spread <= 5.0):
        raise FomcInputError("spread", spread, "a proposal standard deviation in (0, 5]")
    if (
        isinstance(max_levels, bool)
        or not isinstance(max_levels, int)
        or not (1 <= max_levels <= 50)
    ):
        raise FomcInputError("max_levels", max_levels, "an integer in 1 .. 50")


def check_rare(
    model,
    *,
    failure,
    controller=None,
    cell=0,
    samples=1000,
    p0=0.1,
    seed=0,
    spread=1.0,
    max_levels=12,
):
    """Every check of :func:`rare`'s arguments, starting no engine: (model, expression, space,
    seed), or a FomcInputError naming the argument."""
    model = _model(model, controller, cell)
    seed = _seed(seed)
    _check(samples, p0, spread, max_levels)
    expression = failure_expression.parse(failure, list(model.metrics), "failure")
    return model, expression, SearchSpace(model.laws), seed


def rare(
    model,
    *,
    failure: str,
    controller: str | None = None,
    cell: int = 0,
    samples: int = 1000,
    p0: float = 0.1,
    seed: int = 0,
    spread: float = 1.0,
    max_levels: int = 12,
) -> RareResult:
    """The probability of ``failure`` (an expression of :mod:`fomc.search.failure`) under the
    laws of ``model`` (a :class:`fomc.Study` or a study file's path with ``controller`` and
    ``cell``, or a model object), by subset simulation (module docstring): ``samples`` scenarios
    per level, level probability ``p0``, proposal standard deviation ``spread``, at most
    ``max_levels`` levels (P down to about p0^max_levels; fewer failures than that at the last
    level are counted as they are, and said). A mistake raises
    :class:`~fomc.errors.FomcInputError` naming the argument."""
    model, expression, space, seed = check_rare(
        model,
        failure=failure,
        controller=controller,
        cell=cell,
        samples=samples,
        p0=p0,
        seed=seed,
        spread=spread,
        max_levels=max_levels,
    )
    evaluate = _Evaluator(model, space, expression)
    n, d = int(samples), space.d
    seeds_per_level = round(n * p0)
    length = round(1 / p0)
    notes: list[str] = []
    z = np.random.default_rng([seed, 0]).standard_normal((n, d))
    margin, holds = evaluate(z)
    levels = []
    probability, delta2, gamma = 1.0, 0.0, 0.0
    indicator_shape = None
    for level in range(max_levels + 1):
        failures = int(holds.sum())
        chains_indicator = None if indicator_shape is None else holds.reshape(indicator_shape)
        if failures >= seeds_per_level or level == max_levels:
            p_last = failures / n
            gamma = 0.0 if chains_indicator is None else _gamma(chains_indicator)
            if p_last > 0:
                delta2 += (1 - p_last) / (n * p_last) * (1 + gamma)
            probability *= p_last
            levels.append(
                {
                    "level": level,
                    "threshold": 0.0,
                    "probability": p_last,
                    "cov": math.sqrt((1 - p_last) / (n * p_last) * (1 + gamma))
                    if p_last > 0
                    else math.inf,
                    "gamma": gamma,
                    "closed_loops": evaluate.used,
                }
            )
            if level == max_levels and failures < seeds_per_level:
                notes.append(
                    f"stopped at max_levels = {max_levels} with {failures} failures at "
                    f"the last level: the estimate is that count, its CoV large"
                )
            break
        order = np.argsort(-margin, kind="stable")
        threshold = float(margin[order[seeds_per_level - 1]])
        distinct = len(set(margin[np.isfinite(margin)].tolist()))
        if not math.isfinite(threshold) or (level == 0 and distinct <= seeds_per_level):
            return _fallback(model, evaluate, expression, n, seed, notes, level)
        # F_i = {margin >= threshold}: p0 of the scenarios, more where the chains' repeated
        # states tie at the threshold
        p_level = float(np.mean(margin >= threshold))
        gamma = (
            0.0
            if chains_indicator is None
            else _gamma((margin >= threshold).reshape(indicator_shape))
        )
        delta2 += (1 - p_level) / (n * p_level) * (1 + gamma)
        probability *= p_level
        levels.append(
            {
                "level": level,
                "threshold": threshold,
                "probability": p_level,
                "cov": math.sqrt((1 - p_level) / (n * p_level) * (1 + gamma)),
                "gamma": gamma,
                "closed_loops": evaluate.used,
            }
        )
        log.info(
            "level %d: threshold %.6g of the margin, %d closed loops so far",
            level,
            threshold,
            evaluate.used,
        )
        # the chains: seeds_per_level of them, length 1 / p0, advanced together
        current_z = z[order[:seeds_per_level]].copy()
        current_m = margin[order[:seeds_per_level]].copy()
        current_h = holds[order[:seeds_per_level]].copy()
        all_z = np.empty((seeds_per_level, length, d))
        all_m = np.empty((seeds_per_level, length))
        all_h = np.empty((seeds_per_level, length), dtype=bool)
        all_z[:, 0], all_m[:, 0], all_h[:, 0] = current_z, current_m, current_h
        for step in range(1, length):
            generator = np.random.default_rng([seed, level + 1, step])
            candidate = current_z + spread * generator.standard_normal(current_z.shape)
            ratio = np.exp(-0.5 * (candidate**2 - current_z**2))
            accept = generator.random(current_z.shape) < np.minimum(1.0, ratio)
            candidate = np.where(accept, candidate, current_z)
            moved = np.flatnonzero(accept.any(axis=1))
            cand_m, cand_h = evaluate(candidate[moved])
            inside = cand_m >= threshold
            chosen = moved[inside]
            current_z[chosen] = candidate[chosen]
            current_m[chosen], current_h[chosen] = cand_m[inside], cand_h[inside]
            all_z[:, step], all_m[:, step], all_h[:, step] = current_z, current_m, current_h
        z = all_z.reshape(n, d)
        margin, holds = all_m.reshape(n), all_h.reshape(n)
        indicator_shape = (seeds_per_level, length)
    cov = math.sqrt(delta2) if probability > 0 else math.inf
    return RareResult(
        failure=expression.text,
        method="subset simulation",
        probability=probability,
        cov=cov,
        interval=_lognormal_interval(probability, cov),
        levels=pd.DataFrame(levels),
        failures=int(holds.sum()),
        closed_loops=evaluate.used,
        seed=seed,
        samples_per_level=n,
        p0=p0,
        notes=notes,
        model=model_description(model),
    )


def _fallback(model, evaluate, expression, n, seed, notes, level) -> RareResult:
    notes.append(
        f"the failure's margin cannot rank the scenarios at level {level} (too few "
        "distinct values): no intermediate level can be set; crude Monte Carlo "
        f"of {10 * n} scenarios instead"
    )
    result = crude_monte_carlo(model, failure=expression.text, samples=10 * n, seed=seed)
    result.notes = notes + result.notes
    result.closed_loops += evaluate.used
    return result


def crude_monte_carlo(
    model,
    *,
    failure: str,
    controller: str | None = None,
    cell: int = 0,
    samples: int = 10_000,
    seed: int = 0,
    batch: int = 2000,
) -> RareResult:
    """The share of ``samples`` independent scenarios (drawn from the model's laws in
    standard-normal space, as :func:`rare` draws them) in which ``failure`` holds, its CoV
    sqrt((1 - P) / (n P)) and its Wilson 95 % interval; evaluated in batches of ``batch``, drawn
    whole first so that the answer does not depend on the batch."""
    model = _model(model, controller, cell)
    seed = _seed(seed)
    samples = _budget(samples)
    expression = failure_expression.parse(failure, list(model.metrics), "failure")
    space = SearchSpace(model.laws)
    evaluate = _Evaluator(model, space, expression)
    z = np.random.default_rng([seed, 0xC0DE]).standard_normal((samples, space.d))
    failures = 0
    for start in range(0, samples, batch):
        _, holds = evaluate(z[start : start + batch])
        failures += int(holds.sum())
    p = failures / samples
    cov = math.sqrt((1 - p) / (samples * p)) if p > 0 else math.inf
    levels = pd.DataFrame(
        [
            {
                "level": 0,
                "threshold": 0.0,
                "probability": p,
                "cov": cov,
                "gamma": 0.0,
                "closed_loops": evaluate.used,
            }
        ]
    )
    upper = _wilson(0, samples)[1]
    notes = (
        []
        if failures
        else [
            f"no failure in {samples} scenarios: P < {upper:.3g} (the Wilson interval's upper end)"
        ]
    )
    return RareResult(
        failure=expression.text,
        method="crude Monte Carlo",
        probability=p,
        cov=cov,
        interval=_wilson(failures, samples),
        levels=levels,
        failures=failures,
        closed_loops=evaluate.used,
        seed=seed,
        samples_per_level=samples,
        p0=1.0,
        notes=notes,
        model=model_description(model),
    )
