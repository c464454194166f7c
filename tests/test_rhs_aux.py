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


def _delayed_signal_problem(with_rhs_aux: bool):
    """D^a y = -y + s(t - 1) with the recorded signal s = 1 + y: f_0 = -y0 + s(0) reads the
    prehistory of s, which is s(0) only once the signal at step 0 is stored. The closed loops of
    fomc's own controllers have u(0) = 0 either way, so they cannot tell the order apart."""
    import taichi as ti

    from fomc.engine.problem import FractionalProblem, past_value

    @ti.func
    def signals(t, y, traj, step, params: ti.template(), past: ti.template()):
        return ti.Vector([1.0 + y[0]], dt=ti.f64)

    @ti.func
    def rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
        delay_steps = ti.i32(params[traj, 0])
        return ti.Vector([-y[0] + past_value(past, traj, 1, step - delay_steps)], dt=ti.f64)

    @ti.func
    def rhs_aux(t, y, traj, step, params: ti.template(), past: ti.template()):
        return rhs(t, y, traj, step, params, past), signals(t, y, traj, step, params, past)

    return FractionalProblem(
        name="delayed_signal", n_state=1, n_params=1, rhs=rhs, state_names=("y",),
        param_names=("delay_steps",), max_delay=1.0, n_aux=1, aux=signals, aux_names=("s",),
        rhs_aux=rhs_aux if with_rhs_aux else None,
    )  # fmt: skip


def test_step_zero_reads_the_prehistory_of_its_own_signals():
    """The engine's two passes of rhs_aux at step 0 give the f_0 of aux-then-rhs, which the NumPy
    implementation also computes: y stays near its exact value, not near that of s(0) = 0."""
    from fomc.engine.reference import solve_reference

    dt, t_end, y0 = 0.01, 0.5, 0.5
    runs = {
        name: solve(_delayed_signal_problem(joint), [y0], [round(1.0 / dt)], alpha=0.9, dt=dt,
                    t_end=t_end)
        for name, joint in (("joint", True), ("apart", False))
    }  # fmt: skip
    _, reference = solve_reference(
        _delayed_signal_problem(False), np.array([[y0]]), np.array([[round(1.0 / dt)]]),
        alpha=0.9, dt=dt, t_end=t_end,
    )  # fmt: skip
    # within the delay, D^a y = -y + 1 + y0: y = (1 + y0) - (1 + y0 - y0) E_a(-t^a), moving up
    assert runs["joint"].y[0, -1, 0] > y0 + 0.1
    for run in runs.values():
        assert np.abs(run.y[0] - reference).max() <= 1e-12
        assert np.abs(run.aux[0, :, 0] - (1.0 + run.y[0, :, 0])).max() <= 1e-15
