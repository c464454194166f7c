"""``fomc regress STUDY.toml GOLDEN.json``: run a study and compare its summary metrics with a
committed golden file; ``--update`` (re)writes the golden file on purpose.

What is compared, per (cell, controller) row of :func:`fomc.report.aggregate.summary`, and why
the tolerances are what they are:

- counts (trajectories, converged) and status shares: exactly. They are integers (or ratios of
  integers) and a change in them is a change in behaviour.
- times (convergence and periodicity quantiles and their intervals): within 2 steps dt. The
  computation is deterministic for a given machine and build (bitwise, tested), but on a CPU
  with another vector width the history sums round differently in the last digits, and a
  threshold crossing at the edge of the tolerance may then move by a step.
- errors, control effort and k_hat (quantiles, medians, intervals): within 1e-6 relative: last-
  digit rounding differences, even amplified by the chaotic transient before switch-on (about
  e^(0.18 t), 1e2 to 1e3 over 4 T), stay below 1e-10 (and an absolute 1e-12 for values that
  are zero up to rounding).
- infinities ("not reached") must match exactly.

Anything else moves a metric that a report states, and fails.

A golden file that is missing (without ``--update``: a typo in a CI path must not pass by writing
one) or that does not read back as one is a one-line error, exit status 2, before the study runs.
"""

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from fomc.errors import FomcInputError
from fomc.io.json_output import number as _number
from fomc.io.json_output import plain as _plain
from fomc.io.json_output import write_text_atomic
from fomc.report import aggregate
from fomc.study.store import StoreError, read_manifest, read_table

EXACT = ("trajectories", "converged", "success", "periodic")
RELATIVE = 1e-6
ABSOLUTE = 1e-12  # for values that are 0 up to rounding (an interval's bound at p = 0)
TIME_STEPS = 2


def _kind(column: str) -> str:
    if column in EXACT or column.startswith("status_") or column.startswith("needed_for"):
        return "exact"
    if "time" in column:
        return "time"
    return "relative"


def summary_rows(store: Path) -> tuple[list[dict], dict]:
    manifest = read_manifest(store)
    table = read_table(store)
    frame = aggregate.summary(table, int(manifest["seed"]))
    return [{key: _plain(value) for key, value in row.items()} for row in
            frame.to_dict("records")], manifest  # fmt: skip


def compare(golden: dict, rows: list[dict], dt: float) -> list[str]:
    """One line per difference beyond the tolerances (empty: the same)."""
    differences = []
    keyed = {(row["cell"], row["controller"]): row for row in rows}
    for expected in golden["rows"]:
        key = (expected["cell"], expected["controller"])
        where = f"cell {key[0]} {key[1]}"
        if key not in keyed:
            differences.append(f"{where}: missing from this run")
            continue
        got = keyed[key]
        for column, value in expected.items():
            if column in ("cell", "controller") or "." in column:
                continue
            want, have = _number(value), _number(got.get(column))
            if isinstance(want, str) or isinstance(have, str):
                if want != have:
                    differences.append(f"{where} {column}: golden {want!r}, now {have!r}")
                continue
            if (want is None) != (have is None):
                differences.append(f"{where} {column}: golden {want}, now {have}")
                continue
            if math.isnan(want) and math.isnan(have):
                continue
            if math.isinf(want) or math.isinf(have) or math.isnan(want) or math.isnan(have):
                if want != have:
                    differences.append(f"{where} {column}: golden {want}, now {have}")
                continue
            kind = _kind(column)
            if kind == "exact":
                bad, limit = want != have, "exactly"
            elif kind == "time":
                bad, limit = abs(want - have) > TIME_STEPS * dt, f"within {TIME_STEPS} dt"
            else:
                allowed = max(RELATIVE * max(abs(want), abs(have)), ABSOLUTE)
                bad, limit = abs(want - have) > allowed, f"within {RELATIVE:g} relative"
            if bad:
                differences.append(
                    f"{where} {column}: golden {want:.10g}, now {have:.10g} (should agree {limit})"
                )
        # a golden row without a metric this run has would pass it unchecked, forever
        unchecked = sorted(set(got) - set(expected) - {"cell", "controller"})
        if unchecked:
            differences.append(
                f"{where}: {len(unchecked)} metric(s) not in the golden file, unchecked "
                f"({', '.join(unchecked[:4])}{' ...' if len(unchecked) > 4 else ''}; rewrite it "
                "on purpose with --update)"
            )
    extra = set(keyed) - {(r["cell"], r["controller"]) for r in golden["rows"]}
    differences += [f"cell {c} {name}: new in this run" for c, name in sorted(extra)]
    return differences


def check_golden_target(path: Path, update: bool) -> None:
    """Refuse, before anything runs, a golden path that is a folder or below a file, and with
    ``update`` one in a folder fomc may not write to (one line naming the path)."""
    path = Path(path)
    remedy = "a file path for the golden JSON"
    if path.is_dir():
        raise StoreError(path, "a folder, not a golden file", remedy)
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            raise StoreError(path, f"below {parent}, which is a file", remedy)
    existing = next(p for p in path.parents if p.exists())
    if update and not os.access(existing, os.W_OK | os.X_OK):
        raise StoreError(existing, "fomc may not write here (permission denied)",
                         "a folder you can write to for the golden file")  # fmt: skip


def read_golden(path: Path) -> dict:
    """The golden file at ``path``, checked to be one (rows of cell, controller and metric values
    that are numbers, null or strings); anything else is a one-line error naming the path."""
    path = Path(path)
    if not path.exists():
        raise FomcInputError("golden", str(path), "an existing golden file (fomc regress STUDY "
                             "GOLDEN --update writes one)")  # fmt: skip
    remedy = "a golden file written by fomc regress --update; rewrite it with --update"
    try:
        golden = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise StoreError(path, f"not a valid golden file (truncated or corrupted: {error})",
                         remedy) from None  # fmt: skip
    rows = golden.get("rows") if isinstance(golden, dict) else None
    plain = (type(None), bool, int, float, str)
    if not isinstance(rows, list) or not all(
        isinstance(row, dict) and isinstance(row.get("controller"), str)
        and isinstance(row.get("cell"), int) and all(isinstance(v, plain) for v in row.values())
        for row in rows
    ):  # fmt: skip
        raise StoreError(path, "not a valid golden file (no list of rows with cell, controller "
                         "and metric values)", remedy)  # fmt: skip
    return golden


def regress(study_path: Path, golden_path: Path, *, update: bool, out: Path | None = None,
            say=print, arch: str | None = None) -> int:  # fmt: skip
    """Exit status: 0 same (or updated), 1 differences. The study and (unless ``update``) the
    golden file are read and checked before anything runs; ``arch``: the Taichi backend, started
    only then."""
    from fomc.engine.runtime import ensure_runtime
    from fomc.study.config import load_study
    from fomc.study.run import run_study

    study = load_study(study_path)
    check_golden_target(golden_path, update)
    golden = None if update else read_golden(golden_path)
    ensure_runtime(arch)
    with tempfile.TemporaryDirectory() as scratch:
        store = Path(out) if out is not None else Path(scratch) / study.name
        run_study(study, store, force=True)
        rows, manifest = summary_rows(store)
    dt = float(np.max([cell["dt"] for cell in manifest["cells"]]))
    if golden is None:
        golden = {"study": str(study_path), "digest": study.digest,
                  "tolerances": {"exact": list(EXACT) + ["status_*", "needed_for_*"],
                                 "times": f"{TIME_STEPS} dt", "others": f"{RELATIVE:g} relative"},
                  "rows": rows}  # fmt: skip
        Path(golden_path).parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(Path(golden_path), json.dumps(golden, indent=1) + "\n")
        say(f"wrote {golden_path}: {len(rows)} rows of summary metrics")
        return 0
    if golden.get("digest") != study.digest:
        say(f"note: the golden file was made from study digest {golden.get('digest')}, this study "
            f"is {study.digest}")  # fmt: skip
    differences = compare(golden, rows, dt)
    if not differences:
        say(f"same: {len(rows)} rows of summary metrics agree with {golden_path}")
        return 0
    say(f"{len(differences)} difference(s) from {golden_path} (a metric moved, or is unchecked):")
    for line in differences:
        say(f"  {line}")
    return 1
