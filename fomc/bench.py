"""``fomc bench``: the engine measured side by side with the NumPy implementation and pycaputo.

Everything is measured in one run, on this machine, on the same 9-state delayed problem
(:mod:`fomc.problems.delayed_duffing9`, a stand-in of the adaptive closed loop's size and history
access) at alpha = 0.98 and dt = 0.005 (N = 24000 is the paper's Duffing horizon, about 19 T):

1. engine throughput (trajectory-steps per second) for B in {1, 64, 1024} and N in {6000, 24000},
   and the achieved GFLOP/s of the history sums (2 sums x 2 flops per past value and state);
2. one trajectory with the NumPy implementation (N in {6000, 24000}) and with pycaputo's PECE
   (N = 6000 only: its cost grows as N^2 in Python-level work), as ratios to the engine's B = 1;
3. the bytes the sums read per second against the read bandwidth of a plain vectorised loop over
   data of one trajectory's history size (cache) and over 128 MiB per thread (memory),
   the effect of giving each trajectory its own task (B = 2 against B = 1), and the history layout
   (state-major, used, against time-major).

Compile time is excluded: each kernel is warmed up on a short run first.
"""

import platform
import time
from typing import TextIO

import numpy as np
import taichi as ti

from fomc.engine import solve
from fomc.engine.memory.full import FullMemory
from fomc.engine.pece import TASK_GRAIN
from fomc.engine.reference import rhs_function, solve_reference
from fomc.engine.runtime import ensure_runtime
from fomc.problems import get_problem
from fomc.problems.delayed_duffing9 import params_for

ALPHA = 0.98
DT = 0.005


@ti.kernel
def _stream_read(
    data: ti.types.ndarray(dtype=ti.f64, ndim=2),
    out: ti.types.ndarray(dtype=ti.f64, ndim=1),
    repeats: ti.i32,
):
    # one task per row (as in the engine); each row is read `repeats` times
    for task in range(data.shape[0] * TASK_GRAIN):
        if task % TASK_GRAIN == 0:
            row = task // TASK_GRAIN
            total = 0.0
            for _ in range(repeats):
                for k in range(data.shape[1]):
                    total += data[row, k]
            out[row] = total


def _read_bandwidth(threads: int, row_bytes: int, repeats: int) -> float:
    """GB/s of a plain vectorised read of ``threads`` rows of ``row_bytes`` each."""
    data = np.ones((threads, max(1, row_bytes // 8)))
    out = np.zeros(threads)
    _stream_read(data, out, 1)
    start = time.perf_counter()
    _stream_read(data, out, repeats)
    ti.sync()
    return data.nbytes * repeats / (time.perf_counter() - start) / 1e9


def _engine_rate(problem, batch, n_steps, memory="full", repeats=1):
    initial = np.tile(problem.default_initial_state, (batch, 1))
    initial[:, 0] += np.linspace(-0.05, 0.05, batch)
    best = np.inf
    for _ in range(repeats):
        solution = solve(
            problem, initial, params_for(DT), alpha=ALPHA, dt=DT, t_end=n_steps * DT,
            memory=memory, save_every=n_steps,
        )  # fmt: skip
        best = min(best, solution.wall_seconds)
    return batch * n_steps / best, best


def _sum_flops(batch, n_steps, n_state):
    return 2.0 * n_state * n_steps * (n_steps + 1) * batch


def _pycaputo_rate(problem, n_steps):
    from pycaputo.controller import make_fixed_controller
    from pycaputo.derivatives import CaputoDerivative
    from pycaputo.events import StepCompleted
    from pycaputo.fode import caputo
    from pycaputo.stepping import evolve

    source = rhs_function(problem, params_for(DT), dt=DT)
    initial = np.array(problem.default_initial_state)
    method = caputo.PECE(
        ds=(CaputoDerivative(ALPHA),) * problem.n_state,
        control=make_fixed_controller(DT, tstart=0.0, tfinal=n_steps * DT),
        source=source, y0=(initial,), corrector_iterations=1,
    )  # fmt: skip
    start = time.perf_counter()
    source.accept(0, initial)
    last = None
    for event in evolve(method, dtinit=DT):
        if isinstance(event, StepCompleted):
            step = int(round(event.t / DT))
            source.accept(step, event.y)
            last = event.y
    seconds = time.perf_counter() - start
    return n_steps / seconds, seconds, last


def run_benchmark(*, quick: bool = False, arch: str = "cpu", stream: TextIO) -> dict:
    info = ensure_runtime(arch)
    problem = get_problem("delayed_duffing9")
    sizes = (1000, 3000) if quick else (6000, 24000)
    batches = (1, 64) if quick else (1, 64, 1024)
    write = lambda text="": print(text, file=stream, flush=True)  # noqa: E731
    write(f"fomc bench: {problem.name} ({problem.n_state} states, delay T = 2 pi), "
          f"alpha = {ALPHA}, dt = {DT}, memory = full, PECE")  # fmt: skip
    write(f"machine: {platform.processor() or platform.machine()}, {info.threads} Taichi threads, "
          f"arch = {info.arch}, Taichi {'.'.join(map(str, ti.__version__))}, "
          f"fast_math = {info.fast_math}")  # fmt: skip
    _engine_rate(problem, 2, 50)  # compile
    _engine_rate(problem, 1, sizes[0], repeats=3)  # warm the thread pool, allocator and clocks
    results: dict = {"engine": {}, "numpy": {}, "pycaputo": {}}

    write()
    write(f"{'B':>6} {'N':>7} {'seconds':>9} {'traj-steps/s':>13} {'GFLOP/s (sums)':>15}")
    for n_steps in sizes:
        for batch in batches:
            repeats = 5 if batch * n_steps <= 2_000_000 else 1
            rate, seconds = _engine_rate(problem, batch, n_steps, repeats=repeats)
            gflops = _sum_flops(batch, n_steps, problem.n_state) / seconds / 1e9
            results["engine"][(batch, n_steps)] = rate
            write(f"{batch:>6} {n_steps:>7} {seconds:>9.3f} {rate:>13.3g} {gflops:>15.1f}")

    write()
    write("one trajectory, other implementations (ratio = engine B=1 rate / their rate):")
    for n_steps in sizes:
        start = time.perf_counter()
        solve_reference(
            problem, problem.default_initial_state, params_for(DT), alpha=ALPHA, dt=DT,
            t_end=n_steps * DT,
        )  # fmt: skip
        seconds = time.perf_counter() - start
        rate = n_steps / seconds
        results["numpy"][n_steps] = rate
        ratio = results["engine"][(1, n_steps)] / rate
        write(f"  NumPy implementation N = {n_steps:>6}: {seconds:8.2f} s, {rate:9.3g} steps/s, "
              f"engine is {ratio:6.1f}x faster")  # fmt: skip
    try:
        import pycaputo  # noqa: F401
    except ImportError:
        write("  pycaputo: not installed (pip install 'fomc[test]'), skipped")
    else:
        n_steps = sizes[0]
        rate, seconds, last = _pycaputo_rate(problem, n_steps)
        results["pycaputo"][n_steps] = rate
        ratio = results["engine"][(1, n_steps)] / rate
        check = solve(
            problem, problem.default_initial_state, params_for(DT), alpha=ALPHA, dt=DT,
            t_end=n_steps * DT, save_every=n_steps,
        ).final_state[0]  # fmt: skip
        write(f"  pycaputo PECE         N = {n_steps:>6}: {seconds:8.2f} s, {rate:9.3g} steps/s, "
              f"engine is {ratio:6.1f}x faster (final states differ by "
              f"{np.max(np.abs(check - last)):.1e})")  # fmt: skip
        write("    (pycaputo evaluates the right side through a one-trajectory Taichi kernel, "
              "like the NumPy implementation)")  # fmt: skip

    write()
    write("where the time goes:")
    n_steps = sizes[-1]
    n_state = problem.n_state
    batch = batches[1]
    rate = results["engine"][(batch, n_steps)]
    # each step reads every stored value of the history once (8 bytes per state) and two weights
    history_bytes = FullMemory().bytes_per_trajectory(n_steps, n_state)
    traffic = rate * (n_steps + 1) / 2 * (8 * n_state + 16) / 1e9
    memory_rate = _read_bandwidth(info.threads, 2**27, 1)
    cache_rate = _read_bandwidth(info.threads, history_bytes, max(1, 2**31 // history_bytes))
    results["traffic_gbs"], results["cache_read_gbs"] = traffic, cache_rate
    write(f"  read bandwidth, {info.threads} threads: {memory_rate:.1f} GB/s from memory (128 MiB "
          f"per thread), {cache_rate:.1f} GB/s from cache ({history_bytes / 2**20:.2f} MiB per "
          f"thread, one trajectory's history at N = {n_steps})")  # fmt: skip
    write(f"  history sums at B = {batch}, N = {n_steps}: {traffic:.1f} GB/s of history and weights"
          " "
          f"read = {traffic / cache_rate:.2f} of the cache read bandwidth "
          f"({traffic / memory_rate:.2f} of the memory bandwidth)")  # fmt: skip
    one = _engine_rate(problem, 1, sizes[0], repeats=5)[1]
    two = _engine_rate(problem, 2, sizes[0], repeats=5)[1]
    write(f"  one task per trajectory: B = 2 takes {two / one:.2f}x the time of B = 1 "
          f"(1.0 = both cores busy; 2.0 = one core does both)")  # fmt: skip
    _engine_rate(problem, 2, 50, memory=FullMemory(layout="time_major"))  # compile
    time_major, _ = _engine_rate(problem, batch, sizes[0], memory=FullMemory(layout="time_major"))
    state_major = results["engine"][(batch, sizes[0])]
    write(f"  history layout at B = {batch}, N = {sizes[0]}: state-major (used) "
          f"{state_major:.3g} vs time-major {time_major:.3g} traj-steps/s "
          f"({state_major / time_major:.2f}x)")  # fmt: skip
    return results
