"""Figures of ``fomc chaos``: with ``--sweep`` a bifurcation diagram, x1 sampled stroboscopically
against the swept parameter (the data: :class:`fomc.analysis.chaos.BifurcationResult`); and the
spread instruments, K per trajectory and the Lyapunov exponent per window
(:class:`fomc.analysis.chaos.ZeroOneVerdict`, :class:`fomc.analysis.lyapunov.LyapunovEstimate`)."""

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


def plot_instruments(spread, windows, path: str | Path, *, title: str | None = None) -> Path:
    """The spread instruments of ``fomc chaos``: the 0-1 test's K per trajectory against its
    threshold, with the central range the verdict reads (``spread``, a ZeroOneVerdict), and the
    Lyapunov exponent per window with its interval (``windows``, a LyapunovEstimate or None)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ks = np.asarray(spread.k_values)
    left.plot(np.arange(ks.size), ks, "o", color="k", markersize=4)
    left.axhline(spread.threshold, color="C3", linestyle="--",
                 label=f"threshold {spread.threshold:g}")  # fmt: skip
    low, high = spread.k_range
    if np.isfinite(low):
        left.axhspan(low, high, color="C0", alpha=0.2,
                     label=f"central {100 * spread.coverage:.0f} %")  # fmt: skip
    left.set(xlabel="trajectory", ylabel="K", ylim=(-0.1, 1.1),
             title=f"0-1 test: {spread.verdict}")  # fmt: skip
    left.legend(loc="best", fontsize=8)
    if windows is not None and windows.slopes:
        slopes = np.asarray(windows.slopes)
        right.hist(slopes, bins=max(5, min(30, slopes.size // 2)), color="0.6")
        right.axvline(windows.exponent, color="k", label=f"mean {windows.exponent:.3g} 1/s")
        a, b = windows.interval
        if np.isfinite(a):
            right.axvspan(a, b, color="C0", alpha=0.3,
                          label=f"{100 * windows.confidence:.0f} % interval")  # fmt: skip
        right.axvline(0.0, color="C3", linestyle="--")
        right.legend(loc="best", fontsize=8)
        right.set(xlabel="slope of mean ln separation per window [1/s]", ylabel="windows",
                  title=f"largest Lyapunov exponent, {windows.used} windows")  # fmt: skip
    else:
        right.text(0.5, 0.5, "no windows", ha="center", va="center", transform=right.transAxes)
        right.set_axis_off()
    if title:
        figure.suptitle(title)
    write_atomic(path, lambda temporary: figure.savefig(temporary, dpi=120, format="png"))
    plt.close(figure)
    return path
