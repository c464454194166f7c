"""The batched fractional Adams-Bashforth-Moulton (PECE) engine in Taichi.

Scheme (Diethelm, Ford & Freed 2002, eqs. 3.7-3.11), uniform step h, grid t_n = n h:

    predictor  y^P_{n+1} = y_0 + h^a / Gamma(a+1) * sum_{j=0..n} b_{n-j} f_j
    corrector  y_{n+1}   = y_0 + h^a / Gamma(a+2) * ( F(t_{n+1}, y^P_{n+1}) + C_n ),
               C_n = s_n f_0 + sum_{j=1..n} c_{n-j} f_j,      f_j = F(t_j, y_j)

with ``corrector_iterations`` > 1 repeating the corrector on its own output (PE(CE)^k). The order
of convergence is 1 + a for smooth D^a y and min(1 + a, 2) per Garrappa (2010), but only a on
solutions that behave like t^a at 0 (the usual case: see tests/test_convergence.py).

One kernel launch marches B trajectories: the parallel loop runs over trajectories, time is marched
inside it. Taichi's CPU backend gives each task at least 512 consecutive iterations of a parallel
loop, so a plain ``for traj in range(B)`` runs B <= 512 trajectories on one core; the loop therefore
runs over ``B * TASK_GRAIN`` iterations, of which every ``TASK_GRAIN``-th does one trajectory,
which puts each trajectory in a task of its own (``fomc bench`` shows the effect). On CUDA the
loop runs over B, one GPU thread per trajectory.

A trajectory's parameter row is copied into the task's own storage before its march
(:class:`_LocalRow`), the history ring's length is read once (:class:`_LocalRing`: the integer
divisions of its slots can then be shared), and the corrector passes run as a loop whose body the
compiler knows runs at least once: then a value of the row and of t that a step's evaluations
share, such as the forcing's cos(w t) from :mod:`fomc.engine.trig`, can be computed once per
step, where the row read from its array is read again after every store (Taichi tells LLVM
nothing about which arrays alias) and the corrector's evaluations inside a loop that may run
zero times cannot serve the accepted state's (README, "Speed").
"""

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import taichi as ti

from fomc.engine.memory import MemoryStrategy, memory_strategy
from fomc.engine.observer import Observer
from fomc.engine.problem import FractionalProblem, is_finite
from fomc.engine.runtime import ensure_runtime, keep_compiled_kernels
from fomc.engine.solution import Solution
from fomc.engine.status import Status
from fomc.engine.weights import step_factors
from fomc.errors import FomcInputError
from fomc.grid import step_count

TASK_GRAIN = 512
_kernels: dict[tuple[FractionalProblem, str], Callable] = {}


def history_window(problem: FractionalProblem, dt: float) -> int:
    """Slots of the history ring: ``ceil(max_delay / dt) + 1``.

    The extra slot lets the right-hand side read ``step - max_delay/dt`` both before and after the
    state at ``step`` is stored (the evaluation that completes a step happens after the store).
    """
    return math.ceil(problem.max_delay / dt - 1e-9) + 1


def _build_kernel(
    problem: FractionalProblem, memory: MemoryStrategy, observer: Observer | None
) -> Callable:
    n_state, n_aux = problem.n_state, problem.n_aux
    vector = ti.types.vector(n_state, ti.f64)
    rhs, aux, state_check = problem.rhs, problem.aux, problem.state_check
    rhs_aux = problem.rhs_aux
    has_rhs_aux = rhs_aux is not None and n_aux > 0
    has_observer = observer is not None
    observe = observer.observe if has_observer else None
    convolve, record = memory.functions(n_state)
    local_storage = memory.local_storage(n_state)
    array1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
    array2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
    array3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
    memory_array = ti.types.ndarray(dtype=ti.f64, ndim=memory.state_ndim)
    codes = ti.types.ndarray(dtype=ti.i32, ndim=1)
    non_finite, out_of_bounds = int(Status.NON_FINITE), int(Status.OUT_OF_BOUNDS)
    has_state_check = state_check is not None
    grain = TASK_GRAIN if ensure_runtime().arch == "cpu" else 1
    # the signals tabulated over one period: the problem's, then the observer's (problem.py, 6.)
    n_tab_problem = problem.n_tabulated
    n_tab_observer = observer.n_tabulated if has_observer else 0
    tabulate_problem = problem.tabulate
    tabulate_observer = observer.tabulate if has_observer else None
    first_table = problem.n_channels

    vector_row = ti.types.vector(max(problem.n_params, 1), ti.f64)

    @ti.func
    def store_state(past: ti.template(), traj, step, y):
        slot = step % (past.shape[2] - 1)
        for i in ti.static(range(n_state)):
            past[traj, i, slot] = y[i]

    @ti.func
    def store_signals(past: ti.template(), traj, step, signals):
        slot = step % (past.shape[2] - 1)
        for j in ti.static(range(n_aux)):
            past[traj, n_state + j, slot] = signals[j]

    @ti.func
    def store_initial_signals(past: ti.template(), traj, signals):
        # the signals at step 0, which are also their prehistory (the last slot)
        store_signals(past, traj, 0, signals)
        for j in ti.static(range(n_aux)):
            past[traj, n_state + j, past.shape[2] - 1] = signals[j]

    @ti.func
    def accept(past: ti.template(), traj, step, y, t, params: ti.template()):
        # store the accepted state (step >= 1) and its aux signals in the ring; return f(t, y)
        store_state(past, traj, step, y)
        f = vector(0.0)
        if ti.static(has_rhs_aux):
            # one evaluation of the work the right side and the signals share (problem.py, 4.)
            f_joint, signals = rhs_aux(t, y, traj, step, params, past)
            store_signals(past, traj, step, signals)
            f = f_joint
        else:
            if ti.static(n_aux > 0):
                store_signals(past, traj, step, aux(t, y, traj, step, params, past))
            f = rhs(t, y, traj, step, params, past)
        return f

    @ti.func
    def save(
        saved: ti.template(), saved_aux: ti.template(), past: ti.template(), traj, row, y, slot
    ):
        for i in ti.static(range(n_state)):
            saved[traj, row, i] = y[i]
        for j in ti.static(range(n_aux)):
            saved_aux[traj, row, j] = past[traj, n_state + j, slot]

    @ti.func
    def check(t, y, traj, params: ti.template(), state_bound):
        code = 0
        for i in ti.static(range(n_state)):
            if is_finite(y[i]) == 0:
                code = non_finite
        if code == 0:
            for i in ti.static(range(n_state)):
                if ti.abs(y[i]) > state_bound:
                    code = out_of_bounds
        if ti.static(has_state_check):
            if code == 0:
                code = state_check(t, y, traj, params)
        return code

    @ti.func
    def fill_tables(past: ti.template(), traj, params: ti.template(), settings: ti.template(), dt):
        # one period (ring window - 1 = P steps) and its end, at the times the march uses
        for step in range(past.shape[2] - 1):
            t = step * dt
            if ti.static(n_tab_problem > 0):
                values = tabulate_problem(t, traj, params)
                for j in ti.static(range(n_tab_problem)):
                    past[traj, first_table + j, step] = values[j]
            if ti.static(n_tab_observer > 0):
                observed_values = tabulate_observer(t, traj, params, settings)
                for j in ti.static(range(n_tab_observer)):
                    past[traj, first_table + n_tab_problem + j, step] = observed_values[j]

    @ti.kernel
    def march(
        initial_state: array2,
        params_array: array2,
        memory_state: memory_array,
        memory_coefficients: array1,
        past_array: array3,
        saved: array3,
        saved_aux: array3,
        observed: array2,
        observer_settings: array2,
        final_state: array2,
        status: codes,
        steps_completed: codes,
        n_steps: ti.i32,
        dt: ti.f64,
        predictor_factor: ti.f64,
        corrector_factor: ti.f64,
        corrector_iterations: ti.i32,
        save_every: ti.i32,
        state_bound: ti.f64,
    ):
        for task in range(initial_state.shape[0] * grain):
            if task % grain == 0:
                traj = task // grain
                local = local_storage()  # the memory's own, for this trajectory's march
                row = vector_row(0.0)
                for j in ti.static(range(problem.n_params)):
                    row[j] = params_array[traj, j]
                # the row and the ring as every ti.func reads them, bound once (_TaskView)
                params = ti.static(_LocalRow(row, params_array, traj))
                window = past_array.shape[2] - 1
                past = ti.static(_LocalRing(past_array, window))
                if ti.static(n_tab_problem + n_tab_observer > 0):
                    fill_tables(past, traj, params, observer_settings, dt)
                y_0 = vector(0.0)
                for i in ti.static(range(n_state)):
                    y_0[i] = initial_state[traj, i]
                for i in ti.static(range(n_state)):
                    past[traj, i, window] = y_0[i]
                store_state(past, traj, 0, y_0)
                code = check(0.0, y_0, traj, params, state_bound)
                # f_0 reads the prehistory, which holds the signals at 0: so the signals first,
                # then f_0, not through accept; with rhs_aux, as two passes of one call, so that
                # the kernel holds one copy less of its right side's code (a control law's: about
                # a fifth of a closed loop's compile time, fomc bench section 7)
                f_0 = vector(0.0)
                if ti.static(has_rhs_aux):
                    for evaluation in range(2):
                        f_pass, signals_0 = rhs_aux(0.0, y_0, traj, 0, params, past)
                        f_0 = f_pass  # the second pass's stays: it read the prehistory
                        if evaluation == 0:
                            store_initial_signals(past, traj, signals_0)
                else:
                    if ti.static(n_aux > 0):
                        store_initial_signals(
                            past,
                            traj,
                            aux(0.0, y_0, traj, 0, params, past),
                        )
                    f_plain_0 = rhs(0.0, y_0, traj, 0, params, past)
                    f_0 = f_plain_0
                record(memory_state, local, memory_coefficients, traj, 0, f_0)
                save(saved, saved_aux, past, traj, 0, y_0, 0)
                if ti.static(has_observer):
                    observe(
                        0.0,
                        y_0,
                        traj,
                        0,
                        params,
                        past,
                        observed,
                        observer_settings,
                    )
                y = y_0
                completed = 0
                for n in range(n_steps):
                    if code == 0:
                        step = n + 1
                        t = step * dt
                        predictor_sum, corrector_sum = convolve(
                            memory_state, local, memory_coefficients, traj, n
                        )
                        y_explicit = y_0 + corrector_factor * corrector_sum
                        y_new = y_0 + predictor_factor * predictor_sum
                        passes = 0
                        while True:  # >= 1 pass, and the compiler can tell (module docstring)
                            y_new = y_explicit + corrector_factor * rhs(
                                t, y_new, traj, step, params, past
                            )
                            passes += 1
                            if passes >= corrector_iterations:
                                break
                        code = check(t, y_new, traj, params, state_bound)
                        if code == 0:
                            y = y_new
                            # a fresh name on purpose: see the scoping note in engine/problem.py
                            f_new = accept(past, traj, step, y, t, params)
                            if ti.static(has_observer):
                                observe(
                                    t,
                                    y,
                                    traj,
                                    step,
                                    params,
                                    past,
                                    observed,
                                    observer_settings,
                                )
                            if step % save_every == 0:
                                save(
                                    saved,
                                    saved_aux,
                                    past,
                                    traj,
                                    step // save_every,
                                    y,
                                    step % window,
                                )
                            # last in the step: with the memory's modes in registers, code
                            # between their update and the next step's sums (the observer's)
                            # made the study kernel slower than with them in an array
                            record(memory_state, local, memory_coefficients, traj, step, f_new)
                            completed = step
                for i in ti.static(range(n_state)):
                    final_state[traj, i] = y[i]
                status[traj] = code
                steps_completed[traj] = completed

    return march


class _TaskView(tuple):
    """An array as a trajectory's task reads it, part of it held in the task's own storage.

    Bound once per trajectory in the kernel with ``name = ti.static(View(...))`` and handed to
    every ``ti.func`` in the array's place. (A Taichi kernel binds a Python object to a name only
    through ``ti.static``, which takes tuples: hence an empty tuple with attributes. The object
    lives while the kernel is compiled, its fields are the kernel's values.)"""

    # makes Taichi's frontend take the constructor for its own, so it does not warn that a
    # Python function is called inside a kernel (it is evaluated while the kernel is compiled)
    _is_taichi_function = False

    def __new__(cls, *fields):
        return super().__new__(cls, ())


class _LocalRow(_TaskView):
    """A trajectory's parameter row held in its task's storage (``row``, a ``ti.Vector`` of the
    kernel), read the way every ``ti.func`` reads the parameter array: ``params[traj, column]``.
    A compile-time ``column`` reads the copy; a column computed at run time (a series'
    coefficients in a loop) reads ``array`` itself, so that the copy never needs run-time
    indexing, which would move all of it from registers to the stack."""

    def __init__(self, row, array, traj) -> None:
        self.row, self.array, self.traj = row, array, traj

    def __getitem__(self, index):
        from taichi.lang import impl

        _, column = index
        if isinstance(column, int):
            return impl.subscript(None, self.row, column)
        return impl.subscript(None, self.array, self.traj, column)


class _LocalRing(_TaskView):
    """The history ring ``array`` (B, channels, window + 1), read and written as the array itself
    (``past[traj, channel, slot]``, ``past.shape``), with its ``window`` a value of the task,
    computed once per trajectory. Every :func:`~fomc.engine.problem.past_value` takes ``step mod
    window``: with the window read from the array's shape again after every store (Taichi tells
    LLVM nothing about which memory a store may change), no two reads at the same step could
    share that integer division."""

    def __init__(self, array, window) -> None:
        self.array, self.window = array, window

    @property
    def shape(self):
        return (self.array.shape[0], self.array.shape[1], self.window + 1)

    def __getitem__(self, index):
        from taichi.lang import impl

        return impl.subscript(None, self.array, *index)


def _kernel_for(
    problem: FractionalProblem, memory: MemoryStrategy, observer: Observer | None = None
) -> tuple[Callable, bool]:
    """The compiled march kernel for (problem, memory, observer) and whether this call had to
    build it.

    Problems and observers compare by identity (``eq=False``), so they key their own kernels.
    """
    key = (problem, memory.kernel_key(), observer)
    fresh = key not in _kernels
    if fresh:
        _kernels[key] = _build_kernel(problem, memory, observer)
    return _kernels[key], fresh


def batch_rows(name: str, value: Any, width: int, batch: int | None) -> np.ndarray:
    """``value`` as a contiguous (rows, width) float64 array, one row per trajectory, validated;
    a single row is repeated to ``batch`` rows when ``batch`` is given."""
    array = np.array(value, dtype=np.float64, ndmin=1)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width:
        raise FomcInputError(
            name, f"array of shape {np.shape(value)}", f"shape (B, {width}) or ({width},)"
        )
    if batch is not None and array.shape[0] not in (1, batch):
        raise FomcInputError(
            name, f"{array.shape[0]} rows", f"1 or {batch} rows (one per trajectory)"
        )
    if batch is not None and array.shape[0] == 1 and batch > 1:
        array = np.repeat(array, batch, axis=0)
    if not np.all(np.isfinite(array)):
        raise FomcInputError(name, "non-finite entries", "finite numbers")
    return np.ascontiguousarray(array)


def validate_grid(alpha: float, dt: float, t_end: float) -> int:
    """Check the order and the time grid; return the number of steps,
    :func:`fomc.grid.step_count` (``floor(t_end / dt + 1e-9)``)."""
    for name, value in (("alpha", alpha), ("dt", dt), ("t_end", t_end)):
        if not isinstance(value, (int, float, np.floating)) or not math.isfinite(value):
            raise FomcInputError(name, value, "a finite number")
    if not 0.0 < alpha <= 1.0:
        raise FomcInputError("alpha", alpha, "0 < alpha <= 1")
    if dt <= 0.0:
        raise FomcInputError("dt", dt, "dt > 0")
    if t_end < dt:
        raise FomcInputError("t_end", t_end, f"t_end >= dt = {dt}")
    n_steps = step_count(t_end, dt)
    if n_steps >= 2**31 - 2:
        raise FomcInputError("t_end", t_end, f"fewer than 2^31 steps of dt = {dt}")
    return n_steps


def solve(
    problem: FractionalProblem,
    initial_state: Any,
    params: Any,
    *,
    alpha: float,
    dt: float,
    t_end: float,
    memory: str | MemoryStrategy = "full",
    corrector_iterations: int = 1,
    save_every: int = 1,
    state_bound: float = 1e6,
    observer: Observer | None = None,
    observer_settings: Any = None,
    arch: str | None = None,
) -> Solution:
    """March B trajectories of ``D^alpha y = problem.rhs`` from t = 0 to ``n * dt``, with
    n = :func:`fomc.grid.step_count` ``(t_end, dt)`` = ``floor(t_end / dt + 1e-9)``.

    Parameters
    ----------
    problem : the system (see :class:`fomc.engine.problem.FractionalProblem`).
    initial_state : (B, n_state) or (n_state,) initial states y(0).
    params : (B, n_params) or (n_params,) parameter rows (a single row is shared by all).
    alpha : commensurate order, 0 < alpha <= 1.
    dt : step [s], > 0. t_end : final time [s], >= dt.
    memory : memory strategy name or object ("full").
    corrector_iterations : corrector passes per step, >= 1 (1 is PECE).
    save_every : keep the state every this many steps (>= 1); the final state is always kept.
    state_bound : a trajectory with some |y_i| > state_bound stops with status OUT_OF_BOUNDS.
    observer : what to accumulate on every accepted state (:class:`fomc.engine.observer.Observer`;
        None: nothing), with ``observer_settings`` its (B, n_settings) or (n_settings,) rows.
    arch : "cpu" or "cuda"; None (default): the backend the process already runs, else "cpu".
    """
    n_steps = validate_grid(alpha, dt, t_end)
    if not isinstance(corrector_iterations, (int, np.integer)) or corrector_iterations < 1:
        raise FomcInputError("corrector_iterations", corrector_iterations, "an integer >= 1")
    if not isinstance(save_every, (int, np.integer)) or save_every < 1:
        raise FomcInputError("save_every", save_every, "an integer >= 1")
    if not (isinstance(state_bound, (int, float)) and state_bound > 0):
        raise FomcInputError("state_bound", state_bound, "a number > 0")
    initial = batch_rows("initial_state", initial_state, problem.n_state, None)
    batch = initial.shape[0]
    rows = batch_rows("params", params, problem.n_params, batch)
    strategy = memory_strategy(memory)
    info = ensure_runtime(arch)

    memory_state, coefficients = strategy.prepare(alpha, n_steps, batch, problem.n_state)
    window = history_window(problem, dt)
    n_tabulated = problem.n_tabulated + (0 if observer is None else observer.n_tabulated)
    past = np.zeros((batch, problem.n_channels + n_tabulated, window + 1))
    saved = np.full((batch, n_steps // save_every + 1, problem.n_state), np.nan)
    saved_aux = np.full((batch, saved.shape[1], max(problem.n_aux, 1)), np.nan)
    if observer is None:
        observed = np.zeros((batch, 1))
        settings = np.zeros((batch, 1))
    else:
        observed = np.tile(np.array(observer.initial, dtype=np.float64), (batch, 1))
        settings = (
            batch_rows("observer_settings", observer_settings, observer.n_settings, batch)
            if observer.n_settings
            else np.zeros((batch, 1))
        )
    final_state = np.empty((batch, problem.n_state))
    status = np.zeros(batch, dtype=np.int32)
    steps_completed = np.zeros(batch, dtype=np.int32)
    predictor_factor, corrector_factor = step_factors(alpha, dt)

    kernel, first_call = _kernel_for(problem, strategy, observer)
    start = time.perf_counter()
    kernel(
        initial, rows, memory_state, coefficients, past, saved, saved_aux, observed, settings,
        final_state, status,
        steps_completed, n_steps, float(dt), predictor_factor, corrector_factor,
        int(corrector_iterations), int(save_every), float(state_bound),
    )  # fmt: skip
    ti.sync()
    wall = time.perf_counter() - start
    if first_call:
        # the kernel is compiled: on disk now, so that a run killed later does not compile it again
        # (nothing to write, and no restart, where it came from the disk cache)
        keep_compiled_kernels()
    return Solution(
        problem=problem.name,
        state_names=problem.state_names,
        alpha=float(alpha),
        dt=float(dt),
        n_steps=n_steps,
        t=np.arange(saved.shape[1]) * save_every * float(dt),
        y=saved,
        aux=saved_aux[:, :, : problem.n_aux],
        aux_names=problem.aux_names or tuple(f"aux{j}" for j in range(problem.n_aux)),
        observed=observed[:, : 0 if observer is None else observer.n_observed],
        observed_names=() if observer is None else observer.names,
        final_state=final_state,
        status=status,
        steps_completed=steps_completed,
        memory=strategy.describe(),
        corrector_iterations=int(corrector_iterations),
        wall_seconds=wall,
        threads=info.threads,
        counters={
            "history_window": window,
            # the strategy's arrays and what each trajectory keeps in its own task
            "memory_bytes": batch * strategy.bytes_per_trajectory(n_steps, problem.n_state),
            # the first launch of a kernel in a process compiles it (or loads Taichi's disk cache)
            "wall_includes_compile": first_call,
        },
    )
