"""The statistics a report states, each with its uncertainty.

- :func:`wilson` : binomial proportion with its Wilson score interval (good coverage near 0 and 1,
  where the normal interval collapses);
- :func:`quantiles` : quantiles of a time or error where "never" (NaN: did not converge, or the
  trajectory stopped) counts as +infinity, so a median is "not reached" when fewer than half
  converge, instead of the median of the lucky ones;
- :func:`bootstrap_median` : percentile bootstrap interval of that median, seeded;
- :func:`hoeffding_size` / :func:`wilson_size` : trajectories needed for a proportion to within
  +-epsilon at 95 % (distribution-free, and by the Wilson interval at the observed p);
- :func:`paired` : per-scenario differences between two controllers, their median with a
  bootstrap interval, who wins how often, and the Wilcoxon signed-rank test on the scenarios where
  both values are finite.
"""

import math

import numpy as np
from scipy import stats as scipy_stats

Z95 = 1.959963984540054
QUANTILES = (0.10, 0.25, 0.50, 0.75, 0.90)


def wilson(successes: int, trials: int, z: float = Z95) -> tuple[float, float, float]:
    """(p, low, high) of a binomial proportion; NaNs when there are no trials."""
    if trials == 0:
        return math.nan, math.nan, math.nan
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # at p = 0 or 1 the bound is exactly p; rounding must not put it on the wrong side
    return p, min(p, max(0.0, centre - half)), max(p, min(1.0, centre + half))


def _censored(values) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    return np.where(np.isnan(values), np.inf, values)


def quantiles(values, levels=QUANTILES) -> np.ndarray:
    """Quantiles (inverted-CDF definition: each is an observed value or +inf), NaN = +inf."""
    data = _censored(values)
    if data.size == 0:
        return np.full(len(levels), np.nan)
    return np.quantile(data, levels, method="inverted_cdf")


def bootstrap_median(values, seed: int, resamples: int = 2000, level: float = 0.95):
    """(low, high): percentile bootstrap interval of the censored median."""
    data = _censored(values)
    if data.size == 0:
        return math.nan, math.nan
    generator = np.random.default_rng(seed)
    medians = np.empty(resamples)
    for start in range(0, resamples, 200):  # bounded memory for large n
        count = min(200, resamples - start)
        draws = data[generator.integers(0, data.size, size=(count, data.size))]
        medians[start : start + count] = np.quantile(draws, 0.5, axis=1, method="inverted_cdf")
    tail = (1 - level) / 2
    low, high = np.quantile(medians, [tail, 1 - tail], method="inverted_cdf")
    return float(low), float(high)


def hoeffding_size(epsilon: float, confidence: float = 0.95) -> int:
    """Trajectories for any proportion to within +-epsilon with this confidence (Hoeffding)."""
    return math.ceil(math.log(2 / (1 - confidence)) / (2 * epsilon * epsilon))


def wilson_size(p: float, epsilon: float, z: float = Z95) -> int:
    """The least n whose Wilson interval at the observed share p is at most +-epsilon wide."""
    if not math.isfinite(p):
        p = 0.5

    def half_width(n: int) -> float:
        _, low, high = wilson(round(p * n), n, z)
        return (high - low) / 2

    high = 1
    while half_width(high) > epsilon:
        high *= 2
    low = max(1, high // 2)
    while low < high:  # the half-width falls with n (up to rounding of p n)
        middle = (low + high) // 2
        if half_width(middle) <= epsilon:
            high = middle
        else:
            low = middle + 1
    return high


def paired(first, second, seed: int) -> dict:
    """Per-scenario comparison of two controllers' values (lower is better; NaN = never)."""
    a, b = _censored(first), _censored(second)
    # inf - inf: both never, a tie (0); two huge finite values may differ by more than the
    # largest float: that difference is +-inf, and is left out of the Wilcoxon test below
    with np.errstate(invalid="ignore", over="ignore"):
        difference = np.where(np.isinf(a) & np.isinf(b) & (a == b), 0.0, a - b)
    both = np.isfinite(a) & np.isfinite(b) & np.isfinite(difference)
    out = {
        "scenarios": int(a.size),
        "first_better": float(np.mean(a < b)) if a.size else math.nan,
        "second_better": float(np.mean(b < a)) if a.size else math.nan,
        "ties": float(np.mean(a == b)) if a.size else math.nan,
        "both_finite": int(both.sum()),
        "median_difference": float(np.quantile(difference, 0.5, method="inverted_cdf"))
        if a.size
        else math.nan,
    }
    low, high = bootstrap_median(difference, seed) if a.size else (math.nan, math.nan)
    out["median_difference_low"], out["median_difference_high"] = low, high
    finite = difference[both]
    if finite.size >= 10 and np.any(finite != 0):
        test = scipy_stats.wilcoxon(finite, zero_method="wilcox")
        out["wilcoxon_statistic"], out["wilcoxon_p"] = float(test.statistic), float(test.pvalue)
    else:
        out["wilcoxon_statistic"] = out["wilcoxon_p"] = math.nan
    return out
