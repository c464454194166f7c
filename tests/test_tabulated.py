"""Signals of t alone read from a one-period table (fomc.engine.problem, item 6) instead of being
evaluated at every step: the linear controller's target orbit, the metrics' reference orbit, and
a problem's own periodic forcing. The table must stand for the signal at every step, in the
engine and in the NumPy reference implementation, and the series must still serve an orbit that
does not repeat after the loop's period."""

import dataclasses
import math

import numpy as np
import pytest
import taichi as ti
from conftest import perturbed_duffing_loops

from fomc.engine import FractionalProblem, solve
from fomc.engine.problem import periodic_value
from fomc.engine.reference import solve_reference
from fomc.model.controllers.base import Context
from fomc.model.controllers.linear import Linear
from fomc.model.loop import run_loop, switch_on_time

_vector1 = ti.types.vector(1, ti.f64)
PERIOD = 1.0


@ti.func
def _forcing(t, traj, params: ti.template()):
    w = 2.0 * math.pi / PERIOD
    return _vector1(params[traj, 0] * ti.cos(w * t) + 0.3 * ti.sin(2.0 * w * t + 0.4))


@ti.func
def _direct_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    return _vector1(-y[0] + _forcing(t, traj, params)[0])


@ti.func
def _tabulated_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    # the forcing from its table: channel n_channels = 1 (no aux); P = PERIOD / dt steps, a
    # parameter (the NumPy implementation's past is not a ring of P + 2 slots)
    return _vector1(-y[0] + periodic_value(past, traj, 1, step, ti.i32(params[traj, 1])))


DIRECT = FractionalProblem(
    name="forced_relaxation", n_state=1, n_params=2, rhs=_direct_rhs, state_names=("y",),
    param_names=("amplitude", "period_steps"),
)  # fmt: skip
TABULATED = FractionalProblem(
    name="forced_relaxation_tabulated", n_state=1, n_params=2, rhs=_tabulated_rhs,
    state_names=("y",), param_names=("amplitude", "period_steps"), max_delay=PERIOD,
    n_tabulated=1, tabulate=_forcing,
)  # fmt: skip


def test_a_tabulated_forcing_gives_the_directly_evaluated_trajectory():
    """Over ten periods, the table (one period, filled once) gives the states of the forcing
    evaluated at every step to rounding: the only difference is cos(w t) at t = step dt against
    t = (step mod P) dt, a few ulps of w t."""
    settings = dict(alpha=0.8, dt=PERIOD / 200, t_end=10 * PERIOD)
    amplitudes = np.array([[0.5, 200], [1.0, 200], [-2.0, 200]])
    direct = solve(DIRECT, np.zeros((3, 1)), amplitudes, **settings)
    tabulated = solve(TABULATED, np.zeros((3, 1)), amplitudes, **settings)
    assert tabulated.ok.all()
    np.testing.assert_allclose(tabulated.y, direct.y, rtol=0, atol=1e-13)
    assert np.abs(direct.y).max() > 0.1  # the forcing moves the state
    # and the NumPy implementation fills and reads the same table
    _, reference = solve_reference(TABULATED, [0.0], amplitudes[2], **settings)
    np.testing.assert_allclose(tabulated.y[2], reference, rtol=0, atol=1e-13)


def test_tabulated_signals_are_declared_with_their_function_and_a_period():
    with pytest.raises(ValueError, match="tabulate"):
        dataclasses.replace(TABULATED, tabulate=None)
    with pytest.raises(ValueError, match="max_delay"):
        dataclasses.replace(TABULATED, max_delay=0.0)


@pytest.fixture(scope="module")
def loops():
    return perturbed_duffing_loops(
        3, 5, x0_spread=0.2, theta_spread=0.05, tone=(0.05, 1.5, 0.2), t_end=40.0
    )


def _control_from_the_orbit(plant, orbit, run, gains, t_on):
    """u = -K^T (x - x*(t)) / g(x) after t_on, with x*(t) from the orbit's series in NumPy."""
    x = run.y[:, :, : plant.n]
    error = x - orbit(run.t)[None, :, :]
    u = -(error @ np.asarray(gains)) / (1.0 + x[:, :, 0] ** 2)
    return np.where(run.t[None, :] >= t_on, u, 0.0)


@pytest.mark.parametrize("repeats", [True, False], ids=["table", "series"])
def test_the_linear_law_steers_to_the_orbit_from_its_table_or_its_series(loops, repeats):
    """The recorded control is -K^T (x - x*(t)) / g with x*(t) the orbit at every step, whether
    the law reads x* from the table (the orbit repeats after T) or evaluates the series (an orbit
    of another period: the table would not stand for it)."""
    plant, period, _, orbit, inputs = loops
    if not repeats:
        orbit = dataclasses.replace(orbit, period=orbit.period * (1 + 1e-6))
        context = dataclasses.replace(inputs["context"], orbit=orbit)
        inputs = {**inputs, "context": context}
    settings = Linear(t_on=2 * period)
    run = run_loop(plant, settings, **inputs)
    assert run.ok.all()
    gains, _ = settings.design(plant, inputs["context"])
    t_on = switch_on_time(settings, plant, period)
    expected = _control_from_the_orbit(plant, orbit, run, gains, t_on)
    np.testing.assert_allclose(run.aux[:, :, 0], expected, rtol=1e-11, atol=1e-12)
    assert np.abs(expected).max() > 0.01


def test_the_tracking_error_reads_the_reference_from_its_table_or_its_series(loops):
    """The in-kernel tracking error against a reference that repeats after T (table) and one that
    does not (series) equals the error computed from the stored states and the NumPy orbit."""
    from fomc.metrics import in_kernel as loop_metrics

    plant, period, delay_steps, orbit, inputs = loops
    other = dataclasses.replace(orbit, period=orbit.period * (1 + 1e-6))
    settings = loop_metrics.MetricSettings(10.0, delay_steps)  # every step in the window counts
    for reference in (orbit, other):
        observe = loop_metrics.LoopMetrics(settings, reference)
        run = run_loop(plant, Linear(t_on=2 * period), observe=observe, **inputs)
        window = run.y[:, -delay_steps:, : plant.n] - reference(run.t[-delay_steps:])[None]
        expected = np.sum(window**2, axis=(1, 2))
        got = run.observed[:, loop_metrics.NAMES.index("steady_tracking_sq")]
        np.testing.assert_allclose(got, expected, rtol=1e-11)


def test_linear_encoding_is_unchanged_by_the_table(loops):
    """The parameter row still carries the series (the table is the engine's, filled in the
    kernel): the same width and values as the block declares."""
    plant, period, _, orbit, inputs = loops
    context = Context(orbit=orbit, alpha=plant.alpha, nominal_theta=plant.theta,
                      constants=plant.constants)  # fmt: skip
    encoded = Linear().encode(plant, context)
    assert encoded["orbit"].shape == (Linear.blocks(plant)[1].size,)
