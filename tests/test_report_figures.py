"""What a reader of the report sees: each figure as matplotlib drew it (recorded just before it
is saved), the tables as rendered, the files a build leaves. Synthetic stores, no kernel runs."""

import sys
from pathlib import Path

import matplotlib.colors
import numpy as np
import pandas as pd
import pytest

from fomc.plots import report as figures
from fomc.report.render import build

sys.path.insert(0, str(Path(__file__).parent))
import report_tables  # noqa: E402


@pytest.fixture
def drawn(monkeypatch):
    """name of the PNG -> what its figure showed: suptitle, visible axes (x limits, x label,
    lines by label with their colour and x data, legend texts and title)."""
    record = {}
    save = figures._save

    def recording_save(figure, path, title):
        panels = []
        for axes in figure.axes:
            if not axes.get_visible() or axes.get_label() == "<colorbar>":
                continue
            legend = axes.get_legend()
            panels.append({
                "xlim": axes.get_xlim(), "xlabel": axes.get_xlabel(), "title": axes.get_title(),
                "lines": {line.get_label(): (matplotlib.colors.to_hex(line.get_color()),
                                             np.asarray(line.get_xdata(), dtype=float))
                          for line in axes.get_lines()},
                "legend": [t.get_text() for t in legend.get_texts()] if legend else [],
                "legend_title": legend.get_title().get_text() if legend else "",
            })  # fmt: skip
        result = save(figure, path, title)
        record[Path(path).name] = {"title": figure._suptitle.get_text(), "panels": panels}
        return result

    monkeypatch.setattr(figures, "_save", recording_save)
    return record


def _store(tmp_path, **options):
    with_samples = options.pop("with_samples", True)
    study = options.pop("study", "synthetic")
    return report_tables.store(tmp_path / "store", report_tables.table(**options),
                               with_samples=with_samples, study=study)  # fmt: skip


def test_every_figure_says_its_study_and_size(tmp_path, drawn):
    build(_store(tmp_path, study="my-study", trajectories=9))
    assert len(drawn) >= 8
    for name, figure in drawn.items():
        title = " ".join(figure["title"].split())  # the title may be wrapped
        assert title.startswith("my-study: "), name
        assert "9 scenarios per cell x 2 cell(s)" in title, name


def test_ecdf_panels_share_their_time_axis(tmp_path, drawn):
    frame = report_tables.table(cells=3)
    # one cell converges late: its panel must not get an axis of its own
    late = frame["cell"] == 2
    frame.loc[late, "convergence_time"] *= 30
    build(report_tables.store(tmp_path / "store", frame))
    for name in ("convergence_time_ecdf.png", "periodicity_time_ecdf.png",
                 "steady_state_error_ecdf.png", "steady_state_error_max_ecdf.png"):
        limits = {panel["xlim"] for panel in drawn[name]["panels"]}
        assert len(limits) == 1, (name, limits)


def test_a_controller_with_no_converged_run_has_no_empty_legend_entry(tmp_path, drawn):
    store = _store(tmp_path, error_scale={"adaptive": 5.0})  # adaptive never converges
    build(store)
    for panel in drawn["convergence_time_ecdf.png"]["panels"]:
        assert not any(text.startswith("adaptive") for text in panel["legend"]), panel["legend"]
        assert "adaptive" not in panel["lines"]
        assert panel["legend_title"] == "none converged: adaptive"
        assert any(text.startswith("linear (") for text in panel["legend"])


def test_error_figures_have_the_tolerance_line(tmp_path, drawn):
    store = report_tables.store(tmp_path / "store", report_tables.table(), tolerance=0.08)
    build(store)
    for name in ("steady_state_error_ecdf.png", "steady_state_error_max_ecdf.png"):
        for panel in drawn[name]["panels"]:
            _, x = panel["lines"]["tolerance 0.08"]
            assert np.all(x == 0.08)
    scatter = drawn["paired_adaptive_vs_linear.png"]["panels"][0]
    assert "tolerance 0.08" in scatter["lines"]
    robustness = drawn["robustness_uncertainty.disturbance.amplitude.high.png"]["panels"][1]
    assert "tolerance 0.08" in robustness["lines"]


def test_colours_follow_the_controller_name_not_its_order(tmp_path, drawn):
    colours = []
    for order in (("adaptive", "linear", "mine"), ("mine", "linear", "adaptive")):
        drawn.clear()
        build(report_tables.store(tmp_path / "-".join(order),
                                  report_tables.table(controllers=order)))  # fmt: skip
        lines = drawn["steady_state_error_ecdf.png"]["panels"][0]["lines"]
        colours.append({label.split(" ")[0]: colour for label, (colour, _) in lines.items()
                        if not label.startswith("tolerance")})  # fmt: skip
    assert colours[0] == colours[1]
    assert colours[0]["adaptive"] == matplotlib.colors.to_hex("tab:red")
    assert colours[0]["linear"] == matplotlib.colors.to_hex("tab:blue")
    assert figures.colour("mine") == figures.colour("mine") in figures.SPARE_COLOURS


def test_axis_labels_are_words_and_the_full_path(tmp_path, drawn):
    build(_store(tmp_path))
    label = "disturbance amplitude bound (uncertainty.disturbance.amplitude.high)"
    for panel in drawn["robustness_uncertainty.disturbance.amplitude.high.png"]["panels"]:
        assert panel["xlabel"] == label
    assert drawn["convergence_time_ecdf.png"]["panels"][1]["title"] == \
        "disturbance amplitude bound = 0.2"  # fmt: skip
    text = (tmp_path / "store" / "report.md").read_text()
    assert "amplitude.high =" not in text and f"## Robustness against {label}" in text
    assert figures.axis_label("uncertainty.initial_state.high") == \
        "initial state upper bound (uncertainty.initial_state.high)"  # fmt: skip
    assert figures.axis_words("controllers.adaptive.gamma_k") == "controllers adaptive gamma k"


def test_time_series_for_every_cell_with_the_switch_on_marked(tmp_path, drawn):
    build(_store(tmp_path, cells=4))
    for cell in range(4):
        figure = drawn[f"samples_cell{cell}.png"]
        for panel in figure["panels"]:
            _, x = panel["lines"]["switch-on"]
            assert np.all(x == report_tables.CONTROL_ON)


def test_many_cells_draw_a_stated_selection(tmp_path, drawn):
    build(_store(tmp_path, cells=20, trajectories=3))
    series = sorted(name for name in drawn if name.startswith("samples_cell"))
    assert series == sorted(f"samples_cell{c}.png" for c in (0, 4, 8, 11, 15, 19))
    text = (tmp_path / "store" / "report.md").read_text()
    assert "6 of the 20 cells, spread over the sweep: cells 0, 4, 8, 11, 15, 19." in text
    assert "The table shows 6 of the 20 cells, spread over the sweep (cells 0, 4, 8, 11, 15, 19)" \
        in text  # fmt: skip
    paired_rows = [line for line in text.split("## Paired")[1].split("## Robustness")[0]
                   .splitlines() if line.startswith("| disturbance")]  # fmt: skip
    assert len(paired_rows) == 6 * 3  # 6 cells x 3 metrics, one pair
    assert "cells 0, 4, 8, 11, 15, 19 of 20 shown" in " ".join(
        drawn["convergence_time_ecdf.png"]["title"].split())  # fmt: skip


def test_the_periodicity_time_has_its_figure(tmp_path, drawn):
    build(_store(tmp_path))
    figure = drawn["periodicity_time_ecdf.png"]
    assert "time to become T-periodic" in figure["title"]
    assert figure["panels"][0]["xlabel"] == "time to become T-periodic [s after switch-on]"


def test_a_paired_scatter_for_every_pair(tmp_path, drawn):
    build(_store(tmp_path, controllers=("adaptive", "linear", "pyragas")))
    assert {name for name in drawn if name.startswith("paired_")} == {
        "paired_adaptive_vs_linear.png", "paired_adaptive_vs_pyragas.png",
        "paired_linear_vs_pyragas.png"}  # fmt: skip


def test_stale_figures_go_and_only_this_build_is_listed(tmp_path):
    store = _store(tmp_path, controllers=("adaptive", "linear", "pyragas"))
    build(store)
    assert (store / "figures" / "paired_linear_vs_pyragas.png").exists()
    mine = store / "figures" / "my_own_plot.png"
    mine.write_bytes(b"the user's file")
    (store / "figures" / "robustness_old.axis.png").write_bytes(b"stale")
    # the same store, now one controller and no sweep: no paired or robustness figure
    report_tables.store(store, report_tables.table(controllers=("linear",), cells=1, sweep={}))
    written = build(store)
    pngs = sorted(p.name for p in (store / "figures").glob("*.png"))
    assert "my_own_plot.png" in pngs and mine.read_bytes() == b"the user's file"
    assert not any(name.startswith(("paired_", "robustness_")) for name in pngs)
    listed = sorted(p.name for p in written if p.suffix == ".png")
    assert listed == sorted(set(pngs) - {"my_own_plot.png"})
    assert all(p.exists() for p in written)


def test_replay_commands_use_the_absolute_store_path(tmp_path, monkeypatch):
    store = _store(tmp_path)
    monkeypatch.chdir(tmp_path)
    build(Path("store"))  # a relative path, as a user types it
    worst = pd.read_csv(store / "worst_cases.csv")
    for command in worst["replay"]:
        assert command.startswith(f"fomc simulate --from {store.resolve()} --cell ")
    assert f"--from {store.resolve()} " in (store / "report.md").read_text()


def test_never_and_not_a_number_are_encoded_one_way(tmp_path):
    store = _store(tmp_path, stopped=0.25, error_scale={"adaptive": 5.0})
    build(store, k_worst=12)
    text = (store / "report.md").read_text()
    worst_text = text.split("## Worst cases")[1]
    assert "| never |" in worst_text and "| n/a |" in worst_text  # never converged; stopped
    assert "not reached [not reached, not reached]" in text  # adaptive's median time
    raw = (store / "worst_cases.csv").read_text().splitlines()
    header = raw[0].split(",")
    time_at, error_at = header.index("convergence_time"), header.index("steady_state_error")
    rows = [line.split(",") for line in raw[1:]]
    stopped = [row for row in rows if row[header.index("status")] != "OK"]
    assert stopped and all(row[time_at] == "inf" and row[error_at] == "" for row in stopped)
    never = [row for row in rows if row[header.index("converged")] == "False"]
    assert all(row[time_at] == "inf" for row in never)
    summary = (store / "summary.csv").read_text()
    assert ",inf," in summary and "nan" not in summary.lower()


def test_tables_sit_in_a_container_that_scrolls(tmp_path):
    store = _store(tmp_path, stopped=0.25)  # headline, stopped, paired, worst cases
    build(store)
    page = (store / "report.html").read_text()
    tables = page.count("<table")
    assert tables >= 4
    assert page.count("<div class='table' style='overflow-x:auto'><table") == tables


def test_every_curve_lies_inside_its_panel(tmp_path, drawn):
    """One converged run in one cell and none in the other (a panel with no data must not impose
    its empty 0..1 range on the shared axis)."""
    frame = report_tables.table(trajectories=4)
    frame["converged"] = False
    frame["convergence_time"] = np.nan
    frame.loc[(frame["cell"] == 1) & (frame["trajectory"] == 0) & (frame["controller"] == "linear"),
              ["converged", "convergence_time"]] = [True, 2.37]  # fmt: skip
    build(report_tables.store(tmp_path / "store", frame))
    for name, figure in drawn.items():
        if not name.endswith("_ecdf.png"):
            continue
        for panel in figure["panels"]:
            low, high = sorted(panel["xlim"])
            for label, (_, x) in panel["lines"].items():
                assert np.all((x >= low) & (x <= high)), (name, label, x, panel["xlim"])
    assert drawn["convergence_time_ecdf.png"]["panels"][1]["xlim"][1] > 2.37


def test_values_beyond_the_drawing_limit_are_said(tmp_path, monkeypatch):
    texts = {}
    save = figures._save

    def recording_save(figure, path, title):
        texts[Path(path).name] = [t.get_text() for t in figure.texts]
        return save(figure, path, title)

    monkeypatch.setattr(figures, "_save", recording_save)
    frame = report_tables.table()
    frame.loc[frame["trajectory"] == 0, ["steady_state_error", "steady_state_error_max"]] = 1.7e308
    build(report_tables.store(tmp_path / "store", frame))
    for name in ("steady_state_error_ecdf.png", "steady_state_error_max_ecdf.png",
                 "paired_adaptive_vs_linear.png"):
        assert figures.CLIPPED_NOTE in texts[name], name
    assert figures.CLIPPED_NOTE not in texts["convergence_time_ecdf.png"]


def test_a_full_disk_while_writing_the_report_keeps_the_previous_files(tmp_path, monkeypatch):
    """The report's files were written in place (``to_csv``, ``write_text``, ``savefig`` on the
    final name): a full disk or a kill mid-write left half a report.md. Each is now written
    under a temporary name and renamed; a failure names the file, keeps the previous one and
    leaves no temporary behind."""
    import errno
    import os

    store = _store(tmp_path)
    build(store)
    before = {p: p.read_bytes() for p in store.rglob("*") if p.is_file()}

    def disk_full(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)  # every atomic write flushes before its rename
    with pytest.raises(OSError) as raised:
        build(store)
    assert raised.value.errno == errno.ENOSPC
    assert not [p for p in store.rglob("*") if p.name.endswith(".tmp")]
    assert {p: p.read_bytes() for p in store.rglob("*") if p.is_file()} == before
