"""Provenance: the digest is of the resolved study, the fomc version and the plant and controller
code; every resolved setting is listed; the orbit cache key follows the plant's code; the target
rule is parsed once, at validation, and a rule the orbits found cannot satisfy names its field."""

from __future__ import annotations

import copy
import importlib
import json
import math
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

import fomc
from fomc.errors import FomcInputError
from fomc.orbits import search as orbit_search
from fomc.orbits.search import OrbitSearch, find_orbits
from fomc.study.config import StudyErrors, study_from_mapping
from fomc.validate import parse_orbit_rule

ROOT = Path(__file__).resolve().parents[1]
T = 2 * math.pi  # the Duffing paper scenario's period

STUDY = {
    "study": {"name": "prov", "seed": 1, "trajectories": 2},
    "plant": {"system": "duffing", "harmonics": 16},
    "time": {"dt": 0.01, "t_end": "19T", "control_on": "4T"},
    "controllers": {
        "adaptive": {"kind": "adaptive"},
        "pyragas": {"kind": "pyragas"},
        "linear": {"kind": "linear"},
    },
    "metrics": {"steady_window": "3T"},
}


def _with(data, **tables):
    out = copy.deepcopy(data)
    for name, table in tables.items():
        out[name] = {**out.get(name, {}), **table}
    return out


def test_equivalent_files_have_the_same_digest():
    base = study_from_mapping(STUDY)
    in_seconds = _with(STUDY, time={"t_end": 19 * T, "control_on": 4 * T},
                       metrics={"steady_window": 3 * T})  # fmt: skip
    defaults_written = _with(
        STUDY,
        plant={"scenario": "paper", "alpha": 0.98, "orbit_rule": "shadowed"},
        uncertainty={"theta": {"distribution": "none", "relative": 0.0}},
        metrics={"tolerance": 0.05, "reference": "nominal"},
        engine={"memory": {"kind": "compressed", "tolerance": 1e-10}, "chunk": 1024},
        controllers={
            "adaptive": {"kind": "adaptive", "mu": 0.5, "eta": [4.0, 4.0], "gamma": [5.0] * 4,
                         "switching": {"kind": "sat", "delta": 0.05}},
            "pyragas": {"kind": "pyragas", "gains": [0.0, 1.0]},
            "linear": {"kind": "linear", "gains": "auto"},
        },
    )  # fmt: skip
    assert study_from_mapping(in_seconds).digest == base.digest
    assert study_from_mapping(defaults_written).digest == base.digest
    assert study_from_mapping(in_seconds).source != base.source  # the raw files differ


def test_a_changed_setting_or_version_changes_the_digest(monkeypatch):
    base = study_from_mapping(STUDY).digest
    mu = _with(STUDY, controllers={**STUDY["controllers"], "adaptive": {"kind": "adaptive",
                                                                        "mu": 0.6}})  # fmt: skip
    assert study_from_mapping(mu).digest != base
    assert study_from_mapping(_with(STUDY, study={"seed": 2})).digest != base
    # the description is free text: no part of the results
    assert study_from_mapping(_with(STUDY, study={"description": "x"})).digest == base
    monkeypatch.setattr(fomc, "__version__", "99.0")
    assert study_from_mapping(STUDY).digest != base


def _copied_module(tmp_path, monkeypatch, source: Path, name: str):
    """``source`` copied to ``tmp_path/name.py`` and imported as ``name``."""
    shutil.copy(source, tmp_path / f"{name}.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    module = importlib.import_module(name)
    monkeypatch.setitem(sys.modules, name, module)  # removed again after the test
    return module


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def test_editing_a_plant_s_equations_changes_the_digest_and_the_orbit_cache_key(
    tmp_path, monkeypatch
):
    from fomc.model import plants

    module = _copied_module(
        tmp_path, monkeypatch, ROOT / "fomc/model/plants/duffing.py", "edited_duff"
    )
    monkeypatch.setitem(plants._REGISTRY, "duffing", "edited_duff:DUFFING")
    keys = []

    def capture(key):
        keys.append(key)
        raise LookupError("stop before searching")

    monkeypatch.setattr(orbit_search, "_cache_path", capture)
    before = study_from_mapping(STUDY).digest
    with pytest.raises(LookupError):
        find_orbits(module.DUFFING)
    _edit(tmp_path / "edited_duff.py", "return 1.0 + x[0] * x[0]", "return 1.0 + 2.0 * x[0] * x[0]")
    after = study_from_mapping(STUDY).digest
    with pytest.raises(LookupError):
        find_orbits(module.DUFFING)
    assert before != after
    assert keys[0]["plant"] == keys[1]["plant"] == "duffing"
    assert keys[0]["plant_code"] != keys[1]["plant_code"]
    assert {k: v for k, v in keys[0].items() if k != "plant_code"} == {
        k: v for k, v in keys[1].items() if k != "plant_code"
    }


def test_editing_a_controller_s_law_changes_the_digest(tmp_path, monkeypatch):
    from fomc.model import controllers

    source = ROOT / "fomc/model/controllers/pyragas.py"
    _copied_module(tmp_path, monkeypatch, source, "edited_pyragas")
    monkeypatch.setitem(controllers._REGISTRY, "pyragas", "edited_pyragas:Pyragas")
    before = study_from_mapping(STUDY)
    assert before.digest  # read now: a study's digest is of the code as it was when first asked
    _edit(tmp_path / "edited_pyragas.py", "u = -feedback", "u = -2.0 * feedback")
    after = study_from_mapping(STUDY)
    assert before.digest != after.digest
    assert before.code_digests()["plants"] == after.code_digests()["plants"]
    assert (
        before.code_digests()["controllers"]["pyragas"]
        != (after.code_digests()["controllers"]["pyragas"])
    )


def test_resolved_lists_every_setting_with_defaults_filled_in():
    study = study_from_mapping(STUDY)
    resolved = study.resolved()
    text = json.dumps(resolved, allow_nan=False)
    assert json.loads(text) == resolved  # plain JSON data
    [cell] = resolved["cells"]
    adaptive = cell["controllers"]["adaptive"]
    assert adaptive["eta"] == [4.0, 4.0]
    assert adaptive["gamma"] == [5.0, 5.0, 5.0, 5.0]  # the Duffing paper's values
    assert adaptive["gamma_k"] == 1.0 and adaptive["k_hat0"] == 0.1
    assert adaptive["theta_hat0"] == [-1.5, 1.5, 0.2, 0.5]
    assert adaptive["kind"] == "adaptive" and adaptive["switching"] == "sat"
    assert None not in [v for k, v in adaptive.items() if k != "u_max"]  # u_max None: unsaturated
    assert cell["controllers"]["pyragas"]["gains"] == [0.0, 1.0]
    assert cell["controllers"]["linear"]["gains"] == "auto"  # set from the orbit at run time
    assert adaptive["t_on"] == pytest.approx(4 * T) == cell["time"]["control_on"]
    assert cell["time"]["t_end"] == pytest.approx(19 * T)
    assert cell["time"]["steps"] == math.floor(cell["time"]["t_end"] / cell["time"]["dt"] + 1e-9)
    assert cell["plant"]["constants"] == {"w": 1.0} and cell["plant"]["alpha"] == 0.98
    assert cell["metrics"]["steady_steps"] == 3 * cell["time"]["delay_steps"]
    assert resolved["engine"]["memory"] == {"kind": "compressed", "tolerance": 1e-10}
    assert cell["uncertainty"]["quantities"]["x0_1"] == {"value": 0.15}  # every quantity's law
    assert cell["uncertainty"]["quantities"]["x0_2"] == {"value": 0.1}


@pytest.mark.parametrize(
    "text, parsed",
    [("shadowed", ("shadowed", None)), ("largest", ("largest", None)),
     ("smallest", ("smallest", None)), ("index:0", ("index", 0)), ("index:12", ("index", 12))],
)  # fmt: skip
def test_parse_orbit_rule_reads_the_allowed_forms(text, parsed):
    assert parse_orbit_rule(text) == parsed


@pytest.mark.parametrize(
    "text", ["biggest", "index:abc", "index:", "index:-1", "index:1.5", "index:٣", " shadowed",
             "index:1000", "index:" + "9" * 5000, "", None, 3, ["index:1"]]
)  # fmt: skip
def test_a_bad_orbit_rule_is_refused_at_validation_naming_the_field(text):
    with pytest.raises(FomcInputError) as raised:
        parse_orbit_rule(text)
    assert raised.value.field == "plant.orbit_rule"
    for form in ("shadowed", "largest", "smallest", "index:K"):
        assert form in raised.value.allowed
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(_with(STUDY, plant={"orbit_rule": text}))
    assert [e.field for e in raised.value.errors] == ["plant.orbit_rule"]
    assert len(str(raised.value)) < 400  # texts show up to errors.MAX_SHOWN_TEXT


class _Found:
    """What the rule reads of a found orbit."""

    def __init__(self, amplitude: float, unstable: bool = True) -> None:
        self.amplitude = amplitude
        self.unstable = unstable
        self.confirmed = True
        self.shadow_distance = amplitude


def _search(count: int) -> OrbitSearch:
    return OrbitSearch(
        plant="duffing", alpha=0.98, period=T, theta=(), constants=(), harmonics=16,
        orbits=tuple(_Found(1.0 + i) for i in range(count)), rule="shadowed", target_index=None,
        dt=0.01, starts=24,
    )  # fmt: skip


def test_an_orbit_index_past_the_orbits_found_names_plant_orbit_rule_and_the_count():
    assert orbit_search._with_rule(_search(3), "index:2").target_index == 2
    assert orbit_search._with_rule(_search(3), "largest").target_index == 2
    with pytest.raises(FomcInputError) as raised:
        orbit_search._with_rule(_search(3), "index:99")
    assert raised.value.field == "plant.orbit_rule"
    assert "3 period-T orbits found" in raised.value.allowed and "index:2" in raised.value.allowed
    with pytest.raises(FomcInputError, match="no period-T orbit was found"):
        orbit_search._with_rule(_search(0), "index:0")
    with pytest.raises(FomcInputError) as raised:
        orbit_search._with_rule(_search(1), "index:4", field="--rule")
    assert raised.value.field == "--rule"
    assert replace(_search(1)).rule == "shadowed"


def test_find_orbits_refuses_a_bad_rule_before_searching(monkeypatch):
    from fomc.model.plants import get_plant

    def no_search(*args, **kwargs):
        raise AssertionError("the search ran")

    monkeypatch.setattr(orbit_search, "run_loop", no_search)
    with pytest.raises(FomcInputError) as raised:
        find_orbits(get_plant("duffing"), rule="biggest", use_cache=False)
    assert raised.value.field == "plant.orbit_rule"


def test_validation_starts_no_taichi_runtime():
    code = (
        "from fomc.study.config import load_study\n"
        "study = load_study('studies/quickstart.toml')\n"
        "study.digest, study.resolved()\n"
        "from taichi.lang import impl\n"
        "assert impl.get_runtime().prog is None, 'Taichi was started'\n"
        "print('no runtime')\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0 and "no runtime" in done.stdout, done.stderr[-2000:]


def test_find_orbits_names_plant_orbit_rule_when_index_k_is_past_the_cached_orbits(
    tmp_path, monkeypatch
):
    from fomc.model.plants import get_plant

    cached = tmp_path / "search.json"
    cached.write_text(json.dumps(_search(0).to_dict()))  # a search that found no orbit
    monkeypatch.setattr(orbit_search, "_cache_path", lambda key: cached)
    with pytest.raises(FomcInputError) as raised:
        find_orbits(get_plant("duffing"), rule="index:3")
    assert raised.value.field == "plant.orbit_rule" and "no period-T orbit" in raised.value.allowed
    assert find_orbits(get_plant("duffing"), rule="shadowed").target_index is None
