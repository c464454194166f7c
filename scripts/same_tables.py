"""Compare the trajectories.parquet of two study stores bit for bit (NaN equal to NaN).

    python scripts/same_tables.py reports/quickstart runs/quickstart [more pairs...]

Exit status 0 when every pair holds the same columns, in the same order, with the same rows and
the same bits in every float; otherwise the differing columns are printed and the status is 1.
This is how a change meant to leave every number where it is gets checked against the shipped
reports (run the studies to runs/ with ``fomc run studies/NAME.toml``, then compare).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd


def differences(left: Path, right: Path) -> list[str]:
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
            out.append(f"column {name} differs")
    return out


def main(argv: list[str]) -> int:
    if len(argv) < 2 or len(argv) % 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    status = 0
    for left, right in zip(argv[::2], argv[1::2], strict=True):
        found = differences(Path(left), Path(right))
        print(f"{left} vs {right}: " + ("bitwise identical" if not found else "; ".join(found)))
        status |= bool(found)
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
