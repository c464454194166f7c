"""Figure of an orbit search: every orbit found in the phase plane and over one period."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fomc.io.json_output import write_atomic  # noqa: E402


def plot_orbits(search, path: Path) -> Path:
    fig, (phase, series) = plt.subplots(1, 2, figsize=(11, 4.2))
    t = np.linspace(0.0, search.period, 600)
    for index, found in enumerate(search.orbits):
        states = found.orbit(t)
        target = index == search.target_index
        label = f"#{index}{' (target)' if target else ''}{'' if found.unstable else ' stable'}"
        style = {"lw": 2.0 if target else 0.9, "ls": "-" if found.unstable else ":"}
        line = phase.plot(states[:, 0], states[:, 1], label=label, **style)[0]
        series.plot(t, states[:, 0], color=line.get_color(), **style)
    phase.set_xlabel("x1")
    phase.set_ylabel("x2")
    phase.legend(fontsize=8)
    series.set_xlabel("t [s] (one period)")
    series.set_ylabel("x1")
    for ax in (phase, series):
        ax.grid(alpha=0.3)
    fig.suptitle(
        f"{search.plant}: period-{search.period:.4g} orbits at alpha = {search.alpha:g} "
        f"(harmonic balance, {search.harmonics} harmonics)",
        fontsize=10,
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, lambda temporary: fig.savefig(temporary, dpi=110, format="png"))
    plt.close(fig)
    return path
