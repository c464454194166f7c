"""One Taichi runtime per process, initialised once with the settings every fomc kernel assumes.

Settings (fixed, so that results are reproducible bit for bit on a given machine and build):

* ``default_fp = f64``: every state, weight and sum is double precision.
* ``fast_math = True``: lets LLVM vectorise the history sums (a floating-point reduction may only be
  vectorised if it may be reassociated). It changes results in the last digits compared with a
  strictly sequential sum, but the generated code is fixed for a given kernel, so a trajectory's
  result does not depend on the batch, the thread count or the run. Because fast-math also lets the
  compiler assume there are no NaNs or infinities, finiteness is tested on the bit pattern
  (:func:`fomc.engine.problem.is_finite`), never with a float comparison.
* ``cpu_max_num_threads``: ``FOMC_THREADS`` from the environment, else the number of CPUs.
"""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
import taichi as ti  # noqa: E402

from fomc.errors import FomcInputError  # noqa: E402

ARCHES = ("cpu", "cuda")


@dataclass(frozen=True)
class RuntimeInfo:
    """What the process's Taichi runtime was started with."""

    arch: str
    threads: int
    fast_math: bool = True


_current: RuntimeInfo | None = None


def default_threads() -> int:
    value = os.environ.get("FOMC_THREADS")
    if value is None:
        return os.cpu_count() or 1
    try:
        threads = int(value)
    except ValueError:
        threads = 0
    if threads < 1:
        raise FomcInputError("FOMC_THREADS", value, "an integer >= 1")
    return threads


def ensure_runtime(arch: str = "cpu", threads: int | None = None) -> RuntimeInfo:
    """Start Taichi once; later calls must ask for the same arch (Taichi holds one per process)."""
    global _current
    if arch not in ARCHES:
        raise FomcInputError("arch", arch, " or ".join(ARCHES))
    if _current is not None:
        if _current.arch != arch:
            raise FomcInputError(
                "arch", arch, f"{_current.arch!r}: this process already runs Taichi on it"
            )
        return _current
    threads = default_threads() if threads is None else threads
    if threads < 1:
        raise FomcInputError("threads", threads, "an integer >= 1")
    options = dict(
        arch=ti.cpu if arch == "cpu" else ti.cuda,
        default_fp=ti.f64,
        default_ip=ti.i32,
        fast_math=True,
        cpu_max_num_threads=threads,
        offline_cache=True,
        enable_fallback=False,
        log_level="warn",
    )
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            ti.init(**options)
        except RuntimeError as error:
            raise FomcInputError("arch", arch, f"an available backend ({error})") from None
    _current = RuntimeInfo(arch=arch, threads=threads)
    return _current


def current_runtime() -> RuntimeInfo | None:
    return _current
