"""Metrics computed inside the kernel (fomc.loop_metrics) against the same metrics computed from
the stored time series (fomc.metrics), on the same runs; observing changes nothing else."""

import numpy as np
import pytest

from fomc import loop_metrics
from fomc.closed_loop import adjusted_step, run_loop, switch_on_time
from fomc.controllers.adaptive import Adaptive
from fomc.controllers.base import Context
from fomc.controllers.linear import Linear
from fomc.disturbance import Disturbance
from fomc.engine.status import Status
from fomc.metrics import trajectory_metrics
from fomc.orbits import find_orbits
from fomc.plants import get_plant

STEADY_PERIODS = 3
PAIRS = {
    "periodicity_time": "delay_error_convergence_time",
    "periodicity_error": "delay_error_steady_rms",
    "convergence_time": "tracking_convergence_time",
    "steady_state_error": "tracking_steady_rms",
    "control_rms": "u_rms",
    "control_peak": "u_peak",
    "control_steady_rms": "u_steady_rms",
}


@pytest.fixture(scope="module")
def setup():
    plant = get_plant("duffing")
    period = plant.forcing_period()
    dt, delay_steps = adjusted_step(period, 0.01)
    orbits = find_orbits(
        plant, alpha=plant.alpha, period=period, theta=plant.theta, constants=plant.constants,
        harmonics=16, rule="shadowed", dt=0.01,
    )  # fmt: skip
    context = Context(
        orbit=orbits.target, alpha=plant.alpha, nominal_theta=plant.theta,
        constants=plant.constants,
    )  # fmt: skip
    rng = np.random.default_rng(11)
    batch = 5
    inputs = dict(
        initial_states=plant.initial_state + rng.uniform(-0.3, 0.3, (batch, plant.n)),
        theta=plant.theta * (1 + rng.uniform(-0.1, 0.1, (batch, plant.m))),
        disturbances=[Disturbance(tones=((0.1, 1.5, 0.2 * b),)) for b in range(batch)],
        alpha=plant.alpha, dt=dt, period=period, context=context, t_end=80.0,
    )  # fmt: skip
    return plant, period, delay_steps, orbits.target, inputs


@pytest.mark.parametrize(
    "controller, tolerance", [(Linear, 0.05), (Adaptive, 0.05), (Linear, 1e-3)]
)
def test_in_kernel_metrics_equal_the_stored_series_metrics(setup, controller, tolerance):
    plant, period, delay_steps, orbit, inputs = setup
    settings = controller(t_on=3 * period)
    metric_settings = loop_metrics.MetricSettings(tolerance, STEADY_PERIODS * delay_steps)
    run = run_loop(plant, settings, metrics=metric_settings, reference=orbit, **inputs)
    assert run.ok.all()
    t_on = switch_on_time(settings, plant, period)
    online = loop_metrics.summarize(
        run, dt=inputs["dt"], first_on=loop_metrics.on_step(t_on, inputs["dt"]),
        has_reference=True, dwell=STEADY_PERIODS * delay_steps,
    )  # fmt: skip
    for b in range(run.batch):
        offline = trajectory_metrics(
            run.t, run.y[b, :, : plant.n], run.aux[b, :, 0], delay_steps=delay_steps,
            reference=orbit(run.t), t_on=t_on, tolerance=tolerance,
            steady_periods=STEADY_PERIODS,
        )  # fmt: skip
        for online_name, offline_name in PAIRS.items():
            expected = offline[offline_name]
            got = online[online_name][b]
            if np.isnan(expected):
                assert np.isnan(got), (online_name, b)
            elif online_name.endswith("_time"):
                assert got == pytest.approx(expected, abs=1e-9), (online_name, b)
            else:
                assert got == pytest.approx(expected, rel=1e-9), (online_name, b)
    # the tolerance matters: with 1e-3 some linear loops never reach the UPO, with 0.05 all do
    # (the adaptive loop settles off the UPO: reports/paper/README.md)
    if controller is Linear:
        converged = np.isfinite(online["convergence_time"])
        assert converged.all() if tolerance == 0.05 else not converged.all()


def test_observing_changes_no_state(setup):
    plant, period, delay_steps, orbit, inputs = setup
    settings = Adaptive()
    plain = run_loop(plant, settings, **inputs)
    observed = run_loop(
        plant, settings, metrics=loop_metrics.MetricSettings(0.05, delay_steps), reference=orbit,
        **inputs,
    )  # fmt: skip
    assert np.array_equal(plain.y, observed.y)
    assert observed.observed.shape == (plain.batch, len(loop_metrics.NAMES))


def test_a_diverging_trajectory_is_a_row_with_its_status(setup):
    plant, period, delay_steps, orbit, inputs = setup
    theta = np.tile(plant.theta, (3, 1))
    theta[1, 1] = -1.0  # x1^3 with the wrong sign: escapes to infinity
    changed = {**inputs, "theta": theta, "initial_states": inputs["initial_states"][:3]}
    changed["disturbances"] = None
    run = run_loop(
        plant, Linear(), metrics=loop_metrics.MetricSettings(0.05, delay_steps), reference=orbit,
        state_bound=1e3, **changed,
    )  # fmt: skip
    assert list(run.status) == [Status.OK, Status.OUT_OF_BOUNDS, Status.OK]
    t_on = switch_on_time(Linear(), plant, period)
    online = loop_metrics.summarize(
        run, dt=inputs["dt"], first_on=loop_metrics.on_step(t_on, inputs["dt"]), has_reference=True
    )
    assert np.isnan(online["convergence_time"][1]) and np.isnan(online["control_rms"][1])
    assert np.isfinite(online["convergence_time"][[0, 2]]).all()
    assert online["state_peak"][1] > 100.0
