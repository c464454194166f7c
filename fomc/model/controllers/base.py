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
  saturates u; the law itself computes the unsaturated control; ``build_tables(plant, loop)``
  optionally names signals of t alone (a target orbit) that the engine tabulates over one period
  for the law to read back (default: none);
- ``encode(plant, context)``: the values of its blocks (``{block: {field: value}}``, or the
  block's numbers; it must not read ``t_on`` or ``u_max``, which are the loop block's: rows that
  differ only in those share one encoding), and ``initial_extra(plant)``: the initial
  values of its states.

Settings common to all: ``t_on`` [s] (None: the paper's 4 T) and ``u_max`` (None: no saturation).

Each setting is a dataclass field; declared with :func:`setting`, it carries its unit, its allowed
range and a line of help, which ``fomc schema`` prints and :meth:`Controller.check` enforces (a
plugin's settings declared so are documented and checked like the built-in ones).
"""

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from fomc.validate import check_number


def setting(default: Any = None, *, doc: str = "", unit: str = "", allowed: str = "",
            low: float | None = None, high: float | None = None, low_open: bool = False) -> Any:
    """A controller setting: a dataclass field with ``default`` and its description for
    ``fomc schema`` (``doc``, ``unit``, ``allowed`` in words). A scalar setting with ``low`` /
    ``high`` is range-checked by :meth:`Controller.check` (``low_open``: low itself excluded);
    the words of ``allowed`` default to that range."""
    if not allowed and (low is not None or high is not None):
        bracket = "(" if low_open else "["
        allowed = f"a number in {bracket}{low if low is not None else '-inf':g}, " \
                  f"{high if high is not None else 'inf':g}]"
    metadata = {"doc": doc, "unit": unit, "allowed": allowed, "low": low, "high": high,
                "low_open": low_open}  # fmt: skip
    return dataclasses.field(default=default, metadata=metadata)


def declared_bounds(settings) -> list[tuple[str, float, float, bool]]:
    """(field, low, high, low_open) of every setting of ``settings`` declared with a range."""
    out = []
    for item in fields(settings):
        meta = item.metadata
        if meta.get("low") is None and meta.get("high") is None:
            continue
        low = -math.inf if meta.get("low") is None else meta["low"]
        high = math.inf if meta.get("high") is None else meta["high"]
        out.append((item.name, low, high, bool(meta.get("low_open"))))
    return out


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

    t_on: float | None = setting(
        None, unit="s", low=0.0, allowed="a time >= 0 (in a study: time.control_on)",
        doc="switch-on time; None: the plant's default (the paper's 4 T)",
    )  # fmt: skip
    # 1e12: "no saturation" in any unit a plant of states up to 1e6 could use
    u_max: float | None = setting(
        None, unit="the plant's input", low=0.0, low_open=True, high=1e12,
        doc="saturation |u| <= u_max; none: not saturated",
    )  # fmt: skip

    @classmethod
    def state_names(cls, plant) -> tuple[str, ...]:
        return ()

    @classmethod
    @abstractmethod
    def blocks(cls, plant) -> list: ...

    @classmethod
    @abstractmethod
    def build_law(cls, plant, loop) -> Callable: ...

    @classmethod
    def build_tables(cls, plant, loop) -> tuple[int, Callable] | None:
        """``(count, tabulate)``: signals of t alone that the law reads from a one-period table
        (:mod:`fomc.engine.problem`, item 6), or None (the default: none)."""
        return None

    @abstractmethod
    def encode(self, plant, context) -> dict[str, Sequence[float]]: ...

    def initial_extra(self, plant) -> tuple[float, ...]:
        return ()

    def check(self, plant, alpha: float | None = None) -> None:
        """Validate the settings against the plant (sizes) and the order ``alpha`` (default the
        plant's); raise :class:`FomcInputError`."""
        self.check_declared(self)

    def check_declared(self, settings: "Controller") -> None:
        """Every scalar setting of ``settings`` (these settings, or their resolved copy) declared
        with a range (:func:`setting`) in it; None is a setting left to its default."""
        for name, low, high, low_open in declared_bounds(settings):
            value = getattr(settings, name)
            if value is not None:
                check_number(f"{self.name}.{name}", value, low=low, high=high, low_open=low_open)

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
