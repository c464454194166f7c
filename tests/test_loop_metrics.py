"""Metrics computed inside the kernel (fomc.metrics.in_kernel) against the same metrics computed
from the stored time series (fomc.metrics.from_series), on the same runs; observing changes nothing
else."""

import numpy as np
import pytest
from conftest import perturbed_duffing_loops

from fomc.engine.status import Status
from fomc.grid import step_count
from fomc.metrics import in_kernel as loop_metrics
from fomc.metrics.from_series import trajectory_metrics
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.linear import Linear
from fomc.model.loop import run_loop, switch_on_time

STEADY_PERIODS = 3
#: The metrics both compute, under one name (the vocabulary's: fomc.metrics)
SHARED = (
    "periodicity_time", "periodicity_error", "periodicity_error_max", "convergence_time",
    "steady_state_error", "steady_state_error_max", "control_rms", "control_peak",
    "control_steady_rms", "state_peak",
)  # fmt: skip
TIMES = ("periodicity_time", "convergence_time")  # s after switch-on, both ways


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
    observe = loop_metrics.LoopMetrics(metric_settings, orbit)
    run = run_loop(plant, settings, observe=observe, **inputs)
    assert run.ok.all()
    t_on = switch_on_time(settings, plant, period)
    online = loop_metrics.summarize(
        run, dt=inputs["dt"], t_on=t_on,
        has_reference=True, dwell=STEADY_PERIODS * delay_steps,
    )  # fmt: skip
    for b in range(run.batch):
        offline = trajectory_metrics(
            run.t, run.y[b, :, : plant.n], run.aux[b, :, 0], delay_steps=delay_steps,
            reference=orbit(run.t), t_on=t_on, tolerance=tolerance,
            steady_periods=STEADY_PERIODS,
        )  # fmt: skip
        # one set of names: the kernel's summary and the stored-series metrics (less the reasons)
        assert set(online) == {key for key in offline if not key.endswith("_missing_reason")}
        assert set(online) == set(SHARED)
        for name in SHARED:
            expected = offline[name]
            got = online[name][b]
            if np.isnan(expected):
                assert np.isnan(got), (name, b)
            elif name in TIMES:
                assert got == pytest.approx(expected, abs=1e-9), (name, b)
            else:
                assert got == pytest.approx(expected, rel=1e-9), (name, b)
    # the rule and the maximum are one quantity: with the steady window after t_on (and T),
    # converged <=> max < tolerance; and a maximum is never below the RMS over the same points
    n_steps = step_count(inputs["t_end"], inputs["dt"])
    assert (n_steps + 1 - STEADY_PERIODS * delay_steps) * inputs["dt"] > t_on + period
    for time, rms, largest in (
        ("convergence_time", "steady_state_error", "steady_state_error_max"),
        ("periodicity_time", "periodicity_error", "periodicity_error_max"),
    ):
        converged = np.isfinite(online[time])
        assert np.array_equal(converged, online[largest] < tolerance), time
        assert (online[largest] >= online[rms]).all() and (online[rms] > 0).all(), time
    # the tolerance matters: with 1e-3 some linear loops never reach the UPO, with 0.05 all do
    # (the adaptive loop settles off the UPO: reports/paper/README.md)
    if controller is Linear:
        converged = np.isfinite(online["convergence_time"])
        assert converged.all() if tolerance == 0.05 else not converged.all()


@pytest.mark.parametrize("controller", [Adaptive, Linear])
def test_observing_changes_no_state(setup, controller):
    """The observer only reads the state. The kernel with it is another compiled kernel, whose
    fast-math code LLVM may arrange differently: the adaptive loop's states then differ from the
    plain kernel's at the rounding level (at most 1.0e-13 here over 80 s, from the switch-on on;
    the linear loop's are the same bits). An observer that wrote into the state would move it
    by far more than 1e-11."""
    plant, period, delay_steps, orbit, inputs = setup
    settings = controller()
    plain = run_loop(plant, settings, **inputs)
    observe = loop_metrics.LoopMetrics(loop_metrics.MetricSettings(0.05, delay_steps), orbit)
    observed = run_loop(plant, settings, observe=observe, **inputs)
    assert np.array_equal(np.isnan(plain.y), np.isnan(observed.y))
    assert np.nanmax(np.abs(plain.y - observed.y)) <= 1e-11 * np.nanmax(np.abs(plain.y))
    assert np.array_equal(plain.status, observed.status)
    assert observed.observed.shape == (plain.batch, len(loop_metrics.NAMES))


def test_a_diverging_trajectory_is_a_row_with_its_status(setup):
    plant, period, delay_steps, orbit, inputs = setup
    theta = np.tile(plant.theta, (3, 1))
    theta[1, 1] = -1.0  # x1^3 with the wrong sign: escapes to infinity
    changed = {**inputs, "theta": theta, "initial_states": inputs["initial_states"][:3]}
    changed["disturbances"] = None
    observe = loop_metrics.LoopMetrics(loop_metrics.MetricSettings(0.05, delay_steps), orbit)
    run = run_loop(plant, Linear(), observe=observe, state_bound=1e3, **changed)
    assert list(run.status) == [Status.OK, Status.OUT_OF_BOUNDS, Status.OK]
    t_on = switch_on_time(Linear(), plant, period)
    online = loop_metrics.summarize(
        run, dt=inputs["dt"], t_on=t_on, has_reference=True
    )
    assert np.isnan(online["convergence_time"][1]) and np.isnan(online["control_rms"][1])
    for name in ("steady_state_error_max", "periodicity_error_max"):
        assert np.isnan(online[name][1]) and np.isfinite(online[name][[0, 2]]).all(), name
    assert np.isfinite(online["convergence_time"][[0, 2]]).all()
    assert online["state_peak"][1] > 100.0
    # the stored-series metrics of the stopped trajectory agree: no metric, and the reason
    stopped_at = run.steps_completed[1] * run.dt
    offline = trajectory_metrics(
        run.t, run.y[1, :, : plant.n], run.aux[1, :, 0], delay_steps=delay_steps,
        reference=orbit(run.t), t_on=t_on, tolerance=0.05, steady_periods=1,
        stopped_at=stopped_at,
    )  # fmt: skip
    for name in SHARED:
        if name == "state_peak":  # how far it went: there for a stopped run too, the same
            assert offline[name] == pytest.approx(online[name][1], rel=1e-9) and offline[name] > 100
            continue
        assert np.isnan(offline[name]) and np.isnan(online[name][1]), name
    assert offline["convergence_time_missing_reason"] == (
        f"the trajectory stopped at t = {stopped_at:.6g} s, before the horizon"
    )


def test_the_steady_window_ends_on_the_engines_last_step(setup):
    """One step count: t_end / dt = k + 0.6 (round would say k + 1, the engine takes k steps);
    the observer's window holds exactly steady_steps grid points, the last at the engine's final
    step, and the stored-series metrics over the saved grid agree."""
    plant, period, delay_steps, orbit, inputs = setup
    dt = inputs["dt"]
    t_end = (30 * delay_steps + 0.6) * dt
    assert step_count(t_end, dt) == 30 * delay_steps != round(t_end / dt)
    steady_steps = 2 * delay_steps
    observe = loop_metrics.LoopMetrics(loop_metrics.MetricSettings(0.05, steady_steps), orbit)
    run = run_loop(plant, Linear(), observe=observe, **{**inputs, "t_end": t_end})
    assert run.n_steps == step_count(t_end, dt) and run.t.shape == (run.n_steps + 1,)
    counts = run.observed[:, loop_metrics.NAMES.index("steady_count")]
    assert (counts == steady_steps).all()
    t_on = switch_on_time(Linear(), plant, period)
    online = loop_metrics.summarize(
        run, dt=dt, t_on=t_on, has_reference=True,
        dwell=steady_steps,
    )  # fmt: skip
    offline = trajectory_metrics(
        run.t, run.y[0, :, : plant.n], run.aux[0, :, 0], delay_steps=delay_steps,
        reference=orbit(run.t), t_on=t_on, tolerance=0.05, steady_periods=2,
    )  # fmt: skip
    assert online["steady_state_error_max"][0] == pytest.approx(
        offline["steady_state_error_max"], rel=1e-9
    )
