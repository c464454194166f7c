"""One resolved loop setup: typed plant defaults, resolve_setup, and a lossless replay of a row."""

import copy
import math

import pandas as pd
import pytest

from fomc.errors import FomcInputError
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.linear import Linear
from fomc.model.disturbance import Disturbance
from fomc.model.loop import switch_on_time
from fomc.model.plants import get_plant
from fomc.model.plants.base import PlantDefaults
from fomc.model.setup import default_control_on, filled_controller, resolve_setup
from fomc.study.config import study_from_mapping


def test_the_plants_defaults_are_typed_and_keep_the_paper_s_values():
    duffing, gyro = get_plant("duffing"), get_plant("gyro")
    assert isinstance(duffing.defaults, PlantDefaults)
    assert (duffing.defaults.dt, duffing.defaults.t_on_periods) == (0.005, 4)
    assert duffing.defaults.gamma == (5.0, 5.0, 5.0, 5.0) and duffing.defaults.gamma_k == 1.0
    assert duffing.defaults.theta_hat0 == (-1.5, 1.5, 0.2, 0.5) and duffing.defaults.k_hat0 == 0.1
    assert duffing.defaults.disturbance == Disturbance(0.0, ((0.2, 2.0, math.pi / 2),))
    assert gyro.defaults.gamma == (2.0,) * 4 and gyro.defaults.gamma_k == 2.0
    assert gyro.defaults.disturbance == Disturbance(0.0, ((0.1, 1.0, 0.0),))
    assert not hasattr(duffing, "paper")  # one typed source, not a dict beside it
    with pytest.raises(ValueError):
        PlantDefaults(dt=-1.0)


def test_the_adaptive_controller_fills_in_the_plant_s_defaults():
    plant = get_plant("gyro")
    filled = Adaptive(mu=2.0).resolved(plant)
    assert filled.gamma == (2.0,) * 4 and filled.gamma_k == 2.0 and filled.mu == 2.0
    assert filled.resolved(plant) == filled  # filling twice changes nothing
    assert Adaptive().resolved_settings(plant)["theta_hat0"] == [-1.5, 1.5, 0.2, 0.5]
    assert Linear().resolved_settings(plant)["gains"] == "auto"


def test_the_default_switch_on_is_one_rule_in_seconds_and_as_a_study_s_text():
    plant = get_plant("duffing")
    period = 2 * math.pi
    assert switch_on_time(Adaptive(), plant, period) == 4 * period == plant.defaults.t_on(period)
    assert default_control_on(plant) == "4T"
    study = study_from_mapping(_study(time={"dt": 0.01, "t_end": "8T"}))  # no control_on
    assert study.cells[0].control_on == switch_on_time(Adaptive(), plant, study.cells[0].period)
    assert filled_controller(Adaptive(), plant, period).t_on == 4 * period


def test_resolve_setup_fills_every_default():
    setup = resolve_setup("duffing", controllers=(Adaptive(), Linear()), t_end=100.0)
    plant = setup.plant
    assert (setup.alpha, setup.period, setup.dt_requested) == (0.98, 2 * math.pi, 0.005)
    assert setup.delay_steps == round(2 * math.pi / 0.005) and setup.dt == setup.period / 1257
    assert setup.steps == math.floor(100.0 / setup.dt + 1e-9)
    assert setup.t_on == 4 * setup.period
    assert setup.theta == setup.nominal_theta == plant.theta and setup.x0 == plant.initial_state
    assert setup.disturbance == plant.defaults.disturbance
    adaptive = setup.controller("adaptive")
    assert adaptive.gamma == (5.0,) * 4 and adaptive.t_on == setup.t_on
    assert setup.steady_steps == 3 * setup.delay_steps  # the default window: 3 periods
    assert resolve_setup("duffing", steady_steps=1000, t_end=100.0).steady_steps == 1000


@pytest.mark.parametrize(
    ("choices", "field"),
    [
        ({"alpha": 2.0}, "alpha"),
        ({"constants": {"w": 0.0}}, "constants.w"),
        ({"period": 5.0}, "period"),
        ({"dt": 10.0}, "dt"),
        ({"t_end": 1e12}, "t_end"),
        ({"steady_steps": 0}, "steady_steps"),
        ({"steady_periods": 1.5}, "steady_periods"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"harmonics": 2}, "harmonics"),
        ({"orbit_rule": "biggest"}, "orbit_rule"),
        ({"t_on": -1.0}, "t_on"),
        ({"controllers": (Adaptive(t_on=1e6),)}, "adaptive.t_on"),
        ({"controllers": (Adaptive(mu=-1.0),)}, "adaptive.mu"),
        ({"controllers": (Adaptive(), Adaptive())}, "controllers"),
        ({"memory": "nope"}, "memory.kind"),
    ],
)
def test_resolve_setup_names_the_field_out_of_bounds(choices, field):
    with pytest.raises(FomcInputError) as raised:
        resolve_setup("duffing", **{"t_end": 100.0, **choices})
    assert raised.value.field == field


def test_the_period_follows_the_forcing_in_a_study_and_in_a_setup_alike():
    """T stays the scenario's number of forcing periods when the constants move the forcing."""
    study = study_from_mapping(_study(plant={"system": "duffing", "constants": {"w": 2.0}}))
    setup = resolve_setup("duffing", constants={"w": 2.0}, dt=0.01, t_end=100.0)
    assert setup.period == study.cells[0].period == math.pi
    assert setup.dt == study.cells[0].dt and setup.delay_steps == study.cells[0].delay_steps


def test_a_config_of_a_setup_resolves_to_the_same_setup():
    from fomc.apps.simulate import SimulationConfig, _inputs

    setup = resolve_setup(
        "gyro", scenario="chaotic", theta=(101.0, 0.5, 0.05, 1.0), initial_state=(0.2, 0.0),
        disturbance=Disturbance(0.1, ((0.2, 3.0, 1.0),)), dt=0.004, t_end=60.0, t_on=20.0,
        controllers=(Adaptive(delta=0.1),), steady_steps=2345, memory="full",
    )  # fmt: skip
    assert setup.controllers[0].t_on == 20.0
    assert _inputs(SimulationConfig.from_setup(setup)) == setup
    # switches on after the horizon: still a setup
    short = resolve_setup("duffing", t_end=10.0, controllers=(Adaptive(), Linear(t_on=5.0)))
    assert short.t_on > short.t_end
    assert _inputs(SimulationConfig.from_setup(short)) == short


def test_the_study_s_cells_hold_their_controllers_with_every_default_filled_in():
    cell = study_from_mapping(_study()).cells[0]
    plant = get_plant(cell.system)
    assert cell.controllers["adaptive"].gamma == plant.defaults.gamma
    assert cell.controllers["adaptive"].t_on == cell.control_on


def _study(**tables):
    data = {
        "study": {"name": "window", "seed": 3, "trajectories": 4},
        "plant": {"system": "duffing", "harmonics": 16},
        "time": {"dt": 0.01, "t_end": "4T", "control_on": "1T"},
        "uncertainty": {
            "theta": {"distribution": "uniform", "relative": 0.05},
            "initial_state": {"distribution": "uniform", "low": [-0.5, -0.5], "high": [0.5, 0.5]},
            "disturbance": {"components": 1, "amplitude": 0.1, "frequency": 2.0, "phase": 0.5},
        },
        "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
        # 1.6 periods: round(steady_steps / delay_steps) would be 2 periods
        "metrics": {"tolerance": 0.05, "steady_window": "1.6T"},
        "engine": {"memory": {"kind": "compressed", "tolerance": 1e-10}, "chunk": 4, "samples": 0},
    }
    data = copy.deepcopy(data)
    data.update(tables)
    return data


def test_a_replayed_row_has_the_row_s_metrics_with_a_window_of_no_whole_periods(tmp_path):
    """fomc simulate --from: the steady window is the study's, in steps, not rounded to
    periods (1.6 T here), so every metric of the row is the replay's."""
    from fomc.apps.simulate import simulate
    from fomc.study.replay import replay_config
    from fomc.study.run import TABLE, run_study

    study = study_from_mapping(_study())
    cell = study.cells[0]
    assert cell.steady_steps % cell.delay_steps != 0
    store = tmp_path / "store"
    run_study(study, store)
    table = pd.read_parquet(store / TABLE)
    shared = (  # one vocabulary (fomc.metrics): the row's columns are metrics.json's keys
        "convergence_time", "periodicity_time", "steady_state_error", "steady_state_error_max",
        "periodicity_error", "periodicity_error_max", "control_rms", "control_peak",
        "control_steady_rms",
    )  # fmt: skip
    for controller in ("adaptive", "linear"):
        row = table.query(f"trajectory == 1 and controller == '{controller}'").iloc[0]
        setup = replay_config(store, cell=0, trajectory=1, controller=controller)
        assert setup.steady_steps == cell.steady_steps and setup.dt == cell.dt
        assert setup.controllers[0].t_on == cell.control_on
        metrics = simulate(setup).metrics[controller]
        assert metrics["status"] == row["status"] == "OK"
        for column in shared:
            expected, got = row[column], metrics[column]
            if math.isnan(expected):
                assert math.isnan(got), (controller, column)
            else:
                assert got == pytest.approx(expected, rel=1e-9, abs=1e-9), (controller, column)
