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
- errors, control effort and k_hat (quantiles, medians, intervals): within 1e-6 relative (and an
  absolute 1e-12 for values that are zero up to rounding): last-digit rounding differences stay
  far below that where the closed loop contracts.
- infinities ("not reached") must match exactly.
- metrics decided by rounding: where a closed loop does not contract (an adaptive loop that does
  not converge wanders chaotically), a last-bit difference grows to the size of the metric, and
  Taichi compiles for the CPU it runs on (its vector width, with fast-math), so another CPU gives
  other last bits: tests/regression's golden made on the previous development machine was 0.03 %
  to 3.6 % away in 4 adaptive metrics on an AMD EPYC. ``--update`` therefore runs the study
  twice more with its memory perturbed at about the rounding's scale (:func:`probe_values`) and
  names, per row, the metrics that rest on a trajectory column some trajectory of the row moved
  beyond :data:`TRAJECTORY_MOVE` relative (a decision or a status: any move). Those are held to
  :data:`SENSITIVE_RELATIVE` relative, or three times their own largest move in the probes if
  that is more (counts: one more than that), and fomc says so. A study whose loops all contract
  names none, and every metric keeps the tolerances above.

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
#: A trajectory's value that a probe run moved beyond this (relative) is decided by rounding:
#: on tests/regression's study 8 of 96 trajectories (chaotic adaptive ones) moved by 0.057 to
#: 0.23, every other by at most 2.4e-6 (``fomc regress --update`` prints these figures).
TRAJECTORY_MOVE = 1e-4
#: What such a metric is held to (relative), or three times its probe's move if that is larger.
SENSITIVE_RELATIVE = 0.25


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


def _row_key(row: dict) -> str:
    return f"{row['cell']} {row['controller']}"


def compare(golden: dict, rows: list[dict], dt: float) -> list[str]:
    """One line per difference beyond the tolerances (empty: the same)."""
    differences = []
    keyed = {(row["cell"], row["controller"]): row for row in rows}
    sensitive = golden.get("rounding_sensitive", {})
    for expected in golden["rows"]:
        key = (expected["cell"], expected["controller"])
        where = f"cell {key[0]} {key[1]}"
        if key not in keyed:
            differences.append(f"{where}: missing from this run")
            continue
        got = keyed[key]
        loose = sensitive.get(_row_key(expected), {})
        for column, value in expected.items():
            if column in ("cell", "controller") or "." in column:
                continue
            want, have = _number(value), _number(got.get(column))
            if column in loose and _finite(want) and _finite(have):
                allowed = max(SENSITIVE_RELATIVE * max(abs(want), abs(have)),
                              3.0 * loose[column], ABSOLUTE)  # fmt: skip
                if _kind(column) == "exact":
                    allowed = max(allowed, 3.0 * loose[column] + 1.0)
                if abs(want - have) > allowed:
                    differences.append(
                        f"{where} {column}: golden {want:.10g}, now {have:.10g} (decided by "
                        f"rounding: should agree within {allowed:.3g})"
                    )
                continue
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


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


#: The probes' memory tolerances, as multiples of the study's (compressed memory; for full
#: memory, of 1e-12): two perturbations of the weights at about the rounding's scale.
PROBES = (0.1, 0.3)


def probe_values(study) -> list[dict]:
    """The settings of the probe runs: the study's memory perturbed at about the rounding's scale
    (a relative weight error between 1e-13 and 1e-10), nothing else."""
    from fomc.engine.memory.soe import TOLERANCE_RANGE

    memory = study.memory if isinstance(study.memory, dict) else {"kind": study.memory}
    base = float(memory.get("tolerance", 1e-10)) if memory.get("kind") == "compressed" else 1e-12
    low = TOLERANCE_RANGE[0]  # below it the probes go the other way: never the study itself
    tolerances = [factor * base if factor * base >= low else base / factor for factor in PROBES]
    return [{"engine.memory": {"kind": "compressed", "tolerance": tolerance}}
            for tolerance in tolerances]  # fmt: skip


#: The trajectory column a summary count or share rests on, by the metric's name or prefix; any
#: other metric rests on the longest column name that prefixes it.
_COUNT_SOURCES = {"converged": "converged", "success": "converged", "needed_for": "converged",
                  "periodic": "periodicity_time", "stopped": "status",
                  "status": "status"}  # fmt: skip


def _source_column(metric: str, columns) -> str | None:
    for prefix, column in _COUNT_SOURCES.items():
        if metric == prefix or metric.startswith(prefix + "_"):
            return column
    found = [c for c in columns if metric == c or metric.startswith(c + "_")]
    return max(found, key=len) if found else None


_TRAJECTORY_KEYS = ["cell", "controller", "trajectory"]


def _column_moves(table, probe):
    """For each column of the run's ``table`` against one ``probe`` table, per trajectory (the
    run's row order): ``(column, joined, changed, move)``, ``changed`` beyond
    :data:`TRAJECTORY_MOVE` relative (a time reached in one run only, or a non-float value that
    differs: any change), ``move`` the relative move of a float value (0 elsewhere)."""
    joined = table.merge(probe, on=_TRAJECTORY_KEYS, how="left", suffixes=("", "@probe"))
    for column in table.columns:
        if column in _TRAJECTORY_KEYS or "." in column:
            continue
        here, there = joined[column].to_numpy(), joined[column + "@probe"].to_numpy()
        if here.dtype.kind == "f":
            both = np.isfinite(here) & np.isfinite(there)
            with np.errstate(invalid="ignore", divide="ignore"):
                distance = np.abs(here - there)
                larger = np.maximum(np.abs(here), np.abs(there))
                far = distance > np.maximum(TRAJECTORY_MOVE * larger, ABSOLUTE)
                move = np.where(both & (larger > 0), distance / larger, 0.0)
            changed = np.where(both, far, np.isfinite(here) != np.isfinite(there))
        else:
            changed, move = here != there, np.zeros(len(here))
        yield column, joined, changed, move


def rounding_sensitive(table, probe_tables, rows: list[dict]) -> dict:
    """``{"cell controller": {metric: move}}``: the summary metrics of ``rows`` that rest on a
    trajectory column some trajectory of that row's group moved in a probe run beyond
    :data:`TRAJECTORY_MOVE` (a decision, a status, or a time reached in one run only: any move),
    with the largest move of the metric itself between the run and its probes (0 where none
    showed in the summary: the metric is then held to :data:`SENSITIVE_RELATIVE`).

    Per trajectory because a chaotic trajectory moves under nearly any perturbation, while a
    quantile moves only where one crosses its neighbours: a probe seen only through the summary
    missed metrics another CPU then moved."""
    columns = [c for c in table.columns if c not in _TRAJECTORY_KEYS and "." not in c]
    moved: dict[tuple, set] = {}
    for probe in probe_tables:
        for column, joined, changed, _ in _column_moves(table, probe):
            for cell, controller in joined.loc[changed, ["cell", "controller"]].itertuples(
                index=False
            ):
                moved.setdefault((int(cell), str(controller)), set()).add(column)
    found: dict[str, dict[str, float]] = {}
    for row in rows:
        flagged = moved.get((row["cell"], row["controller"]), set())
        for metric in row:
            if metric in ("cell", "controller") or "." in metric:
                continue
            if _source_column(metric, columns) in flagged:
                found.setdefault(_row_key(row), {})[metric] = 0.0
    return found


def trajectory_moves(table, probe_tables) -> np.ndarray:
    """Each trajectory's largest relative move over its finite float columns between the run
    (``table``) and any probe: what ``--update`` reports, beside :data:`TRAJECTORY_MOVE`."""
    largest = np.zeros(len(table))
    for probe in probe_tables:
        for _, _, _, move in _column_moves(table, probe):
            largest = np.maximum(largest, move)
    return largest


def _probe_moves(found: dict, rows: list[dict], probe_rows: list[list[dict]]) -> dict:
    """``found`` with each metric's largest move between ``rows`` and the probes' rows."""
    for probe in probe_rows:
        keyed = {_row_key(row): row for row in probe}
        for row in rows:
            for metric in found.get(_row_key(row), {}):
                want, have = _number(row.get(metric)), _number(keyed[_row_key(row)].get(metric))
                if _finite(want) and _finite(have):
                    found[_row_key(row)][metric] = max(found[_row_key(row)][metric],
                                                       abs(want - have))  # fmt: skip
    return found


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
    sensitive = golden.get("rounding_sensitive", {})
    if not isinstance(sensitive, dict) or not all(
        isinstance(metrics, dict) and all(
            isinstance(name, str) and isinstance(move, (int, float)) and not isinstance(move, bool)
            and math.isfinite(move) and move >= 0 for name, move in metrics.items())
        for metrics in sensitive.values()
    ):  # fmt: skip
        raise StoreError(path, "not a valid golden file (rounding_sensitive is not rows of "
                         "metric names and moves >= 0)", remedy)  # fmt: skip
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
        if golden is None:
            probes = probe_values(study)
            table, probe_tables, probe_rows = read_table(store), [], []
            for number, values in enumerate(probes):
                probe_store = Path(scratch) / f"probe{number}"
                run_study(study.with_values(values), probe_store, force=True)
                probe_tables.append(read_table(probe_store))
                probe_rows.append(summary_rows(probe_store)[0])
            sensitive = _probe_moves(rounding_sensitive(table, probe_tables, rows), rows,
                                     probe_rows)  # fmt: skip
            moves = trajectory_moves(table, probe_tables)
    dt = float(np.max([cell["dt"] for cell in manifest["cells"]]))
    if golden is None:
        golden = {"study": str(study_path), "digest": study.digest,
                  "tolerances": {"exact": list(EXACT) + ["status_*", "needed_for_*"],
                                 "times": f"{TIME_STEPS} dt", "others": f"{RELATIVE:g} relative",
                                 "rounding_sensitive": f"{SENSITIVE_RELATIVE:g} relative or 3x "
                                 "the probe's move"},
                  "probe": probes,
                  "rounding_sensitive": sensitive,
                  "rows": rows}  # fmt: skip
        Path(golden_path).parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(Path(golden_path), json.dumps(golden, indent=1) + "\n")
        count = sum(len(metrics) for metrics in sensitive.values())
        far, near = moves[moves > TRAJECTORY_MOVE], moves[moves <= TRAJECTORY_MOVE]
        spread = f" ({far.min():.2g} to {far.max():.2g})" if far.size else ""
        say(f"wrote {golden_path}: {len(rows)} rows of summary metrics; {count} metric(s) in "
            f"{len(sensitive)} row(s) decided by rounding (a trajectory they rest on moved in a "
            f"probe run), held to {SENSITIVE_RELATIVE:g} relative; the probes moved {far.size} "
            f"of {moves.size} trajectories beyond {TRAJECTORY_MOVE:g} relative{spread}, every "
            f"other by at most {near.max() if near.size else 0.0:.2g}")  # fmt: skip
        return 0
    if golden.get("digest") != study.digest:
        say(f"note: the golden file was made from study digest {golden.get('digest')}, this study "
            f"is {study.digest}")  # fmt: skip
    differences = compare(golden, rows, dt)
    count = sum(len(metrics) for metrics in golden.get("rounding_sensitive", {}).values())
    loosely = f" ({count} decided by rounding, within their wider tolerance)" if count else ""
    if not differences:
        say(f"same: {len(rows)} rows of summary metrics agree with {golden_path}{loosely}")
        return 0
    say(f"{len(differences)} difference(s) from {golden_path} (a metric moved, or is unchecked):")
    for line in differences:
        say(f"  {line}")
    return 1
