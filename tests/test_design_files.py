"""Design files and fomc.evaluate: a file's rows reach the kernel unchanged (and a replay of a row
is that row), fomc.evaluate gives fomc run's rows bit for bit, a chunk that mixes orders or
switch-on times gives the rows of the studies that fix them, and a bad file is one line naming
it and its column."""

import copy
import os
import re

import numpy as np
import pandas as pd
import pytest

import fomc
from fomc.errors import FomcInputError
from fomc.grid import step_count
from fomc.model.disturbance import BLOCK
from fomc.study.config import StudyErrors, load_study, study_from_mapping
from fomc.study.run import TABLE, run_study

STUDY = {
    "study": {"name": "designed", "seed": 5, "trajectories": 6},
    "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16},
    "time": {"dt": 0.02, "t_end": "3T", "control_on": "1T"},
    "uncertainty": {
        "theta": {"distribution": "uniform", "relative": 0.1},
        "initial_state": {"distribution": "uniform", "low": [-1.0, -1.0], "high": [1.0, 1.0]},
    },
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
    "metrics": {"tolerance": 0.05, "steady_window": "1T"},
    "engine": {"memory": {"kind": "compressed", "tolerance": 1e-10}, "chunk": 4, "samples": 0},
}

#: The quantities the design below gives, every kind: plant, state, disturbance, order,
#: switch-on, a controller setting.
COLUMNS = ["theta1", "theta2", "theta3", "theta4", "x0_1", "x0_2", "disturbance1_amplitude",
           "disturbance1_frequency", "disturbance1_phase", "alpha", "control_on",
           "linear_bandwidth"]  # fmt: skip


def _design(rows: int, seed: int = 3) -> pd.DataFrame:
    """Scenarios an outside tool could have made (awkward numbers: full 17 digits)."""
    rng = np.random.default_rng(seed)
    period = 2 * np.pi
    return pd.DataFrame({
        "theta1": -1.0 + 0.1 * rng.uniform(-1, 1, rows),
        "theta2": 1.0 + 0.1 * rng.uniform(-1, 1, rows),
        "theta3": 0.15 + 0.01 * rng.uniform(-1, 1, rows),
        "theta4": 0.3 + 0.03 * rng.uniform(-1, 1, rows),
        "x0_1": rng.uniform(-1, 1, rows),
        "x0_2": rng.uniform(-1, 1, rows),
        "disturbance1_amplitude": rng.uniform(0, 0.2, rows),
        "disturbance1_frequency": rng.uniform(0.5, 3.0, rows),
        "disturbance1_phase": rng.uniform(0, 2 * np.pi, rows),
        "alpha": rng.choice([0.96, 0.98], rows),
        "control_on": rng.uniform(0.5 * period, period, rows),
        "linear_bandwidth": rng.uniform(1.0, 3.0, rows),
    })  # fmt: skip


def _with_file(data: dict, path) -> dict:
    data = copy.deepcopy(data)
    data["uncertainty"]["design"] = {"file": str(path)}
    return data


def _record_run_loop(monkeypatch) -> list[dict]:
    """What fomc.model.loop.run_loop received, call by call."""
    import fomc.model.loop
    import fomc.orbits.search  # noqa: F401  (binds its own run_loop first: its calls are not ours)

    calls, original = [], fomc.model.loop.run_loop

    def recording(plant, settings, **options):
        each = settings if isinstance(settings, list) else [settings] * len(
            options["initial_states"])  # fmt: skip
        calls.append({
            "kind": each[0].name, "alpha": options["alpha"],
            "chunk": options["save_every"] == step_count(options["t_end"], options["dt"]),
            "t_on": np.array([s.t_on for s in each]),
            "bandwidth": np.array([getattr(s, "bandwidth", np.nan) for s in each]),
            **{key: np.array(options[key], copy=True)
               for key in ("initial_states", "theta", "disturbances")},
        })  # fmt: skip
        return original(plant, settings, **options)

    monkeypatch.setattr(fomc.model.loop, "run_loop", recording)
    return calls


def test_a_design_file_s_rows_reach_the_kernel_unchanged(monkeypatch, tmp_path):
    """Every value of every row of a CSV file reaches the engine bit for bit (theta, x0 and the
    disturbance block of its parameter rows, its order, its controllers' switch-on and
    bandwidth), is its row's columns in the table, and is what a replay of the row runs
    (fomc simulate --from: replay_config)."""
    from fomc.study.replay import replay_config

    design = _design(6)
    path = tmp_path / "design.csv"
    design.to_csv(path, index=False, float_format="%.17g")
    calls = _record_run_loop(monkeypatch)
    study = study_from_mapping(_with_file(STUDY, path))
    assert study.cells[0].uncertainty.design_name == "file"
    store = tmp_path / "store"
    run_study(study, store)
    monkeypatch.undo()
    # the kernel's inputs, row by row (a chunk runs one launch per order and controller)
    seen = {}
    for call in calls:
        assert call["chunk"]
        for b in range(len(call["initial_states"])):
            theta = call["theta"][b]
            key = (call["kind"], tuple(call["initial_states"][b]))
            seen[key] = (call["alpha"], theta, call["disturbances"][b], call["t_on"][b],
                         call["bandwidth"][b])  # fmt: skip
    table = pd.read_parquet(store / TABLE)
    for i, row in design.iterrows():
        for kind in ("adaptive", "linear"):
            alpha, theta, block, t_on, bandwidth = seen[(kind, (row["x0_1"], row["x0_2"]))]
            assert alpha == row["alpha"]
            assert theta.tolist() == [row[f"theta{j}"] for j in (1, 2, 3, 4)]
            values = BLOCK.decode(block)
            assert [values["amplitude1"], values["frequency1"], values["phase1"]] == [
                row["disturbance1_amplitude"], row["disturbance1_frequency"],
                row["disturbance1_phase"]]  # fmt: skip
            assert values["bias"] == 0.0 and values["amplitude2"] == 0.0
            assert t_on == row["control_on"]
            if kind == "linear":
                assert bandwidth == row["linear_bandwidth"]
            stored = table.query(f"trajectory == {i} and controller == '{kind}'").iloc[0]
            for column in COLUMNS:
                if column == "linear_bandwidth" and kind == "adaptive":
                    assert np.isnan(stored[column])  # it did not act on the adaptive loop
                else:
                    assert stored[column] == row[column], (column, i)
    # a replay of a row is that row's scenario (and the store keeps no copy of the file)
    setup = replay_config(store, cell=0, trajectory=4, controller="linear")
    row = design.iloc[4]
    assert setup.theta == tuple(row[f"theta{j}"] for j in (1, 2, 3, 4))
    assert setup.x0 == (row["x0_1"], row["x0_2"]) and setup.alpha == row["alpha"]
    assert setup.disturbance.tones == ((row["disturbance1_amplitude"],
                                        row["disturbance1_frequency"], row["disturbance1_phase"]),)
    assert setup.controllers[0].t_on == row["control_on"]
    assert setup.controllers[0].bandwidth == row["linear_bandwidth"]
    from fomc.apps.simulate import simulate  # and it runs to the row's metrics

    metrics = simulate(setup).metrics["linear"]
    stored = table.query("trajectory == 4 and controller == 'linear'").iloc[0]
    for name in ("convergence_time", "periodicity_time", "steady_state_error", "control_rms",
                 "state_peak", "steps_completed"):  # fmt: skip
        if pd.isna(stored[name]):
            assert metrics[name] is None or np.isnan(metrics[name]), name
        else:
            assert stored[name] == pytest.approx(metrics[name], rel=1e-9, abs=1e-9), name
    # a changed file is a different study: a resumed run and a replay refuse it
    changed = design.copy()
    changed.loc[0, "x0_1"] = 0.5
    changed.to_csv(path, index=False, float_format="%.17g")
    assert study_from_mapping(_with_file(STUDY, path)).digest != study.digest
    with pytest.raises(FomcInputError, match="another design file"):
        replay_config(store, cell=0, trajectory=4, controller="linear")
    with pytest.raises(FomcInputError, match="the study changed"):
        run_study(study_from_mapping(_with_file(STUDY, path)), store, resume=True)


def test_a_design_file_is_named_relative_to_its_study_file(tmp_path):
    folder = tmp_path / "studies"
    folder.mkdir()
    _design(6).to_parquet(folder / "scenarios.parquet")
    text = (
        'study = {name = "relative", seed = 5, trajectories = 6}\n'
        'plant = {system = "duffing", harmonics = 16}\n'
        'time = {dt = 0.02, t_end = "3T", control_on = "1T"}\n'
        'metrics = {steady_window = "1T"}\n'
        'uncertainty = {design = {file = "scenarios.parquet"}}\n'
        '[controllers.linear]\nkind = "linear"\n'
    )
    (folder / "study.toml").write_text(text)
    cwd = os.getcwd()
    os.chdir(tmp_path)  # not the study's folder
    try:
        study = load_study("studies/study.toml")
    finally:
        os.chdir(cwd)
    assert os.path.isabs(study.source["uncertainty"]["design"]["file"])  # a replay finds it
    assert study.cells[0].uncertainty.design.rows == 6


def test_evaluate_gives_fomc_run_s_rows_bit_for_bit(tmp_path):
    """fomc.evaluate(study, design) and fomc run of the same study with the design as its file:
    the same table, row for row, every column bit for bit. 1000 scenarios (the issue's size) of a
    short horizon, so that both runs take seconds; two orders, two switch-on times and two
    bandwidths mixed in every chunk, and a sweep of two cells."""
    design = _design(1000, seed=8)
    # two switch-on times and two bandwidths: a linear controller's distinct settings each cost
    # a gain design (~60 ms), one per scenario with continuous ones (the 6-row tests have them)
    period = 2 * np.pi
    design["control_on"] = np.where(design["x0_1"] > 0, 0.5 * period, period)
    design["linear_bandwidth"] = np.where(design["x0_2"] > 0, 1.5, 2.5)
    data = copy.deepcopy(STUDY)
    data["study"]["trajectories"] = 1000
    data["engine"]["chunk"] = 400
    data["sweep"] = {"metrics.tolerance": [0.05, 0.1]}
    path = tmp_path / "design.parquet"
    design.to_parquet(path)
    store = tmp_path / "store"
    run_study(study_from_mapping(_with_file(data, path)), store)
    table = pd.read_parquet(store / TABLE)
    evaluated = fomc.evaluate(study_from_mapping(data), design)
    assert len(evaluated) == 1000 * 2 * 2
    pd.testing.assert_frame_equal(evaluated, table, check_exact=True)
    # a subset of controllers: the same rows of those controllers
    linear = fomc.evaluate(study_from_mapping(data), design.iloc[:5], controllers=["linear"])
    expected = table.query("controller == 'linear' and trajectory < 5").reset_index(drop=True)
    pd.testing.assert_frame_equal(linear, expected, check_exact=True)


def test_evaluate_gives_a_missing_quantity_its_nominal_value():
    """A quantity the study draws but the design lacks is at its nominal value (theta: the plant's,
    x0: the plant's initial state); a fixed one keeps its value."""
    design = pd.DataFrame({"x0_1": [0.25, -0.25]})
    rows = fomc.evaluate(study_from_mapping(STUDY), design, controllers="adaptive")
    plant = fomc.get_plant("duffing")
    assert rows["x0_1"].tolist() == [0.25, -0.25]
    assert rows["x0_2"].tolist() == [plant.initial_state[1]] * 2
    for j in range(4):
        assert rows[f"theta{j + 1}"].tolist() == [plant.theta[j]] * 2
    with pytest.raises(FomcInputError) as raised:
        fomc.evaluate(study_from_mapping(STUDY), pd.DataFrame({"theta7": [1.0]}))
    assert raised.value.field == "design" and "theta7" in str(raised.value)
    with pytest.raises(FomcInputError) as raised:
        fomc.evaluate(study_from_mapping(STUDY), design, controllers=["pid"])
    assert raised.value.field == "controllers"


def test_rows_of_mixed_orders_and_switch_ons_are_those_of_the_studies_that_fix_them(tmp_path):
    """A chunk whose scenarios have two orders and two switch-on times runs one launch per order
    and summarises per switch-on: each row is bit for bit the row of a study that fixes that
    order and switch-on (plant.alpha, time.control_on) and runs only that scenario."""
    design = _design(6, seed=4)
    design["alpha"] = [0.96, 0.98, 0.96, 0.98, 0.98, 0.96]
    period = 2 * np.pi
    design["control_on"] = [period, 0.5 * period, 0.5 * period, period, period, 0.5 * period]
    mixed = fomc.evaluate(study_from_mapping(STUDY), design)
    for i in (0, 1, 2):
        row = design.iloc[[i]]
        data = copy.deepcopy(STUDY)
        data["study"]["trajectories"] = 1
        data["plant"]["alpha"] = float(row["alpha"].iloc[0])
        data["time"]["control_on"] = float(row["control_on"].iloc[0])
        alone = fomc.evaluate(study_from_mapping(data),
                              row.drop(columns=["alpha", "control_on"]).reset_index(drop=True))
        for kind in ("adaptive", "linear"):
            got = mixed.query(f"trajectory == {i} and controller == '{kind}'").iloc[0]
            want = alone.query(f"controller == '{kind}'").iloc[0]
            for column in want.index:
                if column in ("trajectory", "alpha", "control_on"):
                    continue
                same = got[column] == want[column] or (pd.isna(got[column]) and pd.isna(
                    want[column]))  # fmt: skip
                assert same, (i, kind, column, got[column], want[column])


def test_scenarios_that_differ_only_in_switch_on_share_one_gain_design(monkeypatch):
    """The linear gains do not depend on the switch-on: 8 scenarios of one order and bandwidth
    with 8 switch-on times make one gain design per kernel launch (chunks of 4: 2), not 8."""
    from fomc.model.controllers.linear import Linear

    design = _design(8, seed=6).drop(columns=["alpha", "linear_bandwidth"])
    design["control_on"] = np.linspace(0.5, 1.0, 8) * 2 * np.pi
    calls = []
    original = Linear.design

    def counted(self, plant, context):
        calls.append(self.t_on)
        return original(self, plant, context)

    study = study_from_mapping(STUDY)
    before = fomc.evaluate(study, design, controllers=["linear"])
    monkeypatch.setattr(Linear, "design", counted)
    after = fomc.evaluate(study, design, controllers=["linear"])
    assert len(calls) == 2, calls  # one per launch: the first scenario's settings design it
    pd.testing.assert_frame_equal(before, after, check_exact=True)


LINE = re.compile(r"^\S.*: got .*; allowed: .+$")


def _hostile(tmp_path):
    """(label, file name, content: bytes or a DataFrame written as its suffix says, what the
    error must name)."""
    good = _design(6)
    wrong = good.copy()
    wrong.loc[3, "x0_1"] = np.nan
    far = good.copy()
    far.loc[2, "disturbance1_frequency"] = 1e4
    negative = good.copy()
    negative.loc[1, "disturbance1_amplitude"] = -0.1
    late = good.copy()
    late.loc[5, "control_on"] = 30.0
    bad_order = good.copy()
    bad_order.loc[0, "alpha"] = 1.5
    orders = pd.concat([good] * 3, ignore_index=True).iloc[:6].copy()
    bandwidth = good.copy()
    bandwidth.loc[0, "linear_bandwidth"] = -2.0
    text = good.copy()
    text["x0_1"] = ["a", "b", "c", "d", "e", "f"]
    csv = good.to_csv(index=False).encode()
    lines = csv.split(b"\n")
    return [
        ("missing column", "d.csv", good.drop(columns=["x0_2"]), "'x0_2'"),
        ("unknown column", "d.csv", good.assign(colour=1.0), "'colour'"),
        ("NaN", "d.parquet", wrong, "'x0_1' row 3"),
        ("empty field", "d.csv", b"\n".join([lines[0], b"," + lines[1].split(b",", 1)[1],
                                               *lines[2:]]), "'theta1' row 0"),
        ("beyond Nyquist", "d.csv", far, "'disturbance1_frequency' row 2"),
        ("negative amplitude", "d.csv", negative, "'disturbance1_amplitude' row 1"),
        ("switch-on too late", "d.csv", late, "'control_on' row 5"),
        ("order beyond 1", "d.csv", bad_order, "'alpha' row 0"),
        ("a bandwidth linear refuses", "d.csv", bandwidth, "'linear_bandwidth'"),
        ("text column", "d.csv", text, "'x0_1'"),
        ("wrong row count", "d.csv", pd.concat([good, good]), "12 rows"),
        ("too few rows", "d.csv", good.iloc[:2], "2 rows"),
        ("header only", "d.csv", good.iloc[:0], "d.csv"),
        ("an index column", "d.csv", good.to_csv().encode(), "Unnamed: 0"),
        ("binary junk", "d.csv", bytes(range(256)) * 8, "d.csv"),
        ("junk parquet", "d.parquet", b"PAR1" + bytes(200) + b"PAR1", "d.parquet"),
        ("csv named parquet", "d.parquet", csv, "d.parquet"),
        ("empty file", "d.csv", b"", "d.csv"),
        ("UTF-16", "d.csv", good.to_csv(index=False).encode("utf-16"), "d.csv"),
        ("other suffix", "d.xlsx", csv, "d.xlsx"),
        ("infinite value", "d.csv", good.assign(x0_1=np.inf), "'x0_1' row 0"),
        ("duplicate columns", "d.csv", csv.replace(b"x0_2", b"x0_1", 1), "d.csv"),
        ("three orders of two", "d.csv", orders.assign(alpha=[0.9, 0.95, 0.98] * 2), None),
    ]


def test_a_bad_design_file_is_one_line_naming_it_and_its_column(tmp_path):
    for index, (label, name, content, named) in enumerate(_hostile(tmp_path)):
        folder = tmp_path / f"case{index}"
        folder.mkdir()
        path = folder / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif name.endswith(".parquet"):
            content.to_parquet(path)
        else:
            content.to_csv(path, index=False, float_format="%.17g")
        data = _with_file(STUDY, path)
        if named is None:  # a valid file: three orders are allowed
            study_from_mapping(data)
            continue
        with pytest.raises(StudyErrors) as raised:
            study_from_mapping(data)
        lines = str(raised.value).splitlines()
        assert all(LINE.match(line) and len(line) < 600 for line in lines), (label, lines)
        mine = [line for line in lines if line.startswith("uncertainty.design")]
        assert mine, (label, lines)
        assert any(str(path) in line or name in line for line in mine), (label, mine)
        assert any(named in line for line in mine), (label, mine)


def test_a_design_file_that_is_not_a_file_is_refused(tmp_path):
    for label, path in (("a folder", tmp_path / "folder.csv"), ("missing", tmp_path / "no.csv"),
                        ("a pipe", tmp_path / "pipe.csv")):  # fmt: skip
        if label == "a folder":
            path.mkdir()
        if label == "a pipe":
            os.mkfifo(path)
        with pytest.raises(StudyErrors) as raised:
            study_from_mapping(_with_file(STUDY, path))
        assert raised.value.errors[0].field == "uncertainty.design.file", label
        assert str(path) in str(raised.value), label
    for value in ("", 3, ["d.csv"], "a" * 5000 + ".csv"):
        data = copy.deepcopy(STUDY)
        data["uncertainty"]["design"] = {"file": value}
        with pytest.raises(StudyErrors) as raised:
            study_from_mapping(data)
        assert raised.value.errors[0].field == "uncertainty.design.file", value
    data = copy.deepcopy(STUDY)
    data["uncertainty"]["design"] = {"path": "d.csv"}
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    assert {"uncertainty.design.path", "uncertainty.design.file"} <= {
        e.field for e in raised.value.errors}  # fmt: skip


def test_the_readme_s_evaluate_example_runs(capsys):
    """The README's fomc.evaluate example, as it is written there."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    block = readme.split("**From Python**", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    cwd = os.getcwd()
    os.chdir(root)
    try:
        exec(compile(block, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    printed = capsys.readouterr().out
    assert "linear_bandwidth" in printed and len(printed.splitlines()) == 4
