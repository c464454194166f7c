"""Each control law against a value computed by hand (NumPy, the paper's formulas), including the
delayed terms read from the history, the gate at t_on and the input saturation."""

import math

import numpy as np
import pytest

from fomc.engine.pece import history_window
from fomc.engine.reference import _point_evaluator
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.base import Context
from fomc.model.controllers.linear import Linear
from fomc.model.controllers.pyragas import Pyragas
from fomc.model.disturbance import Disturbance
from fomc.model.loop import closed_loop
from fomc.model.plants import evaluate_plant, get_plant
from fomc.orbits.harmonic_balance import Orbit

DT = 0.01
STEP = 4000  # t = 40 s, after t_on


def _evaluate(loop, settings, y, delayed_channels, context=None, step=STEP, disturbance=None):
    """(u, S) and the right-hand side at (t, y) with the history slot of t - T set by hand."""
    problem = loop.problem
    row = loop.params_row(
        settings,
        theta=loop.plant.theta,
        constants=loop.plant.constants,
        disturbance=disturbance or Disturbance(),
        dt=DT,
        context=context,
    )
    window = history_window(problem, DT)
    past = np.zeros((1, problem.n_channels, window + 1))
    delay_steps = round(loop.period / DT)
    past[0, :, (step - delay_steps) % window] = delayed_channels
    aux = _point_evaluator(problem.aux, problem.n_state, 2)
    rhs = _point_evaluator(problem.rhs, problem.n_state, problem.n_state)
    out_aux, out_rhs = np.empty(2), np.empty(problem.n_state)
    args = (step * DT, step, np.ascontiguousarray(y, dtype=np.float64), row[None], past)
    aux(*args, out_aux)
    rhs(*args, out_rhs)
    return out_aux, out_rhs


@pytest.mark.parametrize("plant_name", ["duffing", "gyro"])
@pytest.mark.parametrize("switching", ["sgn", "sat", "tanh"])
def test_adaptive_law_matches_theorem_1(plant_name, switching):
    plant = get_plant(plant_name)
    period = 2.0  # a short period keeps the history small; the law does not care
    loop = closed_loop(plant, Adaptive, period)
    settings = Adaptive(
        eta=(3.0, 2.5),
        mu=0.7,
        M=0.4,
        gamma=(1.0, 2.0, 3.0, 4.0),
        gamma_k=1.5,
        switching=switching,
        delta=0.3,
        memory_factor=0.8,
        t_on=10.0,
    )
    x, x_d = np.array([0.4, -0.3]), np.array([0.1, 0.2])
    theta_hat, theta_hat_d = np.array([-1.2, 1.1, 0.3, 0.4]), np.array([-1.0, 0.9, 0.2, 0.6])
    k_hat, z = 0.25, np.array([0.05, -0.02])
    u_d = 0.37
    y = np.concatenate([x, theta_hat, [k_hat], z])
    delayed = np.concatenate([x_d, theta_hat_d, [0.0], [0.0, 0.0], [u_d, 0.0]])
    (u, surface), rhs = _evaluate(loop, settings, y, delayed)

    t, t_d = STEP * DT, STEP * DT - period
    f, big_f, g = (v[0] for v in evaluate_plant(plant, np.array([t]), x[None]))
    f_d, big_f_d, g_d = (v[0] for v in evaluate_plant(plant, np.array([t_d]), x_d[None]))
    e = x - x_d
    expected_s = e[1] + 3.0 * z[0] + 2.5 * z[1]
    sw = {
        "sgn": np.sign,
        "sat": lambda s: np.clip(s / 0.3, -1, 1),
        "tanh": lambda s: np.tanh(s / 0.3),
    }[switching](expected_s)
    u_eq = -(3.0 * e[0] + 2.5 * e[1] + f - f_d - 0.8 * g_d * u_d) / g
    u_ad = -(big_f @ theta_hat - big_f_d @ theta_hat_d + 2 * k_hat * sw) / g
    u_s = -(0.4 + 0.7) * sw / g
    assert surface == pytest.approx(expected_s, rel=1e-12)
    assert u == pytest.approx(u_eq + u_ad + u_s, rel=1e-10)
    # the plant's equation with the true theta and this u; the adaptation laws; D^a z = e
    assert rhs[0] == pytest.approx(x[1])
    assert rhs[1] == pytest.approx(f + big_f @ np.array(plant.theta) + g * u, rel=1e-10)
    gamma = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(rhs[2:6], gamma * expected_s * (big_f - big_f_d), rtol=1e-10)
    assert rhs[6] == pytest.approx(2 * 1.5 * abs(expected_s), rel=1e-12)
    np.testing.assert_allclose(rhs[7:9], e, rtol=1e-12)

    # Remark 3 drops M from the switching gain
    (u_remark3, _), _ = _evaluate(
        loop, Adaptive(**{**settings.settings(), "remark3": True}), y, delayed
    )
    assert u_remark3 == pytest.approx(u_eq + u_ad - 0.7 * sw / g, rel=1e-10)


def test_gate_and_saturation():
    plant = get_plant("duffing")
    loop = closed_loop(plant, Adaptive, 2.0)
    y = np.array([0.4, -0.3, -1.2, 1.1, 0.3, 0.4, 0.25, 0.05, -0.02])
    delayed = np.concatenate([[0.1, 0.2], np.zeros(7), [0.37, 0.0]])
    (u_off, _), rhs_off = _evaluate(loop, Adaptive(t_on=50.0), y, delayed)
    assert u_off == 0.0 and np.all(rhs_off[2:] == 0.0)  # nothing acts before t_on
    (u_free, _), _ = _evaluate(loop, Adaptive(t_on=0.0), y, delayed)
    (u_sat, _), _ = _evaluate(loop, Adaptive(t_on=0.0, u_max=0.1), y, delayed)
    assert abs(u_free) > 0.1 and u_sat == pytest.approx(math.copysign(0.1, u_free))


@pytest.mark.parametrize("divide_by_g", [True, False])
def test_pyragas_law(divide_by_g):
    plant = get_plant("duffing")
    loop = closed_loop(plant, Pyragas, 2.0)
    x, x_d = np.array([0.4, -0.3]), np.array([0.1, 0.2])
    settings = Pyragas(gains=(0.5, 1.5), divide_by_g=divide_by_g, t_on=0.0)
    (u, surface), _ = _evaluate(loop, settings, x, np.concatenate([x_d, [0.0, 0.0]]))
    expected = -(0.5 * (x[0] - x_d[0]) + 1.5 * (x[1] - x_d[1]))
    assert u == pytest.approx(expected / (1 + x[0] ** 2) if divide_by_g else expected, rel=1e-12)
    assert math.isnan(surface)


def test_linear_law_reads_the_orbit_series():
    plant = get_plant("duffing")
    period = 2 * math.pi
    rng = np.random.default_rng(3)
    coefficients = rng.normal(size=(2, 2 * 8 + 1)) / np.arange(1, 18)
    orbit = Orbit(period=period, alpha=0.98, coefficients=coefficients, residual=0.0, iterations=0)
    context = Context(orbit=orbit, alpha=0.98, nominal_theta=plant.theta, constants=plant.constants)
    loop = closed_loop(plant, Linear, period)
    settings = Linear(gains=(2.0, 3.0), t_on=0.0)
    x = np.array([0.4, -0.3])
    (u, _), _ = _evaluate(loop, settings, x, np.zeros(4), context=context, step=1234)
    reference = orbit(np.array(1234 * DT))
    expected = -(2.0 * (x[0] - reference[0]) + 3.0 * (x[1] - reference[1])) / (1 + x[0] ** 2)
    assert u == pytest.approx(expected, rel=1e-11)


def test_disturbance_enters_the_plant():
    plant = get_plant("duffing")
    loop = closed_loop(plant, Pyragas, 2.0)
    disturbance = Disturbance(bias=0.05, tones=((0.2, 2.0, 0.3), (0.1, 5.0, -1.0)))
    x = np.array([0.4, -0.3])
    _, quiet = _evaluate(loop, Pyragas(t_on=100.0), x, np.zeros(4))
    _, disturbed = _evaluate(loop, Pyragas(t_on=100.0), x, np.zeros(4), disturbance=disturbance)
    t = STEP * DT
    assert disturbed[1] - quiet[1] == pytest.approx(float(disturbance(np.array(t))), rel=1e-12)
    assert disturbance.bound == pytest.approx(0.35)
