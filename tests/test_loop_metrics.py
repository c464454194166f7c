"""Metrics computed inside the kernel (fomc.loop_metrics) against the same metrics computed from
the stored time series (fomc.metrics), on the same runs; observing changes nothing else."""

import numpy as np
import pytest
from conftest import perturbed_duffing_loops

from fomc import loop_metrics
from fomc.closed_loop import run_loop, switch_on_time
from fomc.controllers.adaptive import Adaptive
from fomc.controllers.linear import Linear
from fomc.engine.status import Status
from fomc.metrics import trajectory_metrics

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
    """Five perturbed Duffing closed loops (theta +-10 %, x0 +-0.3, a tone of 0.1 each)."""
    return perturbed_duffing_loops(
        5, 11, x0_spread=0.3, theta_spread=0.1, tone=(0.1, 1.5, 0.0), t_end=80.0
    )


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
