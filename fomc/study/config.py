"""Study files (TOML) -> a validated, resolved :class:`Study`, or every mistake at once.

A study file has the tables ``[study]``, ``[plant]``, ``[time]``, ``[uncertainty.*]``,
``[controllers.NAME]``, ``[metrics]``, ``[engine]`` and an optional ``[sweep]``; ``studies/``
holds examples and ``fomc validate STUDY.toml`` checks one. Every mistake becomes one
:class:`~fomc.errors.FomcInputError` naming the field as a dotted path, what was given and what is
allowed; :func:`load_study` raises them together (:class:`StudyErrors`), one line each (at most
:data:`MAX_ERRORS`; a mistake made in many sweep cells is one line with the count of cells).

Times are seconds or multiples of the UPO period written ``"4T"`` / ``"0.5T"``. What is sampled
per trajectory, ``[uncertainty]`` (every quantity by name with its own law, the compact shorthand
of earlier studies, the design), is parsed by :mod:`fomc.study.uncertainty` through the same
checker.

A sweep is a grid: ``[sweep]`` maps dotted paths of the study (any scalar setting outside
``[study]`` and ``[engine]``, which apply to every cell) to lists of distinct scalar values; each
combination is a cell (at most :data:`MAX_CELLS`), validated as a study of its own.

Validated means runnable: every value is bounded by a physically argued range (below), so that
no validated study overflows, or asks for more than the engine can hold, at run time. What only
the run can know (whether orbit K of ``plant.orbit_rule = "index:K"`` exists) is said by the run
in the same terms (:func:`fomc.orbits.search.find_orbits`).

Validation starts no Taichi runtime (it imports the plant and controller modules, which import
Taichi, but compiles and runs nothing).
"""

from __future__ import annotations

import copy
import decimal
import functools
import hashlib
import itertools
import json
import math
import re
import stat
import sys
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from fomc.errors import FomcInputError, shown
from fomc.grid import step_count
from fomc.study import schema
from fomc.study import uncertainty as _laws
from fomc.study.uncertainty import (  # noqa: F401  (also read as config.NAME)
    DESIGNS,
    DISTRIBUTIONS,
    Distribution,
    Uncertainty,
)
from fomc.validate import (  # noqa: F401  (the shared bounds, also read as config.NAME)
    FORCING_RANGE,
    MAX_CHUNK_BYTES,
    MAX_FORCING_PERIODS,
    MAX_FULL_MEMORY_STEPS,
    MAX_SECONDS,
    MAX_SERIES_ROWS,
    MAX_STATE,
    MAX_STEPS,
    MAX_STEPS_PER_PERIOD,
    MAX_TRAJECTORIES,
    MIN_ALPHA,
    check_steps,
)

#: The layout version of :meth:`Study.resolved` (for manifests): raise it when a key changes.
RESOLVED_FORMAT = 2
TOP_LEVEL = schema.keys("")
#: Tables that apply to the whole study: a sweep cannot vary them per cell.
STUDY_WIDE = schema.STUDY_WIDE
#: The most cells a sweep may have: each cell is validated (and later searched for orbits) on
#: its own; 1000 cells validate in well under a second.
MAX_CELLS = 1000
#: The most lines one :class:`StudyErrors` prints; the rest are counted in a last line.
MAX_ERRORS = 40
#: A study file is a few kB; this bounds the parse time (tomllib: ~0.15 s for 256 kB, measured).
MAX_FILE_BYTES = 256 * 1024
#: Tables and lists nest at most this deep (a study file needs 4: uncertainty.disturbance.bias.low).
MAX_DEPTH = 8
#: Values (table entries and list items, all levels) a study may hold.
MAX_VALUES = 20_000
#: Longest study name (it names the results folder) and description.
MAX_NAME = schema.MAX_NAME
MAX_DESCRIPTION = schema.MAX_DESCRIPTION
MAX_CONTROLLERS = schema.MAX_CONTROLLERS
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
_SCALAR = (str, int, float, bool)


class StudyErrors(FomcInputError):
    """Several mistakes in one study file; ``errors`` lists them, ``str`` is one line each."""

    def __init__(self, errors: list[FomcInputError]) -> None:
        if len(errors) > MAX_ERRORS:
            rest = len(errors) - (MAX_ERRORS - 1)
            errors = [
                *errors[: MAX_ERRORS - 1],
                FomcInputError("study file", f"{rest} more mistakes", "fix the ones above first"),
            ]
        self.errors = errors
        first = errors[0]
        super().__init__(first.field, first.given, first.allowed)
        self.args = ("\n".join(str(e) for e in errors),)

    def __str__(self) -> str:
        return self.args[0]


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
    controllers: dict[str, Any]  # name -> Controller settings, every default filled in
    tolerance: float
    steady_steps: int
    harmonics: int
    orbit_rule: str
    reference: str = "nominal"  # the tracking error's orbit: the nominal plant's, or each one's own

    def resolved(self) -> dict[str, Any]:
        """Every setting of the cell as it runs, defaults filled in, as JSON-able data (times
        in seconds; see :meth:`Study.resolved`)."""
        from fomc.model.plants import get_plant

        plant = get_plant(self.system)
        return {
            "index": self.index,
            "coordinates": dict(self.coordinates),
            "plant": {
                "system": self.system,
                "scenario": self.scenario,
                "alpha": self.alpha,
                "period": self.period,
                "constants": dict(zip(plant.constant_names, self.constants, strict=True)),
                "theta_nominal": dict(zip(plant.theta_names, plant.theta, strict=True)),
                "harmonics": self.harmonics,
                "orbit_rule": self.orbit_rule,
            },
            "time": {
                "dt": self.dt,
                "delay_steps": self.delay_steps,
                "t_end": self.t_end,
                "steps": step_count(self.t_end, self.dt),
                "control_on": self.control_on,
            },
            "uncertainty": self.uncertainty.resolved(),
            "controllers": {
                name: _controller_settings(settings, plant)
                for name, settings in self.controllers.items()
            },
            "metrics": {
                "tolerance": self.tolerance,
                "steady_window": self.steady_steps * self.dt,
                "steady_steps": self.steady_steps,
                "reference": self.reference,
            },
        }


def _controller_settings(settings, plant) -> dict[str, Any]:
    """A controller's settings as it runs, no null among them: ``u_max`` "inf" where u is not
    saturated (the JSON spelling of +infinity: |u| <= inf); the linear controller's gains
    "auto" where the gain rule sets them from the target orbit (the manifest's cells record the
    gains used)."""
    out = {"kind": settings.name, **settings.resolved_settings(plant)}
    if "u_max" in out and out["u_max"] is None:
        out["u_max"] = "inf"
    return out


@dataclass(frozen=True)
class Study:
    """A validated study: its cells and what applies to all of them.

    Build one from a study file (:func:`load_study`) or from the same tables as Python data
    (:meth:`from_dict`); :meth:`with_values` gives a changed copy. ``sweep`` lists the axes of
    the sweep, each the dotted paths that vary together (one path, or a ``[[sweep.zip]]``
    table's)."""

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
    description: str = ""
    sweep: tuple[tuple[str, ...], ...] = ()

    @classmethod
    def from_dict(cls, data: Any) -> Study:
        """The study of ``data``, the tables of a study file as Python data (``{"study": {"name":
        ...}, "plant": {...}, ...}``), validated: every mistake raised together
        (:class:`StudyErrors`), each naming its dotted field. The same as
        :func:`study_from_mapping`."""
        return study_from_mapping(data)

    def with_values(self, values: dict[str, Any]) -> Study:
        """A copy of this study with settings changed by dotted path, validated again:
        ``study.with_values({"study.trajectories": 50, "time.t_end": "10T"})`` (a table given
        as a path replaces it whole: ``{"sweep": {...}}``; None removes a setting)."""
        if not isinstance(values, dict):
            raise FomcInputError("values", values, 'a dict of dotted paths to values, e.g. '
                                 '{"study.trajectories": 50}')  # fmt: skip
        data = copy.deepcopy(self.source)
        for path, value in values.items():
            parts = path.split(".") if isinstance(path, str) else []
            if not parts or not all(parts):
                raise FomcInputError(str(path), value, "a dotted path of the study file, e.g. "
                                     '"study.trajectories"')  # fmt: skip
            node = data
            for i, part in enumerate(parts[:-1]):
                child = node.get(part)
                if child is None:
                    child = node[part] = {}
                if not isinstance(child, dict):
                    raise FomcInputError(path, value, f"a path through tables: "
                                         f"{'.'.join(parts[: i + 1])} is not a table")  # fmt: skip
                node = child
            if value is None:
                node.pop(parts[-1], None)
            else:
                node[parts[-1]] = copy.deepcopy(value)
        return study_from_mapping(data)

    def __repr__(self) -> str:
        cell = self.cells[0]
        axes = "; ".join(" & ".join(paths) + f" in {len(set(positions))} values" for paths,
                         positions in self.sweep_positions().items())  # fmt: skip
        return (
            f"<Study {self.name!r}: {self.trajectories} trajectories x {len(self.cells)} cell(s)"
            f"{f' ({axes})' if axes else ''} x {len(cell.controllers)} controller(s) "
            f"({', '.join(cell.controllers)}); {cell.system}, alpha = {cell.alpha:g}, "
            f"T = {cell.period:.6g} s, t_end = {cell.t_end:.6g} s; seed {self.seed}>"
        )

    def sweep_positions(self) -> dict[tuple[str, ...], list[tuple]]:
        """Each sweep axis (its paths) -> its values in every cell, in cell order."""
        return {paths: [tuple(cell.coordinates[p] for p in paths) for cell in self.cells]
                for paths in self.sweep}  # fmt: skip

    @property
    def series_indices(self) -> list[int]:
        """Trajectories whose decimated time series are kept: the first ``samples`` and ``keep``."""
        return sorted(set(range(self.samples)) | set(self.keep))

    def resolved(self) -> dict[str, Any]:
        """Every resolved setting, as JSON-able data (``json.dumps`` takes it as is):

        ``{"name", "seed", "trajectories", "description", "engine": {"memory": {"kind", and
        "tolerance" for compressed}, "chunk", "samples", "sample_every", "keep": [...]},
        "cells": [Cell.resolved(), ...]}``, a cell being ``{"index", "coordinates": {path:
        value}, "plant": {"system", "scenario", "alpha", "period" [s], "constants": {name:
        value}, "theta_nominal": {name: value}, "harmonics", "orbit_rule"}, "time": {"dt" [s],
        "delay_steps", "t_end" [s], "steps", "control_on" [s]}, "uncertainty": {...},
        "controllers": {name: {"kind", every setting with its default filled in}}, "metrics":
        {"tolerance", "steady_window" [s], "steady_steps", "reference"}}``.
        """
        return {
            "name": self.name,
            "seed": self.seed,
            "trajectories": self.trajectories,
            "description": self.description,
            "engine": {
                "memory": _resolved_memory(self.memory),
                "chunk": self.chunk,
                "samples": self.samples,
                "sample_every": self.sample_every,
                "keep": list(self.keep),
            },
            "cells": [cell.resolved() for cell in self.cells],
        }

    def code_digests(self) -> dict[str, dict[str, str]]:
        """Hashes of the source of the plant and controller modules the study runs
        (:mod:`fomc.provenance`): ``{"plants": {system: hash}, "controllers": {kind: hash}}``,
        read once (the first call) so that a file edited during a run does not change them."""
        return copy.deepcopy(self._code)

    @functools.cached_property
    def _code(self) -> dict[str, dict[str, str]]:
        from fomc.model.controllers import controller_class
        from fomc.model.plants import get_plant
        from fomc.provenance import controller_code_digest, plant_code_digest

        systems = {cell.system for cell in self.cells}
        kinds = {c.name for cell in self.cells for c in cell.controllers.values()}
        return {
            "plants": {s: plant_code_digest(get_plant(s)) for s in sorted(systems)},
            "controllers": {k: controller_code_digest(controller_class(k)) for k in sorted(kinds)},
        }

    @functools.cached_property
    def digest(self) -> str:
        """A hash of what the results depend on: the resolved study (:meth:`resolved`, without
        the free-text description), the fomc version and the code of the plants and controllers
        it runs (:meth:`code_digests`). Equivalent files (``"19T"`` or the same time in seconds,
        a default written out or left out) have the same digest; a new fomc version, an edited
        plant or controller gives a new one (a resumed run must match it). Computed once, on first
        use."""
        import fomc

        resolved = self.resolved()
        resolved.pop("description")
        text = json.dumps(
            {"study": resolved, "fomc": fomc.__version__, "code": self.code_digests()},
            sort_keys=True,
            allow_nan=False,
        )
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _resolved_memory(memory: Any) -> dict[str, Any]:
    from fomc.engine.memory import memory_strategy

    strategy = memory_strategy(memory)
    out: dict[str, Any] = {"kind": strategy.name}
    if hasattr(strategy, "tolerance"):
        out["tolerance"] = strategy.tolerance
    return out


class _Checker:
    """Collects mistakes; each ``need_*`` returns the value (or a harmless default) and goes on."""

    def __init__(self) -> None:
        self.errors: list[FomcInputError] = []

    def fail(self, path: str, given: Any, allowed: str) -> None:
        self.errors.append(FomcInputError(path, given, allowed))

    def failed(self, path: str) -> bool:
        return any(e.field == path for e in self.errors)

    def table(self, data: Any, path: str, allowed_keys, required=()) -> dict:
        """``data`` if it is a table (else {}), its unknown and missing keys recorded; ``path``
        "" is the file's top level (its keys are tables: ``[study]``)."""
        if not isinstance(data, dict):
            self.fail(path or "study file", data, "a table")
            return {}
        for key in data:
            if key not in allowed_keys:
                where = f"{path}.{key}" if path else str(key)
                self.fail(where, data[key], f"a key among {', '.join(allowed_keys)}")
        for key in required:
            if key not in data:
                where = f"{path}.{key}" if path else str(key)
                self.fail(where, "nothing", f"a [{key}] table (required)" if not path else
                          "a value (required)")  # fmt: skip
        return data

    def number(self, value: Any, path: str, low=None, high=None, low_open=False, default=0.0):
        """``value`` as a finite float in the range; integers of any size and NaN included."""
        number = _finite(value)
        allowed = _range_text(low, high, low_open) or "a finite number"
        if number is None:
            self.fail(path, value, allowed)
            return default
        if (low is not None and (number < low or (low_open and number == low))) or (
            high is not None and number > high
        ):
            self.fail(path, value, allowed)
            return default
        return number

    def integer(self, value: Any, path: str, low: int, high: int | None = None, default=1) -> int:
        allowed = f"an integer >= {low}" + (f" and <= {high}" if high is not None else "")
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(path, value, allowed)
            return default
        if value < low or (high is not None and value > high):
            self.fail(path, value, allowed)
            return default
        return value

    def text(self, value: Any, path: str, choices) -> str:
        if not isinstance(value, str) or value not in choices:
            self.fail(path, value, " or ".join(repr(c) for c in choices))
            return choices[0]
        return value


def _finite(value: Any) -> float | None:
    """``value`` as a finite float (-0.0 as 0.0), or None: not a number (booleans are not), NaN,
    infinite, or an integer beyond the float range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    if not math.isfinite(number) or 0.0 < abs(number) < sys.float_info.min:
        # a subnormal number (5e-324) reads as 0 once Taichi has set the CPU's flush-to-zero
        # mode: a tolerance of 5e-324 validated, then was refused as 0.0 by fomc run
        return None
    # + 0.0 turns -0.0 into 0.0: NumPy refuses uniform(0.0, -0.0), and the digest is of values
    return number + 0.0


_MIN_NORMAL = decimal.Decimal(sys.float_info.min)  # exactly the smallest normal double


class _SubnormalText:
    """The text of a TOML float below the smallest normal double in magnitude (and not 0)."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:  # an error line shows it as the number it was written as
        return self.text


def _parse_float(text: str) -> float | _SubnormalText:
    """tomllib's float parser, made the same in every process: once Taichi has started, the CPU
    flushes subnormal results to zero, so ``float("5e-324")`` is 0.0 in ``fomc run`` and 5e-324
    in ``fomc validate`` (which starts no Taichi). A number that small is kept as its text (the
    decision is in decimal arithmetic, which no CPU mode changes) and refused by _shape_errors."""
    value = decimal.Decimal(text)
    if value.is_finite() and value != 0 and abs(value) < _MIN_NORMAL:
        return _SubnormalText(text)
    return float(text)


def _subnormal(value: Any) -> bool:
    """Whether ``value`` is a float (or int) of magnitude below the smallest normal double, or
    the text of one (:func:`_parse_float`)."""
    if isinstance(value, _SubnormalText):
        return True
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return 0.0 < abs(float(value)) < sys.float_info.min
    except OverflowError:
        return False


def _range_text(low, high, low_open) -> str:
    if low is None and high is None:
        return ""
    if high is None or (high >= MAX_STATE and low > -MAX_STATE):  # high: against overflow only
        beyond = f" (at most {high:.8g})" if high is not None else ""
        return f"a number {'>' if low_open else '>='} {low:.8g}{beyond}"
    if low is None:
        return f"a number <= {high:.8g}"
    return f"{low:.8g} {'<' if low_open else '<='} x <= {high:.8g}"


_TIME = re.compile(r"\s*([0-9]{0,20}\.?[0-9]{1,20}(?:[eE][-+]?[0-9]{1,4})?)\s*T\s*")



def _time(check: _Checker, value: Any, path: str, period: float, low: float = 0.0) -> float:
    """Seconds, or ``"kT"`` (k periods), finite and in [low, MAX_SECONDS]."""
    if isinstance(value, str):
        match = _TIME.fullmatch(value)
        if not match:
            check.fail(path, value, 'seconds (a number) or a multiple of the period, e.g. "4T"')
            return low
        seconds = float(match.group(1)) * period
    else:
        number = _finite(value)
        if number is None:
            check.fail(path, value, 'seconds (a finite number) or a multiple of the period "kT"')
            return low
        seconds = number
    if not (math.isfinite(seconds) and low <= seconds <= MAX_SECONDS):
        check.fail(path, value, f"a time in [{low:g}, {MAX_SECONDS:g}] s")
        return low
    return seconds


def _field(check: _Checker, table: dict, path: str) -> Any:
    """The value of the schema's field ``path`` (:mod:`fomc.study.schema`) in ``table``, its
    default where the file leaves it out, checked against the field's fixed range or choices."""
    spec = schema.field(path)
    value = table.get(spec.key, spec.default)
    if spec.kind == "integer":
        return check.integer(value, path, spec.low, spec.high, spec.default)
    if spec.kind == "number":
        return check.number(value, path, low=spec.low, high=spec.high, low_open=spec.low_open,
                            default=spec.default)  # fmt: skip
    return check.text(value, path, spec.choices)


def _resolve_cell(check: _Checker, data: dict, index: int, coordinates: dict) -> Cell | None:
    """One cell's values, resolved by the pieces of :func:`fomc.model.setup.resolve_setup` (the
    scenario's period, the default step and switch-on, the adjusted step, the step counts, the
    controllers' defaults), every mistake collected under its dotted path."""
    from fomc.grid import adjusted_step
    from fomc.model import setup as loop_setup
    from fomc.model.plants import get_plant, plant_names
    from fomc.model.plants.base import named_values
    from fomc.validate import parse_orbit_rule

    if "plant" not in data:  # said once, for the whole file
        return None
    plant_spec = check.table(data.get("plant", {}), "plant", schema.keys("plant"),
                             required=("system",))
    system = check.text(plant_spec.get("system"), "plant.system", plant_names())
    if check.failed("plant.system") or check.failed("plant"):
        return None
    plant = get_plant(system)
    scenario_name = check.text(
        plant_spec.get("scenario", loop_setup.DEFAULT_SCENARIO), "plant.scenario",
        sorted(plant.scenarios),
    )  # fmt: skip
    scenario = plant.scenario(scenario_name)
    alpha = check.number(
        plant_spec.get("alpha", scenario.alpha), "plant.alpha", low=0.0, high=1.0, low_open=True,
        default=scenario.alpha,
    )  # fmt: skip
    if alpha < MIN_ALPHA:
        check.fail(
            "plant.alpha", plant_spec.get("alpha"),
            f"0 < x <= 1 and at least {MIN_ALPHA:g} (below it the Caputo derivative is nearly "
            "x - x(0): no dynamics to control)",
        )  # fmt: skip
        alpha = scenario.alpha
    constants = scenario.constants
    if "constants" in plant_spec:
        try:
            constants = named_values(
                "plant.constants", plant.constant_names, scenario.constants,
                plant_spec["constants"],
            )  # fmt: skip
        except FomcInputError as error:
            check.errors.append(error)
    for name, value in zip(plant.constant_names, constants, strict=True):
        if abs(value) > MAX_STATE:
            check.fail(f"plant.constants.{name}", value, f"a number of magnitude <= {MAX_STATE:g}")
            constants = scenario.constants
    if plant.forcing_constant is not None:
        forcing = constants[plant.constant_names.index(plant.forcing_constant)]
        low, high = FORCING_RANGE
        if not low <= forcing <= high:
            check.fail(
                f"plant.constants.{plant.forcing_constant}", forcing,
                f"a forcing angular frequency in [{low:g}, {high:g}] rad/s",
            )  # fmt: skip
            constants = scenario.constants
    # the scenario's T, following the forcing when the constants move it (T stays k forcing periods)
    period = loop_setup.scenario_period(plant, scenario, constants)
    forcing_period = plant.forcing_period(constants)
    period = check.number(
        plant_spec.get("period", period), "plant.period", low=0.0, low_open=True, high=MAX_SECONDS,
        default=period,
    )  # fmt: skip
    if forcing_period is not None and not check.failed("plant.period"):
        multiple = period / forcing_period
        k = round(multiple)
        if not (1 <= k <= MAX_FORCING_PERIODS and abs(multiple - k) <= 1e-3 * k):
            check.fail(
                "plant.period", plant_spec.get("period", period),
                f"k forcing periods 2 pi / {plant.forcing_constant} = {forcing_period:.6g} s "
                f"with k = 1 .. {MAX_FORCING_PERIODS} (a forced system's periodic orbits)",
            )  # fmt: skip
    harmonics = _field(check, plant_spec, "plant.harmonics")
    orbit_rule = plant_spec.get("orbit_rule", loop_setup.DEFAULT_ORBIT_RULE)
    try:
        parse_orbit_rule(orbit_rule, "plant.orbit_rule")
    except FomcInputError as error:
        check.errors.append(error)

    time_spec = check.table(data.get("time", {}), "time", schema.keys("time"),
                            required=("t_end",))
    dt_requested = check.number(
        time_spec.get("dt", loop_setup.default_dt(plant)), "time.dt",
        low=period / MAX_STEPS_PER_PERIOD, high=period,
        default=min(loop_setup.default_dt(plant), period),
    )  # fmt: skip
    dt, delay_steps = adjusted_step(period, dt_requested)
    t_end = dt
    if "t_end" in time_spec:
        t_end = _time(check, time_spec["t_end"], "time.t_end", period, low=dt)
    if not check.failed("time.t_end"):
        try:  # full memory's tighter bound: _size_errors, which knows the engine's memory
            check_steps("time.t_end", time_spec.get("t_end"), step_count(t_end, dt), dt,
                        full_memory=False)  # fmt: skip
        except FomcInputError as error:
            check.errors.append(error)
    control_on_given = time_spec.get("control_on", loop_setup.default_control_on(plant))
    control_on = _time(check, control_on_given, "time.control_on", period)
    times_fit = not (check.failed("time.t_end") or check.failed("time.control_on"))
    if times_fit and t_end <= control_on:
        check.fail(
            "time.t_end", time_spec.get("t_end"),
            f"a time > control_on (time.control_on = {shown(control_on_given)} = {control_on:g} s)",
        )  # fmt: skip
        times_fit = False

    controllers = {}
    specs = check.table(
        data.get("controllers", {}), "controllers", list(_keys(data.get("controllers", {})))
    )
    if not specs and not check.failed("controllers"):
        check.fail("controllers", specs, "at least one [controllers.NAME] table")
    if len(specs) > MAX_CONTROLLERS:
        check.fail("controllers", f"{len(specs)} controllers", f"at most {MAX_CONTROLLERS}")
        specs = {}
    for name, spec in specs.items():
        path = f"controllers.{name}"
        if not (isinstance(name, str) and len(name) <= schema.MAX_CONTROLLER_NAME
                and _NAME.fullmatch(name)):
            check.fail(path, name, "a name of letters, digits, '_', '-', '.' (at most "
                       f"{schema.MAX_CONTROLLER_NAME})")
            continue
        settings = _controller(check, spec, path, plant, alpha, control_on)
        if settings is not None:  # every default filled in (the plant's paper values)
            controllers[name] = loop_setup.filled_controller(settings, plant, period)

    metric_spec = check.table(data.get("metrics", {}), "metrics", schema.keys("metrics"))
    reference = _field(check, metric_spec, "metrics.reference")
    tolerance = _field(check, metric_spec, "metrics.tolerance")
    steady_given = metric_spec.get("steady_window", schema.field("metrics.steady_window").default)
    steady = _time(check, steady_given, "metrics.steady_window", period, low=dt)
    steady_steps = max(1, round(steady / dt))
    if times_fit and not check.failed("metrics.steady_window"):
        _check_window(check, t_end, control_on, period, steady, steady_given, control_on_given)
    trajectories = data.get("study", {}).get("trajectories", 100) if isinstance(
        data.get("study"), dict) else None  # fmt: skip
    facts = _laws.CellFacts(
        plant=plant, dt=dt, alpha=alpha, period=period, t_end=t_end, control_on=control_on,
        steady=steady_steps * dt, controllers=controllers, coordinates=coordinates,
        trajectories=trajectories if isinstance(trajectories, int) and not isinstance(
            trajectories, bool) and trajectories >= 1 else None,
        seconds=lambda value, path: _time(check, value, path, period),
    )  # fmt: skip
    uncertainty = _uncertainty(check, data.get("uncertainty", {}), facts)
    if check.errors:
        return None
    return Cell(
        index=index, coordinates=coordinates, system=system, scenario=scenario_name, alpha=alpha,
        period=period, constants=tuple(constants), dt=dt, delay_steps=delay_steps, t_end=t_end,
        control_on=control_on, uncertainty=uncertainty, controllers=controllers,
        tolerance=tolerance, steady_steps=steady_steps, harmonics=harmonics,
        orbit_rule=orbit_rule, reference=reference,
    )  # fmt: skip


def _check_window(check, t_end, control_on, period, steady, steady_given, control_on_given):
    """The steady window must fit after the switch-on and one period: control_on + T + window
    <= t_end. The field named is the one whose change fixes it: the window when it does not fit
    even with the controller on from t = 0, else the switch-on (and the window's limit with
    it)."""
    slack = 1e-9 * max(1.0, t_end)
    room = t_end - control_on - period  # the longest window after switch-on and one period
    if steady <= room + slack:
        return
    if steady + period > t_end + slack:
        check.fail(
            "metrics.steady_window", steady_given,
            f"at most t_end - time.control_on - T = {max(room, 0.0):g} s",
        )  # fmt: skip
        return
    also = f", or metrics.steady_window <= {room:g} s" if room > 0 else ""
    check.fail(
        "time.control_on", control_on_given,
        f"at most t_end - T - metrics.steady_window = {t_end - period - steady:g} s (the steady "
        f"window {shown(steady_given)} must fit after switch-on and one period){also}",
    )  # fmt: skip


def _controller(check: _Checker, spec: Any, path: str, plant, alpha: float, control_on: float):
    """One ``[controllers.NAME]`` table -> its validated settings, or None (mistakes recorded)."""
    from fomc.model.controllers import controller_class, controller_names

    if not isinstance(spec, dict):
        check.fail(path, spec, "a table with kind = " + " or ".join(controller_names()))
        return None
    kind = check.text(spec.get("kind"), f"{path}.kind", controller_names())
    cls = controller_class(kind)
    options = {k: v for k, v in spec.items() if k != "kind"}
    if "t_on" in options:
        check.fail(f"{path}.t_on", options["t_on"], "nothing here: set time.control_on")
        options.pop("t_on")
    # where a setting was written: switching = { kind = "sat", delta = 0.01 } holds two
    written = {"switching": "switching", "delta": "delta"}
    if isinstance(options.get("switching"), dict):
        written = {"switching": "switching.kind", "delta": "switching.delta"}
        switching = check.table(options.pop("switching"), f"{path}.switching", ("kind", "delta"))
        options["switching"] = switching.get("kind")
        if "delta" in switching:
            options["delta"] = switching["delta"]
    if isinstance(options.get("gains"), str) and options["gains"] == "auto":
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
        key = error.field.split(".", 1)[-1]
        check.errors.append(
            FomcInputError(f"{path}.{written.get(key, key)}", error.given, error.allowed)
        )
        return None
    except (TypeError, ValueError, OverflowError) as error:  # a check that missed a type: say so
        check.fail(path, kind, f"valid settings ({shown(str(error))})")
        return None
    return settings


def _uncertainty(check: _Checker, data: Any, facts: _laws.CellFacts) -> Uncertainty:
    """``[uncertainty]`` of a cell: :func:`fomc.study.uncertainty.parse` (its laws, the compact
    shorthand, the design)."""
    return _laws.parse(check, data, facts)


def _keys(table: Any) -> list:
    return list(table) if isinstance(table, dict) else []


def _get(data: dict, path: str):
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(path)
        node = node[part]
    return node


def _with_values(data: dict, values: dict[str, Any]) -> dict:
    """``data`` with the dotted ``path = value`` pairs set, copying only the tables on each path
    (the rest is shared: validation never changes what it reads)."""
    out = dict(data)
    for path, value in values.items():
        parts = path.split(".")
        node = out
        for part in parts[:-1]:
            node[part] = dict(node[part])
            node = node[part]
        node[parts[-1]] = value
    return out


def _shape_errors(data: Any) -> list[FomcInputError]:
    """Nesting deeper than MAX_DEPTH, more than MAX_VALUES values or a subnormal number, found
    without recursion (a recursive walk, a deep copy or a repr of 10^4 nested tables would
    exhaust Python's stack)."""
    errors = []
    count = 0
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if isinstance(value, dict):
            items = [(f"{path}.{key}" if path else str(key), item) for key, item in value.items()]
        elif isinstance(value, list):
            items = [(f"{path}[{i}]", item) for i, item in enumerate(value)]
        else:
            if _subnormal(value):
                allowed = f"0 or a number of magnitude >= {sys.float_info.min:.8g} (a subnormal "
                errors.append(FomcInputError(path or "study file", value, allowed + "number "
                                             "reads as 0 in the engine)"))  # fmt: skip
            continue
        if depth >= MAX_DEPTH:
            errors.append(
                FomcInputError(
                    path or "study file",
                    f"a {type(value).__name__} {depth} levels deep",
                    f"tables and lists nested at most {MAX_DEPTH} levels deep",
                )  # fmt: skip
            )
            continue
        count += len(items)
        if count > MAX_VALUES:
            return [
                FomcInputError(
                    "study file",
                    f"more than {MAX_VALUES} values",
                    f"at most {MAX_VALUES} values (a study holds a few dozen)",
                )  # fmt: skip
            ]
        stack.extend((item, item_path, depth + 1) for item_path, item in items)
        if len(errors) >= MAX_ERRORS:
            break
    return errors


def study_from_mapping(data: Any) -> Study:
    """Validate a parsed study file; raise :class:`StudyErrors` with every mistake found."""
    shape = _shape_errors(data)
    if shape:  # nothing below may walk such a value
        raise StudyErrors(shape)
    check = _Checker()
    data = check.table(data, "", TOP_LEVEL, required=("study", "plant", "controllers"))
    head = check.table(data.get("study", {}), "study", schema.keys("study"))
    name = head.get("name", schema.field("study.name").default)
    if not (isinstance(name, str) and len(name) <= MAX_NAME and _NAME.fullmatch(name)):
        check.fail(
            "study.name", name,
            f"letters, digits, '_', '-' and '.', not starting with '.' or '-', at most "
            f"{MAX_NAME} characters (it names the folder)",
        )  # fmt: skip
    description = head.get("description", schema.field("study.description").default)
    if not (isinstance(description, str) and len(description) <= MAX_DESCRIPTION):
        check.fail("study.description", description, f"text of at most {MAX_DESCRIPTION} chars")
        description = ""
    seed = _field(check, head, "study.seed")
    trajectories = _field(check, head, "study.trajectories")
    engine = check.table(data.get("engine", {}), "engine", schema.keys("engine"))
    memory = engine.get("memory", dict(schema.DEFAULT_MEMORY))
    try:
        from fomc.engine.memory import memory_strategy

        memory_strategy(memory)
    except FomcInputError as error:
        check.errors.append(FomcInputError(f"engine.{error.field}", error.given, error.allowed))
    except (TypeError, ValueError):
        check.fail("engine.memory", memory, '"full" or { kind = "compressed", tolerance = 1e-10 }')
    chunk = _field(check, engine, "engine.chunk")
    samples = _field(check, engine, "engine.samples")
    sample_every = _field(check, engine, "engine.sample_every")
    keep = engine.get("keep", [])
    if not isinstance(keep, list) or len(keep) > schema.MAX_KEEP:
        check.fail("engine.keep", keep, f"a list of at most {schema.MAX_KEEP} trajectory indices")
        keep = []
    last = None if check.failed("study.trajectories") else trajectories - 1  # no second mistake
    keep = tuple(
        check.integer(index, f"engine.keep[{i}]", 0, last, 0) for i, index in enumerate(keep)
    )

    axes = _sweep_axes(check, data)
    cells, cell_errors = [], []
    shared = {k: v for k, v in data.items() if k != "sweep"}
    combinations = _sweep_cells(axes)
    if check.failed("sweep"):  # too many cells to look at: the sweep's own mistake is enough
        combinations = iter(())
    for index, coordinates in enumerate(combinations):
        cell_check = _Checker()
        cell = _resolve_cell(cell_check, _with_values(shared, coordinates), index, coordinates)
        cell_errors.append((coordinates, _unique(cell_check.errors)))
        if cell is not None:
            cells.append(cell)
    errors = _unique(check.errors) + _merge_cell_errors(cell_errors)
    if not errors:
        errors = _duplicate_cells(cells, axes)
    if not errors:
        series = len(set(range(min(samples, trajectories))) | set(keep))
        errors = _size_errors(cells, trajectories, chunk, memory, series, sample_every)
    if not errors and "analysis" in data:
        from fomc.study.sensitivity_settings import check_analysis

        errors = check_analysis(data["analysis"], cells)
    if errors:
        raise StudyErrors(errors)
    return Study(
        name=name, seed=seed, trajectories=trajectories, cells=tuple(cells), memory=memory,
        chunk=chunk, samples=min(samples, trajectories), sample_every=sample_every, keep=keep,
        source=data, description=description, sweep=tuple(axis.paths for axis in axes),
    )  # fmt: skip


#: Rows (trajectory x controller, all cells) a study's table may have: ~200 bytes each, so 20 GB.
MAX_ROWS = 100_000_000
#: Chunk files a study may have (each is a file, a line of the manifest and a kernel launch per
#: controller): 1000 cells of 1 trajectory (1000 chunks) ran in 47 s, but 5e7 rows in chunks of
#: 1 would be 5e7 files and a manifest of 1.5 GB before the first result.
MAX_CHUNKS = 100_000


def _size_errors(
    cells, trajectories: int, chunk: int, memory, series: int, sample_every: int
) -> list[FomcInputError]:
    """Sizes the run could not hold: the table's rows, the time series' rows (``series``
    trajectories per cell, every ``sample_every`` steps) and a chunk's full memory."""
    from fomc.model.controllers import controller_class
    from fomc.model.plants import get_plant

    errors = []
    rows = trajectories * sum(len(cell.controllers) for cell in cells)
    if rows > MAX_ROWS:
        errors.append(
            FomcInputError(
                "study.trajectories",
                trajectories,
                f"at most {MAX_ROWS:.0e} table rows in all (trajectories x controllers x cells "
                f"= {rows:.3g})",
            )  # fmt: skip
        )
    chunks = len(cells) * -(-trajectories // chunk)
    if chunks > MAX_CHUNKS:
        errors.append(
            FomcInputError(
                "engine.chunk", chunk, f"at least {-(-trajectories * len(cells) // MAX_CHUNKS)} "
                f"trajectories per chunk: at most {MAX_CHUNKS} chunk files in all (cells x "
                f"ceil(trajectories / chunk) = {chunks})",
            )  # fmt: skip
        )
    series_rows = sum(
        series * len(cell.controllers) * (step_count(cell.t_end, cell.dt) // sample_every + 1)
        for cell in cells
    )
    if series_rows > MAX_SERIES_ROWS:
        errors.append(
            FomcInputError(
                "engine.sample_every",
                sample_every,
                f"a step that keeps at most {MAX_SERIES_ROWS:.0e} time-series rows (time points x "
                f"{series} series trajectories x controllers x cells = {series_rows:.3g}); or "
                "fewer engine.samples / engine.keep",
            )  # fmt: skip
        )
    kind = memory.get("kind") if isinstance(memory, dict) else memory
    if kind == "full":
        worst = 0
        for cell in cells:
            try:
                check_steps("time.t_end", cell.t_end, step_count(cell.t_end, cell.dt), cell.dt,
                            full_memory=True)  # fmt: skip
            except FomcInputError as error:
                errors.append(error)  # said once, for the first cell it concerns
                break
            plant = get_plant(cell.system)
            states = plant.n + max(
                len(controller_class(c.name).state_names(plant)) for c in cell.controllers.values()
            )
            worst = max(worst, 8 * states * (step_count(cell.t_end, cell.dt) + 1))
        batch = min(chunk, trajectories)
        if worst * batch > MAX_CHUNK_BYTES:
            errors.append(
                FomcInputError(
                    "engine.chunk",
                    chunk,
                    f"a chunk whose full memory fits in {MAX_CHUNK_BYTES // 2**30} GiB: at most "
                    f"{max(1, MAX_CHUNK_BYTES // worst)} trajectories at {worst / 2**20:.4g} MiB "
                    "each (or engine.memory = compressed)",
                )  # fmt: skip
            )
    return errors


#: The key of ``[sweep]`` that holds zipped axes (``[[sweep.zip]]``): no setting is named "zip".
ZIP = "zip"


@dataclass(frozen=True)
class SweepAxis:
    """One axis of the sweep's grid: a swept setting (``paths`` of one) or settings that vary
    together (a ``[[sweep.zip]]`` table: several paths, one value of each per position).
    ``values[i]`` holds position i's value of every path; ``field`` names the axis in errors."""

    paths: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]
    field: str
    zipped: bool = False

    def label(self, path: str) -> str:
        """The field of one of its paths: ``sweep.plant.alpha``, ``sweep.zip[0].plant.alpha``."""
        return f"{self.field}.{path}" if self.zipped else self.field


def _sweep_axes(check: _Checker, data: dict) -> list[SweepAxis]:
    """The ``[sweep]`` table as axes of the grid, checked: each key a dotted path to a per-cell
    scalar setting with a list of values (a grid axis), and ``zip``, one table (or a list of
    tables, ``[[sweep.zip]]``) of such paths whose lists have one length and vary together (one
    axis); no setting swept twice, distinct cells, at most MAX_CELLS cells in all (a zip counts
    once: its length)."""
    sweep = check.table(data.get("sweep", {}), "sweep", _keys(data.get("sweep", {})))
    axes: list[SweepAxis] = []
    swept: dict[str, str] = {}  # path -> the field that sweeps it
    for key, values in sweep.items():
        if key == ZIP:
            if isinstance(values, list) and not values:
                check.fail(f"sweep.{ZIP}", values, "a table of settings that vary together, or "
                           "a list of them ([[sweep.zip]] tables)")  # fmt: skip
            zips = values if isinstance(values, list) else [values]
            for k, table in enumerate(zips):
                where = f"sweep.{ZIP}[{k}]" if isinstance(values, list) else f"sweep.{ZIP}"
                axis = _zip_axis(check, data, table, where, swept)
                if axis is not None:
                    axes.append(axis)
            continue
        where = f"sweep.{key}"
        checked = _sweep_values(check, data, key, values, where, swept)
        if checked is not None:
            axes.append(SweepAxis((key,), tuple((v,) for v in checked), where))
    cells = math.prod(len(axis.values) for axis in axes)
    if cells > MAX_CELLS:
        sizes = " x ".join(str(len(axis.values)) for axis in axes)
        check.fail("sweep", f"{cells} cells ({sizes})", f"at most {MAX_CELLS} sweep cells")
    return axes


def _zip_axis(check: _Checker, data: dict, table: Any, where: str, swept: dict):
    """One ``[[sweep.zip]]`` table: paths to lists of one length, the positions distinct."""
    if not isinstance(table, dict) or not table:
        check.fail(where, table, "a table of dotted paths to lists of values that vary together, "
                   'e.g. { "plant.alpha" = [0.9, 1.0], "time.dt" = [0.01, 0.005] }')  # fmt: skip
        return None
    paths, columns = [], []
    for path, values in table.items():
        checked = _sweep_values(check, data, path, values, f"{where}.{path}", swept,
                                distinct=False)  # fmt: skip
        if checked is not None:
            paths.append(path)
            columns.append(checked)
    if len(paths) < len(table):
        return None
    lengths = {len(column) for column in columns}
    if len(lengths) > 1:
        check.fail(
            where, ", ".join(f"{path}: {len(column)} values" for path, column in
                             zip(paths, columns, strict=True)),
            "lists of one length: the settings of a zip vary together, one cell per position "
            "(for every combination, sweep them as separate [sweep] keys)",
        )  # fmt: skip
        return None
    positions = list(zip(*columns, strict=True))
    seen: dict[tuple, int] = {}
    for i, position in enumerate(positions):
        key = tuple(_value_key(v) for v in position)
        if key in seen:
            check.fail(
                where, dict(zip(paths, position, strict=True)),
                f"distinct positions: position {i} has the values of position {seen[key]} "
                "(one cell)",
            )  # fmt: skip
            return None
        seen[key] = i
    return SweepAxis(tuple(paths), tuple(positions), where, zipped=True)


def _value_key(value: Any) -> tuple:
    """What makes two sweep values the same cell: 1 and 1.0 are, True and 1 and "1" are not."""
    return (type(value) is bool, type(value) is str, value)


def _sweep_values(check: _Checker, data: dict, path: Any, values: Any, where: str, swept: dict,
                  distinct: bool = True) -> list | None:  # fmt: skip
    """The values of one swept path (checked: a per-cell scalar setting, a non-empty list of
    scalars, distinct unless ``distinct`` is False, swept once), or None (mistake recorded)."""
    if not isinstance(path, str):
        check.fail(where, values, "a dotted path to a setting of this study")
        return None
    top = path.split(".", 1)[0]
    if top in STUDY_WIDE:
        check.fail(
            where, values, f"a per-cell setting: [{top}] applies to every cell "
            "(study.*, engine.* and sweep cannot vary per cell)",
        )  # fmt: skip
        return None
    try:
        current = _get(data, path)
    except KeyError:
        current = None
        if top not in TOP_LEVEL or not _settable(data, path):
            check.fail(where, values, "a dotted path to a setting of this study")
            return None
    if isinstance(current, (dict, list)):
        check.fail(where, values, "a path to a scalar setting, not a table or list")
        return None
    if path in swept:
        check.fail(where, values, f"a setting swept once (it is swept by {swept[path]} already)")
        return None
    if not isinstance(values, list) or not values:
        check.fail(where, values, "a non-empty list of values")
        return None
    if len(values) > MAX_CELLS:
        check.fail(where, f"{len(values)} values", f"at most {MAX_CELLS} sweep cells in all")
        return None
    bad = [i for i, v in enumerate(values) if not isinstance(v, _SCALAR)]
    if bad:
        check.fail(
            f"{where}[{bad[0]}]", values[bad[0]],
            "a number, string or boolean (one value of a scalar setting per cell)"
            + (f"; {len(bad)} such values" if len(bad) > 1 else ""),
        )  # fmt: skip
        return None
    if distinct:
        seen: dict[tuple, int] = {}
        for i, v in enumerate(values):
            key = _value_key(v)
            if key in seen:
                check.fail(f"{where}[{i}]", v, f"distinct values (the same as [{seen[key]}]: one "
                           "cell)")  # fmt: skip
                return None
            seen[key] = i
    swept[path] = where
    return values


def _sweep_cells(axes: list[SweepAxis]):
    """Every cell's coordinates ({path: value}, in the order of the axes and their paths): the
    grid of the axes, the last varying fastest."""
    for combination in itertools.product(*(axis.values for axis in axes)):
        yield {
            path: value
            for axis, position in zip(axes, combination, strict=True)
            for path, value in zip(axis.paths, position, strict=True)
        }


def _duplicate_cells(cells: list[Cell], axes: list[SweepAxis]) -> list[FomcInputError]:
    """Two cells that resolve to the same settings (a swept value that changes nothing: two
    steps adjusted to one T / round(T / dt), "4T" and the same time in seconds) are one run
    done twice: said once, naming the swept setting."""
    seen: dict[str, Cell] = {}
    for cell in cells:
        resolved = cell.resolved()
        resolved.pop("index")
        resolved.pop("coordinates")
        key = json.dumps(resolved, sort_keys=True, default=repr)
        first = seen.setdefault(key, cell)
        if first is cell:
            continue
        differ = [p for p in cell.coordinates if first.coordinates[p] != cell.coordinates[p]
                  or type(first.coordinates[p]) is not type(cell.coordinates[p])]  # fmt: skip
        path = differ[0] if differ else next(iter(cell.coordinates), "sweep")
        axis = next((a for a in axes if path in a.paths), None)
        field = axis.label(path) if axis is not None else "sweep"
        return [FomcInputError(
            field, [first.coordinates.get(path), cell.coordinates.get(path)],
            f"values that make different cells: cells {first.index} and {cell.index} resolve to "
            "the same settings, one run done twice (e.g. two steps adjusted to the same "
            'T / round(T / dt), or "4T" and the same time in seconds)',
        )]  # fmt: skip
    return []


def _merge_cell_errors(cell_errors: list[tuple[dict, list[FomcInputError]]]):
    """One error per field across the sweep cells: the first cell's, with the number of cells
    that have it (no suffix for a mistake every cell makes: it is the study's, not the sweep's)."""
    total = len(cell_errors)
    first: dict[str, tuple[FomcInputError, dict]] = {}
    counts: dict[str, int] = {}
    for coordinates, errors in cell_errors:
        for error in errors:
            if error.field not in first:
                first[error.field] = (error, coordinates)
            counts[error.field] = counts.get(error.field, 0) + 1
    out = []
    for path, (error, coordinates) in first.items():
        count = counts[path]
        if count == total or not coordinates:
            out.append(error)
            continue
        cell = ", ".join(f"{k} = {shown(v, 30)}" for k, v in coordinates.items())
        where = (
            f"sweep cell {cell}" if count == 1 else f"{count} of {total} sweep cells, e.g. {cell}"
        )
        out.append(FomcInputError(error.field, error.given, f"{error.allowed} (in {where})"))
    return out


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
    """Read and validate a study file (UTF-8 TOML of at most MAX_FILE_BYTES); every problem,
    the file's own included, is a :class:`FomcInputError` naming it."""
    path = Path(path)
    where = str(path)
    try:
        info = path.stat()
    except (OSError, ValueError) as error:  # ValueError: a NUL in the name
        reason = getattr(error, "strerror", None) or str(error)
        raise FomcInputError("study file", where, f"a readable file ({reason})") from None
    if stat.S_ISDIR(info.st_mode):
        raise FomcInputError("study file", where, "a file (this is a folder)")
    if not stat.S_ISREG(info.st_mode):
        raise FomcInputError("study file", where, "a regular file (not a pipe or a device)")
    if info.st_size > MAX_FILE_BYTES:
        raise FomcInputError(
            "study file",
            where,
            f"at most {MAX_FILE_BYTES // 1024} kB (it has {info.st_size} bytes)",
        )
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise FomcInputError(
            "study file", where, f"a readable file ({error.strerror or error})"
        ) from None
    if len(raw) > MAX_FILE_BYTES:
        raise FomcInputError("study file", where, f"at most {MAX_FILE_BYTES // 1024} kB")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise FomcInputError(
            "study file", where, f"UTF-8 text (byte {error.start} is not: is this a study file?)"
        ) from None
    text = text.removeprefix("\ufeff")  # a byte-order mark some editors write: not TOML's
    try:
        data = tomllib.loads(text, parse_float=_parse_float)
    except tomllib.TOMLDecodeError as error:
        raise FomcInputError(
            "study file", where, f"valid TOML ({shown(str(error), 160)})"
        ) from None
    except RecursionError:
        raise FomcInputError(
            "study file", where, f"TOML whose tables and lists nest at most {MAX_DEPTH} levels deep"
        ) from None
    except (ValueError, OverflowError, MemoryError) as error:  # e.g. an integer of 5000 digits
        raise FomcInputError(
            "study file", where, f"valid TOML ({shown(str(error), 160)})"
        ) from None
    from fomc.study.designs import absolute_paths

    return study_from_mapping(absolute_paths(data, path.absolute().parent))  # a design: beside it
