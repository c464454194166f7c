"""The largest Lyapunov exponent from independent windows (fomc.analysis.lyapunov) against an
independent integration: scipy's solve_ivp with the variational equations and Benettin's
renormalisation every forcing period, on the forced Duffing oscillator at a = 1
(x'' + 0.15 x' - x + x^3 = 0.3 cos t, chaotic with lambda ~ 0.19 1/s)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fomc.analysis import lyapunov
from fomc.errors import FomcInputError
from fomc.model.plants import get_plant

DELTA, GAMMA = 0.15, 0.3


def _duffing(t, z):
    """M Duffing states and tangent vectors, z = (x, v, dx, dv) x M, flattened."""
    x, v, dx, dv = z.reshape(4, -1)
    return np.concatenate([
        v, x - x**3 - DELTA * v + GAMMA * np.cos(t), dv, (1 - 3 * x * x) * dx - DELTA * dv,
    ])  # fmt: skip


def benettin_reference(trajectories=32, transient=150.0, periods=48, seed=3):
    """Benettin with renormalisation every 2 pi, over ``trajectories`` independent trajectories
    integrated side by side (one vectorised solve_ivp call a period), started within 1e-3 of
    x(0) = (0.15, 0.1) and decorrelated by the chaos over ``transient``: the mean exponent and the
    standard error over the trajectories. (Started anywhere, about 8 % of trajectories land on a
    coexisting period-1 attractor with lambda = -0.075 instead: the exponent is the attractor's
    that x(0) reaches, on both sides of the comparison.)"""
    rng = np.random.default_rng(seed)
    m = trajectories
    x, v = 0.15 + 1e-3 * rng.standard_normal(m), 0.1 + 1e-3 * rng.standard_normal(m)
    state = np.concatenate([x, v, np.ones(m), np.zeros(m)])
    state = solve_ivp(_duffing, (0.0, transient), state, rtol=1e-10, atol=1e-12).y[:, -1]
    state[2 * m :] /= np.tile(np.hypot(state[2 * m : 3 * m], state[3 * m :]), 2)  # unit tangents
    logs = np.zeros(m)
    tau, t = 2 * math.pi, transient
    for _ in range(periods):
        state = solve_ivp(_duffing, (t, t + tau), state, rtol=1e-10, atol=1e-12).y[:, -1]
        t += tau
        norm = np.hypot(state[2 * m : 3 * m], state[3 * m :])
        logs += np.log(norm)
        state[2 * m :] /= np.tile(norm, 2)
    per = logs / (periods * tau)
    return float(per.mean()), float(per.std(ddof=1) / math.sqrt(m))


@pytest.fixture(scope="module")
def duffing():
    return get_plant("duffing")


def test_engine_at_order_one_is_second_order_and_accurate_at_the_default_step(duffing):
    """At a = 1 the engine's PECE scheme is Heun's method (order 2): at dt = 2 pi / 1256 (the
    default 0.005 adjusted) it follows solve_ivp within 5e-5 over 20 s (the chaotic growth
    e^(0.19 * 20) ~ 45 included), and halving dt divides the error by about 4. An error of that
    size moves a Lyapunov exponent by far less than its interval."""
    from fomc.analysis.chaos import _run_open_loop

    t_end, errors = 20.0, []
    for steps in (1256, 2512):
        run = _run_open_loop(duffing, np.array([[0.15, 0.1]]), duffing.theta, duffing.constants,
                             alpha=1.0, dt=2 * math.pi / steps, t_end=t_end,
                             save_every=steps // 8, memory="full")  # fmt: skip
        exact = solve_ivp(lambda t, z: _duffing(t, np.array([*z, 0.0, 0.0]))[:2], (0.0, t_end),
                          [0.15, 0.1], t_eval=run.t, rtol=1e-12, atol=1e-13)  # fmt: skip
        errors.append(np.max(np.abs(run.y[0, :, :2] - exact.y.T)))
    assert errors[0] < 5e-5
    assert 3.0 < errors[0] / errors[1] < 5.0, errors


@pytest.mark.slow
def test_exponent_matches_benettin_with_the_variational_equations(duffing):
    reference, reference_error = benettin_reference(trajectories=64, periods=64, seed=4)
    estimate = lyapunov.lyapunov_exponent(duffing, alpha=1.0, bases=96, partners=2,
                                          window=80.0, seed_time=150.0)  # fmt: skip
    low, high = estimate.interval
    assert estimate.used == 96 and estimate.stopped == 0
    assert reference > 0.1  # clearly positive: the test means something
    assert reference_error < 0.01
    assert low <= reference <= high, (estimate.describe(), reference, reference_error)
    assert abs(estimate.exponent - reference) <= 0.1 * reference
    # the interval is the spread of independent windows, not of partners of one trajectory
    assert len(estimate.slopes) == 96 and estimate.spread > 0.02
    assert estimate.growth > 5


def test_a_periodic_attractor_has_a_negative_exponent(duffing):
    # strongly damped: every trajectory settles on one period-1 orbit
    estimate = lyapunov.lyapunov_exponent(duffing, alpha=1.0, theta={"theta3": 0.5}, bases=8,
                                          partners=1, window=40.0, seed_time=60.0)  # fmt: skip
    assert estimate.interval[1] < 0


def test_inputs_are_checked(duffing):
    with pytest.raises(FomcInputError, match="bases"):
        lyapunov.lyapunov_exponent(duffing, alpha=1.0, bases=1)
    with pytest.raises(FomcInputError, match="window"):
        lyapunov.lyapunov_exponent(duffing, alpha=1.0, window=1.0)


def test_directions_depend_on_seed_and_index_only():
    a = lyapunov.unit_directions(2, 3, 7, 5)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0)
    assert np.array_equal(a, lyapunov.unit_directions(2, 3, 7, 5))
    assert not np.array_equal(a, lyapunov.unit_directions(2, 3, 7, 6))
