"""The figures of ``fomc falsify`` and ``fomc rare``: data in, PNG out.

- :func:`plot_convergence`: the best objective value so far against the closed loops used (and
  each generation's best), with an optional reference line (a sample's worst, an exact value);
- :func:`plot_worst_case`: the worst scenario's time series (states with the reference orbit
  dashed, the tracking error on a log scale, the control);
- :func:`plot_levels`: subset simulation's levels, the probability reached at each against the
  closed loops used, with the crude Monte Carlo estimate where there is one.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fomc.io.json_output import write_atomic  # noqa: E402


def _title(ax, text: str) -> None:
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(text, 90)), fontsize=8)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    out = write_atomic(Path(path), lambda temporary: fig.savefig(temporary, dpi=110, format="png"))
    plt.close(fig)
    return out


def plot_convergence(
    history, path: Path, *, objective: str, title: str, reference: tuple[float, str] | None = None
) -> Path:
    """``history``: a DataFrame with closed_loops, generation_best and best (per generation)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    loops = history["closed_loops"].to_numpy()
    best = np.asarray(history["best"], dtype=float)
    shown = np.where(np.isfinite(best), best, np.nan)
    ax.plot(
        loops,
        np.asarray(history["generation_best"], dtype=float),
        ".",
        color="tab:gray",
        ms=4,
        label="best of the generation",
    )
    ax.step(loops, shown, where="post", color="tab:red", label="best so far")
    if reference is not None:
        ax.axhline(reference[0], color="tab:blue", ls="--", lw=1, label=reference[1])
    ax.set_xlabel("closed loops evaluated")
    ax.set_ylabel(objective)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _title(ax, title)
    return _save(fig, path)


def plot_worst_case(frame, path: Path, *, title: str, t_on: float | None = None) -> Path:
    """``frame``: the time series of ``fomc simulate`` (t, x1.., x<i>_upo, tracking_error, u)."""
    states = [c for c in frame.columns if c.startswith("x") and c[1:].isdigit()]
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 6.4), sharex=True)
    t = frame["t"].to_numpy()
    for i, name in enumerate(states):
        colour = f"C{i}"
        axes[0].plot(t, frame[name], color=colour, lw=0.8, label=name)
        if f"{name}_upo" in frame:
            axes[0].plot(
                t,
                frame[f"{name}_upo"],
                color=colour,
                lw=0.8,
                ls="--",
                label=f"{name} of the reference orbit",
            )
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].set_ylabel("state")
    if "tracking_error" in frame:
        axes[1].semilogy(t, np.maximum(frame["tracking_error"].to_numpy(), 1e-16), lw=0.8)
    axes[1].set_ylabel("tracking error")
    axes[2].plot(t, frame["u"], lw=0.8, color="tab:red")
    axes[2].set_ylabel("u")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        if t_on is not None:
            ax.axvline(t_on, color="tab:blue", lw=0.6, ls=":")
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)


def plot_levels(levels, path: Path, *, title: str, crude=None) -> Path:
    """``levels``: subset simulation's (probability, closed_loops per level); ``crude``: an
    optional (probability, low, high) of crude Monte Carlo, drawn as a band."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    reached = np.cumprod(levels["probability"].to_numpy())
    ax.semilogy(
        levels["closed_loops"].to_numpy(),
        reached,
        "o-",
        color="tab:red",
        label="P reached at each level (subset simulation)",
    )
    if crude is not None and crude[0] > 0:
        ax.axhline(crude[0], color="tab:blue", lw=1, label="crude Monte Carlo")
        ax.axhspan(max(crude[1], 1e-300), crude[2], color="tab:blue", alpha=0.15)
    ax.set_xlabel("closed loops evaluated")
    ax.set_ylabel("probability")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    _title(ax, title)
    return _save(fig, path)
