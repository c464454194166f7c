"""Is the adaptive controller's final distance to the UPO set by the state at switch-on?
``reports/paper/conditioning/``.

    .venv/bin/python reports/paper/conditioning.py [--out DIR] [--scenarios N] [--t-end SECONDS]

Three families of N scenarios, the controllers on at 4 T, every trajectory's time series kept
(``engine.keep``): the paper's nominal FO Duffing (a = 0.98, d = 0.2 cos 2t) from x(0) ~
U([-1, 1]^2), and the laws of the shipped studies ``duffing_robustness``, ``paper_gyro`` and
``gyro_robustness`` without their sweeps (theta +-10 % and a disturbance tone of amplitude up to
0.2 at a random frequency for the robustness studies; the nominal gyro with the paper's
d = 0.1 sin t for paper_gyro; the same x(0) law; the gyro in its chaotic scenario). Per
trajectory:

- *mismatch before switch-on*: the RMS of the tracking error ||x - x*|| over the last open-loop
  period [t_on - T, t_on) (x* the target UPO), and the RMS of the periodicity error
  ||x(t) - x(t - T)|| over the same period (reference-free: whether the open loop was already
  T-periodic, e.g. on a coexisting stable orbit);
- *final distance*: the tracking RMS over the last 10 T (the table's steady_state_error).

For each family and controller: the Spearman rank correlation of final distance against mismatch
(scipy.stats.spearmanr, with its p-value), the least-squares slope of final against mismatch, and
the shares that converged to the UPO and that became T-periodic, split by the fate of the same
scenario without control (an ``open_loop`` controller in the same study): settles to a T-periodic
motion for good (a coexisting stable orbit), or stays aperiodic. Writes ``points.parquet``,
``table.csv``, ``table.md``, ``split.csv`` and ``scatter.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

import fomc

TOLERANCE = 0.05
#: The open loop's name in each study: the reference for "was the motion going to be periodic".
OPEN_LOOP = "open_loop"
#: The nominal Duffing of the paper's example (its d = 0.2 cos 2t), random x(0) only.
NOMINAL = {
    "study": {"name": "conditioning-duffing", "seed": 20261215},
    "plant": {"system": "duffing", "alpha": 0.98},
    "time": {"t_end": "48T", "control_on": "4T"},
    "uncertainty": {"initial_state": {"distribution": "uniform", "low": [-1.0, -1.0],
                                      "high": [1.0, 1.0]},
                    "quantities": {"disturbance1_amplitude": 0.2, "disturbance1_frequency": 2.0,
                                   "disturbance1_phase": math.pi / 2}},
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
}  # fmt: skip
#: The families: the nominal Duffing, and the laws of shipped studies without their sweep
#: (duffing_robustness, gyro_robustness: theta +-10 %, a disturbance tone of amplitude up to 0.2
#: and random frequency; paper_gyro: the nominal gyro with the paper's d = 0.1 sin t, on at 4 T).
FAMILIES = {
    "duffing, nominal plant": NOMINAL,
    "duffing_robustness laws": "studies/duffing_robustness.toml",
    "paper_gyro laws": "studies/paper_gyro.toml",
    "gyro_robustness laws": "studies/gyro_robustness.toml",
}


def study(family: str, scenarios: int, t_end: str):
    """The family's study: ``scenarios`` scenarios, horizon ``t_end``, no sweep, every series
    kept, the steady window the last 10 T."""
    source = FAMILIES[family]
    base = fomc.Study.from_dict(source) if isinstance(source, dict) else fomc.load_study(source)
    return base.with_values({
        "sweep": None, "study.trajectories": scenarios, "time.t_end": t_end,
        "metrics.tolerance": TOLERANCE, "metrics.steady_window": "10T", "engine.samples": 0,
        "engine.keep": list(range(scenarios)), "engine.sample_every": 10,
        "controllers.open_loop": {"kind": "none"},
    })  # fmt: skip


def before_switch_on(samples: pd.DataFrame, t_on: float, period: float) -> pd.DataFrame:
    """Per (trajectory, controller): the RMS tracking and periodicity errors over the last
    open-loop period [t_on - T, t_on) of the kept series."""
    states = sorted(c for c in samples.columns if c.startswith("x") and not c.endswith("_upo"))
    rows = []
    dt = float(np.median(np.diff(np.unique(samples["t"]))))
    lag = int(round(period / dt))
    for (trajectory, controller), group in samples.groupby(["trajectory", "controller"]):
        group = group.sort_values("t")
        t = group["t"].to_numpy()
        x = group[states].to_numpy()
        upo = group[[f"{s}_upo" for s in states]].to_numpy()
        window = (t >= t_on - period - 1e-9) & (t < t_on - 1e-9)
        tracking = np.linalg.norm(x - upo, axis=1)[window]
        index = np.flatnonzero(window)
        periodicity = np.linalg.norm(x[index] - x[index - lag], axis=1)
        rows.append({"trajectory": trajectory, "controller": controller,
                     "mismatch_tracking_rms": float(np.sqrt(np.mean(tracking**2))),
                     "mismatch_periodicity_rms": float(np.sqrt(np.mean(periodicity**2)))})
    return pd.DataFrame(rows)


def measure(scenarios: int, t_end: str) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    from scipy import stats

    points, summary, split = [], [], []
    for plant in FAMILIES:
        results = fomc.run(study(plant, scenarios, t_end))
        cell = results.study.cells[0]
        before = before_switch_on(results.samples, cell.control_on, cell.period)
        table = results.table.merge(before, on=["trajectory", "controller"])
        table["plant"] = plant
        # the open loop's own fate: T-periodic for good (a coexisting stable orbit) or not
        settles = table[table["controller"] == OPEN_LOOP].set_index("trajectory")[
            "periodicity_time"].notna()  # fmt: skip
        table["open_loop_settles"] = table["trajectory"].map(settles)
        points.append(table)
        for controller, group in table.groupby("controller", sort=False):
            if controller == OPEN_LOOP:
                continue
            ok = group[group["status"] == "OK"]
            rho, p = stats.spearmanr(ok["mismatch_tracking_rms"], ok["steady_state_error"])
            slope, intercept = np.polyfit(ok["mismatch_tracking_rms"], ok["steady_state_error"], 1)
            summary.append({"plant": plant, "controller": controller, "scenarios": len(group),
                            "stopped": int((group["status"] != "OK").sum()),
                            "spearman_rho": rho, "spearman_p": p, "slope": slope,
                            "intercept": intercept,
                            "median_final": float(ok["steady_state_error"].median())})
            for label, part in (("settles T-periodic", group[group["open_loop_settles"]]),
                                ("stays aperiodic", group[~group["open_loop_settles"]])):
                split.append({"plant": plant, "controller": controller, "group": label,
                              "scenarios": len(part),
                              "converged_share": float(part["converged"].mean())
                              if len(part) else math.nan,
                              "periodic_share": float(part["periodicity_time"].notna().mean())
                              if len(part) else math.nan,
                              "median_final": float(part["steady_state_error"].median())
                              if len(part) else math.nan})  # fmt: skip
    return pd.concat(points, ignore_index=True), pd.DataFrame(summary), pd.DataFrame(split)


def markdown(summary: pd.DataFrame, split: pd.DataFrame, scenarios: int, t_end: str) -> str:
    lines = [
        f"{scenarios} scenarios per family, x(0) ~ U([-1, 1]^2), horizon {t_end}, final = "
        "tracking RMS over the last 10 T, mismatch = tracking RMS over the last open-loop period "
        "(`python reports/paper/conditioning.py`).", "",
        "| family | controller | scenarios (stopped) | Spearman rho (p) of final vs mismatch | "
        "slope | median final |", "|---|---|---|---|---|---|",
    ]  # fmt: skip
    for _, r in summary.iterrows():
        lines.append(f"| {r['plant']} | {r['controller']} | {r['scenarios']} ({r['stopped']}) | "
                     f"{r['spearman_rho']:.3f} ({r['spearman_p']:.1g}) | {r['slope']:.3g} | "
                     f"{r['median_final']:.3g} |")  # fmt: skip
    lines += ["", "| family | controller | the open loop alone | scenarios | converged to the UPO "
              "| T-periodic | median final |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for _, r in split.iterrows():
        def share(value):
            return "n/a" if pd.isna(value) else f"{100 * value:.1f} %"

        final = "n/a" if pd.isna(r["median_final"]) else f"{r['median_final']:.3g}"
        lines.append(f"| {r['plant']} | {r['controller']} | {r['group']} | {r['scenarios']} | "
                     f"{share(r['converged_share'])} | {share(r['periodic_share'])} | {final} |")
    return "\n".join(lines) + "\n"


def figure(points: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plants = list(FAMILIES)
    fig, axes = plt.subplots(1, len(plants), figsize=(5 * len(plants), 4.5))
    for ax, plant in zip(axes, plants, strict=True):
        family = points[(points["plant"] == plant) & (points["controller"] != OPEN_LOOP)]
        for controller, group in family.groupby("controller"):
            ax.loglog(group["mismatch_tracking_rms"], group["steady_state_error"], ".", ms=3,
                      label=controller)
        ax.plot([1e-3, 3], [1e-3, 3], "k:", lw=0.8, label="final = mismatch")
        ax.set_xlabel("tracking RMS over the last open-loop period")
        ax.set_ylabel("final tracking RMS (last 10 T)")
        ax.set_title(plant)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/paper/conditioning"))
    parser.add_argument("--scenarios", type=int, default=400)
    parser.add_argument("--t-end", default="48T")
    args = parser.parse_args()
    points, summary, split = measure(args.scenarios, args.t_end)
    args.out.mkdir(parents=True, exist_ok=True)
    points.to_parquet(args.out / "points.parquet", index=False)
    summary.to_csv(args.out / "table.csv", index=False)
    split.to_csv(args.out / "split.csv", index=False)
    (args.out / "table.md").write_text(markdown(summary, split, args.scenarios, args.t_end))
    figure(points, args.out / "scatter.png")
    print(markdown(summary, split, args.scenarios, args.t_end))


if __name__ == "__main__":
    main()
