"""Figures of a sensitivity analysis (matplotlib, PNG): per metric, the first-order and total
Sobol' indices of every quantity with their bootstrap intervals, the controllers side by side
(one panel each, the same quantities in the same order, the controllers in their report colours).
Data in (the tidy table of :mod:`fomc.study.sensitivity`), PNG out."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from fomc.io.files import write_file  # noqa: E402
from fomc.plots.report import NotDrawn, colour  # noqa: E402


def indices(table: pd.DataFrame, metric: str, path: Path, *, title: str, words: str = "",
            notes: dict | None = None) -> Path:  # fmt: skip
    """The indices of ``metric`` (rows of ``table`` with that metric) at ``path``; ``notes``:
    a panel's text instead of bars (controller -> why it has no index)."""
    rows = table[table["metric"] == metric]
    if rows.empty:
        raise NotDrawn(f"no controller has indices of {metric}")
    controllers = list(dict.fromkeys(rows["controller"]))
    quantities = list(dict.fromkeys(rows["quantity"]))
    height = 1.2 + 0.38 * len(quantities)
    figure, axes = plt.subplots(1, len(controllers), figsize=(4.2 * len(controllers) + 1.2,
                                height), sharey=True, squeeze=False)  # fmt: skip
    place = np.arange(len(quantities))
    for axis, controller in zip(axes[0], controllers, strict=True):
        mine = rows[rows["controller"] == controller].set_index("quantity").reindex(quantities)
        shade = colour(controller)
        if mine["ST"].notna().any():
            for offset, name, alpha_ in ((-0.18, "S1", 0.45), (0.18, "ST", 1.0)):
                value = mine[name].to_numpy(dtype=float)
                low = value - mine[f"{name}_low"].to_numpy(dtype=float)
                high = mine[f"{name}_high"].to_numpy(dtype=float) - value
                axis.barh(place + offset, value, height=0.34, color=shade, alpha=alpha_,
                          xerr=np.vstack([low, high]), ecolor="k", capsize=2,
                          label="first order S1" if name == "S1" else "total ST")  # fmt: skip
            axis.axvline(0.0, color="k", lw=0.6)
            axis.legend(loc="best", fontsize=7, framealpha=0.8)
        else:
            text = (notes or {}).get(controller, "no index: the metric does not vary")
            axis.text(0.5, 0.5, text, ha="center", va="center", wrap=True, fontsize=8,
                      transform=axis.transAxes)  # fmt: skip
        axis.set_title(controller, color=shade)
        axis.set_xlim(-0.1, 1.1)
        axis.set_xlabel("Sobol' index (share of the variance)")
        axis.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(place, quantities)
    axes[0][0].invert_yaxis()
    figure.suptitle(title + (f"\n{words}" if words else ""), fontsize=9)
    figure.tight_layout()
    write_file(path, lambda target: figure.savefig(target, format="png", dpi=110))
    plt.close(figure)
    return Path(path)
