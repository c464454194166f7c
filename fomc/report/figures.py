"""The report's figures (matplotlib, PNG). Each function draws one figure and returns its path."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")
MAX_PANELS = 6


def _save(figure, path: Path) -> Path:
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def _colour(controllers: list[str], name: str) -> str:
    return COLOURS[controllers.index(name) % len(COLOURS)]


def _cells_to_draw(table: pd.DataFrame) -> list[int]:
    cells = sorted(table["cell"].unique())
    if len(cells) <= MAX_PANELS:
        return cells
    picks = np.linspace(0, len(cells) - 1, MAX_PANELS).round().astype(int)
    return [cells[i] for i in picks]


def _cell_title(table: pd.DataFrame, cell: int, axes: list[str]) -> str:
    row = table[table["cell"] == cell].iloc[0]
    if not axes:
        return "all scenarios"
    return ", ".join(f"{'.'.join(axis.split('.')[-2:])} = {_text(row[axis])}" for axis in axes)


def _text(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float, np.number)) else str(value)


def _positions(values) -> tuple[np.ndarray, list[str] | None]:
    """Numbers as they are; anything else ("4T") at 0, 1, ... with the values as tick labels."""
    try:
        return np.asarray(values, dtype=float), None
    except (TypeError, ValueError):
        labels = list(dict.fromkeys(values))
        return np.array([labels.index(v) for v in values], dtype=float), [str(v) for v in labels]


def _panels(count: int):
    columns = min(count, 3)
    rows = int(np.ceil(count / columns))
    figure, grid = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.2 * rows), squeeze=False)
    for extra in grid.flat[count:]:
        extra.set_visible(False)
    return figure, list(grid.flat[:count])


def ecdf(table: pd.DataFrame, metric: str, label: str, path: Path, axes: list[str],
         log: bool = False) -> Path:  # fmt: skip
    """ECDF of ``metric`` per controller and cell, as a share of all trajectories (so the curve
    ends at the share that ever got a finite value)."""
    controllers = list(dict.fromkeys(table["controller"]))
    cells = _cells_to_draw(table)
    figure, panels = _panels(len(cells))
    for panel, cell in zip(panels, cells, strict=True):
        for controller in controllers:
            values = table[(table["cell"] == cell) & (table["controller"] == controller)][metric]
            total = len(values)
            finite = np.sort(values[np.isfinite(values)].to_numpy())
            if log:
                finite = finite[finite > 0]
            share = np.arange(1, finite.size + 1) / max(total, 1)
            panel.step(finite, share, where="post", color=_colour(controllers, controller),
                       label=f"{controller} ({finite.size}/{total})")  # fmt: skip
        panel.set_ylim(0, 1.02)
        panel.set_xlabel(label)
        panel.set_ylabel("share of scenarios")
        panel.set_title(_cell_title(table, cell, axes), fontsize=9)
        if log:
            panel.set_xscale("log")
        panel.grid(alpha=0.3)
        panel.legend(fontsize=8)
    return _save(figure, path)


def paired_scatter(table: pd.DataFrame, first: str, second: str, path: Path) -> Path:
    """Steady-state error of ``first`` against ``second`` on the same scenarios (log-log)."""
    a = table[table["controller"] == first].set_index(["cell", "trajectory"])["steady_state_error"]
    b = table[table["controller"] == second].set_index(["cell", "trajectory"])
    b = b["steady_state_error"].reindex(a.index)
    both = np.isfinite(a.to_numpy()) & np.isfinite(b.to_numpy()) & (a.to_numpy() > 0) & (
        b.to_numpy() > 0)  # fmt: skip
    figure, panel = plt.subplots(figsize=(5, 4.6))
    x, y = b.to_numpy()[both], a.to_numpy()[both]
    cells = np.array([cell for cell, _ in a.index])[both]
    scatter = panel.scatter(x, y, c=cells, s=6, cmap="viridis", alpha=0.6)
    if x.size:
        low = min(x.min(), y.min()) / 1.5
        high = max(x.max(), y.max()) * 1.5
        panel.plot([low, high], [low, high], "k--", lw=0.8, label="equal")
        panel.set_xlim(low, high)
        panel.set_ylim(low, high)
    panel.set_xscale("log")
    panel.set_yscale("log")
    panel.set_xlabel(f"{second}: steady-state error")
    panel.set_ylabel(f"{first}: steady-state error")
    panel.set_title(f"same scenarios ({both.sum()} where both are finite)", fontsize=9)
    if np.unique(cells).size > 1:
        figure.colorbar(scatter, ax=panel, label="sweep cell")
    panel.legend(fontsize=8)
    panel.grid(alpha=0.3, which="both")
    return _save(figure, path)


def robustness(curves: pd.DataFrame, axis: str, path: Path) -> Path:
    """Success probability and median steady-state error against a sweep axis, with bands."""
    controllers = list(dict.fromkeys(curves["controller"]))
    figure, (left, right) = plt.subplots(1, 2, figsize=(9.5, 3.6))
    _, labels = _positions(curves[axis].to_list())
    for controller in controllers:
        part = curves[curves["controller"] == controller]
        if labels is None:
            part = part.sort_values(axis)
        colour = _colour(controllers, controller)
        x, _ = _positions(part[axis].to_list())
        if labels is not None:
            x = np.array([labels.index(str(v)) for v in part[axis]], dtype=float)
        left.plot(x, part["success"], "o-", color=colour, label=controller)
        left.fill_between(x, part["success_low"], part["success_high"], color=colour, alpha=0.2)
        median = part["error_median"].to_numpy(dtype=float)
        shown = np.isfinite(median)
        right.plot(x[shown], median[shown], "o-", color=colour, label=controller)
        high = np.where(np.isfinite(part["error_high"]), part["error_high"], np.nan)
        right.fill_between(x, part["error_low"], high, color=colour, alpha=0.2)
    if labels is not None:
        for panel in (left, right):
            panel.set_xticks(range(len(labels)), labels)
    left.set_ylim(-0.02, 1.02)
    left.set_ylabel("converged to the UPO (95 % CI)")
    right.set_ylabel("median steady-state error (95 % CI)")
    right.set_yscale("log")
    for panel in (left, right):
        panel.set_xlabel(axis)
        panel.grid(alpha=0.3)
        panel.legend(fontsize=8)
    return _save(figure, path)


def time_series(samples: pd.DataFrame, cell: int, path: Path, count: int = 3) -> Path:
    """x1(t) of the first sample trajectories of ``cell``, every controller, the UPO dashed."""
    part = samples[samples["cell"] == cell]
    trajectories = sorted(part["trajectory"].unique())[:count]
    controllers = list(dict.fromkeys(part["controller"]))
    figure, panels = plt.subplots(len(trajectories), 1, figsize=(9, 2.4 * len(trajectories)),
                                  squeeze=False, sharex=True)  # fmt: skip
    for panel, index in zip(panels[:, 0], trajectories, strict=True):
        for controller in controllers:
            run = part[(part["trajectory"] == index) & (part["controller"] == controller)]
            panel.plot(run["t"], run["x1"], color=_colour(controllers, controller), lw=0.8,
                       label=controller)  # fmt: skip
        first = part[(part["trajectory"] == index) & (part["controller"] == controllers[0])]
        if "x1_upo" in first:
            panel.plot(first["t"], first["x1_upo"], "k--", lw=0.7, label="UPO")
        panel.set_ylabel(f"x1, trajectory {index}")
        panel.grid(alpha=0.3)
        panel.legend(fontsize=7, loc="upper right", ncol=3)
    panels[-1, 0].set_xlabel("t [s]")
    return _save(figure, path)
