"""Study files (TOML) -> a validated, resolved :class:`Study`, or every mistake at once.

A study file has the tables ``[study]``, ``[plant]``, ``[time]``, ``[uncertainty.*]``,
``[controllers.NAME]``, ``[metrics]``, ``[engine]`` and an optional ``[sweep]``; ``studies/``
holds examples and ``fomc validate STUDY.toml`` checks one. Every mistake becomes one
:class:`~fomc.errors.FomcInputError` naming the field as a dotted path, what was given and what is
allowed; :func:`load_study` raises them together (:class:`StudyErrors`).

Times are seconds or multiples of the UPO period written ``"4T"`` / ``"0.5T"``. Distributions:
a number (fixed), ``{distribution = "uniform", low, high}`` or ``{distribution = "normal", mean,
std}``; vectors take a list per bound, or one number for every component.

A sweep is a grid: ``[sweep]`` maps dotted paths of the study (any scalar setting) to lists of
values; each combination is a cell, validated as a study of its own.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from fomc.errors import FomcInputError

TOP_LEVEL = ("study", "plant", "time", "uncertainty", "controllers", "metrics", "engine", "sweep")
DISTRIBUTIONS = ("uniform", "normal")
MAX_TRAJECTORIES = 10_000_000


class StudyErrors(FomcInputError):
    """Several mistakes in one study file; ``errors`` lists them, ``str`` is one line each."""

    def __init__(self, errors: list[FomcInputError]) -> None:
        self.errors = errors
        first = errors[0]
        super().__init__(first.field, first.given, first.allowed)
        self.args = ("\n".join(str(e) for e in errors),)

    def __str__(self) -> str:
        return self.args[0]


@dataclass(frozen=True)
class Distribution:
    """A scalar draw: ``kind`` "fixed" (``low`` is the value), "uniform" (low, high) or
    "normal" (low = mean, high = std)."""

    kind: str
    low: float
    high: float = 0.0

    def draw(self, generator) -> float:
        if self.kind == "fixed":
            return self.low
        if self.kind == "uniform":
            return float(generator.uniform(self.low, self.high))
        return float(generator.normal(self.low, self.high))


@dataclass(frozen=True)
class Uncertainty:
    """What is sampled per trajectory. ``theta``: (kind, relative) with kind "none", "uniform"
    (theta_nom (1 + U(-r, r))) or "normal" (theta_nom (1 + N(0, r))); ``initial_state``: one
    Distribution per plant state; ``disturbance``: bias and per-component amplitude, angular
    frequency [rad/s] and phase [rad]."""

    theta_kind: str
    theta_relative: float
    initial_state: tuple[Distribution, ...]
    bias: Distribution
    components: int
    amplitude: Distribution
    frequency: Distribution
    phase: Distribution


@dataclass(frozen=True)
class Cell:
    """One sweep cell: the study with the cell's values applied, resolved."""

    index: int
    coordinates: dict[str, Any]
    system: str
    scenario: str
    alpha: float
    period: float
    constants: tuple[float, ...]
    dt: float
    delay_steps: int
    t_end: float
    control_on: float
    uncertainty: Uncertainty
    controllers: dict[str, Any]  # name -> Controller settings
    tolerance: float
    steady_steps: int
    harmonics: int
    orbit_rule: str
    reference: str = "nominal"  # the tracking error's orbit: the nominal plant's, or each one's own


@dataclass(frozen=True)
class Study:
    """A validated study: its cells and what applies to all of them."""

    name: str
    seed: int
    trajectories: int
    cells: tuple[Cell, ...]
    memory: dict[str, Any]
    chunk: int
    samples: int
    sample_every: int
    keep: tuple[int, ...]
    source: dict[str, Any] = field(repr=False)

    @property
    def series_indices(self) -> list[int]:
        """Trajectories whose decimated time series are kept: the first ``samples`` and ``keep``."""
        return sorted(set(range(self.samples)) | set(self.keep))

    @property
    def digest(self) -> str:
        """A hash of the resolved study: a resumed run must match it."""
        text = json.dumps(self.source, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class _Checker:
    """Collects mistakes; each ``need_*`` returns the value (or a harmless default) and goes on."""

    def __init__(self) -> None:
        self.errors: list[FomcInputError] = []

    def fail(self, path: str, given: Any, allowed: str) -> None:
        self.errors.append(FomcInputError(path, given, allowed))

    def table(self, data: Any, path: str, allowed_keys, required=()) -> dict:
        if not isinstance(data, dict):
            self.fail(path, data, "a table")
            return {}
        for key in data:
            if key not in allowed_keys:
                self.fail(f"{path}.{key}", data[key], f"a key among {', '.join(allowed_keys)}")
        for key in required:
            if key not in data:
                self.fail(f"{path}.{key}", "nothing", "a value (required)")
        return data

    def number(self, value: Any, path: str, low=None, high=None, low_open=False, default=0.0):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            self.fail(path, value, _range_text(low, high, low_open) or "a finite number")
            return default
        if (low is not None and (value < low or (low_open and value == low))) or (
            high is not None and value > high
        ):
            self.fail(path, value, _range_text(low, high, low_open))
            return default
        return float(value)

    def integer(self, value: Any, path: str, low: int, high: int | None = None, default=1) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, value, f"an integer >= {low}" + (f" and <= {high}" if high else ""))
            return default
        if value < low or (high is not None and value > high):
            self.fail(path, value, f"an integer >= {low}" + (f" and <= {high}" if high else ""))
            return default
        return value

    def text(self, value: Any, path: str, choices) -> str:
        if not isinstance(value, str) or value not in choices:
            self.fail(path, value, " or ".join(repr(c) for c in choices))
            return choices[0]
        return value


def _range_text(low, high, low_open) -> str:
    if low is None and high is None:
        return ""
    if high is None:
        return f"a number {'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"a number <= {high:g}"
    return f"{low:g} {'<' if low_open else '<='} x <= {high:g}"


_TIME = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*T\s*$")


def _time(check: _Checker, value: Any, path: str, period: float, low: float = 0.0) -> float:
    """Seconds, or ``"kT"`` (k periods)."""
    if isinstance(value, str):
        match = _TIME.match(value)
        if not match:
            check.fail(path, value, 'seconds (a number) or a multiple of the period, e.g. "4T"')
            return 0.0
        seconds = float(match.group(1)) * period
    else:
        seconds = check.number(value, path, low=low)
    if seconds < low:
        check.fail(path, value, f"a time >= {low:g} s")
    return seconds


def _distribution(check: _Checker, value: Any, path: str, low_bound=None) -> Distribution:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return Distribution("fixed", check.number(value, path, low=low_bound))
    spec = check.table(value, path, ("distribution", "low", "high", "mean", "std"))
    kind = check.text(spec.get("distribution"), f"{path}.distribution", DISTRIBUTIONS)
    if kind == "uniform":
        low = check.number(spec.get("low"), f"{path}.low", low=low_bound)
        high = check.number(spec.get("high"), f"{path}.high", low=low_bound)
        if low > high:
            check.fail(f"{path}.low", low, f"low <= high = {high:g}")
        return Distribution("uniform", low, high)
    mean = check.number(spec.get("mean"), f"{path}.mean")
    std = check.number(spec.get("std"), f"{path}.std", low=0.0)
    return Distribution("normal", mean, std)


def _vector_distribution(check: _Checker, spec: dict, path: str, n: int):
    """initial_state: uniform low/high (lists of n or numbers), normal mean/std, or value."""
    kind = spec.get("distribution", "fixed" if "value" in spec else None)
    if kind == "fixed":
        values = _components(check, spec.get("value"), f"{path}.value", n)
        return tuple(Distribution("fixed", v) for v in values)
    kind = check.text(kind, f"{path}.distribution", DISTRIBUTIONS)
    first, second = ("low", "high") if kind == "uniform" else ("mean", "std")
    lows = _components(check, spec.get(first), f"{path}.{first}", n)
    highs = _components(check, spec.get(second), f"{path}.{second}", n)
    out = []
    for i, (low, high) in enumerate(zip(lows, highs, strict=True)):
        if kind == "uniform" and low > high:
            check.fail(f"{path}.low[{i}]", low, f"low <= high = {high:g}")
        if kind == "normal" and high < 0:
            check.fail(f"{path}.std[{i}]", high, "a number >= 0")
        out.append(Distribution(kind, low, high))
    return tuple(out)


def _components(check: _Checker, value: Any, path: str, n: int) -> list[float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [check.number(value, path)] * n
    if not isinstance(value, list) or len(value) != n:
        check.fail(path, value, f"a list of {n} numbers (one per plant state) or one number")
        return [0.0] * n
    return [check.number(v, f"{path}[{i}]") for i, v in enumerate(value)]


def _resolve_cell(check: _Checker, data: dict, index: int, coordinates: dict) -> Cell | None:
    from fomc.closed_loop import adjusted_step
    from fomc.controllers import controller_class, controller_names
    from fomc.plants import get_plant, plant_names
    from fomc.plants.base import named_values

    plant_spec = check.table(
        data.get("plant", {}), "plant", ("system", "scenario", "alpha", "constants", "period",
                                         "harmonics", "orbit_rule"), required=("system",),
    )  # fmt: skip
    system = check.text(plant_spec.get("system"), "plant.system", plant_names())
    if check.errors and any(e.field == "plant.system" for e in check.errors):
        return None
    plant = get_plant(system)
    scenario_name = check.text(
        plant_spec.get("scenario", "paper"), "plant.scenario", sorted(plant.scenarios)
    )
    scenario = plant.scenario(scenario_name)
    alpha = check.number(
        plant_spec.get("alpha", scenario.alpha), "plant.alpha", low=0.0, high=1.0, low_open=True,
        default=scenario.alpha,
    )  # fmt: skip
    constants = scenario.constants
    if "constants" in plant_spec:
        try:
            constants = named_values(
                "plant.constants", plant.constant_names, scenario.constants,
                plant_spec["constants"],
            )  # fmt: skip
        except FomcInputError as error:
            check.errors.append(error)
    if plant.forcing_constant is not None:
        forcing = constants[plant.constant_names.index(plant.forcing_constant)]
        if forcing == 0.0:
            check.fail(f"plant.constants.{plant.forcing_constant}", forcing, "a nonzero frequency")
            constants = scenario.constants
    # the scenario's T, following the forcing when the constants move it (T stays k forcing periods)
    period = scenario.period
    if plant.forcing_period(scenario.constants) is not None:
        period *= plant.forcing_period(constants) / plant.forcing_period(scenario.constants)
    period = check.number(
        plant_spec.get("period", period), "plant.period", low=0.0, low_open=True, default=period
    )
    harmonics = check.integer(plant_spec.get("harmonics", 32), "plant.harmonics", 4, 64, 32)
    orbit_rule = plant_spec.get("orbit_rule", "shadowed")
    if not isinstance(orbit_rule, str):
        check.fail("plant.orbit_rule", orbit_rule, "shadowed, largest, smallest or index:K")

    time_spec = check.table(
        data.get("time", {}), "time", ("dt", "t_end", "control_on"), required=("t_end",)
    )
    dt_requested = check.number(
        time_spec.get("dt", plant.paper.get("dt", 0.005)), "time.dt", low=period * 1e-7,
        high=period, default=min(0.005, period),
    )  # fmt: skip
    dt, delay_steps = adjusted_step(period, dt_requested)
    t_end = _time(check, time_spec.get("t_end", 0.0), "time.t_end", period, low=dt)
    control_on = _time(
        check, time_spec.get("control_on", f"{plant.paper.get('t_on_periods', 4)}T"),
        "time.control_on", period,
    )  # fmt: skip
    if t_end <= control_on:
        check.fail("time.t_end", time_spec.get("t_end"), f"a time > control_on = {control_on:g} s")
    if t_end / dt > 2**31 - 3:
        check.fail("time.t_end", time_spec.get("t_end"), "fewer than 2^31 steps of dt")

    uncertainty = _uncertainty(check, data.get("uncertainty", {}), plant)

    controllers = {}
    specs = check.table(
        data.get("controllers", {}), "controllers", list(data.get("controllers", {}))
    )
    if not specs:
        check.fail("controllers", specs, "at least one [controllers.NAME] table")
    for name, spec in specs.items():
        path = f"controllers.{name}"
        if not isinstance(spec, dict):
            check.fail(path, spec, "a table with kind = " + " or ".join(controller_names()))
            continue
        kind = check.text(spec.get("kind"), f"{path}.kind", controller_names())
        cls = controller_class(kind)
        options = {k: v for k, v in spec.items() if k != "kind"}
        if "t_on" in options:
            check.fail(f"{path}.t_on", options["t_on"], "nothing here: set time.control_on")
            options.pop("t_on")
        if isinstance(options.get("switching"), dict):  # switching = { kind = "sat", delta = 0.01 }
            switching = options.pop("switching")
            options["switching"] = switching.get("kind")
            if "delta" in switching:
                options["delta"] = switching["delta"]
        if options.get("gains") == "auto":
            options["gains"] = None
        known = {f.name for f in fields(cls)} - {"t_on"}
        clean = {}
        for key, value in options.items():
            if key not in known:
                check.fail(f"{path}.{key}", value, f"a field among {', '.join(sorted(known))}")
                continue
            clean[key] = tuple(value) if isinstance(value, list) else value
        try:
            settings = cls(t_on=control_on, **clean)
            settings.check(plant, alpha)
        except FomcInputError as error:
            check.errors.append(
                FomcInputError(
                    f"{path}.{error.field.split('.', 1)[-1]}", error.given, error.allowed
                )
            )
            continue
        except (TypeError, ValueError) as error:
            check.fail(path, clean, f"valid settings ({error})")
            continue
        controllers[name] = settings

    metric_spec = check.table(
        data.get("metrics", {}), "metrics", ("tolerance", "steady_window", "reference")
    )
    reference = check.text(metric_spec.get("reference", "nominal"), "metrics.reference",
                           ("nominal", "own"))  # fmt: skip
    tolerance = check.number(metric_spec.get("tolerance", 0.05), "metrics.tolerance", low=0.0,
                             low_open=True, default=0.05)  # fmt: skip
    steady = _time(check, metric_spec.get("steady_window", "3T"), "metrics.steady_window", period)
    steady_steps = max(1, round(steady / dt))
    if steady > t_end - control_on - period + 1e-9:
        check.fail(
            "metrics.steady_window", metric_spec.get("steady_window", "3T"),
            f"at most t_end - control_on - T = {t_end - control_on - period:g} s",
        )  # fmt: skip
    if check.errors:
        return None
    return Cell(
        index=index, coordinates=coordinates, system=system, scenario=scenario_name, alpha=alpha,
        period=period, constants=tuple(constants), dt=dt, delay_steps=delay_steps, t_end=t_end,
        control_on=control_on, uncertainty=uncertainty, controllers=controllers,
        tolerance=tolerance, steady_steps=steady_steps, harmonics=harmonics,
        orbit_rule=orbit_rule, reference=reference,
    )  # fmt: skip


def _uncertainty(check: _Checker, data: Any, plant) -> Uncertainty:
    spec = check.table(data, "uncertainty", ("theta", "initial_state", "disturbance"))
    theta = check.table(spec.get("theta", {}), "uncertainty.theta", ("distribution", "relative"))
    theta_kind = check.text(
        theta.get("distribution", "none"), "uncertainty.theta.distribution",
        ("none", *DISTRIBUTIONS),
    )  # fmt: skip
    relative = check.number(theta.get("relative", 0.0), "uncertainty.theta.relative", low=0.0,
                            high=1.0)  # fmt: skip
    initial = spec.get("initial_state", {"value": list(plant.initial_state)})
    initial = check.table(
        initial,
        "uncertainty.initial_state",
        ("distribution", "low", "high", "mean", "std", "value"),
    )
    initial_state = _vector_distribution(check, initial, "uncertainty.initial_state", plant.n)
    disturbance = check.table(
        spec.get("disturbance", {}), "uncertainty.disturbance",
        ("components", "bias", "amplitude", "frequency", "phase"),
    )  # fmt: skip
    from fomc.disturbance import MAX_TONES

    components = check.integer(
        disturbance.get("components", 0), "uncertainty.disturbance.components", 0, MAX_TONES, 0
    )
    path = "uncertainty.disturbance"
    return Uncertainty(
        theta_kind=theta_kind,
        theta_relative=relative,
        initial_state=initial_state,
        bias=_distribution(check, disturbance.get("bias", 0.0), f"{path}.bias"),
        components=components,
        amplitude=_distribution(check, disturbance.get("amplitude", 0.0), f"{path}.amplitude", 0.0),
        frequency=_distribution(check, disturbance.get("frequency", 1.0), f"{path}.frequency", 0.0),
        phase=_distribution(check, disturbance.get("phase", 0.0), f"{path}.phase"),
    )


def _keys(table: Any) -> list:
    return list(table) if isinstance(table, dict) else []


def _get(data: dict, path: str):
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


def _set(data: dict, path: str, value: Any) -> None:
    parts = path.split(".")
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def study_from_mapping(data: Any) -> Study:
    """Validate a parsed study file; raise :class:`StudyErrors` with every mistake found."""
    check = _Checker()
    data = check.table(data, "study file", TOP_LEVEL, required=("study", "plant", "controllers"))
    head = check.table(
        data.get("study", {}), "study", ("name", "seed", "trajectories", "description")
    )  # fmt: skip
    name = head.get("name", "study")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        check.fail("study.name", name, "letters, digits, '_', '-' and '.' (it names the folder)")
    seed = check.integer(head.get("seed", 0), "study.seed", 0, 2**63 - 1, 0)
    trajectories = check.integer(
        head.get("trajectories", 100), "study.trajectories", 1, MAX_TRAJECTORIES, 1
    )
    engine = check.table(
        data.get("engine", {}), "engine", ("memory", "chunk", "samples", "sample_every", "keep")
    )
    memory = engine.get("memory", {"kind": "compressed", "tolerance": 1e-10})
    try:
        from fomc.engine.memory import memory_strategy

        memory_strategy(memory)
    except FomcInputError as error:
        check.errors.append(FomcInputError(f"engine.{error.field}", error.given, error.allowed))
    except TypeError:
        check.fail("engine.memory", memory, '"full" or { kind = "compressed", tolerance = 1e-10 }')
    chunk = check.integer(engine.get("chunk", 1024), "engine.chunk", 1, 1_000_000, 1024)
    samples = check.integer(engine.get("samples", 3), "engine.samples", 0, 100, 3)
    sample_every = check.integer(
        engine.get("sample_every", 10), "engine.sample_every", 1, 10_000, 10
    )
    keep = engine.get("keep", [])
    if not isinstance(keep, list):
        check.fail("engine.keep", keep, "a list of trajectory indices")
        keep = []
    keep = tuple(
        check.integer(index, f"engine.keep[{i}]", 0, trajectories - 1, 0)
        for i, index in enumerate(keep)
    )

    sweep = check.table(data.get("sweep", {}), "sweep", _keys(data.get("sweep", {})))
    axes = []
    for path, values in sweep.items():
        try:
            current = _get(data, path)
        except KeyError:
            current = None
            if not _settable(data, path):
                check.fail(f"sweep.{path}", values, "a dotted path to a setting of this study")
                continue
        if isinstance(current, (dict, list)):
            check.fail(f"sweep.{path}", values, "a path to a scalar setting, not a table or list")
            continue
        if not isinstance(values, list) or not values:
            check.fail(f"sweep.{path}", values, "a non-empty list of values")
            continue
        axes.append((path, values))

    cells = []
    for index, combination in enumerate(itertools.product(*(values for _, values in axes))):
        cell_data = copy.deepcopy({k: v for k, v in data.items() if k != "sweep"})
        coordinates = {}
        for (path, _), value in zip(axes, combination, strict=True):
            _set(cell_data, path, value)
            coordinates[path] = value
        cell_check = _Checker()
        cell = _resolve_cell(cell_check, cell_data, index, coordinates)
        for error in cell_check.errors:
            where = f" (sweep cell {coordinates})" if coordinates else ""
            check.errors.append(FomcInputError(error.field, error.given, error.allowed + where))
        if cell is not None:
            cells.append(cell)
    if check.errors:
        raise StudyErrors(_unique(check.errors))
    return Study(
        name=name, seed=seed, trajectories=trajectories, cells=tuple(cells), memory=memory,
        chunk=chunk, samples=min(samples, trajectories), sample_every=sample_every, keep=keep,
        source=data,
    )  # fmt: skip


def _settable(data: dict, path: str) -> bool:
    """A missing leaf under an existing table (e.g. plant.alpha left to its default)."""
    parent, _, _ = path.rpartition(".")
    try:
        return isinstance(_get(data, parent), dict) if parent else False
    except KeyError:
        return False


def _unique(errors: list[FomcInputError]) -> list[FomcInputError]:
    seen, out = set(), []
    for error in errors:
        if str(error) not in seen:
            seen.add(str(error))
            out.append(error)
    return out


def load_study(path: str | Path) -> Study:
    """Read and validate a study file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise FomcInputError(
            "study file", str(path), f"a readable file ({error.strerror})"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise FomcInputError("study file", str(path), f"valid TOML ({error})") from None
    return study_from_mapping(data)
