"""The per-trajectory table of a study -> the summaries a report states (pandas).

- :func:`summary` : one row per (cell, controller): success probability (converged to the
  reference UPO within the horizon) with its Wilson interval and half-width, the trajectories a
  +-2 % answer would need, quantiles of convergence time and steady-state error (never = +inf)
  with a bootstrap interval of each median, periodicity, control effort, k_hat, the share of each
  status. Written as ``summary.csv``.
- :func:`paired` : every pair of controllers on the same scenarios of a cell: per-scenario
  differences of convergence time and steady-state error, their median with a bootstrap interval,
  who wins how often, the Wilcoxon signed-rank test.
- :func:`worst_cases` : the k worst scenarios per controller, with the command that replays each.
- :func:`robustness` : success and median error against each sweep axis (other axes pooled).
"""

import itertools

import numpy as np
import pandas as pd

from fomc.report import stats

PRECISION = 0.02  # the +-epsilon of the sample-size statement
METRICS = {"convergence_time": "convergence time [s after switch-on]",
           "steady_state_error": "steady-state error (RMS distance to the UPO)"}  # fmt: skip
STATUSES = ("OK", "OUT_OF_BOUNDS", "NON_FINITE", "SINGULAR")


def sweep_axes(table: pd.DataFrame) -> list[str]:
    """The sweep coordinates: the columns with a dotted path for a name."""
    return [column for column in table.columns if "." in column]


def _seed(base: int, *parts) -> int:
    return int(np.random.SeedSequence([base, *parts]).generate_state(1)[0])


def summary(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    axes = sweep_axes(table)
    controllers = list(dict.fromkeys(table["controller"]))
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
        for metric in METRICS:
            values = group[metric].to_numpy()
            for level, value in zip(stats.QUANTILES, stats.quantiles(values), strict=True):
                row[f"{metric}_q{round(100 * level)}"] = value
            median_low, median_high = stats.bootstrap_median(
                values, _seed(seed, int(cell), controllers.index(controller), len(row))
            )
            row[f"{metric}_median_low"], row[f"{metric}_median_high"] = median_low, median_high
        periodic = np.isfinite(group["periodicity_time"].to_numpy())
        row["periodic"] = float(periodic.mean())
        row["periodicity_time_median"] = stats.quantiles(group["periodicity_time"], (0.5,))[0]
        row["periodicity_error_median"] = stats.quantiles(group["periodicity_error"], (0.5,))[0]
        row["control_rms_median"] = float(np.nanmedian(group["control_rms"])) if (
            group["control_rms"].notna().any()) else np.nan  # fmt: skip
        row["control_peak_median"] = float(np.nanmedian(group["control_peak"])) if (
            group["control_peak"].notna().any()) else np.nan  # fmt: skip
        k_hat = group["k_hat_final"]
        row["k_hat_final_median"] = float(np.nanmedian(k_hat)) if k_hat.notna().any() else np.nan
        for status in STATUSES:
            row[f"status_{status}"] = float((group["status"] == status).mean())
        rows.append(row)
    return pd.DataFrame(rows)


def paired(table: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    controllers = list(dict.fromkeys(table["controller"]))
    axes = sweep_axes(table)
    rows = []
    for cell, group in table.groupby("cell", sort=True):
        wide = {c: g.set_index("trajectory").sort_index() for c, g in group.groupby("controller")}
        for first, second in itertools.combinations(controllers, 2):
            if first not in wide or second not in wide:
                continue
            for metric in METRICS:
                result = stats.paired(
                    wide[first][metric].to_numpy(), wide[second][metric].to_numpy(),
                    _seed(seed, int(cell), controllers.index(first), controllers.index(second),
                          list(METRICS).index(metric)),
                )  # fmt: skip
                rows.append(
                    {
                        "cell": cell,
                        **{a: group[a].iloc[0] for a in axes},
                        "first": first,
                        "second": second,
                        "metric": metric,
                        **result,
                    }
                )
    return pd.DataFrame(rows)


def worst_cases(table: pd.DataFrame, store, k: int = 5) -> pd.DataFrame:
    """Per controller, the k worst scenarios: stopped first, then never converged, then the
    largest steady-state error."""
    rows = []
    for controller, group in table.groupby("controller", sort=False):
        ranked = group.assign(
            _stopped=(group["status"] != "OK").astype(int),
            _never=(~group["converged"]).astype(int),
            _error=group["steady_state_error"].fillna(np.inf),
        ).sort_values(["_stopped", "_never", "_error"], ascending=False, kind="stable")
        for _, row in ranked.head(k).iterrows():
            rows.append({
                **{c: row[c] for c in group.columns if not c.startswith("_")},
                "replay": f"fomc simulate --from {store} --cell {int(row['cell'])} "
                          f"--trajectory {int(row['trajectory'])} --controller {controller}",
            })  # fmt: skip
    return pd.DataFrame(rows)


def robustness(table: pd.DataFrame, axis: str, seed: int = 0) -> pd.DataFrame:
    """Success (Wilson band) and median steady-state error (bootstrap band) per controller
    against ``axis``, the other sweep axes pooled."""
    rows = []
    # first appearance = the sweep's own order (the table is in cell order)
    for (value, controller), group in table.groupby([axis, "controller"], sort=False):
        p, low, high = stats.wilson(int(group["converged"].sum()), len(group))
        errors = group["steady_state_error"].to_numpy()
        median = stats.quantiles(errors, (0.5,))[0]
        error_low, error_high = stats.bootstrap_median(errors, _seed(seed, len(rows)))
        rows.append(
            {
                axis: value,
                "controller": controller,
                "trajectories": len(group),
                "success": p,
                "success_low": low,
                "success_high": high,
                "error_median": median,
                "error_low": error_low,
                "error_high": error_high,
            }
        )
    return pd.DataFrame(rows)
