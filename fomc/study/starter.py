"""``fomc new NAME --plant P``: a commented starter study, written from the schema
(:mod:`fomc.study.schema`).

The starter sets what a study must say (the plant, the horizon, the controllers) and a small
uncertainty model (every plant parameter relative +-10 %, the initial state +-0.5 around the
plant's, one disturbance tone); every other field is a comment ``# key = default`` followed by
its unit and allowed range. Uncommenting any of those lines changes nothing: the value shown is
the default the validator uses (``tests/test_schema.py`` uncomments them all and compares the
study's digest). A setting without a value to show (``u_max``: no saturation) is described in a
comment of words, not as an assignment.
"""

from __future__ import annotations

import json
import math
import textwrap
from typing import Any

from fomc.errors import FomcInputError
from fomc.study import schema
from fomc.study.uncertainty import theta_column

#: The controllers a starter compares: the paper's two.
CONTROLLERS = ("adaptive", "linear")
#: The starter's horizon (the paper's) and size: a few minutes on a 2-core laptop.
T_END = "19T"
TRAJECTORIES = 100
#: Columns of the comments.
WIDTH = 99


def toml_value(value: Any) -> str | None:
    """``value`` as TOML, or None where TOML cannot say it as the study means it (None, inf)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else None
    if isinstance(value, str):
        return None if value == "inf" else json.dumps(value)
    if isinstance(value, (list, tuple)):
        items = [toml_value(v) for v in value]
        return None if None in items else "[" + ", ".join(items) + "]"
    if isinstance(value, dict):
        items = [(k, toml_value(v)) for k, v in value.items()]
        if any(v is None for _, v in items):
            return None
        return "{ " + ", ".join(f"{k} = {v}" for k, v in items) + " }"
    return None


def _comment(key: str, value: Any, note: str) -> list[str]:
    """The note (wrapped) and ``# key = value`` below it; words alone where TOML cannot show the
    default."""
    shown = toml_value(value)
    if shown is None:
        return _wrapped(f"{key}: {note}; default: none")
    return [*_wrapped(note), f"# {key} = {shown}"]


def _wrapped(text: str) -> list[str]:
    return [f"#   {line}" for line in textwrap.wrap(text, WIDTH - 4)] if text else []


def _note(unit: str, allowed: str, doc: str) -> str:
    parts = [p for p in (f"[{unit}]" if unit else "", allowed) if p]
    text = "; ".join(parts)
    return f"{doc} ({text})" if text and doc else doc or text


def starter(name: str, plant_name: str, scenario: str | None = None) -> str:
    """The starter study ``name`` of the plant ``plant_name`` (in its ``scenario``, or the
    default one), as TOML text. Raises :class:`~fomc.errors.FomcInputError` for a name that
    cannot name a study, an unknown plant or scenario (naming the argument)."""
    import re

    from fomc.model.controllers import controller_class
    from fomc.model.plants import get_plant, plant_names

    if not (isinstance(name, str) and len(name) <= schema.MAX_NAME
            and re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name)):  # fmt: skip
        raise FomcInputError("name", name, schema.field("study.name").allowed)
    if plant_name not in plant_names():
        raise FomcInputError("plant", plant_name, " or ".join(repr(p) for p in plant_names()))
    plant = get_plant(plant_name)
    if scenario is not None and scenario not in plant.scenarios:
        raise FomcInputError("scenario", scenario, " or ".join(repr(s) for s in
                                                               sorted(plant.scenarios)))
    lines = [
        f"# A starter study of the plant {plant_name!r}, written by",
        f"# `fomc new {name} --plant {plant_name}" + (f" --scenario {scenario}" if scenario
                                                    else "") + "`.",  # fmt: skip
        "# Each commented `# key = value` line shows a default: uncommented it changes nothing.",
        f"# Every field: `fomc schema --plant {plant_name}`. Check: `fomc validate {name}.toml`;",
        f"# run: `fomc run {name}.toml`.",
    ]

    def table(header: str, set_values: dict[str, Any]) -> None:
        top = header.split(".")[0]
        lines.extend(["", f"[{header}]" + (f"  # {schema.TABLES[top]}" if "." not in header
                                           else "")])  # fmt: skip
        for f in schema.FIELDS:
            if f.table != header:
                continue
            note = _note(f.unit, f.allowed_text(), f.doc)
            if f.key in set_values:
                lines.extend([*_wrapped(note), f"{f.key} = {toml_value(set_values[f.key])}"])
            elif f.default != schema.REQUIRED:
                lines.extend(_comment(f.key, f.default_for(plant, scenario), note))

    table("study", {"name": name, "trajectories": TRAJECTORIES})
    table("plant", {"system": plant_name, **({"scenario": scenario} if scenario else {})})
    for key in sorted(plant.scenarios):
        s = plant.scenario(key)
        lines.extend(_wrapped(f"scenario {key!r}: alpha {s.alpha:g}, T = {s.period:.10g} s"
                              + (f"; {s.note}" if s.note else "")))  # fmt: skip
    table("time", {"t_end": T_END})
    table("uncertainty", {})
    lines.extend(["", "[uncertainty.quantities]", *_wrapped(
        f"each uncertain quantity by its column name, with its law (`fomc schema --plant "
        f"{plant_name}` lists the quantities and the laws)")])  # fmt: skip
    for theta in plant.theta_names:
        column = theta_column(theta)
        lines.append(f'{column} = {{ distribution = "uniform", relative = 0.1 }}')
    for i, x in enumerate(plant.initial_state):
        low, high = float(x) - 0.5, float(x) + 0.5
        lines.append(f'x0_{i + 1} = {{ distribution = "uniform", low = {low!r}, '
                     f"high = {high!r} }}")  # fmt: skip
    lines += [
        'disturbance1_amplitude = { distribution = "uniform", low = 0.0, high = 0.1 }',
        'disturbance1_frequency = { distribution = "uniform", low = 0.5, high = 3.0 }  # [rad/s]',
        'disturbance1_phase = { distribution = "uniform", low = 0.0, high = 6.283185307179586 }',
    ]
    for controller in CONTROLLERS:
        lines.extend(["", f"[controllers.{controller}]", f'kind = "{controller}"'])
        defaults = controller_class(controller)().resolved_settings(plant)
        for s in schema.controller_settings(controller, plant):
            value = defaults.get(s.name, s.default)
            lines.extend(_comment(s.name, None if value == "inf" else value,
                                  _note(s.unit, s.allowed, s.doc)))  # fmt: skip
    table("metrics", {})
    table("engine", {})
    return "\n".join(lines) + "\n"
