"""``fomc bench``: the engine's memory strategies side by side, and against NumPy and pycaputo.

Everything is measured in one run, on this machine, on the same system: the paper's 9-state
adaptive closed loop of the FO Duffing oscillator (2 plant states, 4 theta_hat, k_hat and the two
I^a e integrals; x(t - T) and u(t - T) read from the history), alpha = 0.98, the paper's
disturbance 0.2 cos 2t, dt = T / 1257 (0.005 adjusted so that T = 2 pi is a whole number of steps;
N = 24000 is the paper's Duffing horizon, about 19 T). Compile time is excluded from every rate
(every kernel is compiled and warmed up before the first measurement) and reported on its own.
Sections:

0. the machine's peak: multiply-adds on independent values in registers, vectorised, on every
   Taichi thread (Taichi's JIT emits no fused multiply-add), in GFLOP/s; every rate below is also
   given as GFLOP/s of the arithmetic the engine does for it (:func:`counted_flops`) and as a
   share of this peak;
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
   the reference), at the paper's horizon, against the previous design of the reference orbit
   (its series evaluated at every step: the code path of an orbit that does not repeat after T,
   measured on the same orbit with its period moved by 1e-9), the two in turn, best of three;
6. the targets of the speed issue and of the fast-memory issue, each marked met or not (full run
   only);
7. the compile time of every kernel timed above: its first launch after Taichi starts again on
   an empty disk cache of the bench's own, with fomc's Taichi settings and with the previous
   ones (:data:`PREVIOUS_TAICHI`), and the adaptive study kernel's rate under each (full run
   only).
"""

import contextlib
import dataclasses
import math
import os
import platform
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

import numpy as np
import taichi as ti

from fomc.engine.memory.full import FullMemory
from fomc.engine.pece import TASK_GRAIN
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
    """(trajectory-steps per second, seconds, solution) of the best of ``repeats`` runs, after
    two untimed runs of 2 trajectories (:func:`_ready`)."""
    _ready(lambda: setup.run(2, n_steps, memory))
    best, solution = math.inf, None
    for _ in range(repeats):
        solution = setup.run(batch, n_steps, memory)
        best = min(best, solution.wall_seconds)
    return batch * n_steps / best, best, solution


def _ready(launch: Callable) -> None:
    """Launch twice, untimed: the compressed memory's kernel depends on its number of modes,
    which depends on N and the tolerance, so a size not launched before compiles a kernel of its
    own, and the first launch after a compile loads every kernel again (the restart that keeps
    the compiled ones on disk: fomc.engine.runtime.keep_compiled_kernels)."""
    launch()
    launch()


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


class _Study:
    """Both controllers as a study runs them: metrics observed in the kernel, the nominal UPO as
    the reference (and the linear controller's target). ``previous=True``: the same orbit with
    its period moved by 1e-9 relative, which the table of one period no longer stands for, so
    that the law and the observer evaluate its series at every step (the previous design)."""

    def __init__(self, setup: _Setup) -> None:
        from fomc.metrics import in_kernel as loop_metrics
        from fomc.model.controllers.base import Context
        from fomc.orbits import find_orbits

        self.setup = setup
        loop = setup.loop
        orbit = find_orbits(
            setup.plant, alpha=loop.alpha, period=loop.period, theta=loop.nominal_theta,
            constants=loop.constants, dt=loop.dt_requested,
        ).target  # fmt: skip
        self.inputs = {}
        for previous in (False, True):
            reference = dataclasses.replace(orbit, period=orbit.period * (1 + 1e-9 * previous))
            context = Context(orbit=reference, alpha=loop.alpha, nominal_theta=loop.nominal_theta,
                              constants=loop.constants)  # fmt: skip
            settings = loop_metrics.MetricSettings(loop.tolerance, loop.steady_steps)
            self.inputs[previous] = (context, loop_metrics.LoopMetrics(settings, reference))

    def run(self, controller, batch: int, n_steps: int, memory, previous: bool = False):
        setup = self.setup
        context, observe = self.inputs[previous]
        return run_loop(
            setup.plant, controller, initial_states=setup.initial_states(batch),
            alpha=setup.loop.alpha, dt=setup.dt, t_end=n_steps * setup.dt,
            disturbances=setup.disturbance, period=setup.period, context=context,
            save_every=n_steps, memory=memory, observe=observe, arch=setup.arch,
        )  # fmt: skip


def study_rates(study: _Study, batch: int, n_steps: int, memory, repeats: int = 3) -> dict:
    """{controller: (rate, previous design's rate, last solution)}: the two designs in turn,
    best of ``repeats`` each (on a shared machine a load change otherwise lands on one of them)."""
    out = {}
    for controller in study.setup.loop.controllers:
        best = {False: math.inf, True: math.inf}
        for previous in (False, True):
            _ready(lambda c=controller, p=previous: study.run(c, 2, n_steps, memory, p))
        for _ in range(repeats):
            for previous in (False, True):
                solution = study.run(controller, batch, n_steps, memory, previous)
                best[previous] = min(best[previous], solution.wall_seconds)
        out[controller.name] = (batch * n_steps / best[False], batch * n_steps / best[True],
                                solution)  # fmt: skip
    return out


def counted_flops(memory: dict, n_state: int, n_steps: int) -> float:
    """Floating-point operations per trajectory-step that ``fomc bench`` counts: the engine's own
    arithmetic, i.e. the memory's two sums and updates and the PECE combination (6 per component:
    y_0 + h^a/Gamma(a+1) P, y_0 + h^a/Gamma(a+2) C, and the corrector's + h^a/Gamma(a+2) f), not
    the right-hand side, the control law or the observer (problem-specific, with libm calls).

    full memory: step n sums n + 1 past values into two sums (2 multiplies, 2 adds each): 2 (N + 1)
    per component on average over N steps. compressed: 4 for f_0, 4 per exact step (L) and 6 per
    mode (K: e^-s H + f, and its two weighted sums)."""
    if memory["kind"] == "full":
        per_component = 2.0 * (n_steps + 1)
    else:
        per_component = 4.0 + 4.0 * memory["exact_steps"] + 6.0 * memory["modes"]
    return n_state * (per_component + 6.0)


def peak_gflops(threads: int, arch: str = "cpu", repeats: int = 5) -> float:
    """The machine's multiply-add rate from a Taichi kernel: 128 independent values per task,
    each multiplied and added to in turn (no fused multiply-add: Taichi's JIT emits none), one task
    per thread on a CPU (as the engine runs trajectories), 2^16 GPU threads on CUDA; best of
    ``repeats`` of about 0.1-0.2 s each (runs of a few ms gave 48-56 GFLOP/s on a virtual machine
    where these give 104, and the engine's history sum then showed over 100 % of that "peak"),
    GFLOP/s."""
    values, rounds = 128, 20_000_000
    grain = TASK_GRAIN if arch == "cpu" else 1
    tasks = threads if arch == "cpu" else 1 << 16

    @ti.kernel
    def multiply_add(out: ti.types.ndarray(dtype=ti.f64, ndim=1), rounds: ti.i32, scale: ti.f64):
        for task in range(out.shape[0] * grain):
            if task % grain == 0:
                a = ti.Vector.zero(ti.f64, values)
                for j in ti.static(range(values)):
                    a[j] = 1.0 + 1e-3 * j
                for _ in range(rounds):
                    for j in ti.static(range(values)):
                        a[j] = a[j] * scale + 1e-9
                out[task // grain] = a.sum()

    out = np.zeros(tasks)
    with warnings.catch_warnings():  # Taichi warns of unrolling 128 iterations: that is the point
        warnings.simplefilter("ignore")
        multiply_add(out, 10, 0.9999999)
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        multiply_add(out, rounds, 0.9999999)
        ti.sync()
        best = min(best, time.perf_counter() - start)
    return 2.0 * values * rounds * tasks / best / 1e9


class _Report:
    """Rates as trajectory-steps/s, counted flops, GFLOP/s and the share of the measured peak."""

    def __init__(self, peak: float, n_state: int) -> None:
        self.peak, self.n_state = peak, n_state

    def figures(self, rate: float, memory: dict, n_steps: int) -> tuple[float, float, float]:
        flops = counted_flops(memory, self.n_state, n_steps)
        gflops = rate * flops / 1e9
        return flops, gflops, 100.0 * gflops / self.peak

    def columns(self, rate: float, memory: dict, n_steps: int) -> str:
        flops, gflops, share = self.figures(rate, memory, n_steps)
        return f"{flops:>10.0f} {gflops:>8.2f} {share:>7.1f}%"


#: The Taichi settings the previous design compiled with (fomc.engine.runtime): Taichi's
#: whole-kernel CSE on (opt_level 1; its CFG passes stay off, as since 3c4b8b2).
PREVIOUS_TAICHI = {"opt_level": 1}


CACHE_VARIABLE = "TI_OFFLINE_CACHE_FILE_PATH"  # Taichi reads it on every start


@contextlib.contextmanager
def _own_caches(count: int):
    """``count`` empty Taichi disk caches of the bench's own (paths), for the block; afterwards
    the process's cache setting is back, Taichi starts again on it with fomc's own settings, and
    the bench's caches are gone."""
    from fomc.engine.runtime import flush_kernel_cache

    before = os.environ.get(CACHE_VARIABLE)
    paths = [tempfile.mkdtemp(prefix="fomc-bench-cache-") for _ in range(count)]
    try:
        yield paths
    finally:
        if before is None:
            os.environ.pop(CACHE_VARIABLE, None)
        else:
            os.environ[CACHE_VARIABLE] = before
        flush_kernel_cache()
        for path in paths:
            shutil.rmtree(path, ignore_errors=True)


def _compile_seconds(launches: dict, **taichi_options) -> dict:
    """Each kernel's first launch after Taichi starts again on an empty disk cache of its own: a
    compile (its run, 2 trajectories of 50 steps, is negligible), with ``taichi_options`` over
    fomc's settings. Taichi then starts once more on fomc's own settings and the cache it had,
    which holds every kernel of this run."""
    from fomc.engine.runtime import flush_kernel_cache

    with _own_caches(1) as (path,):
        os.environ[CACHE_VARIABLE] = path
        flush_kernel_cache(**taichi_options)
        seconds = {}
        for name, launch in launches.items():
            start = time.perf_counter()
            launch()
            seconds[name] = time.perf_counter() - start
    return seconds


def run_benchmark(
    *, quick: bool = False, arch: str = "cpu", tolerance: float = TOLERANCE, stream: TextIO
) -> dict:
    info = ensure_runtime(arch)
    setup = _setup(arch)
    compressed = {"kind": "compressed", "tolerance": tolerance}
    sizes = (1000, 4000) if quick else (6000, 24000, 96000)
    compressed_batch = 32 if quick else COMPRESSED_BATCH
    n_study, study_batch = (sizes[-1], 64) if quick else (24000, 1024)
    write = lambda text="": print(text, file=stream, flush=True)  # noqa: E731
    loop = closed_loop(setup.plant, Adaptive, setup.period)
    n_state = loop.problem.n_state
    write(f"fomc bench: FO Duffing + adaptive controller ({n_state} states, delay T = 2 pi), "
          f"alpha = {setup.loop.alpha}, dt = T/{round(setup.period / setup.dt)} = "
          f"{setup.dt:.6f}, PECE")  # fmt: skip
    write(f"machine: {platform.processor() or platform.machine()}, {info.threads} Taichi threads, "
          f"arch = {info.arch}, Taichi {'.'.join(map(str, ti.__version__))}, "
          f"fast_math = {info.fast_math}")  # fmt: skip
    results: dict = {"full": {}, "compressed": {}, "arch": arch, "threads": info.threads}

    write()
    peak = peak_gflops(info.threads, info.arch)
    results["peak_gflops"] = peak
    report = _Report(peak, n_state)
    write(f"0. peak of this machine: {peak:.1f} GFLOP/s (multiply and add on 128 independent "
          f"values per task, vectorised, no FMA, every thread); below, GFLOP/s counts the "
          f"engine's arithmetic only (memory sums and updates, PECE update: counted_flops)")

    # every kernel compiled and launched once more after the last compile (each first compile
    # restarts Taichi, after which every kernel loads again): no rate below includes either
    study = _Study(setup)
    time_major_memory = FullMemory(layout="time_major")
    n_check = sizes[0]
    row = loop.params_row(
        setup.settings, theta=setup.loop.theta, constants=setup.loop.constants,
        disturbance=setup.disturbance, dt=setup.dt, context=None,
    )  # fmt: skip
    initial = loop.initial_state(setup.settings, setup.initial_states(1)[0])
    # the compressed kernels at the study's N: the kernel of section 5 (its modes are N's)
    launches = {
        "adaptive loop, full memory": lambda: setup.run(2, 50, "full"),
        "adaptive loop, compressed memory": lambda: setup.run(2, n_study, compressed),
        "adaptive loop, full memory, time-major": lambda: setup.run(2, 50, time_major_memory),
        **{
            f"study kernel, {c.name}": (lambda c=c: study.run(c, 2, n_study, compressed))
            for c in setup.loop.controllers
        },
        "NumPy implementation's right side": lambda: solve_reference(
            loop.problem, initial, row, alpha=setup.loop.alpha, dt=setup.dt, t_end=2 * setup.dt
        ),
    }
    for launch in (*launches.values(), *launches.values()):  # compile (or load), then load
        launch()

    write()
    write(f"1. full vs compressed memory (tolerance {tolerance:g}), compile time excluded")
    write(f"{'N':>7} {'memory':>11} {'B':>5} {'seconds':>9} {'traj-steps/s':>13} "
          f"{'bytes/traj':>11} {'flops/step':>10} {'GFLOP/s':>8} {'of peak':>8} "
          f"{'compressed/full':>16}")  # fmt: skip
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
            results[name][n_steps] = {
                "rate": rate, "seconds_per_trajectory": seconds / batch,
                "gflops": report.figures(rate, solution.memory, n_steps)[1],
            }  # fmt: skip
        for name, (rate, seconds, batch, solution) in rows.items():
            ratio = f"{rate / rows['full'][0]:16.1f}" if name == "compressed" else ""
            write(f"{n_steps:>7} {name:>11} {batch:>5} {seconds:>9.3f} {rate:>13.3g} "
                  f"{solution.counters['memory_bytes'] // batch:>11} "
                  f"{report.columns(rate, solution.memory, n_steps)} {ratio}")  # fmt: skip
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
    write(f"2. compressed memory against its tolerance at N = {sizes[1]} (rate, B = "
          f"{compressed_batch}) and N = {n_check} (state error vs full, B = "
          f"{FULL_BATCH[n_check]})")  # fmt: skip
    write(f"{'tolerance':>10} {'L':>3} {'K':>3} {'weight error':>13} {'traj-steps/s':>13} "
          f"{'flops/step':>10} {'GFLOP/s':>8} {'of peak':>8} {'max |y - y_full|':>17}")
    results["tolerances"] = {}
    for value in (1e-6, 1e-8, 1e-10, 1e-12):
        memory = {"kind": "compressed", "tolerance": value}
        rate, _, solution = _rate(setup, compressed_batch, sizes[1], memory, repeats=2)
        check = setup.run(FULL_BATCH[n_check], n_check, memory)
        difference = float(np.max(np.abs(check.final_state - reference.final_state)))
        described = solution.memory
        results["tolerances"][value] = {"rate": rate, "state_error": difference, **described}
        write(f"{value:>10.0e} {described['exact_steps']:>3} {described['modes']:>3} "
              f"{described['max_relative_weight_error']:>13.2e} {rate:>13.3g} "
              f"{report.columns(rate, described, sizes[1])} {difference:>17.2e}")  # fmt: skip

    write()
    write(f"3. one trajectory, other implementations (full memory, N = {n_check})")
    engine_one, _, one = _rate(setup, 1, n_check, compressed, repeats=3)
    engine_batch = results["compressed"][n_check]["rate"]
    start = time.perf_counter()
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
    batch = FULL_BATCH[n_check]
    time_major = _rate(setup, batch, n_check, time_major_memory, repeats=2)[0]
    state_major = results["full"][n_check]["rate"]
    results["layout_ratio"] = state_major / time_major
    write(f"  full-memory history layout at B = {batch}, N = {n_check}: state-major (used) "
          f"{state_major:.3g} vs time-major {time_major:.3g} traj-steps/s "
          f"({state_major / time_major:.2f}x)")  # fmt: skip

    write()
    write(f"5. study kernels: in-kernel metrics, compressed memory ({tolerance:g}), "
          f"N = {n_study}, B = {study_batch}; previous design: the reference orbit's series "
          f"at every step (the two in turn, best of three)")
    write(f"{'controller':>11} {'traj-steps/s':>13} {'flops/step':>10} {'GFLOP/s':>8} "
          f"{'of peak':>8} {'previous':>13} {'ratio':>6}")
    results["study"], results["study_previous"] = {}, {}
    for name, (rate, previous, solution) in study_rates(study, study_batch, n_study,
                                                          compressed).items():  # fmt: skip
        results["study"][name], results["study_previous"][name] = rate, previous
        controller = next(c for c in setup.loop.controllers if c.name == name)
        controller_state = closed_loop(setup.plant, type(controller), setup.period).problem
        study_report = _Report(peak, controller_state.n_state)
        write(f"{name:>11} {rate:>13.3g} "
              f"{study_report.columns(rate, solution.memory, n_study)} "
              f"{previous:>13.3g} {rate / previous:>5.2f}x")  # fmt: skip

    if not quick:
        write()
        write("6. targets")
        bare = results["tolerances"][1e-10]["rate"]
        adaptive, linear = results["study"]["adaptive"], results["study"]["linear"]
        ratio = bare / results["full"][24000]["rate"]
        exponent = results["compressed"]["exponent"]
        for text, met in (
            (f"study kernel, adaptive (metrics, N = 24000, 1e-10): {adaptive:.3g} traj-steps/s "
             f"(speed issue: >= 8e6)", adaptive >= 8e6),
            (f"study kernel, linear: {linear:.3g} traj-steps/s (speed issue: >= the adaptive "
             f"one, {adaptive:.3g})", linear >= adaptive),
            (f"bare adaptive loop (compressed, 1e-10, N = 24000): {bare:.3g} traj-steps/s "
             f"(speed issue: >= 1e7; fast-memory issue: >= 3e6)", bare >= 1e7),
            (f"compressed / full: {ratio:.1f}x (fast-memory issue: >= 30x)", ratio >= 30),
            (f"growth exponent of compressed cost: {exponent:.2f} (fast-memory issue: <= 1.1)",
             exponent <= 1.1),
        ):  # fmt: skip
            write(f"  [{'met' if met else 'NOT MET'}] {text}")

    write()
    if quick:
        write("7. compile time per kernel: measured by the full run only")
    else:
        results["compile_seconds"] = _compile_seconds(launches)
        results["compile_seconds_previous"] = _compile_seconds(launches, **PREVIOUS_TAICHI)
        write("7. compile time per kernel (its first launch on an empty disk cache), seconds; "
              "previous design: Taichi's whole-kernel CSE on (opt_level = 1)")
        write(f"  {'kernel':<42} {'seconds':>7} {'previous':>8} {'ratio':>6}")
        for name, seconds in results["compile_seconds"].items():
            previous = results["compile_seconds_previous"][name]
            write(f"  {name:<42} {seconds:7.2f} {previous:8.2f} {previous / seconds:5.2f}x")
        write("  the adaptive study kernel's rate under each setting (the two in turn, best of "
              "two; N and B of section 5):")
        results["study_rate_by_setting"] = _rate_by_setting(
            study, study_batch, n_study, compressed
        )
        for setting, rate in results["study_rate_by_setting"].items():
            write(f"    {setting:<40} {rate:.3g} traj-steps/s")
    return results


def _rate_by_setting(study: _Study, batch: int, n_steps: int, memory) -> dict:
    """The adaptive study kernel's rate with fomc's Taichi settings and with the previous ones,
    alternating (each start compiles it again, untimed), best of two each."""
    from fomc.engine.runtime import flush_kernel_cache

    controller = study.setup.loop.controllers[0]
    settings = {"fomc's (opt_level 0)": {}, "previous (opt_level 1)": PREVIOUS_TAICHI}
    best = dict.fromkeys(settings, math.inf)
    with _own_caches(len(settings)) as paths:  # a cache for each: none loads the other's code
        for _ in range(2):
            for (name, options), path in zip(settings.items(), paths, strict=True):
                os.environ[CACHE_VARIABLE] = path
                flush_kernel_cache(**options)
                _ready(lambda: study.run(controller, 2, n_steps, memory))
                solution = study.run(controller, batch, n_steps, memory)
                best[name] = min(best[name], solution.wall_seconds)
    return {name: batch * n_steps / seconds for name, seconds in best.items()}
