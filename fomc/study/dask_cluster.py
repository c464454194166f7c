"""Chunks of a study on a Dask cluster (``fomc run STUDY --scheduler tcp://HOST:PORT`` or
``--workers N``). fomc does not schedule anything itself: it submits one task per missing chunk
and writes each result into the results store as it arrives, exactly as an in-process run does.

- A worker computes a chunk from the study's validated source and the cell's target orbit (found
  once by the client, shipped with the task), so it needs nothing but fomc installed. The result
  depends on (seed, cell, trajectory indices) only: the table is bitwise the one of a local run.
- Taichi keeps one runtime per process and is not thread-safe: a worker initialises it once (the
  first chunk it runs), and a process-wide lock makes even a worker started with several threads
  run one chunk at a time. Run workers with one thread each and limit Taichi's own threads with
  ``FOMC_THREADS`` so that workers x FOMC_THREADS = cores:

      FOMC_THREADS=1 dask worker tcp://HOST:8786 --nworkers 16 --nthreads 1 --memory-limit 4GiB

- Faults: a worker that dies while it holds a chunk is replaced by Dask, which runs the chunk
  again elsewhere; only the client writes chunk files, once each, on arrival, atomically. An
  interrupted client leaves every chunk written so far; ``--resume`` (against the cluster or not)
  computes the rest. A scheduler that does not answer within ``CONNECT_TIMEOUT`` seconds is a
  user error naming ``--scheduler``; so is an address Dask cannot parse (at once, with Dask's
  reason: ``not-an-address`` lacks a port).

Dask is an optional extra (``pip install 'fomc[dask]'``); nothing here is imported otherwise.
This module sits above the runner: it imports :mod:`fomc.study.run` (a worker runs its
``run_chunk``), and the runner reaches the cluster only through the :class:`Cluster` it is given
(``run_chunks``, ``describe``), never by importing this module.
"""

import os
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field

from fomc.errors import FomcInputError
from fomc.study.config import study_from_mapping
from fomc.study.run import Chunk, cell_context, run_chunk

CONNECT_TIMEOUT = 10.0
_lock = threading.Lock()
_studies: dict = {}


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise FomcInputError(
            "cluster", "Dask is not installed",
            "pip install 'fomc[dask]' (the extra with dask.distributed)",
        ) from None  # fmt: skip
    return distributed


@dataclass
class Cluster:
    """A Dask client, on an existing scheduler or on a local cluster this run started."""

    client: object
    address: str
    local_workers: int | None = None
    _cluster: object = field(default=None, repr=False)

    @classmethod
    def connect(cls, address: str, timeout: float = CONNECT_TIMEOUT) -> "Cluster":
        """A client of the scheduler at ``address``. A malformed address is refused at once
        with Dask's reason; "no answer within" is said only when the timeout really ran out."""
        distributed = _import_distributed()
        allowed = "the address of a running Dask scheduler, e.g. tcp://host:8786"
        try:  # parsed first: a Client made of a bad address complains again when collected
            from distributed.comm import get_address_host_port

            get_address_host_port(address)
        except ValueError as error:  # no port, an unknown scheme: Dask says which
            raise FomcInputError(
                "scheduler", address, f"{allowed} (not an address: {error})"
            ) from None
        started = time.monotonic()
        try:
            client = distributed.Client(address, timeout=timeout, set_as_default=True)
        except (OSError, TimeoutError, ValueError) as error:
            waited = time.monotonic() - started
            why = (f"no answer within {timeout:g} s" if waited >= 0.9 * timeout
                   else f"could not connect after {waited:.1f} s")  # fmt: skip
            raise FomcInputError("scheduler", address, f"{allowed} ({why}: {error})") from None
        return cls(client, address)

    @classmethod
    def local(cls, workers: int, threads_per_worker_taichi: int | None = None) -> "Cluster":
        """``workers`` worker processes on this machine, one Dask thread each, the CPUs shared
        out between their Taichi runtimes."""
        distributed = _import_distributed()
        if workers < 1:
            raise FomcInputError("workers", workers, "an integer >= 1")
        taichi_threads = threads_per_worker_taichi or max(1, (os.cpu_count() or 1) // workers)
        cluster = distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            env={"FOMC_THREADS": str(taichi_threads)}, silence_logs=40,
        )  # fmt: skip
        client = distributed.Client(cluster, set_as_default=True)
        return cls(client, cluster.scheduler_address, workers, cluster)

    def describe(self) -> dict:
        workers = self.client.scheduler_info().get("workers", {})
        return {"kind": "dask", "scheduler": self.address, "workers": len(workers),
                "local": self.local_workers is not None}  # fmt: skip

    def worker_processes(self) -> dict:
        """Worker address -> process id (for tests that kill one)."""
        return self.client.run(os.getpid)

    def run_chunks(self, study, pending, targets: dict, say) -> Iterator[tuple]:
        """What :func:`fomc.study.run.run_study` asks of a cluster: ``(chunk, rows, kernel
        seconds)`` for every pending chunk, as each completes (:func:`run_on_cluster`)."""
        return run_on_cluster(self, study, pending, targets, say)

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def compute_chunk(source: dict, cell: int, start: int, stop: int, target):
    """On a worker: the rows of one chunk and its kernel seconds (the same code as in-process)."""
    with _lock:  # one chunk at a time per process: Taichi is not thread-safe
        key = repr(sorted(source.items()))
        if key not in _studies:
            _studies.clear()
            _studies[key] = study_from_mapping(source)
        study = _studies[key]
        context = cell_context(study.cells[cell], target)
        return run_chunk(study, context, Chunk(cell, start, stop))


def run_on_cluster(cluster: Cluster, study, pending, targets: dict, say) -> Iterator[tuple]:
    """Yield ``(chunk, rows, kernel seconds)`` for every pending chunk as it completes."""
    distributed = _import_distributed()
    if not pending:
        return
    client = cluster.client
    say(f"{len(pending)} chunks to the Dask cluster at {cluster.address} "
        f"({len(client.scheduler_info().get('workers', {}))} workers)")  # fmt: skip
    # keys of this run only: an interrupted run's cancelled tasks must not meet a resumed one's.
    # The study source and the orbits travel with each task (a few kB): nothing scattered to
    # lose when a worker dies.
    run = uuid.uuid4().hex[:8]
    futures = {}
    for chunk in pending:
        future = client.submit(
            compute_chunk, study.source, chunk.cell, chunk.start, chunk.stop, targets[chunk.cell],
            key=f"fomc-{study.digest}-{run}-{chunk.file_name}", pure=False,
        )  # fmt: skip
        futures[future] = chunk
    try:
        for future in distributed.as_completed(futures):
            frame, seconds = future.result()
            yield futures[future], frame, seconds
    finally:
        for future in futures:
            future.cancel()
