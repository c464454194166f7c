"""Synthetic results stores for the report's tests: a per-trajectory table with the columns of
``trajectories.parquet``, its manifest and sample series, written to a folder, no kernel run.

The rows obey the metric rules the report states: a run converged exactly when it is OK and its
maximum distance to the UPO over the steady window is below the tolerance; its convergence time
is finite exactly then; the RMS error is at most the maximum; a stopped run has NaN metrics.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd

PERIOD = 2 * np.pi
CONTROL_ON = 4 * PERIOD


def table(*, cells: int = 2, trajectories: int = 12, controllers=("adaptive", "linear"),
          sweep: dict | None = None, stopped: float = 0.0, tolerance: float = 0.05,
          with_max: bool = True, error_scale: dict | None = None, seed: int = 0
          ) -> pd.DataFrame:  # fmt: skip
    """The table of a study. ``sweep``: dotted path -> one value per cell (default: a disturbance
    bound); ``stopped``: the share of each controller's runs that stopped (OUT_OF_BOUNDS and
    NON_FINITE alternately); ``error_scale``: controller -> the typical RMS error."""
    rng = np.random.default_rng(seed)
    if sweep is None:
        sweep = {"uncertainty.disturbance.amplitude.high": list(np.linspace(0.0, 0.2, cells))}
    scale = {"adaptive": 0.02, "linear": 0.01, **(error_scale or {})}
    frames = []
    for cell in range(cells):
        theta = rng.uniform(0.9, 1.1, size=(trajectories, 4))
        x0 = rng.uniform(-1, 1, size=(trajectories, 2))
        for name in controllers:
            rms = scale.get(name, 0.03) * rng.lognormal(0.0, 0.6, trajectories)
            largest = rms * rng.uniform(1.2, 3.0, trajectories)
            status = np.array(["OK"] * trajectories, dtype=object)
            count = int(round(stopped * trajectories))
            status[:count] = ["OUT_OF_BOUNDS", "NON_FINITE"] * (count // 2) + \
                ["OUT_OF_BOUNDS"] * (count % 2)  # fmt: skip
            ok = status == "OK"
            converged = ok & (largest < tolerance)
            periodic = ok & (converged | (rng.uniform(size=trajectories) < 0.8))
            frame = pd.DataFrame({
                "cell": cell,
                **{path: [values[cell]] * trajectories for path, values in sweep.items()},
                "trajectory": np.arange(trajectories),
                "controller": name,
                "status": status,
                "reference_found": True,
                "converged": converged,
                "convergence_time": np.where(converged, rng.uniform(0.5, 20, trajectories),
                                             np.nan),
                "periodicity_time": np.where(periodic, rng.uniform(0.1, 10, trajectories),
                                             np.nan),
                "steady_state_error": np.where(ok, rms, np.nan),
                "periodicity_error": np.where(ok, rms / 10, np.nan),
                "control_rms": np.where(ok, rng.uniform(0.05, 1, trajectories), np.nan),
                "control_peak": np.where(ok, rng.uniform(1, 10, trajectories), np.nan),
                "control_steady_rms": np.where(ok, rng.uniform(0.05, 1, trajectories), np.nan),
                "k_hat_final": rng.uniform(0, 5, trajectories) if name == "adaptive" else np.nan,
                "state_peak": np.where(ok, rng.uniform(1, 2, trajectories), np.inf),
                "steps_completed": np.where(ok, 2000, 700).astype(np.int32),
                **{f"theta{i + 1}": theta[:, i] for i in range(4)},
                "x0_1": x0[:, 0], "x0_2": x0[:, 1],
                "disturbance_bias": 0.0,
                "disturbance1_amplitude": rng.uniform(0, 0.2, trajectories),
                "disturbance1_frequency": rng.uniform(0.5, 3, trajectories),
                "disturbance1_phase": rng.uniform(0, 2 * np.pi, trajectories),
                "disturbance_bound": 0.2,
            })  # fmt: skip
            if with_max:
                position = frame.columns.get_loc("periodicity_error") + 1
                frame.insert(position, "steady_state_error_max", np.where(ok, largest, np.nan))
                frame.insert(position + 1, "periodicity_error_max",
                             np.where(ok, largest / 10, np.nan))
            frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def manifest(frame: pd.DataFrame, *, study: str = "synthetic", tolerance=0.05,
             seed: int = 7) -> dict:  # fmt: skip
    axes = [c for c in frame.columns if "." in c]
    cells = []
    for cell, group in frame.groupby("cell", sort=True):
        cells.append({"index": int(cell),
                      "coordinates": {a: _plain(group[a].iloc[0]) for a in axes},
                      "system": "duffing", "scenario": "paper", "alpha": 0.98, "period": PERIOD,
                      "dt": 0.01, "delay_steps": 628, "t_end": 10 * PERIOD,
                      "control_on": CONTROL_ON, "steps": 6283,
                      "memory": {"kind": "exact"}})  # fmt: skip
    return {"study": study, "digest": "0123456789abcdef", "command": f"fomc run {study}.toml",
            "source": {"study": {"name": study}, "metrics": {"tolerance": tolerance}},
            "seed": seed, "trajectories_per_cell": int(frame.groupby("cell")["trajectory"]
                                                       .nunique().max()),
            "controllers": list(dict.fromkeys(frame["controller"])),
            "versions": {"fomc": "test", "machine": "x86_64"}, "arch": "cpu", "threads": 1,
            "cells": cells, "seconds": 1.0, "kernel_seconds": 0.5}  # fmt: skip


def samples(frame: pd.DataFrame, count: int = 2) -> pd.DataFrame:
    """x1(t) of the first ``count`` trajectories of each cell; a stopped run grows, then NaN."""
    t = np.linspace(0, 10 * PERIOD, 400)
    upo = np.sin(t)
    rows = []
    for row in frame[frame["trajectory"] < count].itertuples():
        if row.status == "OK":
            x1 = upo + np.exp(-np.clip(t - CONTROL_ON, 0, None)) * 0.5
        else:
            x1 = np.where(t < CONTROL_ON + 5, upo * np.exp(np.clip(t - CONTROL_ON, 0, None)),
                          np.nan)  # fmt: skip
        rows.append(pd.DataFrame({"cell": row.cell, "trajectory": row.trajectory,
                                  "controller": row.controller, "t": t, "x1": x1,
                                  "x1_upo": upo, "x2": np.cos(t), "x2_upo": np.cos(t),
                                  "u": 0.0}))  # fmt: skip
    return pd.concat(rows, ignore_index=True)


def _plain(value):
    return value.item() if isinstance(value, np.generic) else value


def store(folder: Path, frame: pd.DataFrame, *, with_samples: bool = True, **manifest_options
          ) -> Path:  # fmt: skip
    """Write a store (manifest, table, samples) to ``folder`` and return it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "manifest.json").write_text(json.dumps(manifest(frame, **manifest_options)))
    frame.to_parquet(folder / "trajectories.parquet", index=False)
    if with_samples:
        samples(frame).to_parquet(folder / "samples.parquet", index=False)
    return folder
