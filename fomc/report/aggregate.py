"""The per-trajectory table of a study -> the summaries a report states (pandas).

- :func:`summary` : one row per (cell, controller): success probability (converged to the
  reference UPO within the horizon) with its Wilson interval and half-width, the trajectories a
  +-2 % answer would need, quantiles of convergence time, periodicity time and steady-state error
  (RMS, and its maximum over the steady window where the table has it; never = +inf) with a
  bootstrap interval of each median, periodicity, control effort, k_hat, the count and share of
  each status, and the metric tolerance of the cell. Written as ``summary.csv``.
- :func:`paired` : every pair of controllers on the same scenarios of a cell: per-scenario
  differences of convergence time and steady-state error, their median with a bootstrap interval,
  who wins how often, the Wilcoxon signed-rank test.
- :func:`worst_cases` : the k worst scenarios per controller, with the command that replays each
  (the store's absolute path, so it works from any directory).
- :func:`robustness` : success and median error against each sweep axis (other axes pooled).

Bootstrap streams are keyed by what they describe, never by the order things were computed in:
(seed, table, cell, controller, metric), the names hashed with CRC-32 (:func:`_seed`). Adding a
column, a metric or a controller leaves every other interval as it was.

"Never" and "not a number" in the CSV files: ``inf`` is never (a time that was never reached, a
median that is not reached because fewer than half got there; in ``worst_cases.csv`` a trajectory
that never converged or never became T-periodic has the time ``inf``); an empty field is not a
number (a metric that could not be computed: the run stopped, or there was no data).
"""

import itertools
import math
import shlex
import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.report import stats

PRECISION = 0.02  # the +-epsilon of the sample-size statement
DEFAULT_TOLERANCE = 0.05  # the metric tolerance when the manifest does not say (fomc's default)
METRICS = {"convergence_time": "convergence time [s after switch-on]",
           "periodicity_time": "time to become T-periodic [s after switch-on]",
           "steady_state_error": "steady-state error (RMS distance to the UPO over the steady "
                                 "window)",
           "steady_state_error_max": "maximum distance to the UPO over the steady "
                                     "window"}  # fmt: skip
TIMES = ("convergence_time", "periodicity_time")  # NaN in the table = never
PAIRED_METRICS = ("convergence_time", "steady_state_error", "steady_state_error_max")
STATUSES = ("OK", "OUT_OF_BOUNDS", "NON_FINITE", "SINGULAR")


def sweep_axes(table: pd.DataFrame) -> list[str]:
    """The sweep coordinates: the columns with a dotted path for a name."""
    return [column for column in table.columns if "." in column]


def metrics_in(table: pd.DataFrame, names=METRICS) -> list[str]:
    """The metrics of ``names`` this table has (an older store lacks the maxima)."""
    return [name for name in names if name in table.columns]


def has_max(table: pd.DataFrame) -> bool:
    """Whether the table has the maximum error over the steady window (newer stores)."""
    return "steady_state_error_max" in table.columns


def _key(part) -> int:
    """A non-negative integer naming ``part``: itself for an integer, CRC-32 of its text else."""
    if isinstance(part, (bool, np.bool_)):
        return int(part)
    if isinstance(part, (int, np.integer)) and part >= 0:
        return int(part)
    if isinstance(part, (float, np.floating)):
        part = repr(float(part))  # 0.2 and np.float64(0.2) name the same sweep value
    return zlib.crc32(str(part).encode())


def _seed(base: int, *parts) -> int:
    """The bootstrap seed of the stream named by ``parts`` (names, cells, values) under the
    study's seed ``base``."""
    words = [int(base) % 2**64, *(_key(part) for part in parts)]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def tolerances(manifest: dict, cells) -> dict[int, float]:
    """The metric tolerance of each cell: the swept value where ``metrics.tolerance`` is a sweep
    axis, else the study's ``[metrics] tolerance``, else fomc's default (0.05). Anything that is
    not a positive finite number is ignored (an old or hand-edited manifest)."""

    def number(value):
        try:
            value = float(value)
        except (TypeError, ValueError, OverflowError):
            return None
        return value if math.isfinite(value) and value > 0 else None

    manifest = manifest if isinstance(manifest, dict) else {}
    source = manifest.get("source")
    metrics = source.get("metrics") if isinstance(source, dict) else None
    study_value = number(metrics.get("tolerance")) if isinstance(metrics, dict) else None
    by_cell = {}
    for entry in manifest.get("cells") or []:
        if not isinstance(entry, dict):
            continue
        coordinates = entry.get("coordinates")
        cell_metrics = entry.get("metrics")
        value = None
        if isinstance(coordinates, dict):
            value = number(coordinates.get("metrics.tolerance"))
        if value is None and isinstance(cell_metrics, dict):
            value = number(cell_metrics.get("tolerance"))
        if value is not None and isinstance(entry.get("index"), int):
            by_cell[entry["index"]] = value
    default = study_value if study_value is not None else DEFAULT_TOLERANCE
    return {int(cell): by_cell.get(int(cell), default) for cell in cells}


def median(values) -> float:
    """Median of the values that are not NaN (NaN when there is none). The same number as
    ``np.median``, without its overflow: the middle two are halved before they are added (each
    halving is exact), so two values near the largest float do not average to inf."""
    values = np.sort(np.asarray(values, dtype=np.float64).ravel())
    values = values[~np.isnan(values)]
    if not values.size:
        return math.nan
    middle = values.size // 2
    if values.size % 2:
        return float(values[middle])
    low, high = values[middle - 1], values[middle]
    return float(low) if low == high else float(low / 2 + high / 2)


def summary(table: pd.DataFrame, seed: int = 0, tolerance: dict[int, float] | None = None
            ) -> pd.DataFrame:  # fmt: skip
    """One row per (cell, controller); ``tolerance`` maps a cell to its metric tolerance."""
    axes = sweep_axes(table)
    metrics = metrics_in(table)
    rows = []
    for (cell, controller), group in table.groupby(["cell", "controller"], sort=False):
        n = len(group)
        successes = int(group["converged"].sum())
        p, low, high = stats.wilson(successes, n)
        row = {"cell": cell, **{axis: group[axis].iloc[0] for axis in axes},
               "controller": controller, "trajectories": n, "converged": successes,
               "success": p, "success_low": low, "success_high": high,
               "success_half_width": (high - low) / 2,
               "needed_for_2pct": stats.wilson_size(p, PRECISION),
               "needed_for_2pct_any_p": stats.hoeffding_size(PRECISION)}  # fmt: skip
        if tolerance is not None:
            row["tolerance"] = tolerance.get(int(cell), DEFAULT_TOLERANCE)
        for metric in metrics:
            values = group[metric].to_numpy(dtype=np.float64)
            for level, value in zip(stats.QUANTILES, stats.quantiles(values), strict=True):
                row[f"{metric}_q{round(100 * level)}"] = value
            row[f"{metric}_median_low"], row[f"{metric}_median_high"] = stats.bootstrap_median(
                values, _seed(seed, "summary", int(cell), controller, metric))
        periodic = np.isfinite(group["periodicity_time"].to_numpy(dtype=np.float64))
        row["periodic"] = float(periodic.mean())
        row["periodicity_time_median"] = stats.quantiles(group["periodicity_time"], (0.5,))[0]
        row["periodicity_error_median"] = stats.quantiles(group["periodicity_error"], (0.5,))[0]
        if "periodicity_error_max" in group:
            row["periodicity_error_max_median"] = stats.quantiles(
                group["periodicity_error_max"], (0.5,))[0]
        row["control_rms_median"] = median(group["control_rms"])
        # reference-free: an orbit held by a persistent control is not a natural orbit of the plant
        row["control_steady_rms_median"] = median(group["control_steady_rms"])
        row["control_peak_median"] = median(group["control_peak"])
        row["k_hat_final_median"] = median(group["k_hat_final"])
        row["stopped"] = int((group["status"] != "OK").sum())
        for status in STATUSES:
            row[f"status_{status}"] = float((group["status"] == status).mean())
        rows.append(row)
    return pd.DataFrame(rows)


def paired(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    controllers = list(dict.fromkeys(table["controller"]))
    axes = sweep_axes(table)
    metrics = metrics_in(table, PAIRED_METRICS)
    rows = []
    for cell, group in table.groupby("cell", sort=True):
        wide = {c: g.set_index("trajectory").sort_index() for c, g in group.groupby("controller")}
        for first, second in itertools.combinations(controllers, 2):
            if first not in wide or second not in wide:
                continue
            common = wide[first].index.intersection(wide[second].index)
            for metric in metrics:
                result = stats.paired(
                    wide[first].loc[common, metric].to_numpy(dtype=np.float64),
                    wide[second].loc[common, metric].to_numpy(dtype=np.float64),
                    _seed(seed, "paired", int(cell), first, second, metric),
                )  # fmt: skip
                rows.append({"cell": cell, **{a: group[a].iloc[0] for a in axes},
                             "first": first, "second": second, "metric": metric, **result})
    return pd.DataFrame(rows)


def ranking_error(table: pd.DataFrame) -> str:
    """The error the worst cases are ranked by: the maximum over the steady window (the
    quantity "converged" is decided on) where the table has it, else the RMS."""
    return "steady_state_error_max" if has_max(table) else "steady_state_error"


def replay_command(store, cell: int, trajectory: int, controller: str) -> str:
    """The shell command that replays one trajectory; the store's absolute path, quoted."""
    return (f"fomc simulate --from {shlex.quote(str(Path(store).resolve()))} --cell {int(cell)} "
            f"--trajectory {int(trajectory)} --controller {shlex.quote(str(controller))}")


def worst_cases(table: pd.DataFrame, store, k: int = 5) -> pd.DataFrame:
    """Per controller, the k worst scenarios: stopped first, then never converged, then the
    largest steady-state error (its maximum over the steady window where the table has it)."""
    error = ranking_error(table)
    rows = []
    for controller, group in table.groupby("controller", sort=False):
        ranked = group.assign(
            _stopped=(group["status"] != "OK").astype(int),
            _never=(~group["converged"].astype(bool)).astype(int),
            _error=group[error].fillna(np.inf),
        ).sort_values(["_stopped", "_never", "_error"], ascending=False, kind="stable")
        for _, row in ranked.head(k).iterrows():
            rows.append({
                **{c: row[c] for c in group.columns if not c.startswith("_")},
                "replay": replay_command(store, row["cell"], row["trajectory"], controller),
            })  # fmt: skip
    return pd.DataFrame(rows, columns=[*table.columns, "replay"])


def never_as_infinity(frame: pd.DataFrame) -> pd.DataFrame:
    """A copy of a per-trajectory frame with the times that were never reached (NaN in the table)
    as +inf, so "never" is written ``inf`` like the summary's "not reached"."""
    frame = frame.copy()
    for column in TIMES:
        if column in frame:
            frame[column] = frame[column].astype(np.float64).fillna(np.inf)
    return frame


def robustness(table: pd.DataFrame, axis: str, seed: int = 0) -> pd.DataFrame:
    """Success (Wilson band) and median steady-state error (bootstrap band: RMS, and its maximum
    over the steady window where the table has it) per controller against ``axis``, the other
    sweep axes pooled."""
    errors = {"error": "steady_state_error"}
    if has_max(table):
        errors["error_max"] = "steady_state_error_max"
    rows = []
    # first appearance = the sweep's own order (the table is in cell order)
    for (value, controller), group in table.groupby([axis, "controller"], sort=False):
        p, low, high = stats.wilson(int(group["converged"].sum()), len(group))
        row = {axis: value, "controller": controller, "trajectories": len(group),
               "stopped": int((group["status"] != "OK").sum()),
               "success": p, "success_low": low, "success_high": high}  # fmt: skip
        for prefix, column in errors.items():
            values = group[column].to_numpy(dtype=np.float64)
            row[f"{prefix}_median"] = stats.quantiles(values, (0.5,))[0]
            row[f"{prefix}_low"], row[f"{prefix}_high"] = stats.bootstrap_median(
                values, _seed(seed, "robustness", axis, value, controller, column))
        rows.append(row)
    return pd.DataFrame(rows)
