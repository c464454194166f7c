"""Sobol' and Morris designs and estimators on the unit hypercube: fomc's one door to SALib.

Everything SALib-specific is here; the rest of fomc sees arrays. A design is a matrix of points
in [0, 1)^d (one row per model evaluation); :mod:`fomc.study.sensitivity` maps its columns
through each quantity's inverse CDF, evaluates the model, and hands the outputs back here.

- :func:`sobol_design`: SALib's Saltelli scheme on a scrambled Sobol' sequence
  (``SALib.sample.sobol.sample`` with ``calc_second_order=False``): n base points A, n points B,
  and for each quantity j the matrix A_B^j (A with column j from B): n (d + 2) rows.
- :func:`sobol_indices`: ``SALib.analyze.sobol.analyze``: first-order indices by the estimator
  of Saltelli et al. (2010), total indices by Jansen's (1999), each with a bootstrap interval
  (``resamples`` resamples of the n base rows; the interval is the estimate +- z * the standard
  deviation of the resampled estimates, z the normal quantile of ``confidence``).
- :func:`morris_design` / :func:`morris_indices`: Morris's elementary effects (``r``
  trajectories of d + 1 points on a grid of ``levels`` levels, ``SALib.sample.morris``), mu*
  (the mean absolute effect, with a bootstrap interval) and sigma (the standard deviation of the
  effects: interactions or non-linearity).

Seeds: every draw of SALib's (the scrambling, the Morris trajectories, the bootstrap) is keyed
by an integer given here, so the same call gives the same numbers.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np


def _problem(d: int) -> dict:
    return {"num_vars": d, "names": [f"q{j}" for j in range(d)], "bounds": [[0.0, 1.0]] * d}


def sobol_design(d: int, n: int, seed: int) -> np.ndarray:
    """(n (d + 2), d) points in [0, 1): SALib's Saltelli design of base sample n (a power of 2)
    on a scrambled Sobol' sequence seeded by ``seed``."""
    from SALib.sample import sobol

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SALib's notes on n and skip_values: checked by fomc
        return sobol.sample(_problem(d), n, calc_second_order=False, scramble=True,
                            seed=int(seed))  # fmt: skip


@dataclass(frozen=True)
class SobolIndices:
    """First-order (``S1``) and total (``ST``) indices, (d,) each, with the half-widths of their
    bootstrap intervals (``S1_conf``, ``ST_conf``)."""

    S1: np.ndarray
    S1_conf: np.ndarray
    ST: np.ndarray
    ST_conf: np.ndarray


def sobol_indices(y: np.ndarray, d: int, *, resamples: int, confidence: float,
                  seed: int) -> SobolIndices:  # fmt: skip
    """The indices of the outputs ``y`` ((n (d + 2),), finite, in :func:`sobol_design`'s row
    order) over its d quantities. The output must vary (SALib divides by its standard
    deviation)."""
    from SALib.analyze import sobol

    y = np.asarray(y, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = sobol.analyze(_problem(d), y, calc_second_order=False, num_resamples=resamples,
                               conf_level=confidence, seed=int(seed) or 1)  # fmt: skip
    return SobolIndices(*(np.asarray(result[key], dtype=np.float64)
                          for key in ("S1", "S1_conf", "ST", "ST_conf")))  # fmt: skip


def morris_design(d: int, trajectories: int, levels: int, seed: int) -> np.ndarray:
    """(trajectories (d + 1), d) points of ``trajectories`` Morris trajectories on the grid
    {0, 1 / (levels - 1), ..., 1}. :func:`stratum_centres` places them inside (0, 1) before
    an inverse CDF sees them."""
    from SALib.sample import morris

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return morris.sample(_problem(d), trajectories, num_levels=levels, seed=int(seed))


def stratum_centres(points: np.ndarray, levels: int) -> np.ndarray:
    """Morris grid points k / (levels - 1) -> probabilities (k + 1/2) / levels: the centres of
    ``levels`` equal-probability strata (level 0 and 1 would be a law's infinite tails)."""
    return (np.rint(points * (levels - 1)) + 0.5) / levels


@dataclass(frozen=True)
class MorrisIndices:
    """``mu_star`` (d,), the half-width of its bootstrap interval ``mu_star_conf``, ``sigma``,
    and ``mu`` (the signed mean effect): per unit of the grid's [0, 1] scale."""

    mu_star: np.ndarray
    mu_star_conf: np.ndarray
    sigma: np.ndarray
    mu: np.ndarray


def morris_indices(points: np.ndarray, y: np.ndarray, levels: int, *, resamples: int,
                   confidence: float, seed: int) -> MorrisIndices:  # fmt: skip
    """The elementary-effect statistics of outputs ``y`` at :func:`morris_design`'s ``points``
    (on the grid, before :func:`stratum_centres`)."""
    from SALib.analyze import morris

    d = points.shape[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = morris.analyze(_problem(d), np.asarray(points, dtype=np.float64),
                                np.asarray(y, dtype=np.float64), num_resamples=resamples,
                                conf_level=confidence, num_levels=levels,
                                seed=int(seed))  # fmt: skip
    return MorrisIndices(*(np.asarray(result[key], dtype=np.float64)
                           for key in ("mu_star", "mu_star_conf", "sigma", "mu")))  # fmt: skip
