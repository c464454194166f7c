"""Sweeps: grid axes and zipped axes (``[[sweep.zip]]``: settings that vary together), the cells
and coordinates they give, what is refused (naming the key), the cell cap, and the manifest of a
run: every setting as run, no null among them."""

import json
import math
import re
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from fomc.errors import FomcInputError
from fomc.study.config import MAX_CELLS, StudyErrors, load_study, study_from_mapping

sys.path.insert(0, str(Path(__file__).parent))
from test_study import TINY, tiny  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _errors(data) -> list[FomcInputError]:
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    return raised.value.errors


def test_a_zip_varies_its_settings_together_inside_the_grid():
    data = tiny(sweep={
        "uncertainty.disturbance.amplitude.high": [0.0, 0.2],
        "zip": {"plant.alpha": [0.9, 0.95, 0.98], "metrics.tolerance": [0.04, 0.05, 0.06]},
    })  # fmt: skip
    study = study_from_mapping(data)
    assert study.sweep == (("uncertainty.disturbance.amplitude.high",),
                           ("plant.alpha", "metrics.tolerance"))  # fmt: skip
    coordinates = [cell.coordinates for cell in study.cells]
    # the grid of two axes, the last (the zip) varying fastest, each cell a position of the zip
    assert coordinates == [
        {"uncertainty.disturbance.amplitude.high": high, "plant.alpha": alpha,
         "metrics.tolerance": tolerance}
        for high in (0.0, 0.2) for alpha, tolerance in ((0.9, 0.04), (0.95, 0.05), (0.98, 0.06))
    ]  # fmt: skip
    for cell in study.cells:  # each cell is the study with its values applied
        assert cell.alpha == cell.coordinates["plant.alpha"]
        assert cell.tolerance == cell.coordinates["metrics.tolerance"]
        assert cell.uncertainty.amplitude.high == cell.coordinates[
            "uncertainty.disturbance.amplitude.high"]  # fmt: skip
    assert [cell.index for cell in study.cells] == list(range(6))


def test_several_zips_are_several_axes_and_one_zip_alone_is_the_whole_sweep():
    data = tiny(sweep={"zip": [
        {"plant.alpha": [0.9, 0.95], "time.control_on": ["1T", "0.5T"]},
        {"metrics.tolerance": [0.04, 0.05, 0.06]},
    ]})  # fmt: skip
    study = study_from_mapping(data)
    assert study.sweep == (("plant.alpha", "time.control_on"), ("metrics.tolerance",))
    assert len(study.cells) == 2 * 3
    assert [(c.alpha, c.control_on / c.period) for c in study.cells[::3]] == [(0.9, 1.0),
                                                                                (0.95, 0.5)]
    # a zip of one setting is a grid axis under another name: the same cells
    alone = study_from_mapping(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.95]}}))
    grid = study_from_mapping(tiny(sweep={"plant.alpha": [0.9, 0.95]}))
    assert [c.coordinates for c in alone.cells] == [c.coordinates for c in grid.cells]
    assert alone.resolved()["cells"] == grid.resolved()["cells"]


def test_zipped_lists_of_different_lengths_are_refused_naming_each_setting_and_its_length():
    [error] = _errors(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.95, 1.0],
                                          "metrics.tolerance": [0.04, 0.05]}}))  # fmt: skip
    assert error.field == "sweep.zip"
    assert error.given == "plant.alpha: 3 values, metrics.tolerance: 2 values"
    assert "one length" in error.allowed
    # in a list of zips, the one that is wrong
    zips = [{"plant.alpha": [0.9, 0.95]}, {"metrics.tolerance": [0.04], "plant.harmonics": [8, 12]}]
    [error] = _errors(tiny(sweep={"zip": zips}))
    assert error.field == "sweep.zip[1]" and "plant.harmonics: 2 values" in error.given


@pytest.mark.parametrize("path", ["study.seed", "study.trajectories", "study.name",
                                  "study.description", "engine.chunk", "engine.memory",
                                  "engine.samples", "engine.keep", "sweep.x"])  # fmt: skip
def test_a_setting_that_cannot_vary_per_cell_is_refused_by_name_in_a_grid_and_in_a_zip(path):
    [error] = _errors(tiny(sweep={path: [1, 2]}))
    assert error.field == f"sweep.{path}" and "cannot vary per cell" in error.allowed
    [error] = _errors(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.95], path: [1, 2]}}))
    assert error.field == f"sweep.zip.{path}" and "cannot vary per cell" in error.allowed


def test_what_else_would_duplicate_a_cell_is_refused_naming_the_key():
    # a setting swept twice (as an axis and in a zip)
    zipped = {"plant.alpha": [0.9, 0.95], "metrics.tolerance": [0.04, 0.05]}
    [error] = _errors(tiny(sweep={"plant.alpha": [0.9, 1.0], "zip": zipped}))
    assert error.field == "sweep.zip.plant.alpha" and "swept once" in error.allowed
    # a repeated position of a zip (each value may repeat, the pair may not)
    study = study_from_mapping(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.9],
                                                   "metrics.tolerance": [0.04, 0.05]}}))
    assert len(study.cells) == 2
    [error] = _errors(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.95, 0.9],
                                          "metrics.tolerance": [0.04, 0.05, 0.04]}}))
    assert error.field == "sweep.zip" and "position 2 has the values of position 0" in error.allowed
    # values that resolve to the same cell: one step after the adjustment to T / round(T / dt),
    # and a time in periods beside the same time in seconds
    [error] = _errors(tiny(sweep={"time.dt": [0.01, 0.0100001]}))
    assert error.field == "sweep.time.dt" and "cells 0 and 1 resolve to the same" in error.allowed
    [error] = _errors(tiny(sweep={"time.control_on": ["1T", 2 * math.pi]}))
    assert error.field == "sweep.time.control_on" and "same settings" in error.allowed
    [error] = _errors(tiny(sweep={"zip": {"plant.alpha": [0.9, 0.9],
                                          "time.dt": [0.01, 0.0100001]}}))
    assert error.field == "sweep.zip.time.dt" and "same settings" in error.allowed
    # the grid of the tiny study is untouched by the check
    assert len(study_from_mapping(TINY).cells) == 2


def test_the_cell_cap_counts_a_zip_once_by_its_length():
    alphas = [round(0.9 + 1e-4 * i, 4) for i in range(MAX_CELLS)]
    tolerances = [round(0.01 + 1e-5 * i, 6) for i in range(MAX_CELLS)]
    light = {"study.trajectories": 1, "engine.samples": 0, "uncertainty": None}
    zipped = {"zip": {"plant.alpha": alphas, "metrics.tolerance": tolerances}}
    study = study_from_mapping(tiny(**light, sweep=zipped))
    assert len(study.cells) == MAX_CELLS  # 1000 positions of two settings: 1000 cells, not 10^6
    errors = _errors(tiny(**light, sweep={**zipped, "plant.harmonics": [16, 20]}))
    assert [(e.field, e.given) for e in errors] == [("sweep", "2000 cells (1000 x 2)")]
    errors = _errors(tiny(**light, sweep={"zip": {"plant.alpha": [*alphas, 0.5],
                                                  "metrics.tolerance": [*tolerances, 0.5]}}))
    assert {e.field for e in errors} == {"sweep.zip.plant.alpha", "sweep.zip.metrics.tolerance"}
    assert all(f"at most {MAX_CELLS} sweep cells" in e.allowed for e in errors)


@pytest.mark.parametrize("zip_value", [5, [], {}, [{"plant.alpha": [0.9]}, 3], {"plant": [1]}])
def test_a_malformed_zip_is_one_line_naming_it(zip_value):
    errors = _errors(tiny(sweep={"zip": zip_value}))
    assert errors and all(e.field.startswith("sweep.zip") for e in errors), errors


def _readme_block(heading: str, language: str) -> str:
    text = (ROOT / "README.md").read_text()
    section = text[text.index(heading):]
    match = re.search(rf"```{language}\n(.*?)```", section, re.S)
    assert match, f"no {language} block under {heading}"
    return match.group(1)


def test_the_readme_sweep_example_gives_the_cells_it_says():
    sweep = tomllib.loads(_readme_block("### Sweeps: grids and zipped axes", "toml"))["sweep"]
    data = tomllib.loads((ROOT / "studies" / "quickstart.toml").read_text())
    data["sweep"] = sweep
    study = study_from_mapping(data)
    assert len(study.cells) == 6
    assert study.sweep == (("uncertainty.theta.relative",), ("plant.alpha", "time.dt"))
    pairs = {(c.coordinates["plant.alpha"], c.coordinates["time.dt"]) for c in study.cells}
    assert pairs == {(0.9, 0.01), (0.95, 0.005), (1.0, 0.0025)}


def _nulls(value, path=""):
    if value is None:
        yield path
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _nulls(item, f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _nulls(item, f"{path}[{i}]")


@pytest.fixture(scope="module")
def zipped_run(tmp_path_factory):
    """A zipped sweep through alpha = 1 (the compressed memory's exact kernel), both
    controllers, the linear gains left to the rule, u unsaturated: run into a store."""
    from fomc.study.run import run_study

    zipped = {"plant.alpha": [0.98, 1.0], "metrics.tolerance": [0.05, 0.06]}
    data = tiny(**{"study.trajectories": 3, "engine.chunk": 3, "engine.samples": 1,
                   "sweep": {"zip": zipped}})
    study = study_from_mapping(data)
    out = tmp_path_factory.mktemp("zipped") / "store"
    run_study(study, out)
    return study, out


def test_a_freshly_written_manifest_has_no_null_setting(zipped_run):
    study, out = zipped_run
    manifest = json.loads((out / "manifest.json").read_text())
    assert list(_nulls(manifest)) == []
    assert manifest["sweep"] == [["plant.alpha", "metrics.tolerance"]]
    for entry, cell in zip(manifest["cells"], study.cells, strict=True):
        adaptive, linear = entry["controllers"]["adaptive"], entry["controllers"]["linear"]
        assert adaptive["u_max"] == linear["u_max"] == "inf"  # no saturation
        assert len(adaptive["eta"]) == 2 and len(adaptive["gamma"]) == 4  # the plant's defaults
        # the gains the rule gave on this cell's orbit, as the kernel received them
        assert linear["gains_setting"] == "auto"
        assert len(linear["gains"]) == 2 and all(isinstance(g, float) for g in linear["gains"])
        assert math.isfinite(linear["matignon_margin_rad"])
        resolved = manifest["resolved"]["cells"][cell.index]["controllers"]["linear"]
        assert resolved["gains"] == "auto"  # the setting, as the digest has it
    gains = [tuple(e["controllers"]["linear"]["gains"]) for e in manifest["cells"]]
    assert gains[0] != gains[1]  # per cell: another order, another orbit, other gains
    assert "target_index" in manifest["cells"][0]["orbit"]
    assert manifest["cells"][1]["memory"]["modes"] == 1  # alpha = 1: the exact kernel, no nulls


def test_the_gains_recorded_are_the_gains_the_kernel_used(zipped_run):
    from fomc.study.run import cell_context

    study, out = zipped_run
    manifest = json.loads((out / "manifest.json").read_text())
    from fomc.model.plants import get_plant
    from fomc.orbits import find_orbits

    cell = study.cells[1]
    plant = get_plant(cell.system)
    search = find_orbits(plant, alpha=cell.alpha, period=cell.period, theta=plant.theta,
                         constants=cell.constants, harmonics=cell.harmonics,
                         rule=cell.orbit_rule, dt=cell.dt)  # fmt: skip
    prepared = cell_context(cell, search.target)
    encoded = cell.controllers["linear"].encode(plant, prepared.context)
    assert list(encoded["linear"]["gains"]) == manifest["cells"][1]["controllers"]["linear"][
        "gains"]  # fmt: skip


def test_a_zipped_sweep_has_its_coordinates_in_the_table_and_one_robustness_section(zipped_run):
    from fomc.api import write_report

    study, out = zipped_run
    table = pd.read_parquet(out / "trajectories.parquet")
    cells = table.drop_duplicates("cell").set_index("cell")
    assert cells[["plant.alpha", "metrics.tolerance"]].to_dict("index") == {
        0: {"plant.alpha": 0.98, "metrics.tolerance": 0.05},
        1: {"plant.alpha": 1.0, "metrics.tolerance": 0.06},
    }
    write_report(out)
    report = (out / "report.md").read_text()
    sections = [line for line in report.splitlines() if line.startswith("## Robustness")]
    assert sections == ["## Robustness against fractional order alpha (plant.alpha) with "
                        "metric tolerance (metrics.tolerance)"]  # fmt: skip
    assert "vary together" in report
    assert "fractional order alpha = 1, metric tolerance = 0.06" in report  # the cell's label


def test_a_study_file_with_a_zip_loads(tmp_path):
    text = (ROOT / "studies" / "quickstart.toml").read_text().split("[sweep]")[0] + (
        '[sweep]\n"uncertainty.disturbance.amplitude.high" = [0.0, 0.2]\n\n'
        '[[sweep.zip]]\n"plant.alpha" = [0.95, 0.98]\n"metrics.tolerance" = [0.06, 0.05]\n'
    )
    path = tmp_path / "zipped.toml"
    path.write_text(text)
    study = load_study(path)
    assert len(study.cells) == 4
    assert study.cells[1].coordinates == {"uncertainty.disturbance.amplitude.high": 0.0,
                                          "plant.alpha": 0.98, "metrics.tolerance": 0.05}
