"""The compressed memory's mode recursion alone, with the modes in an array (fomc's layout until
December 2026) and in the task's own registers (fomc's now): what the second gives, and what it
costs to compile.

    python scripts/modes_microbench.py [--modes K] [--states S] [--steps N]

Both kernels march B = 16 trajectories on one thread; each step updates K modes of S components,

    H_k,i = e^(-s_k) H_k,i + leaving_i,   P_i += A_k H_k,i,   C_i += B_k H_k,i,

with ``leaving`` a stand-in for the value leaving the exact window (fed back from P + C, so that
nothing can be hoisted out of the time loop):

* ``array``: the modes in a float64 array, loops over k at run time and over i unrolled, which
  is what fomc.engine.memory.compressed did;
* ``registers``: the modes a local K x S matrix of the task (handed to the update, a ``ti.func``,
  as a template argument), both loops unrolled at compile time (K a compile-time constant);
* the same, the step under an ``if code == 0`` as in the engine's march;
* the same again, storing the step's two sums in an array as fomc's record does (a few stores
  per step), and, last, storing the previous step's sums instead (carried over a step, as the
  engine's convolution would read them from the task's own storage).

It prints each kernel's compile time (first launch), its rate in steps per core-second (best of
three, process CPU time) and how far the two results differ (LLVM reassociates the sums of the
second under fast-math). README, "Speed", quotes it. The engine now keeps the
modes in registers and, unlike the last two kernels here, stores nothing of them: the two parts
stay in the task's storage too, and the memory's update is the last thing in a step (code
between it and the next step's sums slowed the study kernel).
"""

import argparse
import os
import time

os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
import numpy as np  # noqa: E402
import taichi as ti  # noqa: E402

TASK_GRAIN = 512  # one trajectory per task, as in fomc.engine.pece
BATCH = 16


def kernels(states: int, modes: int, libm_calls: int = 0):
    vector = ti.types.vector(states, ti.f64)
    array1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
    array2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

    @ti.func
    def leaving_of(total, libm_calls: ti.template()):
        leaving = vector(0.0)
        for i in ti.static(range(states)):
            leaving[i] = 1e-3 * (i + 1) + total[i] * 1e-9
        for j in ti.static(range(libm_calls)):  # as a control law's cos(w t) would be
            leaving[j % states] += 1e-12 * ti.cos(total[j % states])
        return leaving

    @ti.kernel
    def in_array(storage: array1, coefficients: array1, out: array2, steps: ti.i32):
        for task in range(out.shape[0] * TASK_GRAIN):
            if task % TASK_GRAIN == 0:
                traj = task // TASK_GRAIN
                base = traj * modes * states
                total = vector(0.0)
                for _ in range(steps):
                    leaving = leaving_of(total, libm_calls)
                    predictor, corrector = vector(0.0), vector(0.0)
                    for k in range(modes):
                        decay = coefficients[k]
                        to_predictor = coefficients[modes + k]
                        to_corrector = coefficients[2 * modes + k]
                        at = base + k * states
                        for i in ti.static(range(states)):
                            mode = decay * storage[at + i] + leaving[i]
                            storage[at + i] = mode
                            predictor[i] += to_predictor * mode
                            corrector[i] += to_corrector * mode
                    total += predictor + corrector
                for i in ti.static(range(states)):
                    out[traj, i] = total[i]

    @ti.func
    def update(local: ti.template(), coefficients: ti.template(), leaving):
        predictor, corrector = vector(0.0), vector(0.0)
        for k in ti.static(range(modes)):
            decay = coefficients[k]
            to_predictor = coefficients[modes + k]
            to_corrector = coefficients[2 * modes + k]
            for i in ti.static(range(states)):
                mode = decay * local[k, i] + leaving[i]
                local[k, i] = mode
                predictor[i] += to_predictor * mode
                corrector[i] += to_corrector * mode
        return predictor, corrector

    @ti.func
    def march_registers(coefficients: ti.template(), out: ti.template(), steps, traj,
                        under_if: ti.template()):  # fmt: skip
        local = ti.Matrix.zero(ti.f64, modes, states)
        total = vector(0.0)
        code = 0
        for _ in range(steps):
            if ti.static(under_if):  # the step as the engine's march runs it
                if code == 0:
                    leaving = leaving_of(total, libm_calls)
                    predictor, corrector = update(local, coefficients, leaving)
                    total += predictor + corrector
                    if total[0] > 1e300:
                        code = 1
            else:
                leaving = leaving_of(total, libm_calls)
                predictor, corrector = update(local, coefficients, leaving)
                total += predictor + corrector
        for i in ti.static(range(states)):
            out[traj, i] = total[i]

    @ti.kernel
    def in_registers(storage: array1, coefficients: array1, out: array2, steps: ti.i32,
                     under_if: ti.template()):  # fmt: skip
        for task in range(out.shape[0] * TASK_GRAIN):
            if task % TASK_GRAIN == 0:
                march_registers(coefficients, out, steps, task // TASK_GRAIN, under_if)

    @ti.func
    def march_storing(storage: ti.template(), coefficients: ti.template(), out: ti.template(),
                      steps, traj, sums_now: ti.template()):  # fmt: skip
        base = traj * modes * states
        local = ti.Matrix.zero(ti.f64, modes, states)
        total = vector(0.0)
        last_predictor, last_corrector = vector(0.0), vector(0.0)
        code = 0
        for n in range(steps):
            if code == 0:
                leaving = leaving_of(total, libm_calls)
                predictor, corrector = update(local, coefficients, leaving)
                # the two sums into an array, as fomc's record does: this step's, or the
                # previous step's (carried over a step in the task's own values)
                stored_predictor, stored_corrector = last_predictor, last_corrector
                if ti.static(sums_now):
                    stored_predictor, stored_corrector = predictor, corrector
                for i in ti.static(range(states)):
                    storage[base + (n % 4) * states + i] = stored_predictor[i]
                    storage[base + 4 * states + i] = stored_corrector[i]
                last_predictor, last_corrector = predictor, corrector
                total += predictor + corrector
                if total[0] > 1e300:
                    code = 1
        for i in ti.static(range(states)):
            out[traj, i] = total[i]

    @ti.kernel
    def storing(storage: array1, coefficients: array1, out: array2, steps: ti.i32,
                sums_now: ti.template()):  # fmt: skip
        for task in range(out.shape[0] * TASK_GRAIN):
            if task % TASK_GRAIN == 0:
                march_storing(storage, coefficients, out, steps, task // TASK_GRAIN, sums_now)

    def variant(kernel, flag):  # one compiled kernel per flag, called like in_array
        return lambda storage, coefficients, out, steps: kernel(
            storage, coefficients, out, steps, flag
        )

    return {"array (fomc before)": in_array, "registers": variant(in_registers, False),
            "registers, under the march's if": variant(in_registers, True),
            "registers, its sums stored in an array": variant(storing, True),
            "registers, the previous step's sums stored": variant(storing, False)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, default=29, help="K (default 29: tolerance 1e-10)")
    parser.add_argument("--states", type=int, default=9, help="S (default 9: the adaptive loop)")
    parser.add_argument("--steps", type=int, default=24000, help="steps per run (default 24000)")
    parser.add_argument("--libm-calls", type=int, default=0,
                        help="libm cos calls per step between the mode updates (default 0)")
    args = parser.parse_args()
    # fomc's Taichi settings (fomc.engine.runtime), on one thread
    ti.init(arch=ti.cpu, default_fp=ti.f64, fast_math=True, cpu_max_num_threads=1,
            offline_cache=False, cfg_optimization=False, opt_level=0, unrolling_limit=0,
            log_level="warn")  # fmt: skip
    rates = np.geomspace(1e-4, 3.0, args.modes)
    rng = np.random.default_rng(0)
    coefficients = np.concatenate([np.exp(-rates), rng.random(args.modes) * 1e-2,
                                   rng.random(args.modes) * 1e-2])  # fmt: skip
    results = {}
    print(f"K = {args.modes} modes, S = {args.states} components, {args.steps} steps, "
          f"B = {BATCH}, one thread, {args.libm_calls} libm calls per step")  # fmt: skip
    for name, kernel in kernels(args.states, args.modes, args.libm_calls).items():
        storage = np.zeros(BATCH * args.modes * args.states)
        out = np.zeros((BATCH, args.states))
        start = time.perf_counter()
        kernel(storage, coefficients, out, 10)
        ti.sync()
        compile_seconds = time.perf_counter() - start
        best = np.inf
        for _ in range(3):
            storage[:] = 0.0
            start = time.process_time()
            kernel(storage, coefficients, out, args.steps)
            ti.sync()
            best = min(best, time.process_time() - start)
        results[name] = out.copy()
        print(f"  {name:<46} compile {compile_seconds:5.2f} s   "
              f"{BATCH * args.steps / best:9.3g} steps per core-second")  # fmt: skip
    first, *others = results.values()
    difference = max(float(np.abs(other / first - 1).max()) for other in others)
    print(f"  largest relative difference of the results: {difference:.2g}")


if __name__ == "__main__":
    main()
