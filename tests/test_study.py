"""Monte Carlo studies: determinism, resume, the paired design, validation, divergence as data."""

import copy
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fomc import metrics as vocabulary
from fomc.errors import FomcInputError
from fomc.grid import step_count
from fomc.study.config import StudyErrors, load_study, study_from_mapping
from fomc.study.run import TABLE, plan, run_study
from fomc.study.sampling import sample

TINY = {
    "study": {"name": "tiny", "seed": 7, "trajectories": 10},
    "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16},
    "time": {"dt": 0.01, "t_end": "4T", "control_on": "1T"},
    "uncertainty": {
        "theta": {"distribution": "uniform", "relative": 0.1},
        "initial_state": {"distribution": "uniform", "low": [-1.0, -1.0], "high": [1.0, 1.0]},
        "disturbance": {
            "components": 1,
            "amplitude": {"distribution": "uniform", "low": 0.0, "high": 0.2},
            "frequency": {"distribution": "uniform", "low": 0.5, "high": 3.0},
            "phase": {"distribution": "uniform", "low": 0.0, "high": 6.28},
        },
    },
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
    "metrics": {"tolerance": 0.05, "steady_window": "1T"},
    "engine": {"memory": {"kind": "compressed", "tolerance": 1e-10}, "chunk": 4, "samples": 1},
    "sweep": {"uncertainty.disturbance.amplitude.high": [0.0, 0.2]},
}


def tiny(**changes):
    data = copy.deepcopy(TINY)
    for path, value in changes.items():
        node = data
        parts = path.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        if value is None:
            node.pop(parts[-1], None)
        else:
            node[parts[-1]] = value
    return data


def _run(data, out, **options):
    run_study(study_from_mapping(data), out, **options)
    return pd.read_parquet(out / TABLE)


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory):
    """The tiny study, uninterrupted, chunks of 4."""
    return _run(TINY, tmp_path_factory.mktemp("reference"))


def test_the_table_has_a_row_per_trajectory_cell_and_controller(reference_table):
    table = reference_table
    assert len(table) == 10 * 2 * 2
    assert set(table["controller"]) == {"adaptive", "linear"}
    assert (table["status"] == "OK").all()
    for column in ("convergence_time", "periodicity_time", "steady_state_error",
                   "periodicity_error", "control_rms", "control_peak", "k_hat_final",
                   "theta1", "x0_1", "disturbance1_amplitude",
                   "uncertainty.disturbance.amplitude.high"):  # fmt: skip
        assert column in table.columns, column
    # k_hat only for the adaptive controller; the linear loop converges to the UPO in 3 T
    assert table.loc[table.controller == "adaptive", "k_hat_final"].notna().all()
    assert table.loc[table.controller == "linear", "k_hat_final"].isna().all()
    assert table.loc[table.controller == "linear", "converged"].mean() > 0.5
    # every column is in the vocabulary (fomc.metrics): a new one cannot appear undocumented
    assert [c for c in table.columns if vocabulary.lookup(c, vocabulary.TABLE) is None] == []
    # cell 0 has no disturbance, cell 1 draws its amplitude in [0, 0.2]
    cells = table.groupby("cell")["disturbance1_amplitude"]
    assert cells.max()[0] == 0.0 and 0.0 < cells.max()[1] <= 0.2


@pytest.mark.parametrize("chunk", [1, 3, 10])
def test_the_same_study_gives_the_same_table_whatever_the_chunking(
    reference_table, chunk, tmp_path
):
    table = _run(tiny(**{"engine.chunk": chunk}), tmp_path)
    pd.testing.assert_frame_equal(table, reference_table, check_exact=True)  # bitwise


def test_thread_count_does_not_change_the_table(reference_table, tmp_path):
    study = tmp_path / "tiny.json"
    study.write_text(json.dumps(TINY))
    script = (
        "import json, sys; from pathlib import Path; "
        "from fomc.study.config import study_from_mapping; from fomc.study.run import run_study; "
        "run_study(study_from_mapping(json.loads(Path(sys.argv[1]).read_text())), "
        "Path(sys.argv[2]))"
    )
    out = tmp_path / "one-thread"
    environment = {**os.environ, "FOMC_THREADS": "1"}
    subprocess.run(
        [sys.executable, "-c", script, str(study), str(out)], check=True, env=environment,
        timeout=600,
    )  # fmt: skip
    pd.testing.assert_frame_equal(pd.read_parquet(out / TABLE), reference_table, check_exact=True)


class _Interrupt:
    """A progress reporter that stops the run after ``chunks`` chunks, as Ctrl-C would."""

    def __init__(self, chunks):
        self.left = chunks

    def start(self, **_):
        pass

    def advance(self, _):
        self.left -= 1
        if self.left == 0:
            raise KeyboardInterrupt

    def finish(self):
        pass


def test_an_interrupted_run_resumed_equals_an_uninterrupted_one(reference_table, tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run_study(study_from_mapping(TINY), tmp_path, progress=_Interrupt(2))
    finished = sorted(p.name for p in (tmp_path / "chunks").glob("*.parquet"))
    assert len(finished) == 2 and not (tmp_path / TABLE).exists()
    # a half-written temporary file (a kill -9 during a write) is removed, not read
    stale = tmp_path / "chunks" / ".cell0001_traj00000008.parquet.999.tmp"
    stale.write_bytes(b"PAR1 trunc")
    run_study(study_from_mapping(TINY), tmp_path, resume=True)
    assert not stale.exists()
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["chunks_reused"] == 2
    assert manifest["chunks_run"] == len(plan(study_from_mapping(TINY))) - 2
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / TABLE), reference_table, check_exact=True
    )


def test_resuming_a_changed_study_is_refused(tmp_path):
    run_study(study_from_mapping(tiny(**{"study.trajectories": 2, "sweep": None})), tmp_path)
    changed = study_from_mapping(tiny(**{"study.trajectories": 3, "sweep": None}))
    with pytest.raises(FomcInputError) as raised:
        run_study(changed, tmp_path, resume=True)
    # named by run_study's argument (fomc run names its options: test_cli_names_the_options)
    assert raised.value.field == "resume" and "the study changed" in str(raised.value)
    with pytest.raises(FomcInputError) as raised:
        run_study(changed, tmp_path)  # without resume: refused too, naming the folder
    assert raised.value.field == "out"
    # the same study again continues the run (nothing to compute) and --force starts over
    again = run_study(
        study_from_mapping(tiny(**{"study.trajectories": 2, "sweep": None})), tmp_path
    )
    assert again.chunks_run == 0 and again.chunks_reused == 1
    assert run_study(changed, tmp_path, force=True).chunks_run == 1


def test_each_plant_s_own_orbit_as_the_reference(reference_table, tmp_path):
    """With theta unperturbed each plant's own orbit is the nominal one: the same table; with
    theta perturbed, the own orbit is found (batched Newton) for most plants and moves the
    tracking metrics."""
    unperturbed = {"uncertainty.theta.relative": 0.0, "sweep": None, "study.trajectories": 4}
    nominal = _run(tiny(**unperturbed), tmp_path / "nominal")
    own = _run(tiny(**unperturbed, **{"metrics.reference": "own"}), tmp_path / "own")
    assert own["reference_found"].all()
    columns = ["convergence_time", "steady_state_error", "periodicity_time"]
    np.testing.assert_allclose(own[columns], nominal[columns], rtol=1e-9, atol=1e-12)
    perturbed = _run(tiny(**{"metrics.reference": "own"}), tmp_path / "perturbed")
    assert perturbed["reference_found"].mean() > 0.8
    both = perturbed.merge(reference_table, on=["cell", "trajectory", "controller"])
    found = both["reference_found_x"]
    assert not np.allclose(both.loc[found, "steady_state_error_x"],
                           both.loc[found, "steady_state_error_y"])  # fmt: skip
    assert np.isnan(both.loc[~found, "steady_state_error_x"]).all()


def test_engine_keep_adds_time_series_of_chosen_trajectories(tmp_path):
    run_study(study_from_mapping(tiny(**{"engine.keep": [7], "sweep": None})), tmp_path)
    series = pd.read_parquet(tmp_path / "samples.parquet")
    assert set(series["trajectory"]) == {0, 7}
    assert set(series["controller"]) == {"adaptive", "linear"}


def _record_run_loop(monkeypatch) -> list[dict]:
    """Wrap ``fomc.model.loop.run_loop`` (what a study calls for every chunk and controller) to
    record what each call received; return the list the calls are appended to."""
    import fomc.model.loop
    import fomc.orbits.search  # noqa: F401  (binds its own run_loop first: its calls are not ours)

    calls, original = [], fomc.model.loop.run_loop

    def recording(plant, controller, **options):
        calls.append({
            # a chunk saves only the final state; the sample series (same kernel) save more
            "controller": type(controller).__name__,
            "chunk": options["save_every"] == step_count(options["t_end"], options["dt"]),
            **{key: np.array(options[key], copy=True)
               for key in ("initial_states", "theta", "disturbances")},
        })  # fmt: skip
        return original(plant, controller, **options)

    monkeypatch.setattr(fomc.model.loop, "run_loop", recording)
    return calls


def _same_bits(first: np.ndarray, second: np.ndarray) -> bool:
    return first.shape == second.shape and first.dtype == second.dtype and (
        first.tobytes() == second.tobytes())  # fmt: skip


def test_every_controller_sees_the_same_scenarios(monkeypatch, tmp_path):
    """What run_loop received, call by call: every chunk (and the sample series) runs each
    controller once, on bitwise the same initial states, plant parameters and disturbances."""
    calls = _record_run_loop(monkeypatch)
    data = tiny(**{"study.trajectories": 3, "engine.chunk": 2, "engine.samples": 1})
    study = study_from_mapping(data)
    run_study(study, tmp_path)
    controllers = sorted(type(c).__name__ for c in study.cells[0].controllers.values())
    assert len(controllers) == 2
    # calls come in blocks, one per chunk (or per cell's sample series), a call per controller
    assert len(calls) % 2 == 0 and len(calls) == 2 * (len(plan(study)) + len(study.cells))
    rows = 0
    for block in (calls[i : i + 2] for i in range(0, len(calls), 2)):
        assert sorted(call["controller"] for call in block) == controllers
        assert block[0]["chunk"] == block[1]["chunk"]
        for key in ("initial_states", "theta", "disturbances"):
            assert _same_bits(block[0][key], block[1][key]), key
        rows += len(block[0]["initial_states"]) if block[0]["chunk"] else 0
    assert rows == study.trajectories * len(study.cells)


def test_a_scenario_depends_on_seed_cell_and_index_only():
    study = study_from_mapping(TINY)
    cell = study.cells[1]
    together = sample(study.seed, cell, np.arange(10))
    for index in (0, 3, 9):
        alone = sample(study.seed, cell, [index])
        assert np.array_equal(alone.theta[0], together.theta[index])
        assert np.array_equal(alone.disturbance[0], together.disturbance[index])
    other_cell = sample(study.seed, study.cells[0], np.arange(10))
    assert not np.array_equal(other_cell.initial_state, together.initial_state)
    other_seed = sample(study.seed + 1, cell, np.arange(10))
    assert not np.array_equal(other_seed.initial_state, together.initial_state)


def test_diverging_trajectories_are_rows_with_their_status(tmp_path):
    """Far initial states: the adaptive loop leaves |y| <= 1e6 after switch-on (measured: all six
    of these), the linear one holds; the study completes with a row for each."""
    data = tiny(**{
        "study.trajectories": 6, "sweep": None, "engine.chunk": 4, "engine.samples": 0,
        "uncertainty.initial_state": {"distribution": "uniform", "low": [-40.0, -40.0],
                                      "high": [40.0, 40.0]},
    })  # fmt: skip
    table = _run(data, tmp_path)
    assert len(table) == 12
    adaptive = table[table.controller == "adaptive"]
    linear = table[table.controller == "linear"]
    assert (adaptive["status"] == "OUT_OF_BOUNDS").any()
    assert (linear["status"] == "OK").all()
    stopped = table["status"] != "OK"
    assert table.loc[stopped, ["control_rms", "convergence_time"]].isna().all().all()
    assert not table.loc[stopped, "converged"].any()
    assert (table.loc[stopped, "steps_completed"] < round(4 * 2 * np.pi / 0.01)).all()
    start = table.loc[stopped, ["x0_1", "x0_2"]].abs().max(axis=1)
    assert (table.loc[stopped, "state_peak"] >= start).all()  # the last accepted state's peak


BAD = [
    ({"study.trajectories": 0}, "study.trajectories", ">= 1"),
    ({"study.trajectories": -5}, "study.trajectories", ">= 1"),
    ({"study.seed": "x"}, "study.seed", "integer"),
    ({"study.name": "a b"}, "study.name", "letters"),
    ({"study.colour": 3}, "study.colour", "a key among"),
    ({"plant.system": "lorenz"}, "plant.system", "'duffing'"),
    ({"plant.alpha": 0.0}, "plant.alpha", "0 < x <= 1"),
    ({"plant.alpha": 1.2}, "plant.alpha", "0 < x <= 1"),
    ({"plant.alpha": "high"}, "plant.alpha", "0 < x <= 1"),
    ({"time.t_end": "0.5T"}, "time.t_end", "a time > control_on"),
    ({"time.t_end": "soon"}, "time.t_end", '"4T"'),
    ({"time.dt": -0.1}, "time.dt", "<= x <="),
    ({"uncertainty.theta.distribution": "cauchy"}, "uncertainty.theta.distribution", "'uniform'"),
    ({"uncertainty.theta.relative": 2.0}, "uncertainty.theta.relative", "0 <= x <= 1"),
    (
        {"uncertainty.initial_state.low": [2.0, 2.0]},
        "uncertainty.initial_state.low[0]",
        "low <= high",
    ),  # fmt: skip
    (
        {"uncertainty.initial_state.low": [0.0, 0.0, 0.0]},
        "uncertainty.initial_state.low",
        "a list of 2 numbers",
    ),  # fmt: skip
    ({"uncertainty.disturbance.components": 4}, "uncertainty.disturbance.components", "<= 3"),
    (
        {"uncertainty.disturbance.amplitude.low": 0.5},
        "uncertainty.disturbance.amplitude.low",
        "low <= high",
    ),  # fmt: skip
    ({"controllers.adaptive.kind": "pid"}, "controllers.adaptive.kind", "'adaptive'"),
    ({"controllers.adaptive.eta": [1.0]}, "controllers.adaptive.eta", "2"),
    ({"controllers.adaptive.speed": 1}, "controllers.adaptive.speed", "a field among"),
    ({"controllers.linear.t_on": 3.0}, "controllers.linear.t_on", "time.control_on"),
    ({"controllers": {}}, "controllers", "at least one"),
    ({"metrics.tolerance": 0}, "metrics.tolerance", "> 0"),
    ({"metrics.steady_window": "9T"}, "metrics.steady_window", "at most"),
    ({"engine.memory": {"kind": "short"}}, "engine.memory.kind", "'compressed'"),
    (
        {"engine.memory": {"kind": "compressed", "tolerance": 1.0}},
        "engine.memory.tolerance",
        "<= 0.001",
    ),  # fmt: skip
    ({"engine.chunk": 0}, "engine.chunk", ">= 1"),
    ({"engine.keep": [10]}, "engine.keep[0]", "<= 9"),
    ({"metrics.reference": "mine"}, "metrics.reference", "'own'"),
    ({"sweep": {"plant.colour": [1, 2]}}, "plant.colour", "a key among"),
    ({"sweep": {"solver.order": [1, 2]}}, "sweep.solver.order", "a dotted path"),
    ({"sweep": {"uncertainty.theta": [1, 2]}}, "sweep.uncertainty.theta", "scalar"),
    ({"sweep": {"plant.alpha": []}}, "sweep.plant.alpha", "non-empty list"),
    ({"sweep": {"plant.alpha": [0.9, 1.5]}}, "plant.alpha", "sweep cell"),
]


@pytest.mark.parametrize("changes, field, allowed", BAD)
def test_malformed_studies_are_rejected_naming_the_field(changes, field, allowed):
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(tiny(**changes))
    matches = [e for e in raised.value.errors if e.field == field]
    assert matches, [str(e) for e in raised.value.errors]
    assert allowed in str(matches[0]), str(matches[0])


def test_every_mistake_is_reported_at_once():
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(tiny(**{"study.trajectories": 0, "plant.alpha": 2.0,
                                   "metrics.tolerance": -1}))  # fmt: skip
    fields = {e.field for e in raised.value.errors}
    assert {"study.trajectories", "plant.alpha", "metrics.tolerance"} <= fields
    assert len(str(raised.value).splitlines()) == len(raised.value.errors)


_leaves = st.none() | st.booleans() | st.integers(-5, 5) | st.floats() | st.text(max_size=4)
_values = st.recursive(
    _leaves,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)
_paths = st.sampled_from(
    ["study.trajectories", "study.seed", "plant.system", "plant.alpha", "plant.constants",
     "time.dt", "time.t_end", "time.control_on", "uncertainty.theta",
     "uncertainty.initial_state.low", "uncertainty.disturbance", "controllers.adaptive",
     "controllers.linear.gains", "metrics", "engine.memory", "sweep", "study", "plant"]
)  # fmt: skip


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_paths, _values), min_size=1, max_size=3))
def test_random_malformed_studies_never_raise_anything_but_input_errors(changes):
    data = copy.deepcopy(TINY)
    for path, value in changes:
        node = data
        parts = path.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[parts[-1]] = value
    try:
        study_from_mapping(data)
    except FomcInputError as error:
        assert str(error)  # one line per mistake, each naming a field
        for line in str(error).splitlines():
            assert ": got " in line and "; allowed: " in line


def test_fomc_validate_and_run_on_the_command_line(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(
        'study = {name = "cli", seed = 1, trajectories = 2}\n'
        'plant = {system = "duffing", harmonics = 16}\n'
        'time = {dt = 0.01, t_end = "3T", control_on = "1T"}\n'
        'metrics = {steady_window = "1T"}\n'
        "engine = {samples = 0}\n"
        '[controllers.adaptive]\nkind = "adaptive"\n'
    )
    command = [sys.executable, "-m", "fomc"]
    checked = subprocess.run([*command, "validate", str(study)], capture_output=True, text=True)
    assert checked.returncode == 0 and checked.stdout.startswith("ok: study 'cli'")
    ran = subprocess.run(
        [*command, "run", str(study), "--out", str(tmp_path / "out"), "--quiet"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    assert len(pd.read_parquet(tmp_path / "out" / TABLE)) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text(study.read_text().replace("trajectories = 2", "trajectories = -1").replace(
        'harmonics = 16', 'harmonics = 16, alpha = 3'))  # fmt: skip
    rejected = subprocess.run([*command, "run", str(bad)], capture_output=True, text=True)
    assert rejected.returncode == 2
    lines = rejected.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("fomc: error: ") for line in lines)
    assert "Traceback" not in rejected.stderr
    assert load_study(study).trajectories == 2


def test_a_replayed_trajectory_has_the_metrics_of_its_row(reference_table, tmp_path):
    """fomc simulate --from: the same scenario, the full time series, the same numbers."""
    from fomc.apps.simulate import simulate
    from fomc.study.replay import replay_config

    store = tmp_path / "store"
    run_study(study_from_mapping(TINY), store)
    row = reference_table.query("cell == 1 and trajectory == 6 and controller == 'linear'").iloc[0]
    config = replay_config(store, cell=1, trajectory=6, controller="linear")
    metrics = simulate(config).metrics["linear"]
    assert metrics["status"] == row["status"] == "OK"
    # every column the row shares with metrics.json, by its one name (fomc.metrics)
    shared = [n for n in vocabulary.names(vocabulary.METRICS_JSON) if n in reference_table]
    assert {"convergence_time", "periodicity_time", "steady_state_error", "control_rms",
            "state_peak", "steps_completed"} <= set(shared)  # fmt: skip
    for name in shared:
        if isinstance(metrics[name], (bool, str)):
            assert metrics[name] == row[name], name
        elif pd.isna(row[name]):  # k_hat_final of the linear controller
            assert np.isnan(metrics[name]), name
        else:
            assert row[name] == pytest.approx(metrics[name], rel=1e-9, abs=1e-9), name
    with pytest.raises(FomcInputError) as raised:
        replay_config(store, cell=1, trajectory=10, controller="linear")
    assert raised.value.field == "trajectory"  # the argument (fomc simulate says --trajectory)
