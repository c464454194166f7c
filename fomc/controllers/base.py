"""The controller contract: settings (a frozen dataclass, validated) plus one Taichi control law.

A controller class provides, for a given plant:

- ``state_names(plant)``: its own fractional states (the adaptive law's theta_hat, k_hat and
  I^a e), integrated with the plant as one commensurate system (NOTES.md);
- ``blocks(plant)``: the named blocks it needs in a trajectory's parameter row;
- ``build_law(plant, loop)``: a ``ti.func law(t, y, traj, step, params, past)`` returning
  ``ti.Vector(2 + n_extra)``: ``[u, S, D^a(extra states)...]``. ``loop`` (a
  :class:`fomc.closed_loop.LoopLayout`) gives the column of each block and Taichi helpers to read
  x(t - T), u(t - T) and extra states (t - T). The closed loop gates the law on t >= t_on and
  saturates u; the law itself computes the unsaturated control;
- ``encode(plant, context)``: the values of its blocks, and ``initial_extra(plant)``: the initial
  values of its states.

Settings common to all: ``t_on`` [s] (None: the paper's 4 T) and ``u_max`` (None: no saturation).
"""

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from fomc.errors import FomcInputError


def check_vector(
    field: str, value: Any, size: int, *, positive: bool = False, nonnegative: bool = False
) -> tuple[float, ...]:
    """``value`` as a tuple of ``size`` finite floats; names ``field`` in the error otherwise."""
    array = np.atleast_1d(np.asarray(value, dtype=np.float64)) if value is not None else None
    if array is None or array.ndim != 1 or array.shape[0] != size or not np.all(np.isfinite(array)):
        raise FomcInputError(field, value, f"{size} finite numbers")
    if positive and np.any(array <= 0):
        raise FomcInputError(field, value, "every entry > 0")
    if nonnegative and np.any(array < 0):
        raise FomcInputError(field, value, "every entry >= 0")
    return tuple(float(v) for v in array)


def check_number(
    field: str,
    value: Any,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
) -> float:
    """``value`` as a float in [low, high] (or (low, high] with ``low_open``)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    below = number <= low if low_open else number < low
    if not math.isfinite(number) or below or number > high:
        bracket = "(" if low_open else "["
        raise FomcInputError(field, value, f"a number in {bracket}{low:g}, {high:g}]")
    return number


@dataclass(frozen=True)
class Context:
    """What model-based controllers may know (the adaptive one reads none of it): the target
    orbit (:class:`fomc.orbits.Orbit`), the order, the nominal theta and the known constants."""

    orbit: Any
    alpha: float
    nominal_theta: tuple[float, ...]
    constants: tuple[float, ...]


@dataclass(frozen=True)
class Controller(ABC):
    """Base of every controller's settings. Subclasses are frozen dataclasses too."""

    name: ClassVar[str] = ""
    needs_orbit: ClassVar[bool] = False

    t_on: float | None = None
    u_max: float | None = None

    @classmethod
    def state_names(cls, plant) -> tuple[str, ...]:
        return ()

    @classmethod
    @abstractmethod
    def blocks(cls, plant) -> list[tuple[str, int]]: ...

    @classmethod
    @abstractmethod
    def build_law(cls, plant, loop) -> Callable: ...

    @abstractmethod
    def encode(self, plant, context) -> dict[str, Sequence[float]]: ...

    def initial_extra(self, plant) -> tuple[float, ...]:
        return ()

    def check(self, plant, alpha: float | None = None) -> None:
        """Validate the settings against the plant (sizes) and the order ``alpha`` (default the
        plant's); raise :class:`FomcInputError`."""
        if self.t_on is not None:
            check_number(f"{self.name}.t_on", self.t_on, low=0.0)
        if self.u_max is not None:
            check_number(f"{self.name}.u_max", self.u_max, low=0.0, low_open=True)

    def settings(self) -> dict[str, Any]:
        """The settings as plain data (for metrics.json and reports)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
