"""Compare the trajectories.parquet of two study stores bit for bit (NaN equal to NaN).

    python scripts/same_tables.py reports/quickstart runs/quickstart [more pairs...]
    python scripts/same_tables.py --by-how-much reports/quickstart runs/quickstart

Exit status 0 when every pair holds the same columns, in the same order, with the same rows and
the same bits in every float; otherwise the differing columns are printed and the status is 1.
This is how a change meant to leave every number where it is gets checked against the shipped
reports (run the studies to runs/ with ``fomc run studies/NAME.toml``, then compare).

``--by-how-much``: for each differing float column also the largest absolute difference, the
largest relative one (|a - b| / max(|a|, |b|), over the rows where both are finite and not both
zero), the rows that differ, and the rows where only one of the two is NaN (a time that is
finite in one table and undefined in the other: a convergence decision that flipped).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd


def by_how_much(x: np.ndarray, y: np.ndarray) -> str:
    """How far two float columns of the same length are apart (see the module docstring)."""
    nan_x, nan_y = np.isnan(x), np.isnan(y)
    both = ~nan_x & ~nan_y
    gap = np.abs(x[both] - y[both])
    scale = np.maximum(np.abs(x[both]), np.abs(y[both]))
    with np.errstate(invalid="ignore", divide="ignore"):
        relative = np.where(scale > 0, gap / scale, 0.0)
    differ = int(np.sum(gap > 0) + np.sum(nan_x != nan_y))
    worst = "no finite pair"
    if gap.size:
        worst = f"max abs {gap.max():.3g}, max rel {relative.max():.3g}"
    one_nan = int(np.sum(nan_x != nan_y))
    return f"{worst}; {differ} of {x.size} rows differ, {one_nan} NaN in one only"


def differences(left: Path, right: Path, how_much: bool = False) -> list[str]:
    a = pd.read_parquet(Path(left) / "trajectories.parquet")
    b = pd.read_parquet(Path(right) / "trajectories.parquet")
    if list(a.columns) != list(b.columns):
        return [f"columns differ: {sorted(set(a.columns) ^ set(b.columns))} or their order"]
    if len(a) != len(b):
        return [f"rows differ: {len(a)} against {len(b)}"]
    out = []
    for name in a.columns:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        if x.dtype.kind == "f" and y.dtype.kind == "f":
            same = x.dtype == y.dtype and np.array_equal(x.view(np.uint64), y.view(np.uint64))
        else:
            same = x.dtype == y.dtype and bool(np.all((x == y) | (pd.isna(x) & pd.isna(y))))
        if not same:
            detail = ""
            if how_much and x.dtype.kind == "f" and y.dtype.kind == "f":
                detail = f" ({by_how_much(x.astype(np.float64), y.astype(np.float64))})"
            out.append(f"column {name} differs{detail}")
    return out


def main(argv: list[str]) -> int:
    how_much = "--by-how-much" in argv
    argv = [arg for arg in argv if arg != "--by-how-much"]
    if len(argv) < 2 or len(argv) % 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    status = 0
    for left, right in zip(argv[::2], argv[1::2], strict=True):
        found = differences(Path(left), Path(right), how_much)
        separator = "\n  " if how_much else "; "
        verdict = "bitwise identical" if not found else separator.join([""] * how_much + found)
        print(f"{left} vs {right}: {verdict}")
        status |= bool(found)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
