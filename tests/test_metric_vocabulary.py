"""The one vocabulary of fomc's outputs (fomc.metrics): every name it gives is computed where it
says, the README shows it as it is, and every column and key fomc has shipped is in it (a fresh
study's table and a fresh fomc simulate run are checked in tests/test_study.py and
tests/test_simulate.py)."""

import importlib
import json
import re
from pathlib import Path

import pandas as pd
import pytest

from fomc import metrics as vocabulary
from fomc.metrics import METRICS, METRICS_JSON, OUTPUTS, SERIES, TABLE, lookup, markdown_table

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_TABLES = sorted((ROOT / "reports").glob("*/trajectories.parquet"))
SHIPPED_SIMULATIONS = sorted((ROOT / "reports" / "paper").rglob("metrics.json"))


def _resolve(path: str):
    """The object ``module.attribute[.attribute]`` names (ImportError/AttributeError if none)."""
    parts = path.split(".")
    for split in range(len(parts) - 1, 0, -1):
        try:
            target = importlib.import_module(".".join(parts[:split]))
        except ModuleNotFoundError:
            continue
        for name in parts[split:]:
            target = getattr(target, name)
        return target
    raise ImportError(path)


@pytest.mark.parametrize("metric", METRICS.values(), ids=list(METRICS))
def test_every_name_is_computed_where_it_says(metric):
    assert metric.outputs and set(metric.outputs) <= set(OUTPUTS), metric.name
    assert metric.unit and metric.definition and "\n" not in metric.definition
    for output in metric.outputs:
        for function in metric.functions(output):
            assert callable(_resolve(function)) or isinstance(_resolve(function), property), (
                metric.name, function)  # fmt: skip
    if metric.pattern is None:
        assert re.fullmatch(r"[a-z0-9_A-Z]+", metric.name), metric.name


def test_the_readme_tables_are_the_vocabulary():
    """The README's tables are markdown_table's output, between their markers."""
    readme = (ROOT / "README.md").read_text()
    for output in (TABLE, METRICS_JSON):
        marker = f'<!-- fomc.metrics.markdown_table("{output}") -->\n'
        assert readme.count(marker) == 1, output
        shown = readme.split(marker)[1].split("\n<!-- end of the generated table -->")[0]
        assert shown == markdown_table(output), (
            f"the README's table of {output} differs from fomc.metrics; paste this:\n"
            + markdown_table(output)
        )


def test_a_name_is_looked_up_by_its_output():
    assert lookup("convergence_time", TABLE) is METRICS["convergence_time"]
    assert lookup("theta_psi1_sq", TABLE) is METRICS["theta<j> / theta_<name>"]
    assert lookup("uncertainty.theta.relative", TABLE) is METRICS["<section.key>"]
    assert lookup("disturbance2_phase", TABLE) is METRICS["disturbance<k>_phase"]
    assert lookup("theta_hat3", SERIES) is METRICS["theta_hat<j>"]
    assert lookup("x12_upo", SERIES) is METRICS["x<i>_upo"]
    # a name of one output is not one of another; an unknown name is nobody's
    assert lookup("delay_error", TABLE) is None and lookup("k_hat_peak", TABLE) is None
    assert lookup("u_rms") is None and lookup("convergence_time_after_on") is None


def test_former_names_map_to_names_of_metrics_json():
    for old, new in vocabulary.FORMER_NAMES.items():
        assert lookup(old) is None, old
        assert new is None or lookup(new, METRICS_JSON) is not None, new


@pytest.mark.parametrize("path", SHIPPED_TABLES, ids=lambda p: p.parent.name)
def test_every_column_of_a_shipped_table_is_in_the_vocabulary(path):
    columns = pd.read_parquet(path).columns
    assert [column for column in columns if lookup(column, TABLE) is None] == []


def test_every_name_of_the_table_is_in_some_shipped_table():
    """No stale entry: each name (or template) of trajectories.parquet names a shipped column."""
    columns = {c for path in SHIPPED_TABLES for c in pd.read_parquet(path).columns}
    assert SHIPPED_TABLES
    for metric in METRICS.values():
        if TABLE in metric.outputs:
            assert any(metric.matches(column) for column in columns), metric.name


def test_every_key_of_a_shipped_simulation_is_in_the_vocabulary():
    """reports/paper/*/metrics.json (written by reports/paper/run.sh): every key is named, and
    every key of metrics.json in the vocabulary is in one of them."""
    assert SHIPPED_SIMULATIONS
    seen = set()
    for path in SHIPPED_SIMULATIONS:
        for controller, block in json.loads(path.read_text())["controllers"].items():
            unknown = [key for key in block if lookup(key, METRICS_JSON) is None]
            assert unknown == [], (str(path), controller)
            seen |= set(block)
    assert seen == set(vocabulary.names(METRICS_JSON))
