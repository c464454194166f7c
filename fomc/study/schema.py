"""The study file's fields, declared once: what ``fomc schema`` prints, what the README's study-file
reference shows (:func:`markdown`), what ``fomc new`` writes (:func:`starter`), and the keys,
defaults and fixed ranges that the validator (:mod:`fomc.study.config`) reads.

A :class:`Field` is one dotted path of a study file with its kind, default, unit, allowed range (in
words, and as numbers where the range is fixed) and a line of help. Defaults that depend on the
plant (the step, the order, the period, the switch-on) are functions of the plant, the same
functions the validator calls (:mod:`fomc.model.setup`). A controller's settings are its
dataclass fields (:func:`fomc.model.controllers.base.setting`): a plugin's controller is
described here without an edit of fomc. Uncertain quantities are named per plant and controller
(:func:`fomc.study.uncertainty.quantities_of`), their laws by :data:`LAW_KEYS
<fomc.study.uncertainty.LAW_KEYS>`.

Ranges that depend on other fields (dt within [T / 100000, T], t_end after control_on, the window
after switch-on) are stated in words; ``tests/test_schema.py`` checks each stated range, fixed
or not, against what the validator accepts and refuses.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable
from dataclasses import MISSING, dataclass, fields
from typing import Any

from fomc.io.json_output import plain
from fomc.model import setup as loop_setup
from fomc.model.disturbance import MAX_TONES
from fomc.study import sensitivity_settings as sensitivity
from fomc.study import uncertainty as laws
from fomc.validate import (
    FORCING_RANGE,
    MAX_FORCING_PERIODS,
    MAX_SECONDS,
    MAX_STATE,
    MAX_STEPS,
    MAX_STEPS_PER_PERIOD,
    MAX_TRAJECTORIES,
    MIN_ALPHA,
    RULES,
)

#: A default that the file must give itself.
REQUIRED = "required"
#: Characters of ``study.name`` (it names the output folder) and ``study.description``.
MAX_NAME = 100
MAX_DESCRIPTION = 10_000
#: Controllers of one study, and characters of a controller's name.
MAX_CONTROLLERS = 16
MAX_CONTROLLER_NAME = 64
#: The orbit series' harmonics a study may ask for: the kernel's orbit block holds 64
#: (:data:`fomc.model.orbit_series.MAX_HARMONICS`); the orbit search alone accepts more.
HARMONICS = (4, 64)
#: Bounds of ``[engine]``: a chunk of a million trajectories (~1 GB of compressed memory state),
#: 100 sample trajectories per cell, decimation up to every 10,000th step, 1000 kept indices.
MAX_CHUNK = 1_000_000
MAX_SAMPLES = 100
MAX_SAMPLE_EVERY = 10_000
MAX_KEEP = 1000
#: The compressed memory's default (what ``engine.memory`` is when not given).
DEFAULT_MEMORY = {"kind": "compressed", "tolerance": 1e-10}


@dataclass(frozen=True)
class Field:
    """One field of a study file.

    ``path``: dotted (``"time.dt"``; ``NAME`` stands for a name the user chooses);
    ``kind``: ``number``, ``integer``, ``text``, ``time`` (seconds, or ``"kT"``: k periods of the
    UPO), ``boolean``, ``list``, ``table`` or ``law`` (a number or a law table); ``default``: a
    value, :data:`REQUIRED`, or a function of the plant and its scenario; ``low`` / ``high`` /
    ``choices``: the fixed range the validator applies (None where the range depends on other
    fields, then only ``allowed`` says it); ``sweepable``: may be a ``[sweep]`` axis."""

    path: str
    kind: str
    default: Any
    doc: str
    allowed: str = ""
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple | Callable[[], tuple] | None = None
    sweepable: bool = True

    @property
    def table(self) -> str:
        return self.path.rsplit(".", 1)[0]

    @property
    def key(self) -> str:
        return self.path.rsplit(".", 1)[1]

    def default_for(self, plant=None, scenario: str | None = None) -> Any:
        """The default on ``plant`` in its ``scenario`` (None: the default one); a default that
        depends on the plant is None without one."""
        if callable(self.default):
            if plant is None:
                return None
            return self.default(plant, plant.scenario(scenario or loop_setup.DEFAULT_SCENARIO))
        return self.default

    def allowed_text(self) -> str:
        if self.allowed:
            return self.allowed
        if self.choices is not None:
            choices = self.choices() if callable(self.choices) else self.choices
            return " or ".join(repr(c) for c in choices)
        if self.kind == "integer":
            return f"an integer in [{self.low}, {self.high}]"
        return ""


def _plant_names() -> tuple:
    from fomc.model.plants import plant_names

    return tuple(plant_names())


def _controller_names() -> tuple:
    from fomc.model.controllers import controller_names

    return tuple(controller_names())


def _scenario(plant):
    return plant.scenario(loop_setup.DEFAULT_SCENARIO)


#: The top-level tables, in the order a study file lists them, with what each holds.
TABLES = {
    "study": "what the study is: its name, seed and number of scenarios",
    "plant": "the system, its scenario and order, the target orbit's search",
    "time": "the step, the horizon and the controllers' switch-on",
    "uncertainty": "what each scenario samples, and the design that samples it",
    "controllers": "one [controllers.NAME] table per controller compared on the same scenarios",
    "metrics": "what converged means",
    "engine": "the fractional memory and how the work is cut into chunks",
    "sweep": "grid axes (and [[sweep.zip]] axes that vary together) over per-cell settings",
    "analysis": "analyses of the study: [analysis.sensitivity] is fomc sensitivity's (not part "
                "of the digest)",
}
#: Tables whose settings apply to every cell: not sweepable.
STUDY_WIDE = ("study", "engine", "sweep", "analysis")

_TIME = "seconds, or a multiple of the UPO period written \"4T\""

FIELDS: tuple[Field, ...] = (
    Field("study.name", "text", "study", "names the study and its default output folder "
          "runs/NAME", f"letters, digits, '_', '-', '.', not starting with '.' or '-', at most "
          f"{MAX_NAME} characters", sweepable=False),
    Field("study.seed", "integer", 0, "the study's seed: scenario i of cell k draws from (seed, "
          "k, i) alone", low=0, high=2**63 - 1, sweepable=False),
    Field("study.trajectories", "integer", 100, "scenarios per sweep cell; every controller runs "
          "on the same ones", low=1, high=MAX_TRAJECTORIES, sweepable=False),
    Field("study.description", "text", "", "free text, shown in the report",
          f"text of at most {MAX_DESCRIPTION} characters", sweepable=False),
    Field("plant.system", "text", REQUIRED, "the plant, by its registered name (built-in or a "
          "plugin's fomc.plants entry point)", choices=_plant_names),
    Field("plant.scenario", "text", loop_setup.DEFAULT_SCENARIO, "a named setting of the "
          "plant's order, period and constants (the paper's printed values, ...)",
          "a scenario of the plant (fomc schema --plant NAME lists them)"),
    Field("plant.alpha", "number", lambda plant, scenario: scenario.alpha, "the commensurate "
          "order of the plant and of the controllers' fractional operators",
          f"a number in [{MIN_ALPHA:g}, 1]", low=MIN_ALPHA, high=1.0),
    Field("plant.constants", "table", lambda plant, scenario: dict(zip(
        plant.constant_names, scenario.constants, strict=True)),
        "the known constants by name, e.g. { omega = 1.2 } (the others keep the scenario's); the "
        "period follows a changed forcing frequency",
        f"numbers of magnitude <= {MAX_STATE:g}; a forcing frequency in [{FORCING_RANGE[0]:g}, "
        f"{FORCING_RANGE[1]:g}] rad/s"),
    Field("plant.period", "number", lambda plant, scenario: scenario.period, "the UPO period T "
          "that the delayed controllers know", f"k forcing periods, k = 1 .. "
          f"{MAX_FORCING_PERIODS} (forced plants); at most {MAX_SECONDS:g} s", unit="s"),
    Field("plant.harmonics", "integer", loop_setup.DEFAULT_HARMONICS, "harmonics of the "
          "target orbit's Fourier series (harmonic balance)", low=HARMONICS[0],
          high=HARMONICS[1]),
    Field("plant.orbit_rule", "text", loop_setup.DEFAULT_ORBIT_RULE, "which UPO of the search "
          "is the target", " or ".join(repr(r) for r in RULES) + " (K: the search's list index)"),
    Field("time.dt", "number", lambda plant, scenario: loop_setup.default_dt(plant),
          "the requested step, adjusted to T / round(T / dt) (the step used is recorded)",
          f"T / {MAX_STEPS_PER_PERIOD} <= dt <= T", unit="s"),
    Field("time.t_end", "time", REQUIRED, "the horizon", f"{_TIME}; > time.control_on; at most "
          f"{MAX_STEPS:.0e} steps (1e6 with full memory)", unit="s"),
    Field("time.control_on", "time", lambda plant, scenario: (
          loop_setup.default_control_on(plant)), "when every controller "
          "switches on (before it: the open loop)", f"{_TIME}; >= 0 and control_on + T + "
          "metrics.steady_window <= t_end", unit="s"),
    Field("controllers.NAME.kind", "text", REQUIRED, "the controller, by its registered name "
          "(built-in or a plugin's fomc.controllers entry point); its settings follow",
          choices=_controller_names),
    Field("uncertainty.design", "text", "monte-carlo", "how the laws are sampled: independent "
          "draws, a Latin hypercube, a scrambled Sobol' sequence, or a design file",
          " or ".join(repr(d) for d in laws.DESIGNS) + ' or { file = "design.parquet" } (or '
          ".csv; columns: quantities, rows: scenarios)"),
    Field("uncertainty.quantities.QUANTITY", "law", "nominal", "a law per uncertain quantity, "
          "by its column name (theta1, x0_1, disturbance1_amplitude, alpha, control_on, "
          "linear_bandwidth, ...: fomc schema --plant NAME lists them)",
          "a number (fixed) or { distribution = ..., ... } (the laws below)"),
    Field("uncertainty.theta.distribution", "text", "none", "compact form: the same relative "
          "law on every plant parameter", choices=("none", *laws.COMPACT_DISTRIBUTIONS)),
    Field("uncertainty.theta.relative", "number", 0.0, "compact form: theta_nom (1 + U(-r, r)) "
          "or theta_nom (1 + N(0, r))", "a number in [0, 1]", low=0.0, high=1.0),
    Field("uncertainty.initial_state.distribution", "text", "fixed", "compact form: one law "
          "for every state component (fixed: the plant's x(0))",
          "'fixed' or " + " or ".join(repr(d) for d in laws.COMPACT_DISTRIBUTIONS)),
    Field("uncertainty.initial_state.low", "list", REQUIRED, "uniform: the lower bounds (a "
          "number for every component, or a list of n)", f"|x| <= {MAX_STATE:g}"),
    Field("uncertainty.initial_state.high", "list", REQUIRED, "uniform: the upper bounds",
          f"|x| <= {MAX_STATE:g}, >= low"),
    Field("uncertainty.initial_state.mean", "list", REQUIRED, "normal: the means",
          f"|x| <= {MAX_STATE:g}"),
    Field("uncertainty.initial_state.std", "list", REQUIRED, "normal: the standard deviations",
          ">= 0"),
    Field("uncertainty.initial_state.value", "list",
          lambda plant, scenario: list(plant.initial_state), "fixed: x(0)",
          f"|x| <= {MAX_STATE:g}"),
    Field("uncertainty.disturbance.components", "integer", 0, "compact form: the tones of "
          "d(t) = bias + sum_k A_k sin(w_k t + phi_k) in use", low=0, high=MAX_TONES),
    Field("uncertainty.disturbance.bias", "law", 0.0, "compact form: the bias of d(t)",
          f"|d| <= {MAX_STATE:g}"),
    Field("uncertainty.disturbance.amplitude", "law", laws.TONE_NOMINAL["amplitude"],
          "compact form: every tone's amplitude A_k", f"0 <= A <= {MAX_STATE:g}"),
    Field("uncertainty.disturbance.frequency", "law", laws.TONE_NOMINAL["frequency"],
          "compact form: every tone's angular frequency w_k", "0 <= w <= pi / dt (Nyquist)",
          unit="rad/s"),
    Field("uncertainty.disturbance.phase", "law", laws.TONE_NOMINAL["phase"],
          "compact form: every tone's phase phi_k", "-2 pi <= phi <= 2 pi", unit="rad"),
    Field("metrics.tolerance", "number", loop_setup.DEFAULT_TOLERANCE, "converged: the "
          "tracking error to the UPO stays below it for good, over the steady window at least",
          f"a number in (0, {MAX_STATE:g}]", low=0.0, high=MAX_STATE, low_open=True),
    Field("metrics.steady_window", "time", f"{loop_setup.DEFAULT_STEADY_PERIODS}T", "the window "
          "at the end of the horizon whose errors are the steady-state ones",
          f"{_TIME}; >= dt and control_on + T + steady_window <= t_end", unit="s"),
    Field("metrics.reference", "text", "nominal", "the orbit errors are measured to: the nominal "
          "plant's UPO (what the linear controller is given) or each sampled plant's own",
          choices=("nominal", "own")),
    Field("engine.memory", "table", DEFAULT_MEMORY, "the Caputo memory: full (every past step) "
          "or compressed (exact last steps + a sum of exponentials, to a relative tolerance)",
          '"full" or { kind = "compressed", tolerance = t } with 1e-14 <= t <= 1e-4',
          sweepable=False),
    Field("engine.chunk", "integer", 1024, "trajectories per kernel launch and chunk file "
          "(results do not depend on it)", low=1, high=MAX_CHUNK, sweepable=False),
    Field("engine.samples", "integer", 3, "trajectories per cell whose time series are kept "
          "(samples.parquet, for figures)", low=0, high=MAX_SAMPLES, sweepable=False),
    Field("engine.sample_every", "integer", 10, "keep every k-th step of the kept time series",
          low=1, high=MAX_SAMPLE_EVERY, sweepable=False),
    Field("engine.keep", "list", [], "more trajectory indices whose time series are kept",
          f"at most {MAX_KEEP} indices in [0, study.trajectories - 1]", sweepable=False),
    Field("sweep.PATH", "list", REQUIRED, "a grid axis: the values of the dotted setting PATH "
          "(each combination of axes is a cell, validated as a study of its own)",
          "distinct scalars; any per-cell scalar setting (not study.*, engine.*); at most 1000 "
          "cells", sweepable=False),
    Field("sweep.zip", "table", REQUIRED, "[[sweep.zip]]: one axis whose settings vary together "
          "(lists of one length)", "tables of PATH = [values]", sweepable=False),
    # [analysis.sensitivity]: fomc sensitivity (fomc.study.sensitivity_settings checks it)
    Field("analysis.sensitivity.n", "integer", sensitivity.SensitivitySettings.n, "the Sobol' "
          "base sample: n (d + 2) scenarios per controller for d quantities",
          f"a power of 2 in [{sensitivity.MIN_N}, {sensitivity.MAX_N}]", low=sensitivity.MIN_N,
          high=sensitivity.MAX_N, sweepable=False),
    Field("analysis.sensitivity.metrics", "list", list(sensitivity.METRICS_DEFAULT), "the "
          "metrics analysed, by their names in trajectories.parquet",
          f"names among {', '.join(sensitivity.METRICS)}", sweepable=False),
    Field("analysis.sensitivity.quantities", "list", None, "the quantities analysed (default: "
          "every one drawn from a law; the others keep their nominal values)",
          "names of quantities the study draws from a law", sweepable=False),
    Field("analysis.sensitivity.controllers", "list", None, "the controllers analysed (default: "
          "all)", "names of [controllers.NAME] tables", sweepable=False),
    Field("analysis.sensitivity.morris", "integer", sensitivity.SensitivitySettings.morris,
          "Morris trajectories, d + 1 scenarios each (0: no screening)", low=0,
          high=sensitivity.MAX_MORRIS, sweepable=False),
    Field("analysis.sensitivity.levels", "integer", sensitivity.SensitivitySettings.levels,
          "Morris grid levels", f"an even integer in [2, {sensitivity.MAX_LEVELS}]", low=2,
          high=sensitivity.MAX_LEVELS, sweepable=False),
    Field("analysis.sensitivity.resamples", "integer",
          sensitivity.SensitivitySettings.resamples, "bootstrap resamples of each interval",
          low=100, high=sensitivity.MAX_RESAMPLES, sweepable=False),
    Field("analysis.sensitivity.confidence", "number",
          sensitivity.SensitivitySettings.confidence, "the intervals' level",
          "a level in [0.5, 1)", sweepable=False),
    Field("analysis.sensitivity.seed", "integer", None, "the design's and the bootstrap's seed "
          "(default: study.seed)", f"an integer in [0, {2**63 - 1}]", low=0, high=2**63 - 1,
          sweepable=False),
)

FIELD = {f.path: f for f in FIELDS}


def keys(table: str) -> tuple[str, ...]:
    """The keys of ``table`` (``"plant"``, ``"uncertainty.theta"``, ``""`` for the top level)
    that a study file may hold, in their order."""
    if table == "":
        return tuple(TABLES)
    return tuple(f.key for f in FIELDS if f.table == table)


def field(path: str) -> Field:
    return FIELD[path]


# -- controllers -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Setting:
    """One setting of a controller kind, read off its dataclass: name, type (in words), default
    (on a plant, where the controller fills it from the plant's paper values), unit, allowed,
    doc, and ``sampled``: a scalar setting a scenario may draw (``<controller>_<setting>``)."""

    name: str
    type: str
    default: Any
    unit: str
    allowed: str
    doc: str
    sampled: bool


def _type_text(hint) -> str:
    text = str(hint).replace("typing.", "").replace("<class '", "").replace("'>", "")
    text = text.replace("tuple[float, ...]", "list of numbers").replace("float", "number")
    text = text.replace("bool", "boolean").replace("str", "text").replace(" | None", "")
    return text


def controller_settings(kind: str, plant=None) -> list[Setting]:
    """The settings of controller ``kind`` (t_on excepted: ``time.control_on`` sets it), with the
    defaults it uses on ``plant`` where one is given (its ``resolved_settings``)."""
    from fomc.model.controllers import controller_class

    cls = controller_class(kind)
    hints = typing.get_type_hints(cls)
    resolved = {}
    if plant is not None:
        try:
            resolved = cls().resolved_settings(plant)
        except Exception:  # a plugin whose defaults need more than the plant: show its own
            resolved = {}
    sampled = set(laws.scalar_settings(cls()))
    out = []
    for item in fields(cls):
        if item.name == "t_on":
            continue
        default = item.default if item.default is not MISSING else None
        if item.name in resolved:
            default = resolved[item.name]
        meta = item.metadata
        unit = meta.get("unit", "")
        if item.name == "u_max" and default is None:
            default = "inf"
        out.append(Setting(item.name, _type_text(hints.get(item.name, "")), default, unit,
                           meta.get("allowed", ""), meta.get("doc", ""), item.name in sampled))
    return out


# -- uncertain quantities ----------------------------------------------------------------------

def quantities(plant, controllers: dict | None = None) -> list[laws.Quantity]:
    """The quantities a study of ``plant`` (with ``controllers``, a name -> settings mapping, if
    given) may sample, in the canonical order, at the plant's defaults."""
    from fomc.grid import adjusted_step

    scenario = _scenario(plant)
    period = scenario.period
    dt, _ = adjusted_step(period, loop_setup.default_dt(plant))
    t_end = 19 * period
    facts = laws.CellFacts(
        plant=plant, dt=dt, alpha=scenario.alpha, period=period, t_end=t_end,
        control_on=plant.defaults.t_on(period), steady=3 * period,
        controllers={name: loop_setup.filled_controller(settings, plant, period)
                     for name, settings in (controllers or {}).items()},
        trajectories=None, seconds=lambda value, path: value,
        coordinates={},
    )  # fmt: skip
    return list(laws.quantities_of(facts).values())


# -- output ------------------------------------------------------------------------------------

def _shown(value: Any) -> str:
    if isinstance(value, str):
        return value if value in (REQUIRED, "nominal") else f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.10g}"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_shown(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if value is None:
        return "none"
    return str(value)


def _plants() -> list:
    from fomc.model.plants import get_plant

    return [get_plant(name) for name in ("duffing", "gyro")]


def _default_words(f: Field, plants: list) -> str:
    if not callable(f.default):
        return _shown(f.default)
    return "; ".join(f"{p.name}: {_shown(f.default_for(p))}" for p in plants)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def markdown() -> str:
    """The README's study-file reference: every field, every controller kind's settings, the
    laws, with defaults shown for the built-in plants."""
    from fomc.model.controllers import controller_names

    plants = _plants()
    lines = ["| field | kind | default | unit | allowed | what it is |",
             "|---|---|---|---|---|---|"]
    for table in TABLES:
        for f in (f for f in FIELDS if f.path.split(".")[0] == table):
            kind = f.kind + ("" if f.sweepable or table in STUDY_WIDE else ", not sweepable")
            lines.append(f"| `{f.path}` | {kind} | {_cell(_default_words(f, plants))} | {f.unit} "
                         f"| {_cell(f.allowed_text())} | {_cell(f.doc)} |")  # fmt: skip
    lines += ["", "Controller settings (`[controllers.NAME]`, beside `kind`; defaults on the FO "
              "Duffing where the plant's paper values fill them; *sampled*: a scalar a scenario "
              "may draw as `NAME_<setting>`):", ""]  # fmt: skip
    lines += ["| kind | setting | type | default | unit | allowed | what it is |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for kind in controller_names():
        for s in controller_settings(kind, plants[0]):
            what = s.doc + (" (sampled)" if s.sampled else "")
            lines.append(f"| `{kind}` | `{s.name}` | {s.type} | {_cell(_shown(s.default))} | "
                         f"{s.unit} | {_cell(s.allowed)} | {_cell(what)} |")  # fmt: skip
    lines += ["", "Laws (`[uncertainty.quantities]`, `distribution = ...` and its keys):", ""]
    lines += [f"- `{kind}`: {', '.join(f'`{k}`' for k in keys_)}"
              for kind, keys_ in laws.LAW_KEYS.items()]  # fmt: skip
    return "\n".join(lines) + "\n"


def text(plant=None, kind: str | None = None) -> str:
    """``fomc schema``'s output: every field with its defaults on ``plant`` (a Plant, or None for
    every built-in plant), the settings of each controller kind (or of ``kind`` alone) and, with a
    plant, its scenarios and the quantities a study of it may sample."""
    from fomc.model.controllers import controller_names

    plants = [plant] if plant is not None else _plants()
    out = []
    for table, what in TABLES.items():
        out.append(f"[{table}]  {what}")
        for f in (f for f in FIELDS if f.path.split(".")[0] == table):
            if table == "controllers":
                continue
            out.append(f"  {f.path} ({f.kind}{', ' + f.unit if f.unit else ''})")
            out.append(f"      default: {_default_words(f, plants)}")
            if f.allowed_text():
                out.append(f"      allowed: {f.allowed_text()}")
            out.append(f"      {f.doc}")
        if table == "controllers":
            f = FIELD["controllers.NAME.kind"]
            out.append(f"  controllers.NAME.kind (text, required): {f.allowed_text()}")
            for name in [kind] if kind else controller_names():
                out.append(f"  kind = \"{name}\":")
                for s in controller_settings(name, plants[0]):
                    unit = f", {s.unit}" if s.unit else ""
                    sampled = "; sampled as NAME_" + s.name if s.sampled else ""
                    out.append(f"    {s.name} ({s.type}{unit}) default {_shown(s.default)}"
                               f"{'; allowed: ' + s.allowed if s.allowed else ''}{sampled}")
                    if s.doc:
                        out.append(f"        {s.doc}")
    out.append("laws ([uncertainty.quantities] NAME = { distribution = ..., ... }):")
    out += [f"  {kind}: {', '.join(keys_)}" for kind, keys_ in laws.LAW_KEYS.items()]
    if plant is not None:
        out.append(f"scenarios of {plant.name}:")
        for name in sorted(plant.scenarios):
            s = plant.scenario(name)
            out.append(f"  {name}: alpha {s.alpha:g}, T = {s.period:.10g} s, constants "
                       f"{_shown(dict(zip(plant.constant_names, s.constants, strict=True)))}"
                       f"{'  (' + s.note + ')' if s.note else ''}")  # fmt: skip
        from fomc.model.controllers import controller_class

        settings = {name: controller_class(name)() for name in ([kind] if kind else
                                                                ["adaptive", "linear"])}
        allowed = {f"{name}_{s.name}": s.allowed for name in settings
                   for s in controller_settings(name, plant)}  # fmt: skip
        out.append(f"quantities a study of {plant.name} may sample (nominal value; range):")
        for q in quantities(plant, settings):
            nominal = "none" if q.nominal is None else f"{q.nominal:.10g}"
            bounds = f"[{q.low:.6g}, {q.high:.6g}]" if math.isfinite(q.high) else \
                allowed.get(q.name, "its controller's range")
            out.append(f"  {q.name}: {nominal}; {bounds}{' ' + q.unit if q.unit else ''}")
    return "\n".join(out) + "\n"


def as_data(plant=None) -> dict[str, Any]:
    """The schema as JSON-able data (``fomc schema --json``)."""
    from fomc.model.controllers import controller_names

    plants = [plant] if plant is not None else _plants()

    def default(f: Field):
        if callable(f.default):
            return {p.name: plain(f.default_for(p)) for p in plants}
        return plain(f.default)

    return {
        "tables": TABLES,
        "fields": [{"path": f.path, "kind": f.kind, "default": default(f), "unit": f.unit,
                    "allowed": f.allowed_text(), "doc": f.doc, "sweepable": f.sweepable and
                    f.path.split(".")[0] not in STUDY_WIDE} for f in FIELDS],  # fmt: skip
        "controllers": {kind: [{**{k: plain(v) for k, v in vars(s).items()}}
                               for s in controller_settings(kind, plants[0])]
                        for kind in controller_names()},  # fmt: skip
        "laws": {kind: list(k) for kind, k in laws.LAW_KEYS.items()},
    }
