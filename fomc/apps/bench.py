"""``fomc bench``: the engine's memory strategies side by side, and against NumPy and pycaputo.

Everything is measured in one run, on this machine, on the same system: the paper's 9-state
adaptive closed loop of the FO Duffing oscillator (2 plant states, 4 theta_hat, k_hat and the two
I^a e integrals; x(t - T) and u(t - T) read from the history), alpha = 0.98, the paper's
disturbance 0.2 cos 2t, dt = T / 1257 (0.005 adjusted so that T = 2 pi is a whole number of steps;
N = 24000 is the paper's Duffing horizon, about 19 T). Compile time is excluded (every kernel is
warmed up on a short run first). Sections:

1. full against compressed memory at N in {6000, 24000, 96000}, as trajectory-steps per second,
   their ratio, and the growth exponent of the cost of one trajectory in N (a least-squares fit
   of log seconds on log N): 2 for full memory, 1 for memory whose cost per step is constant;
2. the compressed memory's price and accuracy against its tolerance: L, K, the achieved weight
   error, the rate, and the largest state difference from full memory over N = 6000 steps;
3. one trajectory with the NumPy implementation and with pycaputo's PECE (both full memory,
   N = 6000), as ratios to the engine's rate on one trajectory and on a batch;
4. two engine choices: one task per trajectory (B = 2 against B = 1) and the full memory's
   history layout (state-major, used, against time-major);
5. both controllers as a study runs them (metrics observed in the kernel, the nominal UPO as
   the reference), at the paper's horizon;
6. the targets of the fast-memory issue, each marked met or not (full run only).
"""

import math
import platform
import time
from dataclasses import dataclass
from typing import TextIO

import numpy as np
import taichi as ti

from fomc.engine.memory.full import FullMemory
from fomc.engine.reference import rhs_function, solve_reference
from fomc.engine.runtime import ensure_runtime
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.disturbance import Disturbance
from fomc.model.loop import closed_loop, run_loop
from fomc.model.setup import LoopSetup, resolve_setup

TOLERANCE = 1e-10
#: Batch sizes per N: full memory costs O(N^2) per trajectory, so it runs fewer.
FULL_BATCH = {6000: 64, 24000: 16, 96000: 2, 1000: 8, 4000: 4}
COMPRESSED_BATCH = 256


@dataclass
class _Setup:
    loop: LoopSetup  # the paper's Duffing loop, every default filled in (each run sets its N)

    # the first controller (the adaptive one) is the one sections 1-4 time
    arch: str

    @property
    def plant(self):
        return self.loop.plant

    @property
    def settings(self) -> Adaptive:
        return self.loop.controllers[0]

    @property
    def period(self) -> float:
        return self.loop.period

    @property
    def dt(self) -> float:
        return self.loop.dt

    @property
    def disturbance(self) -> Disturbance:
        return self.loop.disturbance

    def initial_states(self, batch: int) -> np.ndarray:
        x0 = np.tile(self.plant.initial_state, (batch, 1))
        x0[:, 0] += np.linspace(-0.05, 0.05, batch)
        return x0

    def run(self, batch: int, n_steps: int, memory, save_every: int | None = None):
        return run_loop(
            self.plant, self.settings, initial_states=self.initial_states(batch),
            alpha=self.loop.alpha, dt=self.dt, t_end=n_steps * self.dt,
            disturbances=self.disturbance, period=self.period, memory=memory,
            save_every=save_every or n_steps, arch=self.arch,
        )  # fmt: skip


def _setup(arch: str) -> _Setup:
    """The paper's scenario of the FO Duffing oscillator under the adaptive (and, for section 5,
    the linear) controller: its order, T = 2 pi, the plant's step and disturbance
    (:func:`fomc.model.setup.resolve_setup`)."""
    from fomc.model.controllers.linear import Linear

    return _Setup(resolve_setup("duffing", controllers=(Adaptive(), Linear())), arch)


def _rate(setup: _Setup, batch: int, n_steps: int, memory, repeats: int = 1):
    """(trajectory-steps per second, seconds, solution) of the best of ``repeats`` runs."""
    best, solution = math.inf, None
    for _ in range(repeats):
        solution = setup.run(batch, n_steps, memory)
        best = min(best, solution.wall_seconds)
    return batch * n_steps / best, best, solution


def _exponent(sizes, seconds_per_trajectory) -> float:
    return float(np.polyfit(np.log(sizes), np.log(seconds_per_trajectory), 1)[0])


def _pycaputo_rate(setup: _Setup, n_steps: int):
    from pycaputo.controller import make_fixed_controller
    from pycaputo.derivatives import CaputoDerivative
    from pycaputo.events import StepCompleted
    from pycaputo.fode import caputo
    from pycaputo.stepping import evolve

    loop = closed_loop(setup.plant, Adaptive, setup.period)
    initial = loop.initial_state(setup.settings, setup.initial_states(1)[0])
    row = loop.params_row(
        setup.settings, theta=setup.loop.theta, constants=setup.loop.constants,
        disturbance=setup.disturbance, dt=setup.dt, context=None,
    )  # fmt: skip
    source = rhs_function(loop.problem, row, dt=setup.dt)
    method = caputo.PECE(
        ds=(CaputoDerivative(setup.loop.alpha),) * loop.problem.n_state,
        control=make_fixed_controller(setup.dt, tstart=0.0, nsteps=n_steps),
        source=source, y0=(initial,), corrector_iterations=1,
    )  # fmt: skip
    start = time.perf_counter()
    source.accept(0, initial)
    last = None
    for event in evolve(method, dtinit=setup.dt):
        if isinstance(event, StepCompleted):
            source.accept(int(round(event.t / setup.dt)), event.y)
            last = event.y
    return n_steps / (time.perf_counter() - start), last


def _study_rates(setup: _Setup, n_steps: int, batch: int, memory) -> dict:
    """Both controllers as a study runs them: metrics observed in the kernel, the nominal UPO as
    the reference (and the linear controller's target)."""
    from fomc.metrics import in_kernel as loop_metrics
    from fomc.model.controllers.base import Context
    from fomc.orbits import find_orbits

    plant = setup.plant
    loop = setup.loop
    orbit = find_orbits(
        plant, alpha=loop.alpha, period=loop.period, theta=loop.nominal_theta,
        constants=loop.constants, dt=loop.dt_requested,
    ).target  # fmt: skip
    context = Context(orbit=orbit, alpha=loop.alpha, nominal_theta=loop.nominal_theta,
                      constants=loop.constants)  # fmt: skip
    observe = loop_metrics.LoopMetrics(
        loop_metrics.MetricSettings(loop.tolerance, loop.steady_steps), orbit
    )
    rates = {}
    for controller in loop.controllers:  # the adaptive and the linear controller
        for count, steps in ((2, 50), (batch, n_steps)):  # compile, then measure
            solution = run_loop(
                plant, controller, initial_states=setup.initial_states(count),
                alpha=loop.alpha, dt=setup.dt, t_end=steps * setup.dt,
                disturbances=setup.disturbance, period=setup.period, context=context,
                save_every=steps, memory=memory, observe=observe,
                arch=setup.arch,
            )  # fmt: skip
        rates[controller.name] = batch * n_steps / solution.wall_seconds
    return rates


def run_benchmark(
    *, quick: bool = False, arch: str = "cpu", tolerance: float = TOLERANCE, stream: TextIO
) -> dict:
    info = ensure_runtime(arch)
    setup = _setup(arch)
    compressed = {"kind": "compressed", "tolerance": tolerance}
    sizes = (1000, 4000) if quick else (6000, 24000, 96000)
    compressed_batch = 32 if quick else COMPRESSED_BATCH
    write = lambda text="": print(text, file=stream, flush=True)  # noqa: E731
    n_state = closed_loop(setup.plant, Adaptive, setup.period).problem.n_state
    write(f"fomc bench: FO Duffing + adaptive controller ({n_state} states, delay T = 2 pi), "
          f"alpha = {setup.loop.alpha}, dt = T/{round(setup.period / setup.dt)} = "
          f"{setup.dt:.6f}, PECE")  # fmt: skip
    write(f"machine: {platform.processor() or platform.machine()}, {info.threads} Taichi threads, "
          f"arch = {info.arch}, Taichi {'.'.join(map(str, ti.__version__))}, "
          f"fast_math = {info.fast_math}")  # fmt: skip
    for memory in ("full", compressed):  # compile both kernels, warm the pool and the clocks
        setup.run(2, 50, memory)
        setup.run(2, sizes[0], memory)
    results: dict = {"full": {}, "compressed": {}, "arch": arch, "threads": info.threads}

    write()
    write(f"1. full vs compressed memory (tolerance {tolerance:g}), compile time excluded")
    write(f"{'N':>7} {'memory':>11} {'B':>5} {'seconds':>9} {'traj-steps/s':>13} "
          f"{'bytes/traj':>11} {'compressed/full':>16}")  # fmt: skip
    reference = None
    for n_steps in sizes:
        rows = {}
        for name, memory, batch in (
            ("full", "full", FULL_BATCH[n_steps]),
            ("compressed", compressed, compressed_batch),
        ):
            repeats = 3 if name == "compressed" or n_steps == sizes[0] else 1
            rate, seconds, solution = _rate(setup, batch, n_steps, memory, repeats)
            rows[name] = (rate, seconds, batch, solution)
            results[name][n_steps] = {"rate": rate, "seconds_per_trajectory": seconds / batch}
        for name, (rate, seconds, batch, solution) in rows.items():
            ratio = f"{rate / rows['full'][0]:16.1f}" if name == "compressed" else ""
            write(f"{n_steps:>7} {name:>11} {batch:>5} {seconds:>9.3f} {rate:>13.3g} "
                  f"{solution.counters['memory_bytes'] // batch:>11} {ratio}")  # fmt: skip
        if reference is None:
            reference = rows["full"][3]
    for name in ("full", "compressed"):
        per_trajectory = [results[name][n]["seconds_per_trajectory"] for n in sizes]
        results[name]["exponent"] = _exponent(sizes, per_trajectory)
    write(
        f"  cost of one trajectory grows as N^{results['full']['exponent']:.2f} with full "
        f"memory and N^{results['compressed']['exponent']:.2f} with compressed memory"
    )

    write()
    n_check = sizes[0]
    write(f"2. compressed memory against its tolerance at N = {sizes[1]} (rate, B = "
          f"{compressed_batch}) and N = {n_check} (state error vs full, B = "
          f"{FULL_BATCH[n_check]})")  # fmt: skip
    write(f"{'tolerance':>10} {'L':>3} {'K':>3} {'weight error':>13} {'traj-steps/s':>13} "
          f"{'max |y - y_full|':>17}")  # fmt: skip
    results["tolerances"] = {}
    for value in (1e-6, 1e-8, 1e-10, 1e-12):
        memory = {"kind": "compressed", "tolerance": value}
        setup.run(2, 50, memory)
        rate, _, solution = _rate(setup, compressed_batch, sizes[1], memory)
        check = setup.run(FULL_BATCH[n_check], n_check, memory)
        difference = float(np.max(np.abs(check.final_state - reference.final_state)))
        described = solution.memory
        results["tolerances"][value] = {"rate": rate, "state_error": difference, **described}
        write(f"{value:>10.0e} {described['exact_steps']:>3} {described['modes']:>3} "
              f"{described['max_relative_weight_error']:>13.2e} {rate:>13.3g} "
              f"{difference:>17.2e}")  # fmt: skip

    write()
    write(f"3. one trajectory, other implementations (full memory, N = {n_check})")
    engine_one, _, one = _rate(setup, 1, n_check, compressed, repeats=3)
    engine_batch = results["compressed"][n_check]["rate"]
    start = time.perf_counter()
    loop = closed_loop(setup.plant, Adaptive, setup.period)
    row = loop.params_row(
        setup.settings, theta=setup.loop.theta, constants=setup.loop.constants,
        disturbance=setup.disturbance, dt=setup.dt, context=None,
    )  # fmt: skip
    initial = loop.initial_state(setup.settings, setup.initial_states(1)[0])
    _, numpy_y = solve_reference(
        loop.problem, initial, row, alpha=setup.loop.alpha, dt=setup.dt, t_end=n_check * setup.dt
    )
    numpy_rate = n_check / (time.perf_counter() - start)
    results["numpy"] = numpy_rate
    full_one = setup.run(1, n_check, "full").final_state[0]
    write(f"  NumPy implementation: {numpy_rate:9.3g} steps/s; the engine (compressed) is "
          f"{engine_one / numpy_rate:7.1f}x faster on one trajectory, "
          f"{engine_batch / numpy_rate:7.0f}x in trajectory-steps/s at B = {compressed_batch} "
          f"(final states: NumPy vs engine full {np.max(np.abs(numpy_y[-1] - full_one)):.1e}, "
          f"vs compressed {np.max(np.abs(numpy_y[-1] - one.final_state[0])):.1e})")  # fmt: skip
    try:
        import pycaputo  # noqa: F401
    except ImportError:
        write("  pycaputo: not installed (pip install 'fomc[test]'), skipped")
    else:
        pycaputo_rate, last = _pycaputo_rate(setup, n_check)
        results["pycaputo"] = pycaputo_rate
        write(f"  pycaputo PECE:        {pycaputo_rate:9.3g} steps/s; the engine (compressed) is "
              f"{engine_one / pycaputo_rate:7.1f}x faster on one trajectory, "
              f"{engine_batch / pycaputo_rate:7.0f}x in trajectory-steps/s at B = "
              f"{compressed_batch} (final states: pycaputo vs engine full "
              f"{np.max(np.abs(last - full_one)):.1e})")  # fmt: skip
    write("  (both evaluate the right side through a one-trajectory Taichi kernel, so that the "
          "dynamics exist once)")  # fmt: skip

    write()
    write("4. engine choices")
    # full memory: a compressed run of one trajectory is over before the thread pool has woken
    n_tasks = sizes[1]  # long enough (0.4 s) that scheduling noise does not matter
    one = _rate(setup, 1, n_tasks, "full", repeats=3)[1]
    two = _rate(setup, 2, n_tasks, "full", repeats=3)[1]
    results["two_over_one"] = two / one
    write(f"  one task per trajectory (full memory, N = {n_tasks}): B = 2 takes {two / one:.2f}x "
          f"the time of B = 1 "
          f"(1.0 = both cores busy; 2.0 = one core does both)")  # fmt: skip
    time_major_memory = FullMemory(layout="time_major")
    setup.run(2, 50, time_major_memory)
    batch = FULL_BATCH[n_check]
    time_major = _rate(setup, batch, n_check, time_major_memory)[0]
    state_major = results["full"][n_check]["rate"]
    results["layout_ratio"] = state_major / time_major
    write(f"  full-memory history layout at B = {batch}, N = {n_check}: state-major (used) "
          f"{state_major:.3g} vs time-major {time_major:.3g} traj-steps/s "
          f"({state_major / time_major:.2f}x)")  # fmt: skip

    write()
    n_study, batch = (sizes[-1], 64) if quick else (24000, 1024)
    write(f"5. study kernels: in-kernel metrics, compressed memory, N = {n_study}, B = {batch}")
    results["study"] = _study_rates(setup, n_study, batch, compressed)
    for name, rate in results["study"].items():
        write(f"  {name:>9}: {rate:9.3g} traj-steps/s")

    if not quick:
        write()
        write("6. targets (fast-memory issue, 9-state adaptive closed loop, N = 24000)")
        rate = results["tolerances"][1e-10]["rate"]
        ratio = rate / results["full"][24000]["rate"]
        exponent = results["compressed"]["exponent"]
        for text, met in (
            (
                f"compressed at tolerance 1e-10: {rate:.3g} traj-steps/s (target >= 3e6)",
                rate >= 3e6,
            ),
            (f"compressed / full: {ratio:.1f}x (target >= 30x)", ratio >= 30),
            (
                f"growth exponent of compressed cost: {exponent:.2f} (target <= 1.1)",
                exponent <= 1.1,
            ),
        ):
            write(f"  [{'met' if met else 'NOT MET'}] {text}")
    return results
