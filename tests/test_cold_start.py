"""The compiled kernels survive a process that is killed: each kernel is written to Taichi's offline
cache right after its first launch (fomc.engine.runtime.flush_kernel_cache), not only at a normal
exit, so the next process loads it instead of compiling it again."""

import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# one tiny solve; then the process kills itself (no atexit, no Taichi finalize) when told to
SOLVE = """
import os, signal, sys, time
from fomc.engine import solve
from fomc.model.problems.relaxation import relaxation_problem

start = time.perf_counter()
solution = solve(relaxation_problem(2), [1.0, 0.5], [1.0], alpha=0.9, dt=0.1, t_end=1.0)
print(f"first launch {time.perf_counter() - start:.2f} s", flush=True)
assert solution.counters["wall_includes_compile"]
if sys.argv[1] == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
"""


def _run(mode: str, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TI_OFFLINE_CACHE_FILE_PATH": str(cache),
           "FOMC_THREADS": "1"}  # fmt: skip
    return subprocess.run([sys.executable, "-c", SOLVE, mode], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=600)  # fmt: skip


def _kernel_files(cache: Path) -> dict[str, int]:
    """Taichi's cached kernels (``*.tic``, one per compiled kernel) and their mtimes [ns]."""
    return {path.name: path.stat().st_mtime_ns for path in cache.rglob("*.tic")}


def test_kernel_cache_survives_a_kill(tmp_path):
    cache = tmp_path / "ticache"
    killed = _run("kill", cache)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert "first launch" in killed.stdout
    written = _kernel_files(cache)
    assert written, f"a killed process left no compiled kernel in {cache}"
    assert any(path.name.endswith(".tcb") for path in cache.rglob("*")), "no cache metadata"

    # the next process finds the kernel: it loads it, so nothing is compiled and rewritten
    again = _run("exit", cache)
    assert again.returncode == 0, again.stderr
    assert _kernel_files(cache) == written, (killed.stdout, again.stdout)
