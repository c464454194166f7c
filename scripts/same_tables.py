"""Compare the trajectories.parquet of two study stores bit for bit (NaN equal to NaN).

    python scripts/same_tables.py reports/quickstart runs/quickstart [more pairs...]
    python scripts/same_tables.py --by-how-much reports/quickstart runs/quickstart
    python scripts/same_tables.py --by-how-much --by controller OLD NEW   # each controller apart

Exit status 0 when every pair holds the same columns, in the same order, with the same rows and
the same bits in every float; otherwise the differing columns are printed and the status is 1.
This is how a change meant to leave every number where it is gets checked against the shipped
reports (run the studies to runs/ with ``fomc run studies/NAME.toml``, then compare).

``--by-how-much``: for each differing float column also the largest absolute difference, the
largest relative one (|a - b| / max(|a|, |b|), over the rows where both are finite and not both
zero), the rows that differ, and the rows where only one of the two is NaN (a time that is
finite in one table and undefined in the other: a convergence decision that flipped); and, where
the tables have a ``converged`` column, the largest relative difference over the rows converged
in both and the number of rows whose ``converged`` differs. (A change of rounding moves a
converged row's metrics by about as much; a trajectory that never settles is chaotic, and any
change of rounding moves its metrics by O(1).)

``--by COLUMN``: the same comparison for the rows of each value of ``COLUMN`` apart (say
``controller``: a stable loop's rows and a chaotic one's are then told apart).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd


def _relative(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """|x - y| / max(|x|, |y|) where both are finite (0 where both are 0), NaN elsewhere."""
    gap = np.abs(x - y)
    scale = np.maximum(np.abs(x), np.abs(y))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(scale > 0, gap / scale, np.where(gap == 0, 0.0, np.nan))


def by_how_much(x: np.ndarray, y: np.ndarray, converged: np.ndarray | None = None) -> str:
    """How far two float columns of the same length are apart (see the module docstring);
    ``converged``: the rows converged in both tables, or None."""
    nan_x, nan_y = np.isnan(x), np.isnan(y)
    both = ~nan_x & ~nan_y
    gap = np.abs(x[both] - y[both])
    relative = _relative(x[both], y[both])
    differ = int(np.sum(gap > 0) + np.sum(nan_x != nan_y))
    worst = "no finite pair"
    if gap.size:
        worst = f"max abs {gap.max():.3g}, max rel {np.nanmax(relative):.3g}"
    one_nan = int(np.sum(nan_x != nan_y))
    text = f"{worst}; {differ} of {x.size} rows differ, {one_nan} NaN in one only"
    if converged is not None:
        settled = converged & both
        if settled.any():
            largest = np.nanmax(_relative(x[settled], y[settled]))
            text += f"; converged in both: max rel {largest:.3g}"
    return text


def differences(
    left: Path, right: Path, how_much: bool = False, by: str | None = None
) -> list[str]:
    a = pd.read_parquet(Path(left) / "trajectories.parquet")
    b = pd.read_parquet(Path(right) / "trajectories.parquet")
    if by is None:
        return _differences(a, b, how_much)
    if by not in a.columns or by not in b.columns:
        return [f"no column {by!r} to group by"]
    out = []
    for value in pd.unique(a[by]):
        found = _differences(a[a[by] == value], b[b[by] == value], how_much)
        out += [f"{by} = {value}: " + ("bitwise identical" if not found else found[0])]
        out += [f"  {line}" for line in found[1:]]
    return out if any("identical" not in line for line in out) else []


def _differences(a: pd.DataFrame, b: pd.DataFrame, how_much: bool) -> list[str]:
    if list(a.columns) != list(b.columns):
        return [f"columns differ: {sorted(set(a.columns) ^ set(b.columns))} or their order"]
    if len(a) != len(b):
        return [f"rows differ: {len(a)} against {len(b)}"]
    out = []
    converged = None
    if how_much and "converged" in a.columns:
        flags = a["converged"].to_numpy(dtype=bool), b["converged"].to_numpy(dtype=bool)
        converged = flags[0] & flags[1]
        flipped = int(np.sum(flags[0] != flags[1]))
    for name in a.columns:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        if x.dtype.kind == "f" and y.dtype.kind == "f":
            same = x.dtype == y.dtype and np.array_equal(x.view(np.uint64), y.view(np.uint64))
        else:
            same = x.dtype == y.dtype and bool(np.all((x == y) | (pd.isna(x) & pd.isna(y))))
        if not same:
            detail = ""
            if how_much and x.dtype.kind == "f" and y.dtype.kind == "f":
                detail = by_how_much(x.astype(np.float64), y.astype(np.float64), converged)
                detail = f" ({detail})"
            out.append(f"column {name} differs{detail}")
    if out and converged is not None:
        out.insert(0, f"converged in both: {int(converged.sum())} rows; converged flips: {flipped}")
    return out


def main(argv: list[str]) -> int:
    how_much = "--by-how-much" in argv
    argv = [arg for arg in argv if arg != "--by-how-much"]
    by = None
    if "--by" in argv:
        at = argv.index("--by")
        if at + 1 >= len(argv):
            print("--by needs a column name", file=sys.stderr)
            return 2
        by = argv[at + 1]
        del argv[at : at + 2]
    if len(argv) < 2 or len(argv) % 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    status = 0
    for left, right in zip(argv[::2], argv[1::2], strict=True):
        found = differences(Path(left), Path(right), how_much, by)
        separator = "\n  " if how_much else "; "
        verdict = "bitwise identical" if not found else separator.join([""] * how_much + found)
        print(f"{left} vs {right}: {verdict}")
        status |= bool(found)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
