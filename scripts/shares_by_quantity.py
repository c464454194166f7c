"""Share of runs converged (and T-periodic) by the range of each sampled quantity of a store.

    python scripts/shares_by_quantity.py reports/duffing_parameters [--bins 3]

For every controller and every sampled column of the store's trajectories.parquet that varies
(a quantity with few distinct values, such as an order drawn from a choice, by value; others by
equal-width bins of its range, thirds by default): the share converged to the reference orbit and
the share T-periodic (a finite periodicity_time) in each bin, and the Spearman correlation of the
quantity with success. The README's reading of the shipped sensitivity study comes from here.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

#: Columns of the table that are results or identifiers, not sampled quantities.
NOT_SAMPLED = {
    "cell", "trajectory", "controller", "status", "reference_found", "converged",
    "convergence_time", "periodicity_time", "steady_state_error", "steady_state_error_max",
    "periodicity_error", "periodicity_error_max", "control_rms", "control_peak",
    "control_steady_rms", "k_hat_final", "state_peak", "steps_completed", "disturbance_bound",
}  # fmt: skip


def shares(table: pd.DataFrame, bins: int) -> list[str]:
    lines = []
    for controller, runs in table.groupby("controller", sort=False):
        lines.append(f"{controller} ({len(runs)} runs): converged {runs['converged'].mean():.1%}, "
                     f"T-periodic {runs['periodicity_time'].notna().mean():.1%}")  # fmt: skip
        for column in [c for c in table.columns if c not in NOT_SAMPLED]:
            values = runs[column]
            if values.nunique() < 2:
                continue
            if values.nunique() <= bins:
                groups = values
                labels = {v: f"= {v:g}" for v in sorted(values.unique())}
            else:
                edges = np.linspace(values.min(), values.max(), bins + 1)
                groups = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
                labels = {k: f"[{edges[k]:.3g}, {edges[k + 1]:.3g}{']' if k == bins - 1 else ')'}"
                          for k in range(bins)}  # fmt: skip
            parts = []
            for key, group in runs.groupby(groups):
                parts.append(f"{labels[key]}: {group['converged'].mean():.0%} converged, "
                             f"{group['periodicity_time'].notna().mean():.0%} periodic "
                             f"(n {len(group)})")  # fmt: skip
            rho_text = "n/a (success is constant)"
            if runs["converged"].nunique() > 1:
                rho_text = f"{spearmanr(values, runs['converged']).statistic:.2f}"
            lines.append(f"  {column}: " + "; ".join(parts) + f"; Spearman with success {rho_text}")
    return lines


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("store", type=Path, help="a study's results folder")
    parser.add_argument("--bins", type=int, default=3, help="bins of each quantity's range (3)")
    args = parser.parse_args(argv)
    path = args.store / "trajectories.parquet"
    if not path.is_file() or args.bins < 2:
        print(f"shares_by_quantity: need {path} and --bins >= 2", file=sys.stderr)
        return 2
    print("\n".join(shares(pd.read_parquet(path), args.bins)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
