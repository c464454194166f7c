"""The hand-over controller (fomc/model/controllers/handover.py): the linear law before
t_handover, the adaptive law from it, the adaptive states waiting until then."""

import math

import numpy as np
import pytest

from fomc.errors import FomcInputError
from fomc.grid import adjusted_step
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.base import Context
from fomc.model.controllers.handover import Handover
from fomc.model.controllers.linear import Linear
from fomc.model.loop import run_loop
from fomc.model.plants import get_plant
from fomc.orbits.search import find_orbits

PERIOD = 2 * math.pi
T_ON = 2 * PERIOD
T_END = 6 * PERIOD


@pytest.fixture(scope="module")
def setting():
    plant = get_plant("duffing")
    dt, _ = adjusted_step(PERIOD, 0.01)
    orbits = find_orbits(plant, alpha=0.98, period=PERIOD, theta=plant.theta,
                         constants=plant.constants, dt=0.01)  # fmt: skip
    context = Context(orbit=orbits.target, alpha=0.98, nominal_theta=plant.theta,
                      constants=plant.constants)  # fmt: skip
    return plant, dt, context


def _run(setting, controller):
    plant, dt, context = setting
    solution = run_loop(plant, controller, initial_states=np.array([[0.3, -0.2]]), alpha=0.98,
                        dt=dt, t_end=T_END, period=PERIOD, context=context,
                        memory="full")  # fmt: skip
    return solution


def test_before_the_hand_over_it_is_the_linear_controller_and_after_it_the_adaptive(setting):
    plant, dt, _ = setting
    linear = _run(setting, Linear(t_on=T_ON))
    late = _run(setting, Handover(t_on=T_ON, t_handover=10 * T_END))  # never hands over
    np.testing.assert_allclose(late.y[0, :, : plant.n], linear.y[0, :, : plant.n], rtol=0,
                               atol=1e-12)  # fmt: skip
    # its adaptive states waited: theta_hat, k_hat at their initial values, I^a e = 0
    extras = late.y[0, -1, plant.n :]
    initial = Handover(t_on=T_ON, t_handover=1.0).initial_extra(plant)
    np.testing.assert_array_equal(extras, initial)
    adaptive = _run(setting, Adaptive(t_on=T_ON))
    now = _run(setting, Handover(t_on=T_ON, t_handover=T_ON))  # hands over at once
    np.testing.assert_allclose(now.y[0], adaptive.y[0], rtol=1e-12, atol=1e-12)


def test_a_hand_over_in_between_follows_the_linear_run_until_then(setting):
    plant, dt, _ = setting
    linear = _run(setting, Linear(t_on=T_ON))
    handed = _run(setting, Handover(t_on=T_ON, t_handover=4 * PERIOD))
    step = int(round(4 * PERIOD / dt))
    np.testing.assert_allclose(handed.y[0, :step, : plant.n], linear.y[0, :step, : plant.n],
                               rtol=0, atol=1e-12)  # fmt: skip
    assert np.max(np.abs(handed.y[0, -1, : plant.n] - linear.y[0, -1, : plant.n])) > 1e-9
    assert np.any(handed.y[0, -1, plant.n :] != Handover(t_handover=1.0).initial_extra(plant))


@pytest.mark.parametrize("settings,field", [
    (Handover(t_on=T_ON), "handover.t_handover"),
    (Handover(t_on=T_ON, t_handover=T_ON - 1.0), "handover.t_handover"),
    (Handover(t_on=T_ON, t_handover=T_ON, linear_bandwidth=0.0), "handover.linear_bandwidth"),
    (Handover(t_on=T_ON, t_handover=T_ON, mu=0.0), "handover.mu"),
])  # fmt: skip
def test_bad_settings_name_the_field(settings, field):
    with pytest.raises(FomcInputError) as raised:
        settings.check(get_plant("duffing"), 0.98)
    assert raised.value.field == field
