"""The compiled kernels survive a process that is killed: each kernel is written to Taichi's offline
cache right after its first launch (fomc.engine.runtime.keep_compiled_kernels), not only at a
normal exit, so the next process loads it instead of compiling it again; and a process whose
kernels all come from the cache does not restart Taichi to write them (the restart would make it
build every kernel's IR again)."""

import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# A closed loop: its compile (1-2 s) and its load from the cache (4-35 ms) lie on either side of
# KEEP_AFTER_SECONDS (0.1 s) by a wide margin; a 2-state relaxation compiles in 0.06-0.2 s.
LOOP = """
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.loop import run_loop
from fomc.model.plants import get_plant

def loop():
    duffing = get_plant("duffing")
    return run_loop(duffing, Adaptive(t_on=0.0), initial_states=[[0.15, 0.1], [0.2, 0.0]],
                    alpha=0.98, dt=0.01, t_end=0.1, period=duffing.period)
"""

# one small solve; then the process kills itself (no atexit, no Taichi finalize) when told to
SOLVE = LOOP + """
import os, signal, sys, time
import taichi as ti
from fomc.engine.runtime import ensure_runtime

ensure_runtime("cpu")
program = ti.lang.impl.get_runtime().prog
start = time.perf_counter()
solution = loop()
print(f"first launch {time.perf_counter() - start:.2f} s", flush=True)
assert solution.counters["wall_includes_compile"]
print("restarted" if ti.lang.impl.get_runtime().prog is not program else "same runtime", flush=True)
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


def test_a_process_whose_kernels_are_cached_restarts_nothing(tmp_path):
    cache = tmp_path / "ticache"
    first = _run("exit", cache)
    assert first.returncode == 0, first.stderr
    assert "restarted" in first.stdout  # it compiled: it wrote the cache at once
    written = _kernel_files(cache)
    again = _run("exit", cache)
    assert again.returncode == 0, again.stderr
    assert "same runtime" in again.stdout, again.stdout  # loaded: nothing to write, no restart
    assert _kernel_files(cache) == written


STUDY = """\
study = {name = "killed", seed = 3, trajectories = 400}
plant = {system = "duffing", harmonics = 8}
time = {dt = 0.01, t_end = "3T", control_on = "1T"}
metrics = {steady_window = "1T"}
engine = {samples = 1, chunk = 1}
[controllers.linear]
kind = "linear"
"""


def test_a_study_killed_after_its_kernels_compiled_leaves_them_to_the_next_run(tmp_path):
    """`fomc run` killed (SIGKILL) once its first chunk is written: its study kernel (and the
    orbit search's) are in the cache; `fomc run --resume` then compiles nothing (no kernel file
    written or rewritten) and finishes the study."""
    import time

    study, out = tmp_path / "killed.toml", tmp_path / "store"
    study.write_text(STUDY)
    cache = tmp_path / "ticache"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TI_OFFLINE_CACHE_FILE_PATH": str(cache),
           "FOMC_CACHE_DIR": str(tmp_path / "fomc-cache"), "FOMC_THREADS": "1"}  # fmt: skip
    command = [sys.executable, "-m", "fomc", "run", str(study), "--out", str(out), "--quiet",
               "--no-report"]  # fmt: skip
    run = subprocess.Popen(command, env=env, cwd=ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 600
        while not list((out / "chunks").glob("*.parquet")) and run.poll() is None:
            assert time.monotonic() < deadline, "no chunk written in 600 s"
            time.sleep(0.02)
        run.send_signal(signal.SIGKILL)
        _, stderr = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == -signal.SIGKILL, f"the run ended before the kill: {stderr}"
    assert not (out / "trajectories.parquet").exists()
    written = _kernel_files(cache)
    assert written, f"a killed run left no compiled kernel in {cache}"

    resumed = subprocess.run([*command, "--resume"], env=env, cwd=ROOT, capture_output=True,
                             text=True, timeout=600)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "trajectories.parquet").exists()
    assert _kernel_files(cache) == written, "the resumed run compiled a kernel again"


# two kernels compiled inside keeping_deferred(): no restart inside, one when it ends
DEFERRED = LOOP + """
import os, signal
import taichi as ti
from fomc.engine import solve
from fomc.engine.runtime import ensure_runtime, keeping_deferred
from fomc.model.problems import get_problem

ensure_runtime("cpu")
program = lambda: ti.lang.impl.get_runtime().prog
start = program()
with keeping_deferred():
    loop()
    duffing = get_problem("duffing_open_loop")
    solve(duffing, [0.1, 0.2], duffing.default_params, alpha=0.98, dt=0.01, t_end=0.1)
    print("inside:", "same runtime" if program() is start else "restarted", flush=True)
print("after:", "same runtime" if program() is start else "restarted", flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_kernels_compiled_in_a_deferred_block_are_kept_once_when_it_ends(tmp_path):
    cache = tmp_path / "ticache"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TI_OFFLINE_CACHE_FILE_PATH": str(cache),
           "FOMC_THREADS": "1"}  # fmt: skip
    killed = subprocess.run([sys.executable, "-c", DEFERRED], capture_output=True, text=True,
                            env=env, cwd=ROOT, timeout=600)  # fmt: skip
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    assert "inside: same runtime" in killed.stdout, killed.stdout
    assert "after: restarted" in killed.stdout, killed.stdout
    assert len(_kernel_files(cache)) == 2, _kernel_files(cache)  # both, though killed
