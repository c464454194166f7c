"""The report of a study run by the engine: files, numbers read off the data, a self-contained
HTML page. (The report on synthetic stores: test_report_divergence, _words, _figures, _browser.)"""

import re
import sys

import pandas as pd
import pytest

from fomc.report.render import build
from fomc.study.config import study_from_mapping
from fomc.study.run import run_study

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from test_study import tiny  # noqa: E402


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    run_study(study_from_mapping(tiny(**{"engine.samples": 2})), out)
    build(out)
    return out


def test_report_files(store):
    for name in ("report.md", "report.html", "summary.csv", "paired.csv", "worst_cases.csv"):
        assert (store / name).stat().st_size > 0, name
    figures = sorted(p.name for p in (store / "figures").glob("*.png"))
    assert "convergence_time_ecdf.png" in figures and "paired_adaptive_vs_linear.png" in figures
    assert "periodicity_time_ecdf.png" in figures
    assert any(name.startswith("robustness_") for name in figures)
    summary = pd.read_csv(store / "summary.csv")
    assert len(summary) == 4  # 2 cells x 2 controllers
    assert (summary["success_low"] <= summary["success"]).all()
    assert (summary["success"] <= summary["success_high"]).all()


def test_the_words_are_the_data(store):
    text = (store / "report.md").read_text()
    summary = pd.read_csv(store / "summary.csv")
    for _, row in summary.iterrows():
        share = f"{100 * row['success']:.1f} %"
        assert f"{row['controller']} converged to the UPO in {share}" in text
    worst = pd.read_csv(store / "worst_cases.csv")
    for command in worst["replay"]:
        assert command in text
        assert command.startswith(f"fomc simulate --from {store.resolve()} --cell ")


def test_html_is_self_contained(store):
    page = (store / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*['"]?(https?:)?//""", page)
    images = re.findall(r"src='data:image/png;base64,", page)
    assert len(images) == len(list((store / "figures").glob("*.png")))
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
