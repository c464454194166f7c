"""The compressed (sum-of-exponentials) memory: its weights against exact arithmetic, its states
against the full-memory engine and the Mittag-Leffler solution, its summary metrics against full
memory's on a small closed-loop study, and its bookkeeping.

Stated bounds (measured values in the comments, on the development machine):

* relative weight error <= tolerance for every weight of the run (measured 2.8e-11 .. 3.3e-11 at
  tolerance 1e-10, 2.2e-14 .. 3.3e-14 at 1e-13, N up to 10^6);
* state error against full memory <= 5 x tolerance x max|y| over the whole run on these stable
  problems, whose stability margins are wide (measured 0.1 .. 1.1 x on D^a y = -y + cos t, the
  larger at tolerance 1e-12 where the rounding of the sums is of the same size; 0.7 x on the
  linear closed loop, 0.1 x on the adaptive one; ``pytest -s`` prints each ratio). The bound in
  general grows as the margin m shrinks, 2 / m x tolerance x max|y|:
  tests/test_compressed_memory_margin.py.
"""

import math
import warnings
from decimal import Decimal, getcontext

import numpy as np
import pymittagleffler
import pytest
import taichi as ti
from conftest import perturbed_duffing_loops, same_bits

from fomc.engine import FractionalProblem, solve
from fomc.engine.memory import memory_strategy
from fomc.engine.memory.compressed import CompressedMemory
from fomc.engine.memory.soe import compress_kernel
from fomc.metrics.from_series import trajectory_metrics
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.linear import Linear
from fomc.model.loop import run_loop, switch_on_time
from fomc.model.problems import get_problem

getcontext().prec = 40
ORDERS = [0.3, 0.5, 0.9, 0.98, 1.0]
STATE_MULTIPLE = 5.0


@ti.func
def _forced_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    return ti.Vector([-params[traj, 0] * y[0] + ti.cos(t)], dt=ti.f64)


#: D^a y = -lambda y + cos t: a stable problem whose solution keeps moving (never settles).
FORCED = FractionalProblem(
    name="forced_relaxation", n_state=1, n_params=1, rhs=_forced_rhs, state_names=("y",),
    param_names=("lambda",),
)  # fmt: skip


def _decimal_weights(alpha: float, m: int) -> tuple[Decimal, Decimal]:
    a = Decimal(repr(alpha))
    k = Decimal(m)
    b = (k + 1) ** a - k**a
    c = (k + 2) ** (a + 1) - 2 * (k + 1) ** (a + 1) + k ** (a + 1)
    return b, c


@pytest.mark.parametrize("alpha", ORDERS)
@pytest.mark.parametrize("n_steps, tolerance", [(2000, 1e-10), (10**6, 1e-10), (10**6, 1e-13)])
def test_weight_error_meets_the_tolerance(alpha, n_steps, tolerance):
    kernel = compress_kernel(alpha, n_steps, tolerance)
    # the design's own measurement over every weight m = L .. N
    assert kernel.max_weight_error <= tolerance
    # an independent one: 40-digit decimals at ages spread over the whole range
    ages = np.unique(
        np.concatenate(
            [
                np.arange(kernel.exact_steps, kernel.exact_steps + 20),
                np.geomspace(kernel.exact_steps, n_steps, 60).astype(int),
                [n_steps - 1],
            ]
        )
    )
    for m in ages:
        b, c = kernel.weights(int(m), 1)
        exact_b, exact_c = _decimal_weights(alpha, int(m))
        assert abs(Decimal(float(b[0])) / exact_b - 1) <= Decimal(tolerance), ("b", m)
        assert abs(Decimal(float(c[0])) / exact_c - 1) <= Decimal(tolerance), ("c", m)
    assert kernel.modes <= 60  # O(log N) modes, not O(N)


def test_the_kernel_itself_is_a_sum_of_decaying_exponentials(rng):
    kernel = compress_kernel(0.98, 24000, 1e-10)
    assert np.all(kernel.rates >= 0) and np.all(kernel.amplitudes > 0)
    u = rng.uniform(kernel.exact_steps, 24002, size=2000)
    exact = u ** (0.98 - 1.0) / math.gamma(0.98)
    assert np.max(np.abs(kernel.kernel(u) / exact - 1.0)) <= 1e-10
    # why truncating the history fails at a = 0.98: at 5000 steps the kernel is still 87 % of its
    # value at 4 steps
    assert kernel.kernel(np.array([5000.0]))[0] / kernel.kernel(np.array([4.0]))[0] > 0.8


@pytest.mark.parametrize("alpha", [0.5, 0.9, 0.98])
@pytest.mark.parametrize("tolerance", [1e-8, 1e-10, 1e-12])
def test_state_error_against_full_memory_on_a_forced_stable_problem(alpha, tolerance):
    settings = dict(alpha=alpha, dt=0.01, t_end=200.0)  # N = 20000
    initial = [[1.0], [-0.5], [0.0]]
    rates = [[1.0], [2.0], [0.5]]
    full = solve(FORCED, initial, rates, memory="full", **settings)
    compressed = solve(FORCED, initial, rates, memory=CompressedMemory(tolerance), **settings)
    error = np.max(np.abs(compressed.y - full.y))
    print(f"state error / (tolerance max|y|) = {error / tolerance / np.max(np.abs(full.y)):.2f}")
    assert error <= STATE_MULTIPLE * tolerance * np.max(np.abs(full.y)), error
    assert compressed.memory["max_relative_weight_error"] <= tolerance


@pytest.mark.parametrize("alpha", ORDERS)
def test_mittag_leffler_solution_with_compressed_memory(alpha):
    """Against the exact E_a(-t^a): the compressed run has the full run's discretisation error."""
    problem = get_problem("relaxation")
    settings = dict(alpha=alpha, dt=2.0**-7, t_end=40.0)
    full = solve(problem, [1.0], [1.0], memory="full", **settings)
    compressed = solve(problem, [1.0], [1.0], memory={"kind": "compressed"}, **settings)
    exact = pymittagleffler.mittag_leffler(-(full.t[1:] ** alpha), alpha, 1.0).real
    error_full = np.max(np.abs(full.y[0, 1:, 0] - exact))
    error_compressed = np.max(np.abs(compressed.y[0, 1:, 0] - exact))
    assert error_full < 5e-3  # the scheme's own error (largest at a = 0.3: 2e-3, first steps)
    assert abs(error_compressed - error_full) <= STATE_MULTIPLE * 1e-10


@pytest.fixture(scope="module")
def duffing_study():
    """Six perturbed Duffing closed loops (theta +-5 %, x0 +-0.2, a disturbance tone each)."""
    plant, period, delay_steps, _, inputs = perturbed_duffing_loops(
        6, 4, x0_spread=0.2, theta_spread=0.05, tone=(0.05, 1.0, 0.1)
    )
    return plant, period, delay_steps, inputs


@pytest.mark.parametrize("controller", [Linear, Adaptive])
def test_converging_closed_loop_matches_full_memory_over_the_whole_run(controller, duffing_study):
    plant, _, _, inputs = duffing_study
    settings = controller(t_on=0.0)  # on from the start: no chaotic transient to amplify
    tolerance = 1e-10
    runs = [
        run_loop(plant, settings, t_end=100.0, memory=memory, **inputs)
        for memory in ("full", {"kind": "compressed", "tolerance": tolerance})
    ]
    assert all(run.ok.all() for run in runs)
    error = np.max(np.abs(runs[1].y - runs[0].y))
    print(f"state error / (tolerance max|y|) = {error / tolerance / np.max(np.abs(runs[0].y)):.2f}")
    assert error <= STATE_MULTIPLE * tolerance * np.max(np.abs(runs[0].y)), error


def test_summary_metrics_of_a_small_study_are_the_same_under_both_memories(duffing_study):
    """Paper settings (switch-on after 4 T of chaotic open loop), both controllers, six plants:
    every metric agrees to 1e-6 relative (the chaotic transient amplifies the 1e-10 weight error
    by about e^(0.18 t) before switch-on), convergence times to the step."""
    plant, period, delay_steps, inputs = duffing_study
    for controller in (Linear, Adaptive):
        settings = controller()
        metrics = []
        for memory in ("full", {"kind": "compressed", "tolerance": 1e-10}):
            run = run_loop(plant, settings, t_end=100.0, memory=memory, **inputs)
            metrics.append(
                [
                    trajectory_metrics(
                        run.t,
                        run.y[b, :, : plant.n],
                        run.aux[b, :, 0],
                        delay_steps=delay_steps,
                        reference=None,
                        t_on=switch_on_time(settings, plant, period),
                        tolerance=0.05,
                        steady_periods=3,
                    )  # fmt: skip
                    for b in range(run.y.shape[0])
                ]
            )
        for full, compressed in zip(*metrics, strict=True):
            assert full.keys() == compressed.keys()
            for name in full:
                if name.endswith("_missing_reason"):  # a sentence, or None with a time
                    assert (full[name] is None) == (compressed[name] is None), name
                elif name.endswith("convergence_time"):
                    assert full[name] == pytest.approx(compressed[name], abs=inputs["dt"] / 2)
                else:
                    assert full[name] == pytest.approx(compressed[name], rel=1e-6), name


def test_compressed_trajectory_is_bitwise_the_same_alone_and_in_a_batch(rng):
    problem = get_problem("duffing_open_loop")
    initial = np.array(problem.default_initial_state) + rng.uniform(-0.1, 0.1, size=(50, 2))
    settings = dict(alpha=0.9, dt=0.01, t_end=30.0, memory={"kind": "compressed"})
    together = solve(problem, initial, problem.default_params, **settings)
    for position in (0, 17, 49):
        alone = solve(problem, initial[position], problem.default_params, **settings)
        assert same_bits(alone.y[0], together.y[position])


def test_the_run_records_what_was_chosen():
    solution = solve(
        get_problem("relaxation"), [1.0], [1.0], alpha=0.98, dt=0.01, t_end=240.0,
        memory={"kind": "compressed", "tolerance": 1e-9},
    )  # fmt: skip
    memory = solution.memory
    assert memory["kind"] == "compressed" and memory["tolerance"] == 1e-9
    assert memory["exact_steps"] >= 1 and 1 <= memory["modes"] <= 60
    assert 0 < memory["max_relative_weight_error"] <= 1e-9
    # O(L + K) numbers per state: a few hundred bytes, not the 192 kB of full memory
    assert solution.counters["memory_bytes"] == 8 * (
        2 * memory["exact_steps"] + memory["modes"] + 3
    )


@pytest.mark.parametrize("n_steps", [1, 2, 3, 4])
def test_short_runs_are_exact(n_steps):
    """With N <= L (fomc's smallest L is 4) the ring holds the whole past: the full sums."""
    problem = get_problem("relaxation")
    settings = dict(alpha=0.6, dt=0.1, t_end=n_steps * 0.1)
    full = solve(problem, [1.0], [1.0], memory="full", **settings)
    compressed = solve(problem, [1.0], [1.0], memory="compressed", **settings)
    np.testing.assert_allclose(compressed.y, full.y, rtol=1e-13, atol=1e-15)


def test_building_the_modes_update_warns_of_nothing():
    """The modes' update is built while its kernel compiles (groups of modes, blocks, a tree of
    sums): none of that may be Python the Taichi frontend warns about on a user's terminal. The
    run compiles a kernel of its own (a fresh problem) with K' = 40: a group of 32 modes and one
    of 8 under its test."""
    problem = FractionalProblem(
        name="forced_relaxation_again", n_state=1, n_params=1, rhs=_forced_rhs,
        state_names=("y",), param_names=("lambda",),
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error", SyntaxWarning)
        run = solve(problem, [1.0], [1.0], alpha=0.5, dt=0.01, t_end=200.0,
                    memory=CompressedMemory(1e-12))  # fmt: skip
    assert run.memory["modes"] > 32 and np.all(np.isfinite(run.y))


def test_memory_strategy_reads_a_study_table():
    strategy = memory_strategy({"kind": "compressed", "tolerance": 1e-8})
    assert isinstance(strategy, CompressedMemory) and strategy.tolerance == 1e-8
    assert memory_strategy("compressed").tolerance == 1e-10


def test_the_exact_window_is_a_power_of_two_the_kernels_can_mask():
    """The kernels take n mod L as n & (L - 1): every L the designer may choose is a power of two,
    and coefficients for another L are refused rather than indexed wrongly."""
    import dataclasses

    from fomc.engine.memory.compressed import compressed_coefficients
    from fomc.engine.memory.soe import EXACT_STEPS_CANDIDATES

    assert all(value & (value - 1) == 0 for value in EXACT_STEPS_CANDIDATES)
    kernel = compress_kernel(0.9, 2000, 1e-8)
    assert compressed_coefficients(kernel)[0] == kernel.exact_steps
    with pytest.raises(ValueError, match="power of two"):
        compressed_coefficients(dataclasses.replace(kernel, exact_steps=6))
