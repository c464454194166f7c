"""A study's results store -> ``report.md``, a self-contained ``report.html``, ``summary.csv``,
``paired.csv``, ``worst_cases.csv`` and ``figures/*.png`` in the same folder.

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice: Markdown
with relative figure links, and HTML with every figure embedded (base64), no external fetches,
every table in a container that scrolls sideways rather than widening the page. Every sentence
under a figure is computed from the data it describes, and states the quantity its rule uses:
"converged" is decided on the maximum distance to the UPO over the steady window, so where a run
did not converge the report gives that maximum (when the store has it) beside the RMS error.

A figure that cannot be drawn (every run stopped, none converged, no positive value for a log
axis) is replaced by a sentence saying why; the rest of the report is written all the same.

"Never" and "not a number" in the report's tables: ``never`` (a trajectory's time) and ``not
reached`` (a median) are +infinity, ``n/a`` is not a number (a metric of a stopped run, or no
data). The CSV files write ``inf`` and an empty field (see :mod:`fomc.report.aggregate`).

The figures of a build replace those of the previous one: before drawing, ``build`` removes the
PNG files in ``figures/`` that match its own names (:data:`FIGURE_PATTERNS`), nothing else.
"""

import base64
import html
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.io.files import StoreError, write_file, write_text
from fomc.plots import report as figures
from fomc.report import aggregate
from fomc.study.store import FIGURE_PATTERNS, SAMPLES, TABLE, read_table

NO_POSITIVE_ERROR = ("no run has a finite error above 0 (every run stopped, or its error is "
                     "exactly 0), so there is nothing to put on a log axis")
MAX_SERIES_CELLS = 6  # example time series: every cell up to this many, else a spread selection
STOP_WORDS = {"OUT_OF_BOUNDS": "left the state bounds", "NON_FINITE": "became non-finite",
              "SINGULAR": "hit a singular control gain"}  # fmt: skip


@dataclass
class _Block:
    kind: str  # "h1", "h2", "p", "table", "figure", "code"
    text: str = ""
    table: pd.DataFrame | None = None
    path: Path | None = None


def _number(value, infinity: str = "not reached") -> str:
    """3 significant digits; NaN/None "n/a"; +inf ``infinity`` ("not reached" / "never")."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return "n/a"
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return infinity if value > 0 else "-inf"
    return f"{value:.3g}"


def _seconds(value, infinity: str = "not reached") -> str:
    text = _number(value, infinity)
    return text if text in ("n/a", infinity, "-inf") else f"{text} s"


def _share(p, low=None, high=None) -> str:
    if p is None or not math.isfinite(float(p)):
        return "n/a"
    text = f"{100 * p:.1f} %"
    if low is not None and high is not None and math.isfinite(low) and math.isfinite(high):
        text += f" [{100 * low:.1f}, {100 * high:.1f}]"
    return text


# an error quantile at +inf: it falls on a run without an error value (it stopped, or found no
# reference orbit of its own), which counts as +inf
ERROR_INFINITY = "inf (no value)"


def _error(value) -> str:
    return _number(value, ERROR_INFINITY)


def _interval(q50, low, high, seconds: bool = False) -> str:
    form = _seconds if seconds else _error
    return f"{form(q50)} [{form(low)}, {form(high)}]"


def _value(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(value)
    return f"{value:g}" if isinstance(value, (int, float, np.number)) else str(value)


def _cell_label(row, axes) -> str:
    return ", ".join(f"{figures.axis_words(axis)} = {_value(row[axis])}" for axis in axes) or \
        "all scenarios"  # fmt: skip


def _tolerance_text(tolerance: dict[int, float]) -> str:
    values = sorted(set(tolerance.values()))
    if len(values) == 1:
        return f"{values[0]:g}"
    return f"per cell, {values[0]:g} to {values[-1]:g}"


def _headline(summary: pd.DataFrame, axes: list[str], has_max: bool) -> pd.DataFrame:
    rows = []
    for _, row in summary.iterrows():
        entry = {
            **({"cell": _cell_label(row, axes)} if axes else {}),
            "controller": row["controller"],
            "n": int(row["trajectories"]),
            "converged [95 % CI]": _share(row["success"], row["success_low"], row["success_high"]),
            "median convergence time [95 % CI]": _interval(
                row["convergence_time_q50"], row["convergence_time_median_low"],
                row["convergence_time_median_high"], seconds=True),
            "T-periodic": _share(row["periodic"]),
            "median time to T-periodic": _seconds(row["periodicity_time_median"]),
            "median steady-state error, RMS [95 % CI]": _interval(
                row["steady_state_error_q50"], row["steady_state_error_median_low"],
                row["steady_state_error_median_high"]),
        }  # fmt: skip
        if has_max:
            entry["median max error over the steady window [95 % CI]"] = _interval(
                row["steady_state_error_max_q50"], row["steady_state_error_max_median_low"],
                row["steady_state_error_max_median_high"])  # fmt: skip
        entry["tolerance"] = _value(row["tolerance"])
        entry["median control RMS"] = _number(row["control_rms_median"])
        if "control_steady_rms_median" in row:
            entry["median steady control RMS"] = _number(row["control_steady_rms_median"])
        entry["stopped"] = f"{int(row['stopped'])} ({_share(row['stopped'] / row['trajectories'])})"
        rows.append(entry)
    return pd.DataFrame(rows)


def _stop_text(runs: pd.DataFrame, words: bool = False) -> str:
    """"2 OUT_OF_BOUNDS, 1 NON_FINITE"; with ``words``, "2 left the state bounds (OUT_OF_BOUNDS),
    ..."."""
    counts = runs["status"].value_counts()
    return ", ".join(f"{int(counts[s])} " + (f"{STOP_WORDS[s]} ({s})" if words else s)
                     for s in STOP_WORDS if s in counts)  # fmt: skip


def _cell_sentences(summary: pd.DataFrame, table: pd.DataFrame, axes: list[str],
                    has_max: bool) -> list[str]:  # fmt: skip
    sentences = []
    for cell, group in summary.groupby("cell", sort=True):
        tolerance = float(group["tolerance"].iloc[0])
        parts = []
        for _, row in group.iterrows():
            runs = table[(table["cell"] == cell) & (table["controller"] == row["controller"])]
            n = int(row["trajectories"])
            text = (f"{row['controller']} converged to the UPO in {_share(row['success'])} of {n} "
                    f"scenarios (95 % CI {_share(row['success_low'])} to "
                    f"{_share(row['success_high'])})")  # fmt: skip
            if math.isfinite(row["convergence_time_q50"]):
                text += f", median {_seconds(row['convergence_time_q50'])} after switch-on"
            text += (f"; its steady-state error (RMS over the steady window) has the median "
                     f"{_error(row['steady_state_error_q50'])}")  # fmt: skip
            if has_max:
                text += (f", its maximum over the window the median "
                         f"{_error(row['steady_state_error_max_q50'])} (converged: below "
                         f"{tolerance:g})")  # fmt: skip
            periodic_only = (runs["status"] == "OK") & ~runs["converged"].astype(bool) & \
                np.isfinite(runs["periodicity_time"].to_numpy(dtype=np.float64))  # fmt: skip
            count = int(periodic_only.sum())
            if count and count >= 0.1 * n:
                rms = _number(aggregate.median(runs.loc[periodic_only, "steady_state_error"]))
                when = _seconds(aggregate.median(runs.loc[periodic_only, "periodicity_time"]))
                # the headline's periodicity median is over every run (never = +inf): say whose
                # median this one is, or the two numbers read as a contradiction
                text += (f"; {count} of its runs ({_share(count / n)}) became T-periodic "
                         f"without converging (median time {when} among these)")  # fmt: skip
                if has_max:
                    largest = runs.loc[periodic_only, "steady_state_error_max"]
                    text += (f": periodic, but their maximum distance to the UPO over the steady "
                             f"window is not below the tolerance {tolerance:g} (median "
                             f"{_number(aggregate.median(largest))}; their RMS error, median "
                             f"{rms}, averages over the window)")  # fmt: skip
                else:
                    rms_value = aggregate.median(runs.loc[periodic_only, "steady_state_error"])
                    text += (f": periodic, but their distance to the UPO reached the tolerance "
                             f"{tolerance:g} somewhere in the steady window (this store has only "
                             f"the RMS error, median {rms} over these runs" + (
                                 ": an average over the window, which can be below the tolerance)"
                                 if rms_value < tolerance else ", above the tolerance too)"))
            stopped = int(row["stopped"])
            if stopped:
                text += (f"; {stopped} of its {n} runs stopped ({_stop_text(runs)}): their errors "
                         "are n/a and they count as not converged")  # fmt: skip
            parts.append(text)
        sentences.append(f"{_cell_label(group.iloc[0], axes)}: " + "; ".join(parts) + ".")
    return sentences


def _metric_words(metric: str) -> str:
    return {"convergence_time": "convergence time",
            "steady_state_error": "steady-state error (RMS)",
            "steady_state_error_max": "maximum error over the steady window"}.get(
        metric, metric.replace("_", " "))  # fmt: skip


def _pair_sentence(paired: pd.DataFrame, first: str, second: str) -> str:
    """One sentence per pair of controllers: per metric, who is better how often (pooled over
    cells, weighted by scenarios) and in how many cells the Wilcoxon test rejects."""
    parts = []
    mine = paired[(paired["first"] == first) & (paired["second"] == second)]
    for metric, group in mine.groupby("metric", sort=False):
        weights = group["scenarios"].to_numpy(dtype=float)
        if weights.sum() == 0:
            continue

        def mean(column, weights=weights, group=group):
            return float(np.average(group[column].fillna(0.0), weights=weights))

        significant = int((group["wilcoxon_p"] < 0.05).sum())
        tested = int(group["wilcoxon_p"].notna().sum())
        parts.append(f"{_metric_words(metric)}: {first} better on {_share(mean('first_better'))} "
                     f"of the scenarios, worse on {_share(mean('second_better'))}, tied on "
                     f"{_share(mean('ties'))}; Wilcoxon rejects equal medians at 5 % in "
                     f"{significant} of {tested} cell(s)")  # fmt: skip
    return f"{first} vs {second}: " + "; ".join(parts) + "." if parts else ""


def _difference(value) -> str:
    """A paired difference: +inf where only the second got a value (the first never did, or
    stopped), -inf the other way round."""
    return _number(value, "+inf")


def _paired_table(paired: pd.DataFrame, axes: list[str], summary: pd.DataFrame) -> pd.DataFrame:
    labels = {int(r["cell"]): _cell_label(r, axes) for _, r in summary.iterrows()}
    rows = []
    for _, row in paired.iterrows():
        rows.append({
            "cell": labels.get(int(row["cell"]), str(row["cell"])),
            "first vs second": f"{row['first']} vs {row['second']}",
            "metric": _metric_words(row["metric"]),
            "first better": _share(row["first_better"]),
            "second better": _share(row["second_better"]),
            "ties": _share(row["ties"]),
            "median difference (first - second) [95 % CI]": (
                f"{_difference(row['median_difference'])} "
                f"[{_difference(row['median_difference_low'])}, "
                f"{_difference(row['median_difference_high'])}]"),
            "Wilcoxon p": _number(row["wilcoxon_p"]),
        })  # fmt: skip
    return pd.DataFrame(rows)


def _worst_table(worst: pd.DataFrame, table: pd.DataFrame, tolerance: dict[int, float]
                 ) -> pd.DataFrame:  # fmt: skip
    sampled = [c for c in table.columns if c.startswith(("theta", "x0_", "disturbance1_"))]
    rows = []
    for _, row in worst.iterrows():
        entry = {"controller": row["controller"], "cell": int(row["cell"]),
                 "trajectory": int(row["trajectory"]), "status": row["status"],
                 "converged": "yes" if bool(row["converged"]) else "no",
                 "convergence time": _seconds(_never(row["convergence_time"]), "never"),
                 "steady-state error, RMS": _error(row["steady_state_error"])}  # fmt: skip
        if "steady_state_error_max" in row:
            entry["max error over the steady window"] = _error(row["steady_state_error_max"])
        entry["tolerance"] = _value(tolerance.get(int(row["cell"]), aggregate.DEFAULT_TOLERANCE))
        entry.update({column: _number(row[column]) for column in sampled})
        rows.append(entry)
    return pd.DataFrame(rows)


def _never(value):
    """A trajectory's time: NaN in the table means never reached (+inf)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return math.nan
    return math.inf if math.isnan(value) else value


def _stopped_table(summary: pd.DataFrame, table: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    rows = []
    for _, row in summary.iterrows():
        runs = table[(table["cell"] == row["cell"]) & (table["controller"] == row["controller"])]
        counts = runs["status"].value_counts()
        rows.append({**({"cell": _cell_label(row, axes)} if axes else {}),
                     "controller": row["controller"], "n": int(row["trajectories"]),
                     **{status: int(counts.get(status, 0)) for status in aggregate.STATUSES}})
    return pd.DataFrame(rows)


#: What a report reads of the table and of the sample series: (column, kind), kind "integer",
#: "number" (a bool counts) or "text".
TABLE_COLUMNS = (("cell", "integer"), ("trajectory", "integer"), ("controller", "text"),
                 ("status", "text"), ("converged", "number"), ("convergence_time", "number"),
                 ("periodicity_time", "number"), ("steady_state_error", "number"),
                 ("periodicity_error", "number"), ("control_rms", "number"),
                 ("control_peak", "number"), ("control_steady_rms", "number"),
                 ("k_hat_final", "number"), ("state_peak", "number"))  # fmt: skip
SAMPLE_COLUMNS = (("cell", "integer"), ("trajectory", "integer"), ("controller", "text"),
                  ("t", "number"), ("x1", "number"), ("u", "number"))  # fmt: skip


def _checked(store: Path, name: str, columns, rows_needed: bool = False) -> pd.DataFrame:
    """``store/name`` read (a corrupted file is a StoreError) and checked to hold ``columns`` of
    their kinds: a table fomc did not write (or one edited by hand) is one line naming the file
    and what it lacks, not a KeyError from deep in the report."""
    frame = read_table(store, name)
    kinds = {"integer": pd.api.types.is_integer_dtype, "number": lambda c: (
        pd.api.types.is_numeric_dtype(c) or pd.api.types.is_bool_dtype(c)),
        "text": lambda c: pd.api.types.is_object_dtype(c) or pd.api.types.is_string_dtype(c)}
    missing = [column for column, _ in columns if column not in frame.columns]
    wrong = [f"{column} ({kind})" for column, kind in columns
             if column in frame.columns and not kinds[kind](frame[column])]  # fmt: skip
    remedy = ("remove it and rerun the study into this folder with --resume" if name == SAMPLES
              else "rerun the study into this folder with --resume: the table is rebuilt from "
              "its chunks")  # fmt: skip
    if missing:
        raise StoreError(store / name, f"not a table of a fomc study: no column "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}", remedy)
    if wrong:
        raise StoreError(store / name, f"columns of the wrong kind: {', '.join(wrong[:5])}",
                         remedy)  # fmt: skip
    if rows_needed and not len(frame):
        raise StoreError(store / name, "no rows: a study has at least one trajectory", remedy)
    return frame


def _span(low: float, high: float, spec: str) -> str:
    """"24.5 to 31.0", or "24.5" where both read the same."""
    low_text, high_text = format(low, spec), format(high, spec)
    return low_text if low_text == high_text else f"{low_text} to {high_text}"


def _remove_stale_figures(figures_dir: Path, drawn: list[Path], manifest: dict) -> None:
    """Remove the PNG files a previous build wrote (its own names only) that this build did not
    draw again: after drawing, so that a build that fails half-way keeps the previous figures.
    In a fomc store (its manifest has the marker) only the files its manifest lists as the
    report's are removed: a user's ``figures/paired_mine.png`` is not fomc's to delete."""
    from fomc.study.store import MARKER, REPORT_FILES, listed

    keep = {Path(path).resolve() for path in drawn}
    ours = None
    if manifest.get(MARKER) is not None:
        ours = {(figures_dir.parent / name).resolve() for name in listed(manifest, REPORT_FILES)}
    for pattern in FIGURE_PATTERNS:
        for path in figures_dir.glob(pattern):
            resolved = path.resolve()
            if path.is_file() and resolved not in keep and (ours is None or resolved in ours):
                path.unlink()


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text))[:80] or "_"


def _figure(blocks: list[_Block], draw, caption: str) -> Path | None:
    """Draw one figure into the report, or say why it could not be drawn."""
    try:
        path = draw()
    except figures.NotDrawn as reason:
        blocks.append(_Block("p", f"No figure here: {reason}. {caption}"))
        return None
    except (ValueError, OverflowError, FloatingPointError, np.linalg.LinAlgError) as error:
        # matplotlib refusing data this module did not foresee must not cost the whole report
        figures.plt.close("all")
        blocks.append(_Block("p", f"No figure here: matplotlib could not draw it ({error}). "
                                  f"{caption}"))  # fmt: skip
        return None
    blocks.append(_Block("figure", caption, path=path))
    return path


def _plain_number(value, digits: str = ".6g") -> str:
    try:
        return format(float(value), digits)
    except (TypeError, ValueError):
        return "?"


def _what_was_run(manifest: dict, seed: int, controllers: list[str], cells: list[int],
                  n_per_cell: int) -> str:  # fmt: skip
    entries = manifest.get("cells") if isinstance(manifest.get("cells"), list) else []
    cell0 = entries[0] if entries and isinstance(entries[0], dict) else {}
    memory = cell0.get("memory") if isinstance(cell0.get("memory"), dict) else {}
    memory_text = str(memory.get("kind", "?"))
    if memory.get("kind") == "compressed":
        memory_text += (f" (tolerance {_plain_number(memory.get('tolerance'), 'g')}: L = "
                        f"{memory.get('exact_steps')}, K = {memory.get('modes')}, achieved weight "
                        f"error {_plain_number(memory.get('max_relative_weight_error'), '.1e')})")
    versions = manifest.get("versions") if isinstance(manifest.get("versions"), dict) else {}
    return (
        f"Command: `{manifest.get('command') or 'fomc run'}`; study digest "
        f"{manifest.get('digest', '?')}, seed {seed}; {n_per_cell} scenarios per cell x "
        f"{len(cells)} cell(s) x {len(controllers)} controller(s) ({', '.join(controllers)}), "
        f"every controller on the same scenarios. Plant {cell0.get('system', '?')} "
        f"({cell0.get('scenario', '?')} scenario), alpha = {_plain_number(cell0.get('alpha'), 'g')}"
        f", T = {_plain_number(cell0.get('period'))} s, dt = {_plain_number(cell0.get('dt'))} s "
        f"({cell0.get('delay_steps', '?')} steps per T), horizon "
        f"{_plain_number(cell0.get('t_end'))} s ({cell0.get('steps', '?')} steps), controllers "
        f"on at {_plain_number(cell0.get('control_on'))} s. Engine memory: {memory_text}. Run "
        f"{manifest.get('started') or '?'} .. {manifest.get('finished') or '?'} "
        f"({_plain_number(manifest.get('seconds'), '.1f')} s, of which the kernels "
        f"{_plain_number(manifest.get('kernel_seconds'), '.1f')} s) on "
        f"{versions.get('machine') or '?'} with {manifest.get('threads') or '?'} threads "
        f"({manifest.get('arch') or '?'}); fomc {versions.get('fomc') or '?'}, Taichi "
        f"{versions.get('taichi') or '?'}, numpy {versions.get('numpy') or '?'}."
    )


def _law_text(law) -> str:
    """A resolved law (fomc.study.uncertainty.Distribution.resolved) in a few characters."""
    kind = law.get("distribution")
    number = _plain_number
    if "relative" in law:
        spread = "U" if kind == "uniform" else "N"
        r = number(law.get("relative"), "g")
        inner = f"-{r}, {r}" if spread == "U" else f"0, {r}"
        return f"{number(law.get('nominal'), 'g')} (1 + {spread}({inner}))"
    if kind == "uniform":
        return f"U({number(law.get('low'), 'g')}, {number(law.get('high'), 'g')})"
    if kind == "normal":
        return f"N({number(law.get('mean'), 'g')}, {number(law.get('std'), 'g')})"
    if kind == "truncated-normal":
        return (f"N({number(law.get('mean'), 'g')}, {number(law.get('std'), 'g')}) on "
                f"[{number(law.get('low'), 'g')}, {number(law.get('high'), 'g')}]")
    if kind == "lognormal":
        return f"lognormal(median {number(law.get('median'), 'g')}, sigma " \
            f"{number(law.get('sigma'), 'g')})"  # fmt: skip
    if kind == "choice":
        values = law.get("values") if isinstance(law.get("values"), list) else []
        return "one of {" + ", ".join(number(v, "g") for v in values[:8]) + \
            (", ..." if len(values) > 8 else "") + "}"  # fmt: skip
    return "?"


def _design_text(manifest: dict) -> str:
    """Which design drew the scenarios, what was sampled, and what the intervals assume."""
    resolved = manifest.get("resolved") if isinstance(manifest.get("resolved"), dict) else {}
    cells = resolved.get("cells") if isinstance(resolved.get("cells"), list) else []
    spec = cells[0].get("uncertainty") if cells and isinstance(cells[0], dict) else None
    spec = spec if isinstance(spec, dict) else {}
    design = spec.get("design", "monte-carlo")  # a store before designs: Monte Carlo
    quantities = spec.get("quantities") if isinstance(spec.get("quantities"), dict) else {}
    drawn = [f"{name} ~ {_law_text(law)}" for name, law in quantities.items()
             if isinstance(law, dict) and "distribution" in law]  # fmt: skip
    independent = ("The Wilson intervals of shares, the bootstrap intervals of medians and the "
                   "paired tests assume independent scenarios")  # fmt: skip
    if isinstance(design, dict):
        columns = design.get("columns") if isinstance(design.get("columns"), list) else []
        text = (f"Design: the rows of the design file {design.get('file', '?')} "
                f"({design.get('rows', '?')} scenarios; its columns "
                f"{', '.join(str(c) for c in columns[:12])}{', ...' if len(columns) > 12 else ''}"
                f" as given). {independent}: they hold if the file's rows are an independent "
                "sample.")  # fmt: skip
    elif design in ("sobol", "latin-hypercube"):
        name = "a scrambled Sobol' sequence" if design == "sobol" else \
            "a scrambled Latin hypercube"  # fmt: skip
        text = (f"Design: {name} (keyed by the seed and the cell), each quantity through its "
                f"law's inverse CDF: every scenario has the study's laws, but the scenarios are "
                f"not independent draws. {independent}, and are computed as if they were: a "
                "QMC design usually makes the actual error of an estimate smaller than they "
                "state (never much larger for a Latin hypercube), but they do not measure it; "
                "run the study with other seeds to see the spread.")  # fmt: skip
    else:
        text = ("Design: Monte Carlo, every scenario drawn independently from its own generator "
                f"keyed by (seed, cell, trajectory). {independent}, as these are.")
    if drawn:
        shown = "; ".join(drawn[:16]) + ("; ..." if len(drawn) > 16 else "")
        text += f" Sampled: {shown}."
    return text


def _definitions(tolerance_text: str, has_max: bool) -> str:
    text = (
        f"Converged: the tracking error ||x - x*|| to the reference UPO stays below the metric "
        f"tolerance ({tolerance_text}) from some time on until the horizon, and at least over the "
        "whole steady window: its maximum over the steady window is below the tolerance (an "
        "error that dips below just before the horizon has not converged). Convergence time: "
        "that time, in seconds after switch-on. Steady-state error: the RMS of ||x - x*|| over "
        "the steady window, an average that can be below the tolerance for a run that did not "
        "converge"
    )
    if has_max:
        text += "; the tables give its maximum over the window too, the quantity the rule uses"
    else:
        text += ("; this store has no maximum over the window (it predates that column: run the "
                 "study again to have it), so the tables give the RMS only")  # fmt: skip
    return text + (
        ". T-periodic: the same rule with ||x(t) - x(t - T)|| instead. Stopped: a run that left "
        "the state bounds (OUT_OF_BOUNDS), became non-finite (NON_FINITE) or hit a singular "
        "control gain (SINGULAR) before the horizon; its errors are n/a and it counts as not "
        "converged. Intervals: Wilson for shares, percentile bootstrap (2000 resamples) for "
        "medians; a scenario that never converged counts as +infinity, so a median is 'not "
        "reached' when fewer than half converge, and a run without an error (stopped, or no "
        f"reference orbit) counts as +infinity ('{ERROR_INFINITY}' where a quantile falls on "
        "one). In the tables 'never' and 'not reached' are +infinity, 'n/a' is not a number."
    )


def build(store: Path, k_worst: int = 5) -> list[Path]:
    """Write the report of the study in ``store``; return the files written by this call."""
    store = Path(store)
    manifest = json.loads((store / "manifest.json").read_text())
    manifest = manifest if isinstance(manifest, dict) else {}
    table = _checked(store, TABLE, TABLE_COLUMNS, rows_needed=True)
    samples = _checked(store, SAMPLES, SAMPLE_COLUMNS) if (store / SAMPLES).exists() else None
    try:
        seed = int(manifest.get("seed", 0))
    except (TypeError, ValueError):
        seed = 0
    study = str(manifest.get("study") or store.name)
    axes = aggregate.sweep_axes(table)
    controllers = [str(c) for c in dict.fromkeys(table["controller"])]
    cells = sorted(int(c) for c in pd.unique(table["cell"]))
    has_max = aggregate.has_max(table)
    tolerance = aggregate.tolerances(manifest, cells)
    summary = aggregate.summary(table, seed, tolerance)
    paired = aggregate.paired(table, seed)
    worst = aggregate.worst_cases(table, store, k_worst)
    n_per_cell = int(table.groupby(["cell", "controller"]).size().max()) if len(table) else 0
    context = figures.Context(study, n_per_cell, len(cells))
    entries = {e.get("index"): e for e in manifest.get("cells") or [] if isinstance(e, dict)}

    figures_dir = store / "figures"
    figures_dir.mkdir(exist_ok=True)
    written = []
    for name, frame in (("summary", summary), ("paired", paired),
                        ("worst_cases", aggregate.never_as_infinity(worst))):  # fmt: skip
        write_file(store / f"{name}.csv", lambda path, f=frame: f.to_csv(path, index=False))
        written.append(store / f"{name}.csv")

    blocks = [_Block("h1", f"Study {study}"), _Block("h2", "What was run")]
    blocks.append(_Block("p", _what_was_run(manifest, seed, controllers, cells, n_per_cell)))
    blocks.append(_Block("p", _design_text(manifest)))
    blocks.append(_Block("p", _definitions(_tolerance_text(tolerance), has_max)))
    blocks.append(_Block("h2", "Headline"))
    blocks.append(_Block("table", table=_headline(summary, axes, has_max)))
    for sentence in _cell_sentences(summary, table, axes, has_max):
        blocks.append(_Block("p", sentence))

    stopped = table[table["status"] != "OK"]
    blocks.append(_Block("h2", "Runs that stopped"))
    if len(stopped):
        blocks.append(_Block("p", (
            f"{len(stopped)} of {len(table)} runs stopped before the horizon: "
            f"{_stop_text(table, words=True)}. They are counted in every share above as not "
            "converged, their times as never, and they have no steady-state error (n/a; "
            "+infinity in the error quantiles), so the error figures show "
            + ("the other runs." if len(stopped) < len(table) else "no run."))))
        blocks.append(_Block("table", table=_stopped_table(summary, table, axes)))
    else:
        blocks.append(_Block("p", f"None: all {len(table)} runs reached the horizon."))
    if "reference_found" in table:
        unreferenced = int(((table["status"] == "OK") & ~table["reference_found"].astype(bool))
                           .sum())  # fmt: skip
        if unreferenced:
            blocks.append(_Block("p", (
                f"{unreferenced} of the runs that reached the horizon found no reference orbit of "
                "their own (metrics.reference = \"own\"): their tracking errors are n/a, they "
                "count as not converged, and as +infinity in the error quantiles.")))

    half = summary["success_half_width"]
    blocks.append(_Block("h2", "Is the study big enough?"))
    blocks.append(_Block("p", (
        f"The success intervals above are {_span(100 * half.min(), 100 * half.max(), '.1f')} "
        f"percentage points wide on each side. Any success probability to within +-2 points at "
        f"95 % needs {int(summary['needed_for_2pct_any_p'].iloc[0])} scenarios per cell "
        f"(Hoeffding); at the observed probabilities, "
        f"{_span(summary['needed_for_2pct'].min(), summary['needed_for_2pct'].max(), '.0f')} "
        f"(the Wilson interval's half-width at the observed share). This study has "
        f"{n_per_cell} per cell."
    )))  # fmt: skip

    blocks.append(_Block("h2", "Convergence time"))
    _figure(blocks, lambda: figures.ecdf(
        table, "convergence_time", "convergence time [s after switch-on]",
        figures_dir / "convergence_time_ecdf.png", axes, context, what="convergence time",
        reached="converged"),
        "Share of scenarios converged to the UPO by a given time after switch-on; the level a "
        "curve ends at is the share that ever converged.")  # fmt: skip

    blocks.append(_Block("h2", "Time to become T-periodic"))
    periodic_lines = [f"{c}: {_share(summary.loc[summary['controller'] == c, 'periodic'].mean())} "
                      "T-periodic (mean over cells)" for c in controllers]  # fmt: skip
    _figure(blocks, lambda: figures.ecdf(
        table, "periodicity_time", "time to become T-periodic [s after switch-on]",
        figures_dir / "periodicity_time_ecdf.png", axes, context,
        what="time to become T-periodic", reached="became T-periodic"),
        "Share of scenarios whose ||x(t) - x(t - T)|| stays below the tolerance from a given "
        "time after switch-on (the paper's claim: the controlled state becomes T-periodic); "
        "T-periodic is not the same as on the UPO. " + "; ".join(periodic_lines) + ".")  # fmt: skip

    blocks.append(_Block("h2", "Steady-state error"))
    lines = []
    for controller in controllers:
        part = summary[summary["controller"] == controller]
        line = (f"{controller}: RMS median "
                f"{_error(aggregate.median(part['steady_state_error_q50']))}, 90 % quantile "
                f"{_error(aggregate.median(part['steady_state_error_q90']))}")
        if has_max:
            line += (f"; maximum over the window median "
                     f"{_error(aggregate.median(part['steady_state_error_max_q50']))}")
        lines.append(line + " (medians over cells)")
    tolerance_words = _tolerance_text(tolerance)
    _figure(blocks, lambda: figures.ecdf(
        table, "steady_state_error", "steady-state error (RMS ||x - x*|| over the window)",
        figures_dir / "steady_state_error_ecdf.png", axes, context,
        what="steady-state error (RMS)", reached="finite", log=True, tolerance=tolerance,
        nothing=NO_POSITIVE_ERROR),
        f"Distribution of the steady-state error (RMS, log scale), the tolerance {tolerance_words} "
        "dotted: a run whose RMS is above it has not converged, one below it may not have either "
        "(the rule is on the maximum); " + "; ".join(lines) + ".")  # fmt: skip
    if has_max:
        _figure(blocks, lambda: figures.ecdf(
            table, "steady_state_error_max", "maximum of ||x - x*|| over the steady window",
            figures_dir / "steady_state_error_max_ecdf.png", axes, context,
            what="maximum error over the steady window", reached="finite", log=True,
            tolerance=tolerance, nothing=NO_POSITIVE_ERROR),
            "Distribution of the maximum distance to the UPO over the steady window (log scale), "
            f"the quantity 'converged' is decided on: where a curve crosses the dotted tolerance "
            f"({tolerance_words}) is the share that converged.")  # fmt: skip

    if len(controllers) >= 2:
        blocks.append(_Block("h2", "Paired comparison (same scenarios)"))
        metric = aggregate.ranking_error(table)
        words = "max error over the steady window" if has_max else "steady-state error (RMS)"
        single = sorted(set(tolerance.values()))
        for first, second in [(a, b) for i, a in enumerate(controllers)
                              for b in controllers[i + 1:]]:  # fmt: skip
            name = f"paired_{_safe_name(first)}_vs_{_safe_name(second)}.png"
            _figure(blocks, lambda first=first, second=second, name=name: figures.paired_scatter(
                table, first, second, figures_dir / name, context, metric=metric, what=words,
                tolerance=single[0] if len(single) == 1 else None),
                f"{first} against {second}, each point one scenario ({words}, log-log); below "
                "the diagonal the first is better." + ((
                    " The dotted lines are the tolerance: left of / below them a run converged."
                    if has_max else " The dotted lines are the tolerance: right of / above them "
                    "a run did not converge (below them it may not have either: the rule is on "
                    "the maximum, which this store lacks).") if len(single) == 1 else ""))
            sentence = _pair_sentence(paired, first, second)
            if sentence:
                blocks.append(_Block("p", sentence))
        blocks.append(_Block("p", (
            "Ties: both never converged, or both stopped. The Wilcoxon signed-rank test uses the "
            "scenarios where both values are finite, in cells with at least 10 of them. In the "
            "table, a median difference of +inf means that in most scenarios only the second "
            "controller got a value (the first never converged, or stopped); -inf the other way "
            "round.")))
        shown = figures.cells_to_draw(cells)
        if len(shown) < len(cells):
            blocks.append(_Block("p", f"The table shows {len(shown)} of the {len(cells)} cells, "
                                      f"spread over the sweep (cells {', '.join(map(str, shown))});"
                                      " paired.csv has them all."))  # fmt: skip
        blocks.append(_Block("table", table=_paired_table(
            paired[paired["cell"].isin(shown)], axes, summary)))

    for axis, together in _robustness_axes(axes, manifest, table):
        curves = aggregate.robustness(table, axis, seed)
        blocks.append(_Block("h2", f"Robustness against {figures.axis_label(axis)}" + "".join(
            f" with {figures.axis_label(other)}" for other in together)))  # fmt: skip
        if together:
            pairs = table.drop_duplicates("cell")[[axis, *together]].drop_duplicates()
            blocks.append(_Block("p", f"{figures.axis_words(axis)} and "
                                      f"{', '.join(figures.axis_words(o) for o in together)} vary "
                                      "together (a zipped sweep axis): " + "; ".join(
                                          ", ".join(f"{c} = {_value(v)}" for c, v in row.items())
                                          for row in pairs.to_dict("records")) + "."))  # fmt: skip
        words = []
        for controller in controllers:
            part = curves[curves["controller"] == controller]
            if not len(part):
                continue
            error = "error_max_median" if has_max else "error_median"
            words.append(f"{controller}: success {_share(part['success'].iloc[0])} at "
                         f"{_value(part[axis].iloc[0])} -> {_share(part['success'].iloc[-1])} "
                         f"at {_value(part[axis].iloc[-1])}, median "
                         f"{'max error over the window' if has_max else 'error (RMS)'} "
                         f"{_error(part[error].iloc[0])} -> {_error(part[error].iloc[-1])}")
        single = sorted(set(tolerance.values()))
        _figure(blocks, lambda curves=curves, axis=axis, single=single: figures.robustness(
            curves, axis, figures_dir / f"robustness_{_safe_name(axis)}.png", context,
            tolerance=single[0] if len(single) == 1 else None),
            "; ".join(words) + " (other axes pooled; bands: 95 % intervals"
            + ("; the right panel: maximum over the window solid, RMS dashed" if has_max else "")
            + ").")  # fmt: skip

    if samples is not None and len(samples):
        blocks.append(_Block("h2", "Example time series"))
        sample_cells = sorted(int(c) for c in pd.unique(samples["cell"]))
        shown = figures.cells_to_draw(sample_cells, MAX_SERIES_CELLS)
        if len(shown) < len(sample_cells):
            blocks.append(_Block("p", f"{len(shown)} of the {len(sample_cells)} cells, spread "
                                      f"over the sweep: cells {', '.join(map(str, shown))}."))
        for cell in shown:
            label = _cell_label(table[table["cell"] == cell].iloc[0], axes) if (
                table["cell"] == cell).any() else f"cell {cell}"  # fmt: skip
            control_on = entries.get(cell, {}).get("control_on")
            try:
                control_on = float(control_on)
            except (TypeError, ValueError):
                control_on = None
            row_text = []
            for index in sorted(samples[samples["cell"] == cell]["trajectory"].unique())[:3]:
                rows = table[(table["cell"] == cell) & (table["trajectory"] == index)]
                row_text.append(f"trajectory {index}: " + ", ".join(
                    f"{r.controller} " + ("converged" if r.converged else (
                        "did not converge" if r.status == "OK" else f"stopped ({r.status})"))
                    for r in rows.itertuples()))  # fmt: skip
            _figure(blocks, lambda cell=cell, label=label, control_on=control_on:
                    figures.time_series(samples, cell, figures_dir / f"samples_cell{cell}.png",
                                        context, title=label, control_on=control_on),
                    f"x1(t) in {label} (cell {cell}), the UPO dashed, the controllers switched on "
                    f"at the dash-dotted line; " + "; ".join(row_text) + ".")  # fmt: skip

    error_words = "maximum error over the steady window" if has_max else \
        "steady-state error (RMS)"  # fmt: skip
    blocks.append(_Block("h2", f"Worst cases ({k_worst} per controller)"))
    blocks.append(_Block("p", (
        f"Stopped runs first, then runs that never converged, then the largest {error_words}. "
        "A run converged when its maximum error over the steady window is below the tolerance, so "
        "a run with an RMS error below the tolerance can be here as not converged"
        + (": its maximum is in the next column." if has_max else ".")
        + " Each command replays one run with its full time series and figures, from any "
        "directory.")))  # fmt: skip
    if len(worst):
        blocks.append(_Block("table", table=_worst_table(worst, table, tolerance)))
        blocks.append(_Block("code", "\n".join(worst["replay"])))
    else:
        blocks.append(_Block("p", "None listed (0 per controller asked for)."))

    # atomically: a full disk or a kill mid-write leaves the previous report, not half of one
    write_text(store / "report.md", _markdown(blocks, store))
    write_text(store / "report.html", _html(blocks, study))
    written += [store / "report.md", store / "report.html"]
    written += [block.path for block in blocks if block.kind == "figure"]
    _remove_stale_figures(figures_dir, written, manifest)
    return written


def _robustness_axes(axes: list[str], manifest: dict, table: pd.DataFrame):
    """(axis, the axes zipped with it) for each robustness section: one per sweep axis, a zipped
    group (the manifest's ``sweep``) drawn once against its first setting, where that setting's
    values tell the group's positions apart (else each of its settings on its own)."""
    groups = manifest.get("sweep") if isinstance(manifest.get("sweep"), list) else []
    zipped = {}
    for group in groups:
        paths = [p for p in group if isinstance(p, str) and p in axes] if isinstance(
            group, list) else []  # fmt: skip
        if len(paths) < 2:
            continue
        positions = table.drop_duplicates("cell")[paths].drop_duplicates()
        if positions[paths[0]].nunique() == len(positions):
            zipped[paths[0]] = paths[1:]
    companions = {p for rest in zipped.values() for p in rest}
    return [(axis, zipped.get(axis, [])) for axis in axes if axis not in companions]


def _markdown_table(frame: pd.DataFrame) -> str:
    def cell(value) -> str:
        return str(value).replace("|", "\\|").replace("\n", " ")

    header = "| " + " | ".join(cell(c) for c in frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body])


def _markdown(blocks: list[_Block], store: Path) -> str:
    out = []
    for block in blocks:
        if block.kind == "h1":
            out.append(f"# {block.text}")
        elif block.kind == "h2":
            out.append(f"## {block.text}")
        elif block.kind == "p":
            out.append(block.text)
        elif block.kind == "table":
            out.append(_markdown_table(block.table))
        elif block.kind == "figure":
            out.append(f"![{block.path.stem}]({block.path.relative_to(store).as_posix()})\n\n"
                       f"{block.text}")  # fmt: skip
        elif block.kind == "code":
            out.append(f"```\n{block.text}\n```")
    return "\n\n".join(out) + "\n"


# tables sit in a container that scrolls sideways: the page itself never gets wider than the
# window, whatever the number of columns (sampled parameters, sweep axes)
_STYLE = """body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em
auto;padding:0 1em;color:#222;line-height:1.45}.table{overflow-x:auto;max-width:100%;margin:1em 0}
table{border-collapse:collapse;font-size:0.78em}td,th{border:1px solid #ccc;padding:3px 5px;
text-align:left;vertical-align:top}th{background:#f2f2f2;font-weight:600}td{min-width:4em}
img{max-width:100%;height:auto}figure{margin:1.5em 0}figcaption{font-size:0.92em;color:#333}
pre{background:#f6f6f6;padding:0.8em;overflow-x:auto;font-size:0.8em}code{background:#f2f2f2;
overflow-wrap:anywhere}p{overflow-wrap:break-word}"""


def _inline(text: str) -> str:
    escaped = html.escape(text)
    parts = escaped.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _html(blocks: list[_Block], title: str) -> str:
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><meta name='viewport' "
           f"content='width=device-width, initial-scale=1'><title>{html.escape(title)}</title>"
           f"<style>{_STYLE}</style></head><body>"]  # fmt: skip
    for block in blocks:
        if block.kind in ("h1", "h2"):
            out.append(f"<{block.kind}>{html.escape(block.text)}</{block.kind}>")
        elif block.kind == "p":
            out.append(f"<p>{_inline(block.text)}</p>")
        elif block.kind == "table":
            table = block.table.to_html(index=False, escape=True, border=0)
            # long column names (disturbance1_amplitude) may break after _ and . in the header
            table = re.sub(r"<th>([^<]*)</th>", lambda m: "<th>" + re.sub(
                r"([_.])", r"\1<wbr>", m.group(1)) + "</th>", table)  # fmt: skip
            table = table.replace(" %", "&nbsp;%")  # "25.0 %" on one line
            out.append(f"<div class='table' style='overflow-x:auto'>{table}</div>")
        elif block.kind == "figure":
            data = base64.b64encode(block.path.read_bytes()).decode()
            out.append(f"<figure><img alt='{html.escape(block.path.stem)}' "
                       f"src='data:image/png;base64,{data}'><figcaption>{_inline(block.text)}"
                       "</figcaption></figure>")  # fmt: skip
        elif block.kind == "code":
            out.append(f"<pre>{html.escape(block.text)}</pre>")
    out.append("</body></html>")
    return "\n".join(out)
