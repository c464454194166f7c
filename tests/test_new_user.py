"""What trying fomc as a new user found that the other tests did not: validation whose verdict
depended on whether Taichi had been loaded (a subnormal number), a study of millions of chunk
files."""

import copy
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fomc.study.config import StudyErrors, load_study, study_from_mapping

sys.path.insert(0, str(Path(__file__).parent))
from test_store import SMALL, SMALL_TOML  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_a_subnormal_number_is_refused_by_validate_as_by_run(tmp_path):
    """``metrics.tolerance = 5e-324`` validated ``ok`` (fomc validate starts no Taichi), then
    ``fomc run`` refused it as 'got 0.0': once Taichi is loaded the CPU flushes subnormal
    numbers to zero. Both now refuse it, naming the field."""
    study = tmp_path / "subnormal.toml"
    study.write_text(SMALL_TOML.replace('metrics = {steady_window = "1T"}',
                                        'metrics = {steady_window = "1T", tolerance = 5e-324}'))
    ran = subprocess.run([sys.executable, "-m", "fomc", "validate", str(study)],
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    assert ran.returncode == 2, ran.stdout
    lines = ran.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in ran.stderr
    assert lines[0].startswith("fomc: error: metrics.tolerance: got 5e-324") and "subnormal" in (
        lines[0])  # fmt: skip


def test_a_subnormal_number_is_refused_in_a_process_that_runs_taichi(tmp_path):
    """In a process with Taichi started (conftest starts it; so does fomc run) tomllib read
    ``low = [-1e-320, -1.0]`` as [0.0, -1.0] and the study ran, while fomc validate refused it."""
    from fomc.engine.runtime import current_runtime

    assert current_runtime() is not None
    study = tmp_path / "subnormal.toml"
    study.write_text(SMALL_TOML + '[uncertainty.initial_state]\ndistribution = "uniform"\n'
                     "low = [-1e-320, -1.0]\nhigh = [1.0, 1.0]\n")  # fmt: skip
    with pytest.raises(StudyErrors) as raised:
        load_study(study)
    assert raised.value.field == "uncertainty.initial_state.low[0]"
    assert "subnormal" in str(raised.value)


def test_a_subnormal_float_in_a_mapping_is_refused():
    """A mapping built in Python (a replay, a cluster task) is checked the same way; the value
    is made from its bits, as arithmetic in this process would flush it to zero."""
    data = copy.deepcopy(SMALL)
    data["metrics"] = {**data.get("metrics", {}), "tolerance": struct.unpack("<d", struct.pack(
        "<Q", 1))[0]}  # fmt: skip
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert raised.value.field == "metrics.tolerance" and "subnormal" in str(raised.value)


def test_a_study_of_millions_of_chunk_files_is_refused_quickly():
    """50,000 trajectories x 1000 cells in chunks of 1 validated (1e8 rows is the table's cap)
    and would have planned 5e7 chunk files and a 1.5 GB manifest before its first result."""
    data = copy.deepcopy(SMALL)
    data["study"]["trajectories"] = 200_001
    data["engine"]["chunk"] = 1
    started = time.perf_counter()
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert time.perf_counter() - started < 5  # measured: well under 0.1 s
    assert raised.value.field == "engine.chunk"
    assert "at least 3 trajectories per chunk" in str(raised.value)
    data["engine"]["chunk"] = 3  # 66,667 chunks: allowed
    assert len(study_from_mapping(data).cells) == 1
