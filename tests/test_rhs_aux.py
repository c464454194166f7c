"""The closed loop's right side and its recorded signals from one evaluation of the control law
(``FractionalProblem.rhs_aux``) march the same loop as two separate evaluations (``rhs`` and
``aux``): the adaptive law reads u(t - T) back from the recorded signals, so a signal stored at
the wrong step, or one evaluation too late, would show within a period of the switch-on. The
two are different compiled kernels, so they agree to rounding, not to the bit (fast-math)."""

import dataclasses

import numpy as np

from fomc.engine import solve
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.loop import closed_loop
from fomc.model.setup import resolve_setup


def test_one_evaluation_for_right_side_and_signals_marches_the_same_loop():
    setup = resolve_setup("duffing", controllers=(Adaptive(t_on=3.0),))
    settings = setup.controllers[0]
    loop = closed_loop(setup.plant, Adaptive, setup.period)
    assert loop.problem.rhs_aux is not None
    separate = dataclasses.replace(loop.problem, rhs_aux=None)  # rhs and aux, as before
    row = loop.params_row(settings, theta=setup.theta, constants=setup.constants,
                          disturbance=setup.disturbance, dt=setup.dt)  # fmt: skip
    initial = np.array([loop.initial_state(settings, x0) for x0 in ([0.15, 0.1], [-0.4, 0.7])])
    runs = [
        solve(problem, initial, row, alpha=setup.alpha, dt=setup.dt, t_end=3 * setup.period,
              memory={"kind": "compressed", "tolerance": 1e-10})
        for problem in (loop.problem, separate)
    ]  # fmt: skip
    joint, apart = runs
    assert (joint.status == 0).all() and (apart.status == 0).all()
    switch_on = int(round(3.0 / setup.dt))
    # the control acts from t = 3 s, and from 3 s + T the law reads u(t - T) back: not all zero
    assert np.abs(joint.aux[:, switch_on + setup.delay_steps :, 0]).max() > 1e-3
    scale = np.abs(apart.y).max()
    assert np.abs(joint.y - apart.y).max() <= 1e-11 * scale
    assert np.abs(joint.aux - apart.aux).max() <= 1e-11 * np.abs(apart.aux).max()
