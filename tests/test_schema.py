"""The study file's schema (fomc.study.schema) is what the validator does: its keys are the keys
the validator accepts, its defaults the values a study left silent gets, its stated ranges the
ones the validator enforces; the README shows it as it is; `fomc new` writes a study that
validates, whose every commented default changes nothing when uncommented."""

import copy
import json
import math
import re
from pathlib import Path

import pytest

from fomc.cli import main
from fomc.errors import FomcInputError
from fomc.model.controllers import controller_class, controller_names
from fomc.model.controllers.base import declared_bounds
from fomc.model.plants import get_plant, plant_names
from fomc.study import schema
from fomc.study.config import StudyErrors, study_from_mapping
from fomc.study.starter import starter

ROOT = Path(__file__).resolve().parents[1]

BASE = {
    "study": {"name": "s", "trajectories": 4},
    "plant": {"system": "duffing"},
    "time": {"t_end": "19T"},
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
}


def _with(path: str, value) -> dict:
    data = copy.deepcopy(BASE)
    node = data
    *heads, key = path.split(".")
    for head in heads:
        node = node.setdefault(head, {})
    node[key] = value
    return data


def _errors(data) -> list[FomcInputError]:
    try:
        study_from_mapping(data)
    except StudyErrors as errors:
        return list(errors.errors)
    return []


def test_the_readme_reference_is_the_schema():
    readme = (ROOT / "README.md").read_text()
    marker = "<!-- fomc.study.schema.markdown() -->\n"
    assert readme.count(marker) == 1
    shown = readme.split(marker)[1].split("<!-- end of the generated table -->")[0]
    assert shown == schema.markdown(), "the README's field table differs; paste:\n" + (
        schema.markdown())


def test_every_table_accepts_its_keys_and_names_a_stranger():
    for table in ("study", "plant", "time", "metrics", "engine"):
        errors = _errors(_with(f"{table}.no_such_key", 1))
        assert [e.field for e in errors] == [f"{table}.no_such_key"], table
        for key in schema.keys(table):
            assert key in errors[0].allowed, (table, key)
    errors = _errors({**BASE, "nonsense": {}})
    assert [e.field for e in errors] == ["nonsense"]
    assert all(t in errors[0].allowed for t in schema.TABLES)


def _fixed_ranges():
    for f in schema.FIELDS:
        if f.low is not None and f.high is not None and f.kind in ("integer", "number"):
            yield f


@pytest.mark.parametrize("spec", list(_fixed_ranges()), ids=lambda f: f.path)
def test_every_fixed_range_is_enforced_at_its_ends(spec):
    step = 1 if spec.kind == "integer" else max(1e-9, 1e-6 * abs(spec.high - spec.low))
    inside = [spec.high] + ([] if spec.low_open else [spec.low])
    if spec.path == "study.trajectories":
        inside = [spec.low, 1000]  # the top, 1e7 scenarios, is accepted but too big to build here
    outside = [spec.low - step, spec.high + step] + ([spec.low] if spec.low_open else [])
    if spec.kind == "integer":
        outside.append(float(spec.low))  # 1.0 is not an integer
    for value in inside:
        data = _with(spec.path, value)
        if spec.path == "engine.sample_every":
            data["engine"]["samples"] = 1
        assert not [e for e in _errors(data) if e.field == spec.path], (spec.path, value)
    for value in outside:
        errors = _errors(_with(spec.path, value))
        assert spec.path in [e.field for e in errors], (spec.path, value)


@pytest.mark.parametrize("kind", controller_names())
def test_every_declared_controller_range_is_enforced(kind):
    settings = controller_class(kind)()
    bounds = [b for b in declared_bounds(settings) if b[0] != "t_on"]
    assert bounds or kind in ("none", "pyragas")
    for name, low, high, low_open in bounds:
        path = f"controllers.c.{name}"
        for value in (low - 1.0 if math.isfinite(low) else None, high * 1.5 if math.isfinite(
                high) else None, low if low_open else None):  # fmt: skip
            if value is None:
                continue
            data = copy.deepcopy(BASE)
            data["controllers"] = {"c": {"kind": kind, name: value}}
            assert path in [e.field for e in _errors(data)], (path, value)
        data = copy.deepcopy(BASE)
        data["controllers"] = {"c": {"kind": kind, name: high if math.isfinite(high) else low}}
        if name == "u_max" or math.isfinite(high):
            assert path not in [e.field for e in _errors(data)], (path, high)


def test_stated_defaults_are_the_defaults():
    """A study that writes out every schema default that is a plain value gives the digest of
    the study that leaves them out."""
    silent = study_from_mapping(BASE).digest
    data = copy.deepcopy(BASE)
    written = 0
    for f in schema.FIELDS:
        head = f.path.split(".")[0]
        if f.default == schema.REQUIRED or "NAME" in f.path or "QUANTITY" in f.path or \
                head in ("sweep", "uncertainty") or f.path.startswith("study."):
            continue
        value = f.default_for(get_plant("duffing"))
        node = data.setdefault(head, {})
        for part in f.path.split(".")[1:-1]:
            node = node.setdefault(part, {})
        node[f.key] = value
        written += 1
    assert written >= 15
    assert study_from_mapping(data).digest == silent


def _uncommented(text: str) -> str:
    return re.sub(r"(?m)^# ([A-Za-z_][A-Za-z0-9_]* = .*)$", r"\1", text)


@pytest.mark.parametrize("plant,scenario", [(p, s) for p in plant_names()
                                            for s in [None, *sorted(get_plant(p).scenarios)]])
def test_a_starter_validates_and_its_comments_are_its_defaults(tmp_path, plant, scenario):
    import tomllib

    text = starter("demo", plant, scenario)
    assert max(len(line) for line in text.splitlines()) <= 100
    study = study_from_mapping(tomllib.loads(text))
    assert study.cells[0].system == plant and len(study.cells[0].controllers) == 2
    assert study.cells[0].scenario == (scenario or "paper")
    full = _uncommented(text)
    assert full.count("\n# ") < text.count("\n# ") - 20  # the defaults were uncommented
    assert study_from_mapping(tomllib.loads(full)).digest == study.digest


def test_fomc_new_writes_once_and_refuses_what_it_cannot_do(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "first", "--plant", "gyro", "--scenario", "chaotic"]) == 0
    written = (tmp_path / "first.toml").read_text()
    assert main(["validate", "first.toml"]) == 0
    capsys.readouterr()
    assert main(["new", "first", "--plant", "duffing"]) == 2  # never replaces a file
    assert (tmp_path / "first.toml").read_text() == written
    (tmp_path / "sub").mkdir()
    assert main(["new", "second", "--out", "sub"]) == 0 and (tmp_path / "sub/second.toml").exists()
    for argv, option in [
        (["new", "../up"], "NAME"), (["new", "a b"], "NAME"), (["new", "x" * 101], "NAME"),
        (["new", "x", "--plant", "nope"], "--plant"), (["new", "x", "--scenario", "z"],
                                                       "--scenario"),
        (["new", "x", "--out", "missing/x.toml"], "--out"),
    ]:  # fmt: skip
        capsys.readouterr()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(f"fomc: error: {option}: ") and "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["first.toml", "second.toml", "sub"]


def test_fomc_schema_lists_every_field_and_the_quantities_a_study_accepts(capsys):
    assert main(["schema"]) == 0
    out = capsys.readouterr().out
    for f in schema.FIELDS:
        assert f.path in out or f.path.startswith("controllers."), f.path
    for kind in controller_names():
        assert f'kind = "{kind}"' in out
    assert main(["schema", "--plant", "gyro"]) == 0
    out = capsys.readouterr().out
    listed = re.findall(r"(?m)^  ([a-z][a-z0-9_]*): ", out.split("may sample")[1])
    assert "theta_psi2" in listed and "control_on" in listed and "linear_bandwidth" in listed
    for name in listed:  # each is a quantity [uncertainty.quantities] accepts by that name
        data = copy.deepcopy(BASE)
        data["plant"] = {"system": "gyro", "scenario": "chaotic"}
        data["uncertainty"] = {"quantities": {name: {"distribution": "choice",
                                                     "values": [0.5, 0.6]}}}  # fmt: skip
        assert not [e for e in _errors(data) if "not a quantity" in e.allowed or (
            e.field == f"uncertainty.quantities.{name}" and "a quantity of" in e.allowed)], name
    assert main(["schema", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {f["path"] for f in data["fields"]} == {f.path for f in schema.FIELDS}
    assert set(data["controllers"]) == set(controller_names())
    assert main(["schema", "--plant", "nope"]) == 2
    assert capsys.readouterr().err.startswith("fomc: error: --plant: ")


def test_the_starter_runs(tmp_path):
    """What fomc new writes runs (here with 2 scenarios and a short horizon)."""
    import tomllib

    import fomc

    study = fomc.Study.from_dict(tomllib.loads(starter("demo", "duffing")))
    small = study.with_values({"study.trajectories": 2, "time.t_end": "8T",
                               "engine.samples": 0})  # fmt: skip
    results = fomc.run(small)
    assert len(results.table) == 4 and set(results.table["controller"]) == {"adaptive", "linear"}
    assert results.table["theta1"].nunique() == 2  # the starter's laws were drawn
