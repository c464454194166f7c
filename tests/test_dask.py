"""Chunks on a Dask cluster (a LocalCluster of 2 worker processes started here): the same table
as in-process, through a killed worker and an interrupted client; an unreachable scheduler is a
clear error within the timeout, a malformed address at once."""

import os
import signal
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("distributed", reason="Dask is an optional extra: pip install 'fomc[dask]'")

from fomc.errors import FomcInputError  # noqa: E402
from fomc.study.config import study_from_mapping  # noqa: E402
from fomc.study.dask_cluster import Cluster  # noqa: E402
from fomc.study.run import TABLE, plan, run_study  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from test_study import tiny  # noqa: E402

STUDY = tiny(**{"engine.chunk": 2, "engine.samples": 0})  # 10 chunks


@pytest.fixture(scope="module")
def cluster():
    started = Cluster.local(2, threads_per_worker_taichi=1)
    yield started
    started.close()


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("in-process")
    run_study(study_from_mapping(STUDY), out)
    return pd.read_parquet(out / TABLE)


def test_cluster_table_is_identical_to_in_process(cluster, in_process, tmp_path):
    run_study(study_from_mapping(STUDY), tmp_path, cluster=cluster)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / TABLE), in_process, check_exact=True)
    assert {"kind": "dask", "local": True}.items() <= cluster.describe().items()


def test_the_table_with_each_plant_s_own_orbit_is_identical_to_in_process(cluster, tmp_path):
    """metrics.reference = "own": each chunk's batched Newton runs on a worker; the table is
    bitwise the one in-process, in chunks of another size too."""
    own = {**STUDY, "metrics": {**STUDY.get("metrics", {}), "reference": "own"}}
    run_study(study_from_mapping(own), tmp_path / "here")
    here = pd.read_parquet(tmp_path / "here" / TABLE)
    assert here["reference_found"].any()
    other_chunks = {**own, "engine": {**own["engine"], "chunk": 3}}
    run_study(study_from_mapping(other_chunks), tmp_path / "there", cluster=cluster)
    there = pd.read_parquet(tmp_path / "there" / TABLE)
    pd.testing.assert_frame_equal(there, here, check_exact=True)


class _Hook:
    """A progress reporter that acts after ``after`` chunks have arrived."""

    def __init__(self, after, action):
        self.after, self.action, self.seen = after, action, 0

    def start(self, **_):
        pass

    def advance(self, _):
        self.seen += 1
        if self.seen == self.after:
            self.action()

    def finish(self):
        pass


def test_a_killed_worker_loses_nothing(cluster, in_process, tmp_path):
    victim = max(cluster.worker_processes().values())

    def kill():  # a worker holding a chunk dies: Dask reruns its chunk elsewhere
        os.kill(victim, signal.SIGKILL)

    study = study_from_mapping(STUDY)
    run_study(study, tmp_path, cluster=cluster, progress=_Hook(1, kill))
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / TABLE), in_process, check_exact=True)
    files = sorted(p.name for p in (tmp_path / "chunks").glob("*.parquet"))
    assert files == sorted(chunk.file_name for chunk in plan(study))
    deadline = time.monotonic() + 60  # the nanny restarts the killed worker
    while len(cluster.worker_processes()) < 2 and time.monotonic() < deadline:
        time.sleep(0.5)
    assert victim not in cluster.worker_processes().values()  # it really died and was replaced


def test_an_interrupted_client_resumes_against_the_cluster(cluster, in_process, tmp_path):
    def interrupt():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(
            study_from_mapping(STUDY), tmp_path, cluster=cluster, progress=_Hook(3, interrupt)
        )
    written = list((tmp_path / "chunks").glob("*.parquet"))
    assert 3 <= len(written) < len(plan(study_from_mapping(STUDY)))
    summary = run_study(study_from_mapping(STUDY), tmp_path, cluster=cluster, resume=True)
    assert summary.chunks_reused == len(written)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / TABLE), in_process, check_exact=True)


def test_an_unreachable_scheduler_is_a_clear_error_within_the_timeout():
    start = time.monotonic()
    with pytest.raises(FomcInputError) as raised:
        Cluster.connect("tcp://127.0.0.1:9", timeout=3)
    assert time.monotonic() - start < 20
    assert raised.value.field == "scheduler"  # fomc run names its option: --scheduler
    assert "no answer within 3 s" in str(raised.value)


@pytest.mark.parametrize("address", ["not-an-address", "http://host:8786", "tcp://host:port"])
def test_a_malformed_scheduler_address_is_refused_at_once_with_the_reason(address):
    start = time.monotonic()
    with pytest.raises(FomcInputError) as raised:
        Cluster.connect(address, timeout=10)
    assert time.monotonic() - start < 5  # measured: about 0.01 s; no connection is tried
    assert raised.value.field == "scheduler"
    assert "not an address" in str(raised.value) and "no answer" not in str(raised.value)
