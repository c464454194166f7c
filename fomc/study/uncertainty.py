"""What a study samples per trajectory: every uncertain quantity by name, each with its own law.

A *quantity* is one number of a scenario, named as its column of ``trajectories.parquet`` (so that
a study file, a design file and the table share names):

- ``theta1`` .. or ``theta_<name>``: each true plant parameter (nominal: the plant's theta);
- ``x0_1`` ..: each initial state component (nominal: the plant's initial state);
- ``disturbance_bias`` and ``disturbance<k>_amplitude`` / ``_frequency`` [rad/s] / ``_phase``
  [rad] of tone k = 1 .. 3 of d(t) = bias + sum_k amplitude_k sin(frequency_k t + phase_k)
  (nominal: no disturbance, frequency 1 rad/s);
- ``alpha``: the order (of the plant and of the controllers' fractional operators; nominal:
  ``plant.alpha``), fixed or a ``choice`` only (below);
- ``control_on``: the switch-on time [s] of every controller (nominal: ``time.control_on``);
- ``<controller>_<setting>``: a scalar setting of one controller, e.g. ``linear_bandwidth``,
  ``adaptive_mu`` (nominal: its value in ``[controllers.NAME]``); it acts on that controller's rows
  only.

Each quantity has a law (:class:`Distribution`), written in ``[uncertainty.quantities]``:

- a number: fixed (``"4T"`` for control_on too); ``{ distribution = "fixed", value = ... }``;
- ``{ distribution = "uniform", low, high }``, or ``{ distribution = "uniform", relative = r }``:
  nominal (1 + U(-r, r));
- ``{ distribution = "normal", mean, std }``, or ``relative = r``: nominal (1 + N(0, r));
- ``{ distribution = "truncated-normal", mean, std, low, high }``: N(mean, std) conditioned on
  [low, high];
- ``{ distribution = "lognormal", median, sigma }``: ln x ~ N(ln median, sigma), drawn through its
  inverse CDF, so within median exp(+-8.1 sigma) (the quantiles at 2^-53 and 1 - 2^-53);
- ``{ distribution = "choice", values = [...], weights = [...] }`` (weights optional: equal).

The compact tables of earlier studies stay valid as shorthand: ``[uncertainty.theta]
distribution, relative`` is a relative law on every theta component, ``[uncertainty.initial_state]``
a law per state (lists of bounds, or one for all), ``[uncertainty.disturbance]`` the bias and the
laws of the amplitude, frequency and phase of its first ``components`` tones; an entry of
``[uncertainty.quantities]`` replaces the compact law of its quantity. Equivalent files resolve to
the same laws (and the same digest), and the compact form draws what it always drew.

Where a quantity's draws must stay in a range (alpha, control_on, controller settings: a value
out of it would not run) only laws of bounded support are accepted: uniform, truncated-normal,
lognormal (if its bounded quantiles fit), choice. The order is special: each distinct alpha needs
its own orbit search (the UPO depends on the order) and its own kernel launch (the engine marches
one order per launch), so alpha is fixed or a choice of at most :data:`MAX_ORDERS` values; a
continuous law would cost one orbit search and one launch of one trajectory per scenario.

The *design* (``[uncertainty] design``) says how the laws are sampled (:mod:`fomc.study.designs`):
``"monte-carlo"`` (default: each trajectory's own generator), ``"latin-hypercube"``, ``"sobol"``
(scrambled, through each law's inverse CDF), or ``{ file = "design.parquet" }`` (or CSV): a table
whose columns are quantities and whose rows are the scenarios.

This module parses and checks (through the study's checker, naming every dotted path) and holds
the laws; it imports nothing of :mod:`fomc.study.config`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from fomc.errors import FomcInputError
from fomc.study import designs
from fomc.validate import MAX_STATE, MIN_ALPHA

DISTRIBUTIONS = ("fixed", "uniform", "normal", "truncated-normal", "lognormal", "choice")
#: The laws of the compact form (``[uncertainty.theta]``, initial_state, disturbance).
COMPACT_DISTRIBUTIONS = ("uniform", "normal")
DESIGNS = ("monte-carlo", "latin-hypercube", "sobol")
#: The keys of ``[uncertainty]``.
TABLES = ("design", "quantities", "theta", "initial_state", "disturbance")
#: Distinct orders one cell may sample: each is one orbit search and one kernel launch per chunk
#: and controller.
MAX_ORDERS = 16
#: Values of one choice law.
MAX_CHOICES = 1000
#: The largest sigma of a lognormal law: exp(8.1 * 10) ~ 1e35 already spans every scale.
MAX_SIGMA = 10.0
#: Inverse-CDF inputs are kept in [TINY, 1 - TINY]: an input of exactly 0 (a generator's random()
#: can return it, a scrambled design's point too) would be -inf for a normal quantile.
TINY = 2.0**-53
#: Nominal disturbance: none (amplitude 0), a tone frequency of 1 rad/s (the compact form's
#: default), phase 0.
TONE_NOMINAL = {"amplitude": 0.0, "frequency": 1.0, "phase": 0.0}


def _clip(u):
    return np.clip(u, TINY, 1.0 - TINY)


@dataclass(frozen=True)
class Distribution:
    """One quantity's law. ``kind``: one of :data:`DISTRIBUTIONS`. Parameters by kind: fixed
    ``value``; uniform ``low``, ``high``; normal ``mean``, ``std``; truncated-normal ``mean``,
    ``std``, ``low``, ``high``; lognormal ``median``, ``sigma``; choice ``values``, ``weights``.
    A relative law (uniform or normal with ``relative`` = r) is nominal (1 + U(-r, r)) or nominal
    (1 + N(0, r)), ``nominal`` its centre.

    Monte Carlo draws (:meth:`draw`) use the generator's own uniform and normal for those two
    kinds (what fomc always drew) and the inverse CDF of one ``random()`` for the others; designs
    map their points through :meth:`ppf`."""

    kind: str
    value: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    median: float | None = None
    sigma: float | None = None
    values: tuple[float, ...] = ()
    weights: tuple[float, ...] = ()
    relative: float | None = None
    nominal: float | None = None

    # -- the old constructor's shape: Distribution("uniform", low, high) -----------------------
    @classmethod
    def fixed(cls, value: float) -> Distribution:
        return cls("fixed", value=float(value))

    @property
    def is_fixed(self) -> bool:
        return self.kind == "fixed"

    def draw(self, generator) -> float:
        """One Monte Carlo draw from ``generator`` (a numpy Generator); fixed draws nothing."""
        kind = self.kind
        if kind == "fixed":
            return self.value
        if kind == "uniform":
            if self.relative is not None:
                return self.nominal * (1.0 + float(generator.uniform(-self.relative,
                                                                     self.relative)))  # fmt: skip
            return float(generator.uniform(self.low, self.high))
        if kind == "normal":
            if self.relative is not None:
                return self.nominal * (1.0 + float(generator.normal(0.0, self.relative)))
            return float(generator.normal(self.mean, self.std))
        return float(self.ppf(np.array([generator.random()]))[0])

    def ppf(self, u) -> np.ndarray:
        """The inverse CDF at ``u`` (an array in [0, 1), clipped to [TINY, 1 - TINY])."""
        u = np.asarray(u, dtype=np.float64)
        kind = self.kind
        if kind == "fixed":
            return np.full(u.shape, self.value)
        if kind == "uniform":
            if self.relative is not None:
                r = self.relative
                return self.nominal * (1.0 + (-r + (r - -r) * u))
            return self.low + (self.high - self.low) * u
        if kind == "choice":
            cumulative = np.cumsum(self.weights) / math.fsum(self.weights)
            index = np.searchsorted(cumulative, u, side="right")
            return np.asarray(self.values)[np.minimum(index, len(self.values) - 1)]
        from scipy.special import ndtri

        z = ndtri(_clip(u))
        if kind == "normal":
            if self.relative is not None:
                return self.nominal * (1.0 + (0.0 + self.relative * z))
            return self.mean + self.std * z
        if kind == "lognormal":
            return self.median * np.exp(self.sigma * z)
        from scipy.stats import truncnorm  # truncated-normal

        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        values = truncnorm.ppf(_clip(u), a, b, loc=self.mean, scale=self.std)
        return np.clip(values, self.low, self.high)  # the last ulp of scipy's tails

    def support(self) -> tuple[float, float]:
        """The smallest interval holding every value this law can give."""
        kind = self.kind
        if kind == "fixed":
            return self.value, self.value
        if kind == "uniform":
            if self.relative is not None:
                ends = (self.nominal * (1.0 - self.relative), self.nominal * (1.0 + self.relative))
                return min(ends), max(ends)
            return self.low, self.high
        if kind == "normal":
            return -math.inf, math.inf
        if kind == "truncated-normal":
            return self.low, self.high
        if kind == "lognormal":
            ends = self.ppf(np.array([0.0, 1.0]))
            return float(ends[0]), float(ends[1])
        return min(self.values), max(self.values)

    def centre(self) -> float | None:
        """Where the law is centred, for words: its nominal, value, mean, median, or the
        midpoint."""
        kind = self.kind
        if self.relative is not None:
            return self.nominal
        if kind == "fixed":
            return self.value
        if kind in ("normal", "truncated-normal"):
            return self.mean
        if kind == "lognormal":
            return self.median
        if kind == "uniform":
            return 0.5 * (self.low + self.high)
        return None

    def resolved(self) -> dict[str, Any]:
        """As JSON-able data: ``{"value": v}`` for a fixed one, else ``{"distribution": kind,
        its parameters}`` (a relative law with its ``relative`` and ``nominal``)."""
        if self.kind == "fixed":
            return {"value": self.value}
        out: dict[str, Any] = {"distribution": self.kind}
        if self.relative is not None:
            out.update(relative=self.relative, nominal=self.nominal)
            return out
        for name in ("low", "high", "mean", "std", "median", "sigma"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        if self.kind == "choice":
            out.update(values=list(self.values), weights=list(self.weights))
        return out

    def text(self) -> str:
        """A short description: "U(0, 0.2)", "0.3 (1 + U(-0.1, 0.1))", "choice {0.95, 0.98}"."""
        kind = self.kind
        if kind == "fixed":
            return f"{self.value:g}"
        if self.relative is not None:
            law = "U" if kind == "uniform" else "N"
            spread = f"-{self.relative:g}, {self.relative:g}" if law == "U" else \
                f"0, {self.relative:g}"  # fmt: skip
            return f"{self.nominal:g} (1 + {law}({spread}))"
        if kind == "uniform":
            return f"U({self.low:g}, {self.high:g})"
        if kind == "normal":
            return f"N({self.mean:g}, {self.std:g})"
        if kind == "truncated-normal":
            return f"N({self.mean:g}, {self.std:g}) on [{self.low:g}, {self.high:g}]"
        if kind == "lognormal":
            return f"lognormal(median {self.median:g}, sigma {self.sigma:g})"
        shown_values = ", ".join(f"{v:g}" for v in self.values[:6])
        return "choice {" + shown_values + (", ..." if len(self.values) > 6 else "") + "}"


@dataclass(frozen=True)
class Quantity:
    """One number of a scenario: its column ``name``, what it sets (``target``: ``("theta",
    j)``, ``("x0", i)``, ``("disturbance", field)`` with a field of
    :data:`fomc.model.disturbance.BLOCK`, ``("alpha",)``, ``("control_on",)`` or ``("setting",
    controller, field)``), its ``nominal`` value (None: it has none, e.g. no saturation), the range
    [``low``, ``high``] its values must lie in, and ``bounded``: whether a draw outside that range
    would not run (only laws of bounded support then)."""

    name: str
    target: tuple
    nominal: float | None
    low: float
    high: float
    bounded: bool = False
    unit: str = ""


@dataclass(frozen=True)
class Uncertainty:
    """What a cell samples: ``quantities``, every quantity of the cell with its law, in the
    canonical order (theta, x0, bias, the tones' amplitude, frequency and phase, alpha,
    control_on, the controllers' settings) that a Monte Carlo draw and a design's dimensions
    follow; ``design``: a name of :data:`DESIGNS` or a :class:`fomc.study.designs.DesignTable`;
    ``tones``: the disturbance tones in use (the others are zero); ``declared``: the quantities
    named in ``[uncertainty.quantities]`` or in the design file, whose columns the table always
    has."""

    quantities: tuple[tuple[Quantity, Distribution], ...]
    design: Any = "monte-carlo"
    tones: int = 0
    declared: frozenset[str] = frozenset()
    points: int = 0  # a generated design's n: the study's trajectories

    def law(self, name: str) -> Distribution:
        for quantity, law in self.quantities:
            if quantity.name == name:
                return law
        raise KeyError(name)

    def quantity(self, name: str) -> Quantity:
        for quantity, _ in self.quantities:
            if quantity.name == name:
                return quantity
        raise KeyError(name)

    # the compact form's view (what earlier code read): tone 1's laws, the bias, x0's laws
    @property
    def amplitude(self) -> Distribution:
        return self.law("disturbance1_amplitude")

    @property
    def frequency(self) -> Distribution:
        return self.law("disturbance1_frequency")

    @property
    def phase(self) -> Distribution:
        return self.law("disturbance1_phase")

    @property
    def bias(self) -> Distribution:
        return self.law("disturbance_bias")

    @property
    def components(self) -> int:
        return self.tones

    @property
    def initial_state(self) -> tuple[Distribution, ...]:
        return tuple(law for q, law in self.quantities if q.target[0] == "x0")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(quantity.name for quantity, _ in self.quantities)

    @property
    def drawn(self) -> tuple[tuple[Quantity, Distribution], ...]:
        """The quantities a Monte Carlo draw or a design samples (the laws not fixed), in order:
        a design's dimensions."""
        return tuple((q, law) for q, law in self.quantities if not law.is_fixed)

    @property
    def design_name(self) -> str:
        return self.design if isinstance(self.design, str) else "file"

    def orders(self, nominal: float) -> tuple[float, ...]:
        """The distinct orders this cell runs (``nominal`` when alpha is not sampled)."""
        if not isinstance(self.design, str) and "alpha" in self.design.columns:
            return tuple(sorted(set(self.design.column("alpha").tolist())))
        law = self.law("alpha") if "alpha" in self.names else None
        if law is None or law.is_fixed:
            return (nominal if law is None else law.value,)
        return tuple(sorted(set(law.values)))

    def resolved(self) -> dict[str, Any]:
        """As JSON-able data: ``{"design": name or {"file": ..., "rows", "columns", "sha256"},
        "tones", "quantities": {name: law}}`` (the compact form resolves to the same)."""
        design = self.design if isinstance(self.design, str) else self.design.resolved()
        return {
            "design": design,
            "tones": self.tones,
            "quantities": {q.name: law.resolved() for q, law in self.quantities
                           if q.target[0] != "disturbance" or _tone(q.name) <= self.tones},
        }


@dataclass(frozen=True)
class CellFacts:
    """What the laws of one cell are checked against: the plant, the step, the order, the period,
    the horizon, the switch-on and the steady window [s], the controllers (filled in), the study's
    trajectory count (None where it is itself wrong), and ``seconds(value, path)``: a time in
    seconds or ``"kT"`` (recording a mistake under ``path``)."""

    plant: Any
    dt: float
    alpha: float
    period: float
    t_end: float
    control_on: float
    steady: float
    controllers: dict
    trajectories: int | None
    seconds: Callable[[Any, str], float]
    coordinates: dict


def _tone(name: str) -> int:
    """The tone k of a disturbance column (0 for the bias)."""
    head = name[len("disturbance"):].split("_")[0]
    return int(head) if head else 0


# -- the quantities of a cell ------------------------------------------------------------------

def theta_column(name: str) -> str:
    """The column of the plant parameter ``name``: itself when it starts with "theta"."""
    return name if name.startswith("theta") else f"theta_{name}"


def scalar_settings(settings) -> list[str]:
    """The settings of a controller that a scenario may vary: its numeric scalar fields
    (t_on excepted: that is control_on)."""
    import typing

    hints = typing.get_type_hints(type(settings))
    out = []
    for item in fields(settings):
        if item.name == "t_on":
            continue
        kind = hints.get(item.name)
        if kind is float or kind == (float | None):
            out.append(item.name)
    return out


def setting_column(controller: str, setting: str) -> str:
    return f"{controller}_{setting}"


def quantities_of(facts: CellFacts) -> dict[str, Quantity]:
    """Every quantity a cell may sample, by column name, in the canonical order."""
    from fomc.model.disturbance import MAX_TONES, TONE_FIELDS

    plant = facts.plant
    out: dict[str, Quantity] = {}
    for j, name in enumerate(plant.theta_names):
        column = theta_column(name)
        out[column] = Quantity(column, ("theta", j), float(plant.theta[j]), -MAX_STATE,
                               MAX_STATE, unit="the plant's")  # fmt: skip
    for i in range(plant.n):
        out[f"x0_{i + 1}"] = Quantity(f"x0_{i + 1}", ("x0", i), float(plant.initial_state[i]),
                                      -MAX_STATE, MAX_STATE, unit="state units")  # fmt: skip
    out["disturbance_bias"] = Quantity("disturbance_bias", ("disturbance", "bias"), 0.0,
                                       -MAX_STATE, MAX_STATE)  # fmt: skip
    nyquist = math.pi / facts.dt  # a faster tone is aliased on the step grid: not what was asked
    ranges = {"amplitude": (0.0, MAX_STATE), "frequency": (0.0, nyquist),
              "phase": (-2 * math.pi, 2 * math.pi)}  # an angle: one turn either way  # fmt: skip
    for k in range(1, MAX_TONES + 1):
        for name in TONE_FIELDS:
            column = f"disturbance{k}_{name}"
            out[column] = Quantity(column, ("disturbance", f"{name}{k}"), TONE_NOMINAL[name],
                                   *ranges[name])  # fmt: skip
    out["alpha"] = Quantity("alpha", ("alpha",), facts.alpha, MIN_ALPHA, 1.0, bounded=True)
    # the steady window must fit after switch-on and one period (config._check_window's slack)
    latest = facts.t_end - facts.period - facts.steady + 1e-9 * max(1.0, facts.t_end)
    out["control_on"] = Quantity("control_on", ("control_on",), facts.control_on, 0.0,
                                 max(latest, 0.0), bounded=True, unit="s")  # fmt: skip
    for controller, settings in facts.controllers.items():
        if "." in controller:  # its columns would read as sweep coordinates (dotted paths)
            continue
        for setting in scalar_settings(settings):
            column = setting_column(controller, setting)
            value = getattr(settings, setting)
            out.setdefault(column, Quantity(
                column, ("setting", controller, setting),
                None if value is None else float(value), -math.inf, math.inf, bounded=True,
            ))  # fmt: skip
    return out


def _allowed_names(quantities: dict[str, Quantity]) -> str:
    theta = [n for n, q in quantities.items() if q.target[0] == "theta"]
    x0 = [n for n, q in quantities.items() if q.target[0] == "x0"]
    settings = [n for n, q in quantities.items() if q.target[0] == "setting"]
    parts = [*theta, *x0, "disturbance_bias", "disturbance<k>_amplitude / _frequency / _phase "
             "(k = 1, 2, 3)", "alpha", "control_on"]  # fmt: skip
    if settings:
        shown_settings = ", ".join(settings[:8]) + (", ..." if len(settings) > 8 else "")
        parts.append(f"<controller>_<setting> ({shown_settings})")
    return "a quantity of this study: " + ", ".join(parts)


# -- parsing -----------------------------------------------------------------------------------

#: The keys of each law's table (beside ``distribution``).
LAW_KEYS = {
    "fixed": ("value",),
    "uniform": ("low", "high", "relative"),
    "normal": ("mean", "std", "relative"),
    "truncated-normal": ("mean", "std", "low", "high"),
    "lognormal": ("median", "sigma"),
    "choice": ("values", "weights"),
}


def _in_range(check, number: float, path: str, given, quantity: Quantity) -> bool:
    if quantity.low <= number <= quantity.high:
        return True
    check.fail(path, given, f"{_range(quantity)}")
    return False


def _range(quantity: Quantity) -> str:
    if quantity.name == "control_on":
        return (f"a time in [0, {quantity.high:.8g}] s (control_on + T + metrics.steady_window <= "
                "t_end)")  # fmt: skip
    if quantity.name == "alpha":
        return f"an order in [{quantity.low:g}, 1]"
    return f"{quantity.low:.8g} <= x <= {quantity.high:.8g}"


def _number(check, facts: CellFacts, value, path: str, quantity: Quantity, **bounds) -> float:
    """A number for ``quantity`` (a time text "4T" for control_on) within ``bounds``, or the
    bounds' ``default`` (the mistake recorded)."""
    if quantity.name == "control_on" and isinstance(value, str):
        seconds = facts.seconds(value, path)
        if check.failed(path):
            return bounds.get("default", 0.0)
        value = seconds
    return check.number(value, path, **bounds)


def parse_law(check, value: Any, path: str, quantity: Quantity, facts: CellFacts) -> Distribution:
    """One ``[uncertainty.quantities]`` entry (a number or a law table) for ``quantity``, checked
    against the quantity's range; mistakes recorded under ``path``."""
    bound = {"low": -MAX_STATE, "high": MAX_STATE}
    if not isinstance(value, dict):
        number = _number(check, facts, value, path, quantity, **bound)
        if not check.failed(path):
            _in_range(check, number, path, value, quantity)
        return _checked_setting(check, Distribution.fixed(number), path, value, quantity, facts)
    kind = value.get("distribution")
    if kind not in DISTRIBUTIONS:
        check.fail(f"{path}.distribution", kind, " or ".join(repr(k) for k in DISTRIBUTIONS))
        return Distribution.fixed(quantity.nominal or 0.0)
    spec = check.table(value, path, ("distribution", *LAW_KEYS[kind]))
    if quantity.name == "alpha" and kind not in ("fixed", "choice"):
        check.fail(f"{path}.distribution", kind, f"'fixed' or 'choice' (at most {MAX_ORDERS} "
                   "orders: each needs its own orbit search and kernel launch)")  # fmt: skip
        return Distribution.fixed(quantity.nominal)
    if quantity.bounded and kind == "normal":
        check.fail(f"{path}.distribution", kind, "a law of bounded support ('uniform', "
                   f"'truncated-normal', 'lognormal' or 'choice'): {quantity.name} must stay in "
                   f"{_range(quantity)}")  # fmt: skip
        return Distribution.fixed(quantity.nominal or 0.0)

    def need(key, **limits):
        if key not in spec:
            check.fail(f"{path}.{key}", "nothing", f"a value (required for {kind})")
            return limits.get("default", 0.0)
        return _number(check, facts, spec[key], f"{path}.{key}", quantity,
                       **{"low": -MAX_STATE, "high": MAX_STATE, **limits})  # fmt: skip

    law = Distribution.fixed(quantity.nominal or 0.0)
    if kind == "fixed":
        number = need("value")
        if not check.failed(f"{path}.value"):
            _in_range(check, number, f"{path}.value", spec.get("value"), quantity)
        law = Distribution.fixed(number)
    elif kind in ("uniform", "normal") and "relative" in spec:
        extra = [k for k in spec if k not in ("distribution", "relative")]
        if extra:
            check.fail(f"{path}.{extra[0]}", spec[extra[0]], "nothing beside relative (a relative "
                       "law is centred on the nominal value)")  # fmt: skip
        if quantity.nominal is None:
            check.fail(f"{path}.relative", spec["relative"], f"low and high: {quantity.name} has "
                       "no nominal value to be relative to")  # fmt: skip
            return law
        r = check.number(spec["relative"], f"{path}.relative", low=0.0, high=1.0)
        law = Distribution(kind, relative=r, nominal=quantity.nominal)
        if kind == "uniform":
            _support_in_range(check, law, f"{path}.relative", spec["relative"], quantity)
    elif kind == "uniform":
        low, high = need("low"), need("high")
        if not check.failed(f"{path}.low") and not check.failed(f"{path}.high"):
            if low > high:
                check.fail(f"{path}.low", spec.get("low"), f"low <= high = {high:g}")
            else:
                _in_range(check, low, f"{path}.low", spec.get("low"), quantity)
                _in_range(check, high, f"{path}.high", spec.get("high"), quantity)
        law = Distribution("uniform", low=low, high=high)
    elif kind == "normal":
        mean = need("mean")
        width = quantity.high - quantity.low
        std = need("std", low=0.0, high=min(width, MAX_STATE))
        if not check.failed(f"{path}.mean"):
            _in_range(check, mean, f"{path}.mean", spec.get("mean"), quantity)
        law = Distribution("normal", mean=mean, std=std)
    elif kind == "truncated-normal":
        mean = need("mean")
        std = need("std", low=0.0, low_open=True, default=1.0)
        low, high = need("low"), need("high", default=1.0)
        if not (check.failed(f"{path}.low") or check.failed(f"{path}.high")):
            if low >= high:
                check.fail(f"{path}.low", spec.get("low"), f"low < high = {high:g}")
            else:
                _in_range(check, low, f"{path}.low", spec.get("low"), quantity)
                _in_range(check, high, f"{path}.high", spec.get("high"), quantity)
        if low >= high:  # said above
            return law
        law = Distribution("truncated-normal", mean=mean, std=std, low=low, high=high)
        if not _mass(law):
            check.fail(f"{path}.mean", spec.get("mean"), f"a mean within 30 std of [{low:g}, "
                       f"{high:g}] (the truncated law has no mass to draw from)")  # fmt: skip
            law = Distribution("truncated-normal", mean=0.5 * (low + high), std=std, low=low,
                               high=high)  # fmt: skip
    elif kind == "lognormal":
        median = need("median", low=0.0, low_open=True, default=1.0)
        sigma = need("sigma", low=0.0, low_open=True, high=MAX_SIGMA, default=1.0)
        law = Distribution("lognormal", median=median, sigma=sigma)
        if not (check.failed(f"{path}.median") or check.failed(f"{path}.sigma")):
            _support_in_range(check, law, f"{path}.sigma", spec.get("sigma"), quantity)
    else:  # choice
        law = _choice(check, spec, path, quantity, facts) or law
    return _checked_setting(check, law, path, value, quantity, facts)


def _failed_under(check, path: str) -> bool:
    return any(e.field == path or e.field.startswith(path + ".") for e in check.errors)


def _mass(law: Distribution) -> bool:
    a, b = (law.low - law.mean) / law.std, (law.high - law.mean) / law.std
    return max(a, -b) < 30.0  # beyond 30 std the normal's mass underflows (~1e-197)


def _support_in_range(check, law: Distribution, path: str, given, quantity: Quantity) -> None:
    low, high = law.support()
    if not (quantity.low <= low and high <= quantity.high):
        check.fail(path, given, f"a law whose values stay in {_range(quantity)} (this one spans "
                   f"{low:.6g} .. {high:.6g})")  # fmt: skip


def _choice(check, spec, path, quantity: Quantity, facts: CellFacts) -> Distribution | None:
    values = spec.get("values")
    if not isinstance(values, list) or not values or len(values) > MAX_CHOICES:
        check.fail(f"{path}.values", values, f"a list of 1 to {MAX_CHOICES} numbers")
        return None
    limit = MAX_ORDERS if quantity.name == "alpha" else MAX_CHOICES
    if len(values) > limit:
        check.fail(f"{path}.values", f"{len(values)} values", f"at most {limit} orders (each "
                   "needs its own orbit search and kernel launch)")  # fmt: skip
        return None
    numbers = []
    for i, item in enumerate(values):
        number = _number(check, facts, item, f"{path}.values[{i}]", quantity, low=-MAX_STATE,
                         high=MAX_STATE)  # fmt: skip
        if check.failed(f"{path}.values[{i}]"):
            return None
        if not _in_range(check, number, f"{path}.values[{i}]", item, quantity):
            return None
        numbers.append(number)
    if len(set(numbers)) != len(numbers):
        check.fail(f"{path}.values", values, "distinct values")
        return None
    weights = spec.get("weights", [1.0] * len(numbers))
    if not isinstance(weights, list) or len(weights) != len(numbers):
        check.fail(f"{path}.weights", weights, f"a list of {len(numbers)} numbers >= 0 (one per "
                   "value)")  # fmt: skip
        return None
    chances = [check.number(w, f"{path}.weights[{i}]", low=0.0, high=MAX_STATE)
               for i, w in enumerate(weights)]  # fmt: skip
    if any(check.failed(f"{path}.weights[{i}]") for i in range(len(chances))):
        return None
    if not math.fsum(chances) > 0:
        check.fail(f"{path}.weights", weights, "weights >= 0 of a positive sum")
        return None
    return Distribution("choice", values=tuple(numbers), weights=tuple(float(w) for w in chances))


def _checked_setting(check, law: Distribution, path: str, given, quantity: Quantity,
                     facts: CellFacts) -> Distribution:  # fmt: skip
    """A controller setting's law: every value it can give must pass the controller's own check
    (its bounds), at the cell's order; the ends of its support (every value of a choice)."""
    if quantity.target[0] != "setting" or _failed_under(check, path):
        return law
    _, controller, setting = quantity.target
    settings = facts.controllers[controller]
    if law.kind == "choice":
        candidates = law.values
    else:
        low, high = law.support()
        candidates = (low,) if low == high else (low, high)
    for candidate in candidates:
        error = setting_error(settings, setting, candidate, facts.plant, facts.alpha)
        if error is not None:
            check.fail(path, given, f"values that {controller} accepts: {error.allowed} (for "
                       f"{error.field}; this law gives {candidate:.6g})")  # fmt: skip
            break
    return law


def setting_error(settings, setting: str, value: float, plant, alpha: float):
    """The controller's own objection (a FomcInputError) to ``setting = value``, or None."""
    try:
        replace(settings, **{setting: float(value)}).check(plant, alpha)
    except FomcInputError as error:
        return error
    except (TypeError, ValueError, OverflowError) as error:
        return FomcInputError(setting, value, str(error))
    return None


# -- the compact form (shorthand) ---------------------------------------------------------------

def compact_law(check, value: Any, path: str, low_bound: float, high_bound: float) -> Distribution:
    """A compact entry: a fixed number, uniform (low, high) or normal (mean, std) within
    [low_bound, high_bound] (the normal's mean; its std at most the width of the range)."""
    if not isinstance(value, dict):
        return Distribution.fixed(check.number(value, path, low=low_bound, high=high_bound))
    spec = check.table(value, path, ("distribution", "low", "high", "mean", "std"))
    kind = check.text(spec.get("distribution"), f"{path}.distribution", COMPACT_DISTRIBUTIONS)
    if kind == "uniform":
        low = check.number(spec.get("low"), f"{path}.low", low=low_bound, high=high_bound)
        high = check.number(spec.get("high"), f"{path}.high", low=low_bound, high=high_bound)
        if low > high:
            check.fail(f"{path}.low", low, f"low <= high = {high:g}")
        return Distribution("uniform", low=low, high=high)
    mean = check.number(spec.get("mean"), f"{path}.mean", low=low_bound, high=high_bound)
    std = check.number(spec.get("std"), f"{path}.std", low=0.0, high=high_bound - low_bound)
    return Distribution("normal", mean=mean, std=std)


def compact_vector(check, spec: dict, path: str, n: int) -> tuple[Distribution, ...]:
    """initial_state: uniform low/high (lists of n or numbers), normal mean/std, or value; every
    component within +-MAX_STATE."""
    kind = spec.get("distribution", "fixed" if "value" in spec else None)
    if kind == "fixed":
        values = _components(check, spec.get("value"), f"{path}.value", n)
        return tuple(Distribution.fixed(v) for v in values)
    kind = check.text(kind, f"{path}.distribution", COMPACT_DISTRIBUTIONS)
    first, second = ("low", "high") if kind == "uniform" else ("mean", "std")
    lows = _components(check, spec.get(first), f"{path}.{first}", n)
    highs = _components(check, spec.get(second), f"{path}.{second}", n)
    out = []
    for i, (low, high) in enumerate(zip(lows, highs, strict=True)):
        if kind == "uniform" and low > high:
            check.fail(f"{path}.low[{i}]", low, f"low <= high = {high:g}")
        if kind == "normal" and high < 0:
            check.fail(f"{path}.std[{i}]", high, "a number >= 0")
        if kind == "uniform":
            out.append(Distribution("uniform", low=low, high=high))
        else:
            out.append(Distribution("normal", mean=low, std=high))
    return tuple(out)


def _components(check, value: Any, path: str, n: int) -> list[float]:
    """A list of n numbers, or one number for every component, each within +-MAX_STATE."""
    bound = {"low": -MAX_STATE, "high": MAX_STATE}
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [check.number(value, path, **bound)] * n
    if not isinstance(value, list) or len(value) != n:
        check.fail(path, value, f"a list of {n} numbers (one per plant state) or one number")
        return [0.0] * n
    return [check.number(v, f"{path}[{i}]", **bound) for i, v in enumerate(value)]


# -- the whole [uncertainty] table -------------------------------------------------------------

def parse(check, data: Any, facts: CellFacts) -> Uncertainty:
    """``[uncertainty]`` of one cell -> its :class:`Uncertainty`, every mistake recorded."""
    from fomc.model.disturbance import MAX_TONES, TONE_FIELDS

    plant = facts.plant
    spec = check.table(data, "uncertainty", TABLES)
    catalogue = quantities_of(facts)
    laws: dict[str, Distribution] = {}

    # the compact form
    theta = check.table(spec.get("theta", {}), "uncertainty.theta", ("distribution", "relative"))
    theta_kind = check.text(theta.get("distribution", "none"), "uncertainty.theta.distribution",
                            ("none", *COMPACT_DISTRIBUTIONS))  # fmt: skip
    relative = check.number(theta.get("relative", 0.0), "uncertainty.theta.relative", low=0.0,
                            high=1.0)  # fmt: skip
    for j, name in enumerate(plant.theta_names):
        nominal = float(plant.theta[j])
        laws[theta_column(name)] = (
            Distribution.fixed(nominal) if theta_kind == "none"
            else Distribution(theta_kind, relative=relative, nominal=nominal)
        )  # fmt: skip
    initial = check.table(spec.get("initial_state", {"value": list(plant.initial_state)}),
                          "uncertainty.initial_state",
                          ("distribution", "low", "high", "mean", "std", "value"))  # fmt: skip
    for i, law in enumerate(compact_vector(check, initial, "uncertainty.initial_state", plant.n)):
        laws[f"x0_{i + 1}"] = law
    disturbance = check.table(spec.get("disturbance", {}), "uncertainty.disturbance",
                              ("components", "bias", *TONE_FIELDS))
    components = check.integer(disturbance.get("components", 0),
                               "uncertainty.disturbance.components", 0, MAX_TONES, 0)  # fmt: skip
    path = "uncertainty.disturbance"
    laws["disturbance_bias"] = compact_law(check, disturbance.get("bias", 0.0), f"{path}.bias",
                                           -MAX_STATE, MAX_STATE)  # fmt: skip
    tone = {}
    for name in TONE_FIELDS:
        q = catalogue[f"disturbance1_{name}"]
        tone[name] = compact_law(check, disturbance.get(name, TONE_NOMINAL[name]),
                                 f"{path}.{name}", q.low, q.high)  # fmt: skip

    # [uncertainty.quantities]: a law per quantity, by name
    given = spec.get("quantities", {})
    given = check.table(given, "uncertainty.quantities", list(given) if isinstance(given, dict)
                        else ())  # fmt: skip
    own: dict[str, Distribution] = {}
    for name, value in given.items():
        where = f"uncertainty.quantities.{name}"
        if name not in catalogue:
            check.fail(where, value, _allowed_names(catalogue))
            continue
        quantity = catalogue[name]
        if quantity.target[0] == "setting":
            swept = f"controllers.{quantity.target[1]}.{quantity.target[2]}"
            if swept in facts.coordinates:
                check.fail(where, value, f"a quantity that is not swept ([sweep] sets {swept} "
                           "per cell)")  # fmt: skip
                continue
        own[name] = parse_law(check, value, where, quantity, facts)

    # the design
    design = spec.get("design", "monte-carlo")
    file_columns: tuple[str, ...] = ()
    table = None
    if isinstance(design, designs.DesignTable):  # a table given in Python (fomc.evaluate)
        table = design
        if facts.trajectories is not None and table.rows != facts.trajectories:
            check.fail("uncertainty.design", f"{table.source} ({table.rows} rows)",
                       f"a table of study.trajectories = {facts.trajectories} rows")  # fmt: skip
    elif isinstance(design, dict):
        table = designs.parse_design_file(check, design, "uncertainty.design", facts.trajectories)
    else:
        design = check.text(design, "uncertainty.design", DESIGNS)
    if table is not None:
        design = table
        where = "uncertainty.design.file" if table.complete else "uncertainty.design"
        file_columns = _known_columns(check, table, catalogue, where)
    elif not isinstance(design, str):
        design = "monte-carlo"  # the file's mistake is said

    named_tones = [_tone(n) for n in (*own, *file_columns)
                   if n in catalogue and catalogue[n].target[0] == "disturbance"]
    tones = max([components, *named_tones])
    for k in range(1, MAX_TONES + 1):
        for name in TONE_FIELDS:
            laws[f"disturbance{k}_{name}"] = tone[name] if k <= tones else Distribution.fixed(0.0)
    declared = set(own) | set(file_columns)
    for name in ("alpha", "control_on"):
        laws[name] = Distribution.fixed(catalogue[name].nominal)
    for name, quantity in catalogue.items():
        if quantity.target[0] == "setting" and name in declared:
            laws[name] = Distribution("fixed", value=quantity.nominal)  # None: a file gives it
    laws.update(own)
    if table is not None and not table.complete:  # what the table lacks: fixed, or nominal
        for name in list(laws):
            law = laws[name]
            if law is None or law.is_fixed or name in file_columns:
                continue
            if catalogue[name].nominal is None:  # (no saturation): the controller's own value
                declared.discard(name)
            else:
                laws[name] = Distribution.fixed(catalogue[name].nominal)
    ordered = tuple((catalogue[name], laws[name]) for name in catalogue if name in laws and (
        catalogue[name].target[0] not in ("alpha", "control_on", "setting") or name in declared
    ))  # fmt: skip
    uncertainty = Uncertainty(ordered, design, tones, frozenset(declared),
                              facts.trajectories or 0)
    facts_alpha_checks(check, uncertainty, facts)
    if not isinstance(design, str):
        check_design(check, design, uncertainty, facts, "uncertainty.design")
    elif design != "monte-carlo":
        designs.check_generated(check, design, uncertainty, facts.trajectories)
    return uncertainty


def check_design(check, table: designs.DesignTable, uncertainty, facts, path: str) -> None:
    """The design's columns and values against the cell's quantities: every quantity the study
    draws from a law is a column, every value is in its quantity's range (and in its law's support
    where the study gives one), the order takes at most MAX_ORDERS values."""
    where = f"{path}.file" if table.complete else path
    missing = [q.name for q, law in uncertainty.quantities
               if not law.is_fixed and q.name not in table.columns]  # fmt: skip
    if missing and table.complete:
        check.fail(where, f"{table.source}: no column {missing[0]!r}"
                   + (f" (nor {', '.join(missing[1:4])})" if len(missing) > 1 else ""),
                   "a column for every quantity the study draws from a law (or fix it in "
                   "[uncertainty])")  # fmt: skip
    for name in table.columns:
        try:
            quantity = uncertainty.quantity(name)
        except KeyError:
            continue  # an unknown column: said by parse
        values = table.column(name)
        law = uncertainty.law(name)
        low, high = quantity.low, quantity.high
        if table.complete and not law.is_fixed and law.kind != "choice":
            support = law.support()
            low, high = max(low, support[0]), min(high, support[1])
        outside = np.flatnonzero((values < low) | (values > high))
        if table.complete and law.kind == "choice":
            outside = np.flatnonzero(~np.isin(values, np.asarray(law.values)) |
                                     (values < quantity.low) | (values > quantity.high))
        if outside.size:
            row = int(outside[0])
            allowed = f"{low:.8g} <= x <= {high:.8g}"
            if (low, high) != (quantity.low, quantity.high):
                allowed += f" (the study's law of {name}: {law.text()})"
            if table.complete and law.kind == "choice":
                allowed = f"one of the values of the study's law of {name} ({law.text()})"
            elif quantity.name == "control_on":
                allowed += " s (control_on + T + metrics.steady_window <= t_end)"
            check.fail(where, f"{table.source}: column {name!r} row {row} = {values[row]:.8g}",
                       allowed + (f"; {outside.size} such rows" if outside.size > 1 else ""))
            continue
        if name == "alpha":
            distinct = np.unique(values)
            if distinct.size > MAX_ORDERS:
                check.fail(where, f"{table.source}: column 'alpha' with {distinct.size} distinct "
                           "values", f"at most {MAX_ORDERS} orders (each needs its own orbit "
                           "search and kernel launch)")  # fmt: skip
        if quantity.target[0] == "setting":
            _, controller, setting = quantity.target
            settings = facts.controllers[controller]
            for value in (values.min(), values.max()):
                error = setting_error(settings, setting, value, facts.plant, facts.alpha)
                if error is not None:
                    check.fail(where, f"{table.source}: column {name!r} value {value:.8g}",
                               f"values that {controller} accepts: {error.allowed}")  # fmt: skip
                    break


def _known_columns(check, table, catalogue: dict, where: str) -> tuple[str, ...]:
    """The design's columns that are quantities of this study; each other one is a mistake."""
    unknown = [c for c in table.columns if c not in catalogue]
    for column in unknown[:3]:
        check.fail(where, f"{table.source}: column {column!r}", _allowed_names(catalogue))
    return tuple(c for c in table.columns if c in catalogue)


def facts_alpha_checks(check, uncertainty: Uncertainty, facts: CellFacts) -> None:
    """Every controller must accept every order the cell samples (Matignon's condition on the
    adaptive law's eta depends on the order)."""
    orders = uncertainty.orders(facts.alpha)
    if orders == (facts.alpha,):
        return
    for name, settings in facts.controllers.items():
        for order in orders:
            try:
                settings.check(facts.plant, order)
            except FomcInputError as error:
                check.fail(f"controllers.{name}", f"{error.field} = {shown_value(error.given)}",
                           f"settings valid at every sampled order (alpha = {order:g}: "
                           f"{error.allowed})")  # fmt: skip
                break


def shown_value(value) -> str:
    from fomc.errors import shown

    return shown(value, 40)
