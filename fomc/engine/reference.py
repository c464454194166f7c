"""The same PECE scheme for one trajectory in plain NumPy: the engine's independent cross-check.

It shares only two things with the Taichi engine: the weights (:mod:`fomc.engine.weights`, tested
on their own against 50-digit arithmetic) and the problem's right-hand side, which is evaluated
through a one-trajectory Taichi kernel so that the dynamics exist once. The history sums, the
history layout, the delayed-value bookkeeping and the step logic are written anew here, in the
textbook form (full arrays of y_j and f_j, sums as NumPy dot products in time order).
"""

from collections.abc import Callable

import numpy as np
import taichi as ti

from fomc.engine.pece import batch_rows, history_window, validate_grid
from fomc.engine.problem import FractionalProblem
from fomc.engine.runtime import ensure_runtime
from fomc.engine.weights import (
    corrector_start_weights,
    corrector_weights,
    predictor_weights,
    step_factors,
)

_evaluators: dict[FractionalProblem, tuple[Callable, Callable | None]] = {}
_tabulators: dict[FractionalProblem, Callable] = {}


def _point_evaluator(function: Callable, n_state: int, n_out: int) -> Callable:
    """A kernel evaluating ``function(t, y, 0, step, params, past)`` at one point into ``out``."""
    vector = ti.types.vector(n_state, ti.f64)
    array1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
    array2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
    array3 = ti.types.ndarray(dtype=ti.f64, ndim=3)

    @ti.kernel
    def evaluate(t: ti.f64, step: ti.i32, y: array1, params: array2, past: array3, out: array1):
        for _ in range(1):
            state = vector(0.0)
            for i in ti.static(range(n_state)):
                state[i] = y[i]
            value = function(t, state, 0, step, params, past)
            for j in ti.static(range(n_out)):
                out[j] = value[j]

    return evaluate


def _evaluators_for(problem: FractionalProblem) -> tuple[Callable, Callable | None]:
    """Point evaluators of the problem's rhs and (if any) aux, compiled once per problem."""
    if problem not in _evaluators:
        evaluate_aux = None
        if problem.n_aux > 0:
            evaluate_aux = _point_evaluator(problem.aux, problem.n_state, problem.n_aux)
        _evaluators[problem] = (
            _point_evaluator(problem.rhs, problem.n_state, problem.n_state),
            evaluate_aux,
        )
    return _evaluators[problem]


def _fill_tables(problem: FractionalProblem, rows: np.ndarray, past: np.ndarray, dt: float) -> None:
    """The problem's tabulated signals (problem.py, item 6) on steps 0 .. P into ``past``, as the
    engine fills them, evaluated by a one-trajectory kernel of ``problem.tabulate``."""
    if problem.n_tabulated == 0:
        return
    if problem not in _tabulators:
        tabulate, count = problem.tabulate, problem.n_tabulated
        array1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
        array2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

        @ti.kernel
        def evaluate(t: ti.f64, params: array2, out: array1):
            for _ in range(1):
                value = tabulate(t, 0, params)
                for j in ti.static(range(count)):
                    out[j] = value[j]

        _tabulators[problem] = evaluate
    out = np.empty(problem.n_tabulated)
    for step in range(history_window(problem, dt)):
        _tabulators[problem](step * dt, rows, out)
        past[0, problem.n_channels :, step] = out


def rhs_function(
    problem: FractionalProblem, params: np.ndarray, *, dt: float | None = None
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``F(t, y)`` of a problem as a NumPy function, for solvers that know nothing of fomc.

    A problem that reads its past (``max_delay > 0``) or records aux signals needs ``dt`` (times
    are mapped to grid steps) and the caller must hand over each accepted state with
    ``source.accept(step, y)``; the returned function then presents that history (and the aux
    signals recorded on it) to the right-hand side as the engine would.
    """
    if (problem.max_delay > 0 or problem.n_aux > 0) and dt is None:
        raise ValueError(f"{problem.name} reads its past: give dt")
    ensure_runtime()
    evaluate_rhs, evaluate_aux = _evaluators_for(problem)
    rows = batch_rows("params", params, problem.n_params, 1)
    window = history_window(problem, dt) if dt is not None else 1
    past = np.zeros((1, problem.n_channels + problem.n_tabulated, window + 1))
    if dt is not None:
        _fill_tables(problem, rows, past, dt)

    def source(t: float, y: np.ndarray) -> np.ndarray:
        step = 0 if dt is None else int(round(t / dt))
        out = np.empty(problem.n_state)
        evaluate_rhs(float(t), step, np.ascontiguousarray(y, dtype=np.float64), rows, past, out)
        return out

    signals = np.empty(problem.n_aux)

    def accept(step: int, y: np.ndarray) -> None:
        slot = step % window
        past[0, : problem.n_state, slot] = y
        if evaluate_aux is not None:
            state = np.ascontiguousarray(y, dtype=np.float64)
            evaluate_aux(step * dt, step, state, rows, past, signals)
            past[0, problem.n_state : problem.n_channels, slot] = signals
        if step == 0:
            past[0, : problem.n_channels, window] = past[0, : problem.n_channels, slot]

    source.accept = accept  # type: ignore[attr-defined]
    return source


def solve_reference(
    problem: FractionalProblem,
    initial_state: np.ndarray,
    params: np.ndarray,
    *,
    alpha: float,
    dt: float,
    t_end: float,
    corrector_iterations: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """March one trajectory; returns ``t`` of shape (N+1,) and ``y`` of shape (N+1, n_state)."""
    n_steps = validate_grid(alpha, dt, t_end)
    y_0 = batch_rows("initial_state", initial_state, problem.n_state, 1)[0]
    rows = batch_rows("params", params, problem.n_params, 1)
    ensure_runtime()
    evaluate_rhs, evaluate_aux = _evaluators_for(problem)
    b = predictor_weights(alpha, n_steps + 1)
    c = corrector_weights(alpha, n_steps + 1)
    s = corrector_start_weights(alpha, n_steps + 1)
    predictor_factor, corrector_factor = step_factors(alpha, dt)

    # The whole history, with the last slot holding the value at step 0 for the prehistory, which is
    # exactly what the engine's ring buffer presents to the right-hand side; the tabulated
    # signals (if any) in the channels after it, one period from slot 0.
    window = history_window(problem, dt)
    channels = problem.n_channels
    past = np.zeros((1, channels + problem.n_tabulated, max(n_steps + 2, window + 1)))
    prehistory = past.shape[2] - 1  # the slot past_value reads for steps before 0
    _fill_tables(problem, rows, past, dt)
    y = np.empty((n_steps + 1, problem.n_state))
    f = np.empty((n_steps + 1, problem.n_state))
    out = np.empty(problem.n_state)
    aux_out = np.empty(problem.n_aux)

    def evaluate(step: int, state: np.ndarray) -> np.ndarray:
        # Hide what the engine's ring no longer holds, so that a problem reading further back than
        # its max_delay fails the cross-check (NaN) instead of passing by luck.
        if step - window >= 0:
            past[0, :channels, step - window] = np.nan
        evaluate_rhs(step * dt, step, np.ascontiguousarray(state), rows, past, out)
        return out.copy()

    def accept(step: int, state: np.ndarray) -> None:
        y[step] = state
        past[0, : problem.n_state, step] = state
        if step == 0:
            past[0, : problem.n_state, prehistory] = state
        if evaluate_aux is not None:
            evaluate_aux(step * dt, step, np.ascontiguousarray(state), rows, past, aux_out)
            past[0, problem.n_state : channels, step] = aux_out
            if step == 0:
                past[0, problem.n_state : channels, prehistory] = aux_out
        f[step] = evaluate(step, state)

    accept(0, y_0)
    for n in range(n_steps):
        predictor_sum = b[n::-1] @ f[: n + 1]
        corrector_sum = s[n] * f[0] + c[:n][::-1] @ f[1 : n + 1]
        y_explicit = y_0 + corrector_factor * corrector_sum
        y_new = y_0 + predictor_factor * predictor_sum
        for _ in range(corrector_iterations):
            y_new = y_explicit + corrector_factor * evaluate(n + 1, y_new)
        accept(n + 1, y_new)
    return np.arange(n_steps + 1) * dt, y
