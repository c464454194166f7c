"""The report's figures (matplotlib, PNG). Each function draws one figure and returns its path,
or raises :class:`NotDrawn` with the reason (a sentence for the report) when the data has nothing
it could show: no finite value, no positive value for a log axis, no converged run.

Every figure says which study and how many scenarios it shows (its suptitle, from
:class:`Context`); a controller has the same colour in every figure of every report
(:func:`colour`); a sweep axis is labelled in words with its dotted path (:func:`axis_label`).
"""

import math
import textwrap
import zlib
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from fomc.io.files import write_file  # noqa: E402

# the project's controllers by their usual names; any other name gets a colour of SPARE by a
# hash of its name, so it too is the same in every report (two unknown names may share one)
FIXED_COLOURS = {"adaptive": "tab:red", "linear": "tab:blue", "pyragas": "tab:green",
                 "none": "tab:gray"}  # fmt: skip
SPARE_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
MAX_PANELS = 6
# matplotlib cannot place values near the largest float (its margins overflow, even in decades on
# a log axis: 5 % of 600 decades is 30 more); drawn values are
# clipped to this magnitude, which on any axis here is "off the scale" all the same
DRAW_LIMIT = 1e200
TOLERANCE_STYLE = {"color": "k", "ls": ":", "lw": 1.0}

# words for the sweep axes of the shipped studies; any other path is spelled out from its parts
AXIS_WORDS = {
    "plant.alpha": "fractional order alpha",
    "uncertainty.theta.relative": "relative parameter uncertainty",
    "uncertainty.disturbance.amplitude.high": "disturbance amplitude bound",
    "uncertainty.disturbance.amplitude.low": "disturbance amplitude lower bound",
    "uncertainty.disturbance.frequency.high": "disturbance frequency upper bound",
    "uncertainty.disturbance.frequency.low": "disturbance frequency lower bound",
    "uncertainty.initial_state.high": "initial state upper bound",
    "uncertainty.initial_state.low": "initial state lower bound",
    "metrics.tolerance": "metric tolerance",
    "metrics.steady_window": "steady window",
    "time.dt": "time step dt",
    "time.t_end": "horizon",
    "time.control_on": "switch-on time",
}
_PART_WORDS = {"high": "upper bound", "low": "lower bound", "uncertainty": "", "theta": "parameter"}


class NotDrawn(Exception):
    """This figure cannot be drawn from the data; ``str()`` is the reason, a clause."""


@dataclass(frozen=True)
class Context:
    """What every figure says it shows: the study and its size."""

    study: str
    scenarios_per_cell: int
    cells: int

    def title(self, what: str, shown: str = "") -> str:
        size = f"{self.scenarios_per_cell} scenarios per cell x {self.cells} cell(s)"
        return f"{self.study}: {what} ({size}{'; ' + shown if shown else ''})"


def colour(name: str) -> str:
    """The colour of a controller, fixed by its name."""
    if name in FIXED_COLOURS:
        return FIXED_COLOURS[name]
    return SPARE_COLOURS[zlib.crc32(str(name).encode()) % len(SPARE_COLOURS)]


def axis_words(path: str) -> str:
    """A sweep axis in words: "disturbance amplitude bound" for its dotted path."""
    if path in AXIS_WORDS:
        return AXIS_WORDS[path]
    words = [_PART_WORDS.get(part, part.replace("_", " ")) for part in path.split(".")]
    return " ".join(word for word in words if word) or path


def axis_label(path: str) -> str:
    """Words and the full dotted path: "disturbance amplitude bound (uncertainty.disturbance
    .amplitude.high)"."""
    return f"{axis_words(path)} ({path})"


def _save(figure, path: Path, title: str) -> Path:
    # about 13 characters of a 10 pt title per inch of figure width
    width = max(30, int(figure.get_figwidth() * 13))
    figure.suptitle(textwrap.fill(title, width), fontsize=10)
    figure.tight_layout()
    try:  # atomically (a full disk leaves the previous figure), the path named in an error
        write_file(path, lambda temporary: figure.savefig(temporary, dpi=110, format="png"))
    finally:
        plt.close(figure)
    return path


def cells_to_draw(cells, limit: int = MAX_PANELS) -> list[int]:
    """All cells when there are at most ``limit``, else ``limit`` spread evenly over the sweep
    (the first and the last included)."""
    cells = sorted(int(c) for c in pd.unique(pd.Series(list(cells))))
    if len(cells) <= limit:
        return cells
    picks = np.linspace(0, len(cells) - 1, limit).round().astype(int)
    return [cells[i] for i in picks]


def selection_text(shown: list[int], total: int) -> str:
    """"" when every cell is shown, else which are."""
    if len(shown) == total:
        return ""
    return f"cells {', '.join(str(c) for c in shown)} of {total} shown"


def cell_title(table: pd.DataFrame, cell: int, axes: list[str]) -> str:
    row = table[table["cell"] == cell].iloc[0]
    if not axes:
        return "all scenarios"
    return ", ".join(f"{axis_words(axis)} = {_text(row[axis])}" for axis in axes)


def _text(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(value)
    return f"{value:g}" if isinstance(value, (int, float, np.number)) else str(value)


def _positions(values) -> tuple[np.ndarray, list[str] | None]:
    """Numbers as they are; anything else ("4T") at 0, 1, ... with the values as tick labels."""
    try:
        positions = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        positions = None
    if positions is not None and np.all(np.isfinite(positions)):
        return np.clip(positions, -DRAW_LIMIT, DRAW_LIMIT), None
    labels = list(dict.fromkeys(str(v) for v in values))
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def _drawable(values, log: bool) -> np.ndarray:
    """The finite values (positive ones on a log axis), clipped to what matplotlib can place."""
    values = np.asarray(values, dtype=np.float64)
    keep = np.isfinite(values) & ((values > 0) if log else True)
    low = 1.0 / DRAW_LIMIT if log else -DRAW_LIMIT
    return np.clip(values[keep], low, DRAW_LIMIT)


def _beyond_limit(values) -> bool:
    """Whether some finite value is drawn clipped at +-DRAW_LIMIT."""
    values = np.asarray(values, dtype=np.float64)
    return bool(np.any(np.isfinite(values) & (np.abs(values) > DRAW_LIMIT)))


CLIPPED_NOTE = f"values beyond {DRAW_LIMIT:.0e} in size are drawn at {DRAW_LIMIT:.0e}"


def _panels(count: int, share: bool = True):
    columns = min(count, 3)
    rows = int(np.ceil(count / columns))
    figure, grid = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.3 * rows + 0.5),
                                squeeze=False, sharex=share, sharey=share)  # fmt: skip
    for extra in grid.flat[count:]:
        extra.set_visible(False)
    # shared axes hide inner tick labels; every visible panel keeps its own (a reader compares
    # panels, and the last row may be incomplete)
    for panel in grid.flat[:count]:
        panel.tick_params(labelbottom=True, labelleft=True)
    return figure, list(grid.flat[:count])


def ecdf(table: pd.DataFrame, metric: str, label: str, path: Path, axes: list[str],
         context: Context, *, what: str, reached: str, log: bool = False,
         tolerance: dict[int, float] | None = None, nothing: str | None = None
         ) -> Path:  # fmt: skip
    """ECDF of ``metric`` per controller and cell, as a share of all trajectories (so the curve
    ends at the share that ever got a finite value). Panels share their axes. ``reached`` says
    what a finite value means ("converged"); a controller with none is named in the panel's
    legend title, not drawn. ``tolerance`` (per cell) adds its vertical line. ``nothing``: the
    reason given when no run has a value to draw (default: "no run <reached>")."""
    controllers = list(dict.fromkeys(table["controller"]))
    all_cells = pd.unique(table["cell"])
    cells = cells_to_draw(all_cells)
    curves = {}
    for cell in cells:
        for controller in controllers:
            values = table[(table["cell"] == cell) & (table["controller"] == controller)][metric]
            curves[cell, controller] = (np.sort(_drawable(values, log)), len(values))
    if not any(values.size for values, _ in curves.values()):
        raise NotDrawn(nothing or f"no run {reached}, so there is no {what} to draw")
    drawn = np.concatenate([values for values, _ in curves.values()])
    right = drawn.max()  # every curve runs on to here at its final share
    clipped = _beyond_limit(table[metric])
    figure, panels = _panels(len(cells))
    for panel, cell in zip(panels, cells, strict=True):
        missing = []
        for controller in controllers:
            values, total = curves[cell, controller]
            if values.size == 0:
                missing.append(controller)
                continue
            share = np.arange(1, values.size + 1) / max(total, 1)
            # from 0 at its first value (a step, not a floating segment) to its final share
            panel.step(np.r_[values[0], values, right], np.r_[0.0, share, share[-1]], where="post",
                       color=colour(controller),
                       label=f"{controller} ({values.size}/{total} {reached})")  # fmt: skip
        if tolerance is not None:
            value = tolerance.get(int(cell))
            if value is not None:
                panel.axvline(value, **TOLERANCE_STYLE, label=f"tolerance {value:g}")
        panel.set_ylim(0, 1.02)
        panel.set_xlabel(label)
        panel.set_ylabel("share of scenarios")
        panel.set_title(textwrap.fill(cell_title(table, cell, axes), 52), fontsize=8)
        if log:
            panel.set_xscale("log")
        elif drawn.min() >= 0:  # times after switch-on: from 0 (set both ends: a limit set
            # switches autoscaling off, and an empty panel would impose its default 0..1)
            panel.set_xlim(0, right * 1.04 if right > 0 else 1.0)
        panel.grid(alpha=0.3)
        if len(missing) == len(controllers):
            panel.text(0.5, 0.5, f"none {reached}", transform=panel.transAxes,
                       ha="center", va="center", fontsize=9)  # fmt: skip
        handles, _ = panel.get_legend_handles_labels()
        if handles:
            title = f"none {reached}: {', '.join(missing)}" if missing else None
            panel.legend(fontsize=7, title=title, title_fontsize=7)
    if clipped:
        figure.text(0.01, 0.005, CLIPPED_NOTE, fontsize=7)
    return _save(figure, path, context.title(what, selection_text(cells, len(all_cells))))


def paired_scatter(table: pd.DataFrame, first: str, second: str, path: Path, context: Context,
                   *, metric: str, what: str, tolerance: float | None = None) -> Path:  # fmt: skip
    """``metric`` of ``first`` against ``second`` on the same scenarios (log-log), coloured by
    sweep cell; ``tolerance`` draws its lines on both axes."""
    a = table[table["controller"] == first].set_index(["cell", "trajectory"])[metric]
    b = table[table["controller"] == second].set_index(["cell", "trajectory"])[metric]
    b = b.reindex(a.index)
    x_all, y_all = b.to_numpy(dtype=np.float64), a.to_numpy(dtype=np.float64)
    both = np.isfinite(x_all) & np.isfinite(y_all) & (x_all > 0) & (y_all > 0)
    if not both.any():
        raise NotDrawn(f"no scenario where both {first} and {second} have a finite positive "
                       f"{what} (the runs stopped or the error is exactly 0)")  # fmt: skip
    x, y = _drawable(x_all[both], True), _drawable(y_all[both], True)
    cells = np.array([cell for cell, _ in a.index])[both]
    figure, panel = plt.subplots(figsize=(5.8, 5.0))
    distinct = np.unique(cells)
    if distinct.size <= 8:  # a few cells: one colour each, named in the legend
        for index, cell in enumerate(distinct):
            mine = cells == cell
            panel.scatter(x[mine], y[mine], s=6, alpha=0.6, color=plt.cm.viridis(
                index / max(distinct.size - 1, 1)), label=f"cell {cell}" if distinct.size > 1
                else None)  # fmt: skip
    else:
        scatter = panel.scatter(x, y, c=cells, s=6, cmap="viridis", alpha=0.6)
        figure.colorbar(scatter, ax=panel, label="sweep cell")
    values = np.r_[x, y] if tolerance is None else np.r_[x, y, tolerance]
    low, high = values.min() / 1.5, values.max() * 1.5
    panel.plot([low, high], [low, high], "k--", lw=0.8, label="equal")
    if tolerance is not None:
        panel.axvline(tolerance, **TOLERANCE_STYLE, label=f"tolerance {tolerance:g}")
        panel.axhline(tolerance, **TOLERANCE_STYLE)
    panel.set_xlim(low, high)
    panel.set_ylim(low, high)
    panel.set_xscale("log")
    panel.set_yscale("log")
    panel.set_xlabel(f"{second}: {what}", fontsize=9)
    panel.set_ylabel(f"{first}: {what}", fontsize=9)
    panel.set_title(f"{first} vs {second}, same scenarios ({int(both.sum())} of {both.size} "
                    "where both are finite)", fontsize=9)  # fmt: skip
    panel.legend(fontsize=7)
    panel.grid(alpha=0.3, which="both")
    if _beyond_limit(x_all[both]) or _beyond_limit(y_all[both]):
        figure.text(0.01, 0.005, CLIPPED_NOTE, fontsize=7)
    return _save(figure, path, context.title(f"paired {what}"))


def robustness(curves: pd.DataFrame, axis: str, path: Path, context: Context, *,
               tolerance: float | None = None) -> Path:  # fmt: skip
    """Success probability and median steady-state error (the maximum over the steady window,
    solid, where the curves have it; the RMS dashed) against a sweep axis, with 95 % bands."""
    controllers = list(dict.fromkeys(curves["controller"]))
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.9))
    _, labels = _positions(curves[axis].to_list())
    drawn_errors = 0
    # with the maximum: it solid with filled markers, the RMS dashed with open ones
    errors = [("error_max", "-", "max"), ("error", "--", "RMS")] if "error_max_median" in curves \
        else [("error", "-", "RMS")]  # fmt: skip
    for controller in controllers:
        part = curves[curves["controller"] == controller]
        if labels is None:
            part = part.sort_values(axis)
            x, _ = _positions(part[axis].to_list())
        else:
            x = np.array([labels.index(str(v)) for v in part[axis]], dtype=float)
        tint = colour(controller)
        left.plot(x, part["success"], "o-", color=tint, label=controller)
        left.fill_between(x, part["success_low"], part["success_high"], color=tint, alpha=0.2)
        for prefix, style, name in errors:
            median = part[f"{prefix}_median"].to_numpy(dtype=float)
            shown = np.isfinite(median) & (median > 0)
            if not shown.any():
                continue
            drawn_errors += 1
            right.plot(x[shown], np.clip(median[shown], 1 / DRAW_LIMIT, DRAW_LIMIT), "o" + style,
                       color=tint, label=f"{controller} ({name})",
                       markerfacecolor=tint if name == "max" or len(errors) == 1 else "white"
                       )  # fmt: skip
            low = part[f"{prefix}_low"].to_numpy(dtype=float)
            high = part[f"{prefix}_high"].to_numpy(dtype=float)
            band = np.isfinite(low) & np.isfinite(high) & (low > 0)
            if band.any():
                right.fill_between(x[band], np.clip(low[band], 1 / DRAW_LIMIT, DRAW_LIMIT),
                                   np.clip(high[band], 1 / DRAW_LIMIT, DRAW_LIMIT), color=tint,
                                   alpha=0.12)  # fmt: skip
    if labels is not None:
        for panel in (left, right):
            panel.set_xticks(range(len(labels)), labels, rotation=45 if len(labels) > 8 else 0)
    left.set_ylim(-0.02, 1.02)
    left.set_ylabel("converged to the UPO (95 % CI)")
    right.set_ylabel("median steady-state error (95 % CI)")
    if drawn_errors:
        if tolerance is not None:
            right.axhline(tolerance, **TOLERANCE_STYLE, label=f"tolerance {tolerance:g}")
        right.set_yscale("log")
    else:
        right.text(0.5, 0.5, "no finite positive median error\n(see the text)", ha="center",
                   va="center", transform=right.transAxes, fontsize=9)  # fmt: skip
    for panel in (left, right):
        panel.set_xlabel(axis_label(axis), fontsize=8)
        panel.grid(alpha=0.3)
        if panel.get_legend_handles_labels()[0]:
            panel.legend(fontsize=7)
    return _save(figure, path, context.title(f"robustness against {axis_words(axis)}",
                                             "other axes pooled"))  # fmt: skip


def time_series(samples: pd.DataFrame, cell: int, path: Path, context: Context, *,
                title: str, control_on: float | None = None, count: int = 3) -> Path:
    """x1(t) of the first sample trajectories of ``cell``, every controller, the UPO dashed and
    the switch-on time marked. A run that left the model is drawn up to where it stopped; the
    y axis keeps to a few times the UPO's range, so one diverging run does not flatten the rest."""
    part = samples[samples["cell"] == cell]
    trajectories = sorted(part["trajectory"].unique())[:count]
    if not trajectories:
        raise NotDrawn(f"no sample time series of cell {cell} in the store")
    controllers = list(dict.fromkeys(part["controller"]))
    figure, panels = plt.subplots(len(trajectories), 1, figsize=(9, 2.3 * len(trajectories) + 0.6),
                                  squeeze=False, sharex=True)  # fmt: skip
    for panel, index in zip(panels[:, 0], trajectories, strict=True):
        reference = None
        stops = []
        for controller in controllers:
            run = part[(part["trajectory"] == index) & (part["controller"] == controller)]
            x1 = run["x1"].to_numpy(dtype=np.float64)
            panel.plot(run["t"], np.clip(x1, -DRAW_LIMIT, DRAW_LIMIT), color=colour(controller),
                       lw=0.8, label=controller)  # fmt: skip
            finite = np.flatnonzero(np.isfinite(x1))
            if finite.size and finite[-1] < x1.size - 1:  # the run stopped: mark where, below
                stops.append((controller, float(run["t"].iloc[finite[-1]]), x1[finite[-1]]))
            if reference is None and "x1_upo" in run and np.isfinite(run["x1_upo"]).any():
                reference = run
        if reference is not None:
            upo = reference["x1_upo"].to_numpy(dtype=np.float64)
            panel.plot(reference["t"], upo, "k--", lw=0.7, label="UPO")
            low, high = np.nanmin(upo), np.nanmax(upo)
            span = max(high - low, 1e-9)
            shown = part[part["trajectory"] == index]["x1"].to_numpy(dtype=np.float64)
            shown = shown[np.isfinite(shown)]
            if shown.size and (shown.max() > high + 5 * span or shown.min() < low - 5 * span):
                panel.set_ylim(low - 5 * span, high + 5 * span)
                panel.text(0.01, 0.04, "y axis cut: a run leaves this range", fontsize=7,
                           transform=panel.transAxes)  # fmt: skip
        low, high = panel.get_ylim()
        for controller, when, value in stops:  # on the panel's edge when off its range
            panel.plot(when, min(max(value, low), high), "x", color=colour(controller), ms=8,
                       mew=2, label=f"{controller} stopped", clip_on=False)  # fmt: skip
        if control_on is not None and math.isfinite(control_on):
            panel.axvline(control_on, color="tab:gray", lw=1.0, ls="-.", label="switch-on")
        panel.set_ylabel(f"x1, trajectory {index}", fontsize=8)
        panel.grid(alpha=0.3)
    # one legend for all panels, outside the data (which fills the whole panel)
    entries = {}
    for panel in panels[:, 0]:
        for handle, name in zip(*panel.get_legend_handles_labels(), strict=True):
            entries.setdefault(name, handle)
    panels[0, 0].legend(entries.values(), entries.keys(), fontsize=7, loc="upper left",
                        bbox_to_anchor=(1.0, 1.0))  # fmt: skip
    panels[-1, 0].set_xlabel("t [s]")
    return _save(figure, path, context.title(f"example x1(t), {title}",
                                             f"{len(trajectories)} sample trajectories"))
