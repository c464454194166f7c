"""Figure of ``fomc chaos --sweep``: a bifurcation diagram, x1 sampled stroboscopically against
the swept parameter (the data: :class:`fomc.analysis.chaos.BifurcationResult`)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fomc.io.json_output import write_atomic  # noqa: E402


def plot_bifurcation(result, path: str | Path, *, title: str | None = None) -> Path:
    """Draw ``result`` (a BifurcationResult) into the PNG ``path``; values where a trajectory
    stopped are marked with a red x on the lowest sample."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure, axes = plt.subplots(figsize=(9, 5), constrained_layout=True)
    n_values, n_initial, n_points = result.samples.shape
    for i in range(n_initial):
        xs = np.repeat(result.values, n_points)
        axes.plot(xs, result.samples[:, i, :].ravel(), ".", color=f"C{i}" if i else "k",
                  markersize=1.5, linestyle="none")  # fmt: skip
    stopped = [v for v, row in zip(result.values, result.status, strict=True)
               if any(s != "OK" for s in row)]  # fmt: skip
    if stopped:
        low = np.nanmin(result.samples) if np.isfinite(result.samples).any() else 0.0
        axes.plot(stopped, [low] * len(stopped), "x", color="C3", markersize=4,
                  label="a trajectory stopped (e.g. SINGULAR)")  # fmt: skip
        axes.legend(loc="best", fontsize=8)
    fixed = ", ".join(f"{k} = {v:g}" for k, v in result.constants.items() if k != result.parameter)
    order = "alpha varies" if result.alpha is None else f"alpha = {result.alpha:g}"
    axes.set(
        xlabel=result.parameter, ylabel="x1(k T_f)",
        title=title or (
            f"{result.system}: stroboscopic x1 after t = {result.transient:g} s ({order}, {fixed})"
        ),
    )  # fmt: skip
    write_atomic(path, lambda temporary: figure.savefig(temporary, dpi=150, format="png"))
    plt.close(figure)
    return path
