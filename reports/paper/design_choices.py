"""Every design choice of the adaptive controller that the paper leaves open, one at a time, on the
paper's FO Duffing scenario over a 600 s horizon: ``reports/paper/design-choices/``.

    .venv/bin/python reports/paper/design_choices.py [--out DIR] [--t-end SECONDS]

One nominal scenario (the paper's: a = 0.98, T = 2 pi, x(0) = (0.15, 0.1), d = 0.2 cos 2t, the
controller on at 4 T) and one row per variant: each of M, mu, delta, gamma_k, k_hat(0), the memory
factor lambda (0 is the "non-invasive" variant: no delayed control in u_eq) and the switch-on time
is a design column run in one batched launch (``fomc.evaluate``); eta, gamma, theta_hat(0), the
switching function and Remark 3 are settings of their own study (``Study.with_values``). The linear
controller is the reference row. Columns: the tracking RMS to the target UPO over the steady window
(``steady_state_error``), whether it converged, the T-periodicity time after switch-on, the
periodicity RMS, the steady control RMS and k_hat at the horizon (names: fomc/metrics). The last
rows: the FO gyro in its chaotic scenario (d = 0.1 sin t, true bound 0.1) with theta_hat(0) as
printed (the Duffing's values) and with the gyro's own nominal theta. Writes ``table.csv`` and
``table.md``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd

import fomc

PERIOD = 2 * math.pi
#: The paper's scenario as a study of one nominal trajectory (the disturbance is its d = 0.2 cos 2t:
#: a fixed tone of amplitude 0.2, 2 rad/s, phase pi / 2).
BASE = {
    "study": {"name": "design-choices", "trajectories": 1},
    "plant": {"system": "duffing", "alpha": 0.98},
    "time": {"t_end": 600.0, "control_on": "4T"},
    "uncertainty": {"quantities": {
        "disturbance1_amplitude": 0.2, "disturbance1_frequency": 2.0,
        "disturbance1_phase": math.pi / 2,
    }},
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
    "metrics": {"tolerance": 0.05, "steady_window": "10T"},
    "engine": {"samples": 0},
}
#: Scalar settings: (column, values), the defaults first in the README's table.
SCALARS = [
    ("adaptive_M", [0.0, 0.1, 2.0, 5.0]),
    ("adaptive_mu", [0.1, 2.0]),
    ("adaptive_delta", [0.01, 0.2]),
    ("adaptive_gamma_k", [0.0, 0.2, 5.0]),
    ("adaptive_k_hat0", [0.0, 1.0]),
    ("adaptive_memory_factor", [0.0, 0.5, 0.9]),
    ("control_on", [2 * PERIOD, 6 * PERIOD, 10 * PERIOD, 20 * PERIOD]),
]
#: Settings that are not scalars (or not sampled): one study each.
OTHERS = [
    ("eta", [1.0, 2.0]), ("eta", [9.0, 6.0]), ("eta", [25.0, 10.0]),
    ("gamma", [0.5, 0.5, 0.5, 0.5]), ("gamma", [50.0, 50.0, 50.0, 50.0]),
    ("theta_hat0", [0.0, 0.0, 0.0, 0.0]), ("theta_hat0", [-1.0, 1.0, 0.15, 0.3]),
    ("switching", "sgn"), ("switching", "tanh"), ("remark3", True),
]
#: The FO gyro where it is chaotic, its paper disturbance d = 0.1 sin t: theta_hat(0) as printed
#: (the Duffing's values) against one that fits the gyro (its nominal theta).
GYRO = {
    **BASE,
    "study": {"name": "design-choices-gyro", "trajectories": 1},
    "plant": {"system": "gyro", "scenario": "chaotic", "alpha": 0.97},
    "uncertainty": {"quantities": {"disturbance1_amplitude": 0.1, "disturbance1_frequency": 1.0,
                                   "disturbance1_phase": 0.0}},
}  # fmt: skip
COLUMNS = ["steady_state_error", "converged", "periodicity_time", "periodicity_error",
           "control_steady_rms", "k_hat_final", "status"]


def _shown(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "(" + ", ".join(f"{v:g}" for v in value) + ")"
    return str(value)


def measure(t_end: float) -> pd.DataFrame:
    study = fomc.Study.from_dict({**BASE, "time": {**BASE["time"], "t_end": t_end}})
    rows = []
    base = fomc.evaluate(study, pd.DataFrame({"x0_1": [0.15]}))
    for _, row in base.iterrows():
        label = "paper defaults" if row["controller"] == "adaptive" else "linear (reference)"
        rows.append({"setting": label, "value": "", "controller": row["controller"],
                     **{c: row[c] for c in COLUMNS}})  # fmt: skip
    design = [(column, value) for column, values in SCALARS for value in values]
    cell = study.cells[0]
    settings = cell.controllers["adaptive"]  # its defaults filled in (the plant's paper values)
    defaults = {column: cell.control_on if column == "control_on" else
                getattr(settings, column.removeprefix("adaptive_")) for column, _ in SCALARS}
    frame = pd.DataFrame([defaults] * len(design))
    for i, (column, value) in enumerate(design):
        frame.loc[i, column] = value
    varied = fomc.evaluate(study, frame, controllers=["adaptive"])
    for i, (column, value) in enumerate(design):
        row = varied.iloc[i]
        shown = f"{value / PERIOD:g} T" if column == "control_on" else _shown(value)
        rows.append({"setting": column.removeprefix("adaptive_"), "value": shown,
                     "controller": "adaptive", **{c: row[c] for c in COLUMNS}})  # fmt: skip
    for setting, value in OTHERS:
        changed = study.with_values({f"controllers.adaptive.{setting}": value})
        row = fomc.evaluate(changed, pd.DataFrame({"x0_1": [0.15]}), controllers=["adaptive"])
        rows.append({"setting": setting, "value": _shown(value), "controller": "adaptive",
                     **{c: row.iloc[0][c] for c in COLUMNS}})  # fmt: skip
    gyro = fomc.Study.from_dict({**GYRO, "time": {**GYRO["time"], "t_end": t_end}})
    nominal = [float(v) for v in gyro.cells[0].controllers["adaptive"].theta_hat0]
    for label, changed in (("gyro: theta_hat0 as printed", gyro),
                           ("gyro: theta_hat0 = the gyro's nominal theta", gyro.with_values(
                               {"controllers.adaptive.theta_hat0": [100.0, 0.5, 0.05, 1.0]}))):
        for _, row in fomc.evaluate(changed, pd.DataFrame({"x0_1": [0.15]})).iterrows():
            if row["controller"] == "linear" and "nominal" in label:
                continue
            value = _shown(nominal) if "printed" in label else "(100, 0.5, 0.05, 1)"
            rows.append({"setting": label, "value": value if row["controller"] == "adaptive"
                         else "", "controller": row["controller"],
                         **{c: row[c] for c in COLUMNS}})  # fmt: skip
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame, t_end: float) -> str:
    lines = [
        f"Paper's FO Duffing scenario, one nominal trajectory, horizon {t_end:g} s, steady window "
        "the last 10 T, tolerance 0.05 (`python reports/paper/design_choices.py`).", "",
        "| setting | value | controller | tracking RMS to the UPO | converged | T-periodic after "
        "[s] | periodicity RMS | steady control RMS | k_hat at t_end |",
        "|---|---|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for _, r in table.iterrows():
        time = "never" if pd.isna(r["periodicity_time"]) else f"{r['periodicity_time']:.3g}"
        status = "" if r["status"] == "OK" else f" ({r['status']})"
        k_hat = "" if pd.isna(r["k_hat_final"]) else f"{r['k_hat_final']:.3g}"
        lines.append(
            f"| {r['setting']} | {r['value']} | {r['controller']} | "
            f"{r['steady_state_error']:.3g}{status} | {'yes' if r['converged'] else 'no'} | "
            f"{time} | {r['periodicity_error']:.2g} | {r['control_steady_rms']:.3g} | {k_hat} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/paper/design-choices"))
    parser.add_argument("--t-end", type=float, default=600.0)
    args = parser.parse_args()
    table = measure(args.t_end)
    args.out.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out / "table.csv", index=False)
    (args.out / "table.md").write_text(markdown(table, args.t_end))
    print(markdown(table, args.t_end))


if __name__ == "__main__":
    main()
