"""The hand-over experiment: can the adaptive controller hold the UPO once it is there?
``reports/paper/handover/``.

    .venv/bin/python reports/paper/handover.py [--out DIR] [--t-end SECONDS]

The paper's FO Duffing scenario (a = 0.98, T = 2 pi, x(0) = (0.15, 0.1), d = 0.2 cos 2t). The
linear controller, which is given the UPO, switches on at 4 T and brings the loop towards it; at
t_handover = 4 T + k T the adaptive law takes over (the ``handover`` controller,
fomc/model/controllers/handover.py), for k from 0 (the adaptive controller alone, as in the paper)
to 20. The mismatch at hand-over is the RMS tracking error ||x - x*|| over the period before it
(what the adaptive law's delayed terms read; the linear run's, which is the same run up to
then); the outcome is the tracking RMS over the last 10 T of the horizon, beside the linear
controller's own over the same window. Verdict: "attracts" when the final RMS is below half the
mismatch, "loses" when it is above twice the mismatch (and above the linear
controller's), "holds" otherwise. Writes ``table.csv``, ``table.md`` and ``tracking.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.apps.simulate import SimulationConfig, simulate
from fomc.model.controllers.handover import Handover
from fomc.model.controllers.linear import Linear

PERIOD = 2 * math.pi
T_ON = 4 * PERIOD
#: Hand-over after k periods of linear control.
PERIODS = (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, 10.0, 20.0)
WINDOW_PERIODS = 10


def _window_rms(frame: pd.DataFrame, t_end: float) -> float:
    window = frame[frame["t"] >= t_end - WINDOW_PERIODS * PERIOD]
    return float(np.sqrt(np.mean(window["tracking_error"] ** 2)))


def _last_period(frame: pd.DataFrame, t: float) -> float:
    """The RMS tracking error over the period before ``t`` (what the delayed terms of the adaptive
    law read at the hand-over), to compare with the final RMS."""
    window = frame[(frame["t"] > t - PERIOD) & (frame["t"] <= t)]
    return float(np.sqrt(np.mean(window["tracking_error"] ** 2)))


def measure(t_end: float) -> tuple[pd.DataFrame, dict[str, pd.DataFrame]]:
    base = SimulationConfig(system="duffing", t_end=t_end, save_every=5)
    linear = simulate(SimulationConfig(**{**vars(base), "controllers": (Linear(),)})).frame
    linear_final = _window_rms(linear, t_end)
    rows, series = [], {"linear": linear}
    for k in PERIODS:
        handover = T_ON + k * PERIOD
        run = simulate(SimulationConfig(**{**vars(base), "controllers": (
            Handover(t_handover=handover),)})).frame  # fmt: skip
        series[f"k = {k:g}"] = run
        mismatch = _last_period(linear, handover)
        final = _window_rms(run, t_end)
        verdict = "holds"
        if final < 0.5 * mismatch:
            verdict = "attracts"
        elif final > 2.0 * mismatch and final > linear_final:
            verdict = "loses"
        rows.append({"periods_of_linear_control": k, "t_handover": handover,
                     "mismatch_at_handover": mismatch, "final_tracking_rms": final,
                     "linear_final_tracking_rms": linear_final, "verdict": verdict})  # fmt: skip
    return pd.DataFrame(rows), series


def markdown(table: pd.DataFrame, t_end: float) -> str:
    lines = [
        f"Paper's FO Duffing scenario, horizon {t_end:g} s; the linear controller from 4 T, the "
        f"adaptive law from t_handover; final RMS over the last {WINDOW_PERIODS} T "
        "(`python reports/paper/handover.py`).", "",
        "| linear control before hand-over | t_handover [s] | RMS ||x - x*|| over the period "
        "before | final tracking RMS (adaptive) | linear alone, same window | verdict |",
        "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for _, r in table.iterrows():
        lines.append(
            f"| {r['periods_of_linear_control']:g} T | {r['t_handover']:.4g} | "
            f"{r['mismatch_at_handover']:.3g} | {r['final_tracking_rms']:.3g} | "
            f"{r['linear_final_tracking_rms']:.3g} | {r['verdict']} |"
        )
    return "\n".join(lines) + "\n"


def figure(series: dict[str, pd.DataFrame], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, frame in series.items():
        ax.semilogy(frame["t"], frame["tracking_error"], lw=0.8 if label != "linear" else 1.6,
                    label=label if label == "linear" else f"hand-over after {label}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tracking error ||x - x*||")
    ax.set_title("Linear control, then the adaptive law: does it hold the UPO?")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/paper/handover"))
    parser.add_argument("--t-end", type=float, default=300.0)
    args = parser.parse_args()
    table, series = measure(args.t_end)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "table.csv", index=False)
    (args.out / "table.md").write_text(markdown(table, args.t_end))
    figure(series, args.out / "tracking.png")
    print(markdown(table, args.t_end))


if __name__ == "__main__":
    main()
