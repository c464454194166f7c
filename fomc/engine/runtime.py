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
* ``cfg_optimization = False``: Taichi's own control-flow-graph passes (store forwarding and dead
  store elimination on its IR) took most of a closed-loop kernel's compile time (adaptive study
  kernel: 8.6 s with them, 2.3 s without, ``fomc bench`` section 7); LLVM's own passes, which run
  after them anyway, do the same work, and the kernel's rate stays within the machine's noise
  (the same section times it under both settings). Results move in the last digits, as with any
  change of the generated code (README, "What the speed changes moved").
* ``opt_level = 0``: turns off Taichi's whole-kernel common-subexpression pass as well, whose cost
  grows faster than the kernel: with the compressed memory's modes unrolled (K' x n_state updates
  in one block) it took 9.3 of the bare compressed loop's 12.4 s of compile, against 4.7 s for the
  whole compile without it (``python scripts/compile_profile.py --opt-level 1`` and without the
  option: Taichi's scoped profiler); LLVM eliminates common subexpressions itself afterwards.
  ``fomc bench`` section 7 times both settings and the rate under each.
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
_options: dict | None = None  # what ti.init was given, for flush_kernel_cache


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


def ensure_runtime(arch: str | None = None, threads: int | None = None) -> RuntimeInfo:
    """Start Taichi once; later calls must ask for the same arch (Taichi holds one per process).

    ``arch`` None: the backend already started, else "cpu". A command line that takes
    ``--arch`` starts the runtime with it first; everything after it then runs there.
    """
    global _current
    if arch is None:
        arch = _current.arch if _current is not None else "cpu"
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
        cfg_optimization=False,  # compile time (module docstring)
        opt_level=0,  # compile time (module docstring)
        unrolling_limit=0,  # fomc unrolls on purpose (the compressed memory's modes): no warning
        enable_fallback=False,
        log_level="warn",
    )
    with contextlib.redirect_stdout(io.StringIO()):
        if arch == "cuda" and (reason := cuda_unavailable()) is not None:
            raise FomcInputError("arch", arch, f"an available backend ({reason})")
        try:
            ti.init(**options)
        except RuntimeError as error:
            raise FomcInputError("arch", arch, f"an available backend ({error})") from None
        if ti.lang.impl.current_cfg().arch != options["arch"]:
            raise FomcInputError("arch", arch, "an available backend (Taichi did not start it)")
    global _options
    _current, _options = RuntimeInfo(arch=arch, threads=threads), options
    return _current


def flush_kernel_cache(**overrides) -> None:
    """Write every kernel compiled so far in this process to Taichi's offline cache, now.

    Taichi 1.7 writes its disk cache only when its program is finalized: at a normal exit (or a
    new ``ti.init``). A run ended by a kill (Ctrl-C twice, a batch system's time limit, a Dask
    worker's nanny) would leave nothing, and the next run would compile everything again. Taichi
    binds no call that writes the cache alone, so this starts the runtime again with the same
    settings: ``ti.init`` finalizes the old program, which writes the cache, and every kernel
    reloads from it on its next launch. fomc passes numpy arrays to its kernels and keeps no
    Taichi fields, so nothing but compiled code is dropped. Does nothing before
    :func:`ensure_runtime`. ``overrides`` start the new runtime with other Taichi settings (only
    ``fomc bench`` does, to time a previous setting beside the current one; the next flush
    without them restores fomc's own).
    """
    if _options is None:
        return
    with contextlib.redirect_stdout(io.StringIO()):  # ti.init's "[Taichi] Starting on ..." line
        ti.init(**{**_options, **overrides})


#: Compile time [s] since Taichi last started above which :func:`keep_compiled_kernels` writes the
#: disk cache. Taichi counts loading a kernel from the cache as compile time too: 4-35 ms here for
#: fomc's kernels, the closed loop's included; compiling a closed loop takes 1-2.5 s (its
#: smallest kernel, a 2-state relaxation, 0.06-0.2 s, which may then go unkept: a kill loses at
#: most that). What a kill can lose is below this.
KEEP_AFTER_SECONDS = 0.1


def compile_seconds_since_start() -> float:
    """Seconds Taichi's program spent compiling (or loading from the disk cache) kernels since
    it started, i.e. since the last :func:`flush_kernel_cache`; 0 before :func:`ensure_runtime`."""
    if _options is None:
        return 0.0
    return float(ti.lang.impl.get_runtime().prog.get_total_compilation_time())


_keeping_deferred = 0  # depth of keeping_deferred() blocks


@contextlib.contextmanager
def keeping_deferred():
    """Within the block, :func:`keep_compiled_kernels` waits: the kernels compiled in it are
    written once, when it ends. For a short stretch that compiles several kernels and launches
    them again (the orbit search: two kernels, each launched two or three times in about 2 s),
    one restart of Taichi instead of one per kernel, and no rebuilding of a kernel's IR after each;
    a kill inside the block loses at most what it compiled."""
    global _keeping_deferred
    _keeping_deferred += 1
    try:
        yield
    finally:
        _keeping_deferred -= 1
        if _keeping_deferred == 0:
            keep_compiled_kernels()


def keep_compiled_kernels() -> bool:
    """:func:`flush_kernel_cache` if kernels were compiled since Taichi last started; True if it
    flushed (never inside :func:`keeping_deferred`).

    A flush restarts Taichi, after which every kernel of the process is built again from its
    source at its next launch (its Taichi IR, then loaded from the disk cache: 0.3-1.5 s for a
    closed-loop kernel). When every kernel launched since the last start came from the disk
    cache there is nothing to keep, so a run whose kernels are all cached restarts nothing.
    """
    if _keeping_deferred or compile_seconds_since_start() < KEEP_AFTER_SECONDS:
        return False
    flush_kernel_cache()
    return True


def cuda_unavailable() -> str | None:
    """Why Taichi cannot run on a CUDA GPU here (None when it can, as far as can be told)."""
    import ctypes.util

    # asked in this order so that a machine without a driver gets no warnings from Taichi's C++
    if ctypes.util.find_library("cuda") is None and not os.path.exists("/dev/nvidiactl"):
        return "no NVIDIA GPU driver on this machine: libcuda.so not found"
    if not ti._lib.core.with_cuda():
        return "Taichi cannot load CUDA here"
    return None


def current_runtime() -> RuntimeInfo | None:
    return _current
