"""The space a search moves in, mapped to the quantities of a study.

- The falsifier searches the unit cube [0, 1]^d. A quantity whose law has a bounded support
  (uniform, truncated-normal, choice, fixed) maps linearly onto that support ("box"): the worst
  case inside the box, every point of it equally admissible. A law of unbounded support (normal;
  lognormal, whose fomc support is median exp(+-8.1 sigma)) maps through its inverse CDF on
  [tail, 1 - tail] ("probability": ``tail`` = 1e-4 by default, i.e. within 3.72 standard
  deviations of a normal's mean): a worst case is sought among values of at least that
  probability, and :attr:`SearchSpace.notes` says so. A choice law maps through its inverse CDF
  (its values, in steps).
- Subset simulation moves in standard-normal space: quantity j = law_j.ppf(Phi(z_j))
  (:meth:`SearchSpace.from_normal`), the exact transformation of independent laws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError

#: Probability cut from each end of an unbounded law's range in the falsifier's box.
DEFAULT_TAIL = 1e-4


@dataclass(frozen=True)
class Dimension:
    """One searched quantity: its name, its law (a :class:`fomc.study.uncertainty.Distribution`)
    and how the unit interval maps onto it (``mode`` "box" or "probability"), with the range."""

    name: str
    law: object
    mode: str
    low: float
    high: float
    tail: float = DEFAULT_TAIL

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        if self.law.kind == "choice":
            return self.law.ppf(u)
        if self.mode == "box":
            return self.low + (self.high - self.low) * u
        return self.law.ppf(self.tail + (1.0 - 2.0 * self.tail) * u)


class SearchSpace:
    """The quantities searched, in order, from ``laws``: (name, law) pairs (the fixed
    laws are skipped: nothing to search)."""

    def __init__(self, laws, *, tail: float = DEFAULT_TAIL) -> None:
        if not (isinstance(tail, float | int) and 0.0 < tail < 0.5):
            raise FomcInputError("tail", tail, "a probability in (0, 0.5)")
        dims = []
        for name, law in laws:
            if law.is_fixed:
                continue
            low, high = law.support()
            mode = "box" if math.isfinite(low) and math.isfinite(high) else "probability"
            if law.kind == "lognormal":
                mode = "probability"  # its fomc support spans exp(+-8.1 sigma): no box to search
            if mode == "probability":
                low, high = (float(v) for v in law.ppf(np.array([tail, 1.0 - tail])))
            dims.append(Dimension(name, law, mode, float(low), float(high), float(tail)))
        if not dims:
            raise FomcInputError(
                "study",
                "no uncertain quantity",
                "a study that draws at least one quantity from a law (its [uncertainty])",
            )
        self.dims = tuple(dims)
        self.tail = float(tail)

    @property
    def names(self) -> list[str]:
        return [d.name for d in self.dims]

    @property
    def d(self) -> int:
        return len(self.dims)

    @property
    def notes(self) -> list[str]:
        """Sentences on the quantities searched in probability space."""
        return [
            f"{d.name}: its law ({d.law.kind}) is unbounded, so it is searched within its "
            f"quantiles {self.tail:g} and {1 - self.tail:g}, [{d.low:.6g}, {d.high:.6g}]"
            for d in self.dims
            if d.mode == "probability"
        ]

    def from_unit(self, u) -> pd.DataFrame:
        """Points of the unit cube, shape (n, d), as a design table (a column per quantity)."""
        u = np.clip(np.atleast_2d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        return pd.DataFrame({d.name: d.from_unit(u[:, j]) for j, d in enumerate(self.dims)})

    def from_normal(self, z) -> pd.DataFrame:
        """Points of standard-normal space, shape (n, d), as a design table: law.ppf(Phi(z))."""
        from scipy.special import ndtr

        z = np.atleast_2d(np.asarray(z, dtype=np.float64))
        return pd.DataFrame({d.name: d.law.ppf(ndtr(z[:, j])) for j, d in enumerate(self.dims)})

    def describe(self) -> list[dict]:
        return [
            {
                "quantity": d.name,
                "law": d.law.kind,
                "searched": d.mode,
                "low": d.low,
                "high": d.high,
            }
            for d in self.dims
        ]
