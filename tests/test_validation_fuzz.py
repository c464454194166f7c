"""Malformed study files: every one is refused with FomcInputError lines naming a field, quickly;
every one that validates resolves to finite, JSON-able settings that the sampler can draw.

The cases come from :mod:`tests.study_fuzz` (about 2000: raw bytes, deep nesting, huge numbers,
junk at every field, unknown keys, huge sweeps, random mutations). In process through
:func:`load_study` (a file per raw case) or :func:`study_from_mapping`; a handful through
``python -m fomc validate`` (exit status 2, ``fomc: error:`` lines, no traceback).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from study_fuzz import BASE, mapping_cases, raw_cases, to_toml

from fomc.errors import FomcInputError
from fomc.study.config import MAX_ERRORS, Study, StudyErrors, load_study, study_from_mapping
from fomc.study.sampling import sample

#: one line of a refusal: "FIELD: got GIVEN; allowed: ALLOWED", bounded
LINE = re.compile(r"^\S.*: got .*; allowed: .+$")
MAX_LINE = 600
#: a generous bound per case (the requirement is a second; the machine is shared and slow)
CASE_SECONDS = 5.0


def _check_refusal(error: FomcInputError, label: str) -> None:
    lines = str(error).splitlines()
    assert lines, label
    assert len(lines) <= MAX_ERRORS, (label, len(lines))
    for line in lines:
        assert LINE.match(line), (label, line[:300])
        assert len(line) <= MAX_LINE, (label, len(line), line[:300])
        # the catch-all for a controller check that let a wrong type through: none may be left
        assert "valid settings (" not in line, (label, line[:300])
    assert len(set(lines)) == len(lines), (label, "a line repeated")


def _check_runnable(study: Study, label: str) -> None:
    """What a run reads first: the resolved settings (JSON without NaN), the digest, and the
    first trajectories' sampled scenarios (finite)."""
    resolved = study.resolved()
    json.dumps(resolved, allow_nan=False)
    assert re.fullmatch(r"[0-9a-f]{16}", study.digest)
    for cell in study.cells[:3]:
        scenarios = sample(study.seed, cell, np.arange(min(3, study.trajectories)))
        for array in (scenarios.theta, scenarios.initial_state, scenarios.disturbance):
            assert np.all(np.isfinite(array)), label
        assert cell.t_end / cell.dt < 2**31 and cell.steady_steps >= 1


def _outcome(run, label: str) -> str:
    started = time.perf_counter()
    try:
        study = run()
    except FomcInputError as error:
        _check_refusal(error, label)
        outcome = "refused"
    else:
        _check_runnable(study, label)
        outcome = "valid"
    seconds = time.perf_counter() - started
    assert seconds < CASE_SECONDS, (label, seconds)
    return outcome


def test_the_base_of_the_fuzz_is_a_valid_study(tmp_path):
    path = tmp_path / "base.toml"
    path.write_text(to_toml(BASE))
    assert load_study(path).trajectories == 4
    assert len(study_from_mapping(BASE).cells) == 2


def test_malformed_files_are_refused_with_field_lines(tmp_path):
    outcomes = {}
    for index, (label, content) in enumerate(raw_cases()):
        path = tmp_path / f"case{index}.toml"
        path.write_bytes(content)
        outcomes[label] = _outcome(lambda path=path: load_study(path), label)
    refused = [label for label, outcome in outcomes.items() if outcome == "refused"]
    assert len(outcomes) > 90
    # the files that are not UTF-8 TOML at all are all refused
    for label in ("empty file", "binary junk", "UTF-16 text", "Latin-1 text", "huge file",
                  "deep arrays", "deep inline tables", "deep dotted key", "5000-digit integer",
                  "400-digit float", "many keys", "NUL bytes"):  # fmt: skip
        assert label in refused, label


def test_malformed_mappings_are_refused_with_field_lines():
    outcomes = {label: _outcome(lambda data=data: study_from_mapping(data), label)
                for label, data in mapping_cases()}  # fmt: skip
    assert len(outcomes) > 1500
    refused = sum(outcome == "refused" for outcome in outcomes.values())
    assert refused > 0.8 * len(outcomes), refused  # most junk is junk; some mutations stay valid


@pytest.mark.parametrize(
    "changes, field",
    [
        ({("plant", "alpha"): 10**400}, "plant.alpha"),
        ({("metrics", "steady_window"): "1e999T"}, "metrics.steady_window"),
        ({("time", "t_end"): "1e999T"}, "time.t_end"),
        ({("uncertainty", "initial_state", "high"): [1.7e308, 1.7e308]},
         "uncertainty.initial_state.high[0]"),
        ({("uncertainty", "disturbance", "frequency"): {"distribution": "uniform", "low": 0.0,
                                                        "high": 1.7e308}},
         "uncertainty.disturbance.frequency.high"),
        ({("uncertainty", "disturbance", "bias"): 1e300}, "uncertainty.disturbance.bias"),
        ({("uncertainty", "disturbance", "phase"): 1e6}, "uncertainty.disturbance.phase"),
        ({("controllers", "adaptive", "mu"): 1e300}, "controllers.adaptive.mu"),
        ({("controllers", "adaptive", "eta"): [10**400, 1]}, "controllers.adaptive.eta"),
        ({("controllers", "adaptive", "switching"): {"kind": ["sat"]}},
         "controllers.adaptive.switching.kind"),
        ({("controllers", "adaptive", "remark3"): "yes"}, "controllers.adaptive.remark3"),
        ({("controllers", "adaptive", "gamma"): {"a": 1}}, "controllers.adaptive.gamma"),
        ({("controllers", "pyragas", "gains"): "strong"}, "controllers.pyragas.gains"),
        ({("controllers", "linear", "divide_by_g"): "no"}, "controllers.linear.divide_by_g"),
        ({("plant", "constants"): {"w": 10**400}}, "plant.constants.w"),
        ({("plant", "constants"): {"w": 1e-9}}, "plant.constants.w"),
        ({("plant", "period"): 1.0}, "plant.period"),
        ({("plant", "orbit_rule"): "biggest"}, "plant.orbit_rule"),
        ({("plant", "orbit_rule"): "index:abc"}, "plant.orbit_rule"),
        ({("plant", "orbit_rule"): ["index:1"]}, "plant.orbit_rule"),
        ({("study", "name"): "."}, "study.name"),
        ({("study", "name"): ".."}, "study.name"),
        ({("study", "name"): "a" * 5000}, "study.name"),
        ({("metrics", "tolerance"): 1e300}, "metrics.tolerance"),
        ({("plant", "alpha"): 0.005}, "plant.alpha"),
        ({("time", "dt"): 1e-6}, "time.dt"),
        ({("time", "t_end"): 2e5}, "time.t_end"),
        ({("engine", "sample_every"): 1, ("engine", "samples"): 100,
          ("study", "trajectories"): 100, ("time", "t_end"): 5e4}, "engine.sample_every"),
        ({("engine", "memory"): "full", ("study", "trajectories"): 10_000,
          ("engine", "chunk"): 10_000, ("time", "t_end"): 9e3}, "engine.chunk"),
        # full memory's cost grows as N^2: 2e6 steps are refused (compressed memory takes them)
        ({("engine", "memory"): "full", ("time", "t_end"): 2e4}, "time.t_end"),
        ({("study", "trajectories"): 10_000_000, ("sweep",): {"plant.alpha": [
            0.9 + 0.01 * i for i in range(10)]}}, "study.trajectories"),
    ],
)  # fmt: skip
def test_a_finite_but_huge_or_mistyped_value_is_named_by_its_own_field(changes, field):
    from study_fuzz import with_value

    data = BASE
    for path, value in changes.items():
        data = with_value(data, path, value)
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    fields = [e.field for e in raised.value.errors]
    assert field in fields, str(raised.value)
    _check_refusal(raised.value, field)
    assert "{" not in str(raised.value).split("; allowed")[0].split(": got")[0]  # a field, no repr


def test_sweeping_a_study_wide_setting_is_refused_naming_the_path():
    for path in ("study.seed", "study.trajectories", "study.name", "engine.chunk", "sweep.x"):
        data = {**BASE, "sweep": {path: [1, 2]}}
        with pytest.raises(StudyErrors) as raised:
            study_from_mapping(data)
        [error] = raised.value.errors
        assert error.field == f"sweep.{path}" and "cannot vary per cell" in error.allowed


def test_sweep_values_must_be_distinct_scalars():
    for values, field in (([[0.9], [0.95]], "sweep.plant.alpha[0]"),
                          ([{"a": 1}], "sweep.plant.alpha[0]"),
                          ([0.9, 0.95, 0.9], "sweep.plant.alpha[2]")):  # fmt: skip
        with pytest.raises(StudyErrors) as raised:
            study_from_mapping({**BASE, "sweep": {"plant.alpha": values}})
        assert [e.field for e in raised.value.errors] == [field], str(raised.value)


def test_a_thousand_cells_validate_quickly_and_more_are_refused_naming_the_cap():
    alphas = [round(0.9 + 1e-4 * i, 4) for i in range(1000)]
    started = time.perf_counter()
    study = study_from_mapping({**BASE, "sweep": {"plant.alpha": alphas}})
    seconds = time.perf_counter() - started
    assert len(study.cells) == 1000
    assert seconds < CASE_SECONDS, seconds  # measured 0.2 s on the 2-core machine
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping({**BASE, "sweep": {"plant.alpha": [*alphas, 0.5]}})
    assert "at most 1000 sweep cells" in str(raised.value)
    grid = {"plant.alpha": alphas[:40], "metrics.tolerance": [0.01 * (i + 1) for i in range(40)]}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping({**BASE, "sweep": grid})
    assert [e.field for e in raised.value.errors] == ["sweep"]
    assert "1600 cells (40 x 40)" in str(raised.value)


def test_a_mistake_made_in_many_cells_is_said_once_with_the_count():
    alphas = [0.9 + 1e-4 * i if i % 2 else 1.5 + 1e-4 * i for i in range(1000)]
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping({**BASE, "sweep": {"plant.alpha": alphas}})
    [error] = raised.value.errors
    assert error.field == "plant.alpha"
    assert "500 of 1000 sweep cells" in str(error)
    assert len(str(raised.value)) < 300
    # a mistake every cell makes is the study's: no cell list at all
    data = {**BASE, "metrics": {**BASE["metrics"], "tolerance": -1.0}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    [error] = raised.value.errors
    assert error.field == "metrics.tolerance" and "sweep cell" not in str(error)


def test_many_mistakes_are_capped_with_a_count_of_the_rest():
    data = {**BASE, "study": {**BASE["study"], **{f"k{i}": i for i in range(500)}}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    lines = str(raised.value).splitlines()
    assert len(lines) == MAX_ERRORS
    assert lines[-1].startswith("study file: got '") and "more mistakes" in lines[-1]


def test_a_late_switch_on_names_control_on():
    # t_end 4T, steady window 1T: switching on at 3.5T leaves no room for one period + window
    data = {**BASE, "time": {**BASE["time"], "control_on": "3.5T"}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    [error] = raised.value.errors
    assert error.field == "time.control_on", str(error)
    assert "metrics.steady_window" in error.allowed  # the other way out is named too
    # after the end: named in t_end's line, which names control_on
    data = {**BASE, "time": {**BASE["time"], "control_on": "30T"}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert "control_on" in str(raised.value) and "steady_window" not in str(raised.value)
    # a window that cannot fit even from t = 0 is the window's mistake
    data = {**BASE, "metrics": {**BASE["metrics"], "steady_window": "3.5T"}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert [e.field for e in raised.value.errors] == ["metrics.steady_window"]


def test_a_long_given_value_is_cut_in_the_message():
    data = {**BASE, "plant": {**BASE["plant"], "system": "x" * 30_000}}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert len(str(raised.value)) < 400
    assert raised.value.errors[0].given == "x" * 30_000  # the value itself is kept


def test_a_folder_a_missing_file_and_a_pipe_are_refused(tmp_path):
    for path in (tmp_path, tmp_path / "missing.toml"):
        with pytest.raises(FomcInputError) as raised:
            load_study(path)
        assert raised.value.field == "study file"
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(FomcInputError, match="not a pipe"):
        load_study(fifo)  # refused, not read (reading a pipe would wait for a writer)


CLI_CASES = {
    "binary": bytes(range(256)),
    "deep": b"a = " + b"[" * 10_000 + b"]" * 10_000 + b"\n",
    "huge_int": to_toml(BASE).replace('"alpha" = 0.98', '"alpha" = ' + "9" * 400).encode(),
    "infinite_window": to_toml(BASE)
    .replace('"steady_window" = "1T"', '"steady_window" = "1e999T"')
    .encode(),  # fmt: skip
    "sweep_lists": (to_toml({**BASE, "sweep": {"plant.alpha": [[0.9], [0.95]]}})).encode(),
    "big_sweep": to_toml(
        {**BASE, "sweep": {"plant.alpha": [round(0.5 + 1e-4 * i, 4) for i in range(5000)]}}
    ).encode(),
    "orbit_rule": to_toml(BASE).replace('"shadowed"', '"biggest"').encode(),
}


def test_fomc_validate_refuses_malformed_files_with_status_2_and_no_traceback(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    for name, content in [*CLI_CASES.items(), ("folder", None)]:
        path = tmp_path if content is None else tmp_path / f"{name}.toml"
        if content is not None:
            path.write_bytes(content)
        started = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "fomc", "validate", str(path)],
            capture_output=True, text=True, timeout=120, env=env,
        )  # fmt: skip
        seconds = time.perf_counter() - started
        assert done.returncode == 2, (name, done.stdout, done.stderr[-2000:])
        assert "Traceback" not in done.stderr, (name, done.stderr[-2000:])
        lines = done.stderr.strip().splitlines()
        assert lines and all(line.startswith("fomc: error: ") for line in lines), (name, lines)
        assert seconds < 60, (name, seconds)


def test_infinite_and_nan_floats_from_toml_are_refused(tmp_path):
    for value in ("inf", "-inf", "nan", "+nan", "1e400"):
        path = tmp_path / "study.toml"
        path.write_text(to_toml(BASE).replace('"alpha" = 0.98', f'"alpha" = {value}'))
        with pytest.raises(StudyErrors) as raised:
            load_study(path)
        assert [e.field for e in raised.value.errors] == ["plant.alpha"], value
        assert not math.isfinite(raised.value.errors[0].given)
