"""The controller contract: settings (a frozen dataclass, validated) plus one Taichi control law.

A controller class provides, for a given plant:

- ``state_names(plant)``: its own fractional states (the adaptive law's theta_hat, k_hat and
  I^a e), integrated with the plant as one commensurate system (NOTES.md);
- ``blocks(plant)``: the :class:`~fomc.model.params.Block` s it needs in a trajectory's parameter
  row (declared fields: the kernel reads each through ``loop.at(block, field)``);
- ``build_law(plant, loop)``: a ``ti.func law(t, y, traj, step, params, past)`` returning
  ``ti.Vector(2 + n_extra)``: ``[u, S, D^a(extra states)...]``. ``loop`` (a
  :class:`fomc.model.loop.LoopLayout`) gives the column of each field and Taichi helpers to read
  x(t - T), u(t - T) and extra states (t - T). The closed loop gates the law on t >= t_on and
  saturates u; the law itself computes the unsaturated control;
- ``encode(plant, context)``: the values of its blocks (``{block: {field: value}}``, or the
  block's numbers), and ``initial_extra(plant)``: the initial
  values of its states.

Settings common to all: ``t_on`` [s] (None: the paper's 4 T) and ``u_max`` (None: no saturation).
"""

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from fomc.validate import check_number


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
    def blocks(cls, plant) -> list: ...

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
            # 1e12: "no saturation" in any unit a plant of states up to 1e6 could use
            check_number(f"{self.name}.u_max", self.u_max, low=0.0, low_open=True, high=1e12)

    def settings(self) -> dict[str, Any]:
        """The settings as plain data (for metrics.json and reports)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def resolved_settings(self, plant) -> dict[str, Any]:
        """Every setting as the controller uses it on ``plant``, defaults filled in (the plant's
        paper values and the like), as JSON-able data: tuples become lists. A setting that is
        only known once the target orbit is (the linear controller's automatic gains) reads
        "auto"."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in self.settings().items()
        }
