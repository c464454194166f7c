"""A study's results store -> ``report.md``, a self-contained ``report.html``, ``summary.csv``,
``paired.csv``, ``worst_cases.csv`` and ``figures/*.png`` in the same folder.

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice: Markdown
with relative figure links, and HTML with every figure embedded (base64), no external fetches.
Every sentence under a figure is computed from the data it describes.
"""

import base64
import html
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.report import aggregate, figures


@dataclass
class _Block:
    kind: str  # "h1", "h2", "p", "table", "figure", "code"
    text: str = ""
    table: pd.DataFrame | None = None
    path: Path | None = None


def _seconds(value: float) -> str:
    text = _number(value)
    return text if text in ("n/a", "not reached") else f"{text} s"


def _number(value: float) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "not reached"
    return f"{value:.3g}"


def _share(p: float, low: float | None = None, high: float | None = None) -> str:
    if p is None or math.isnan(p):
        return "n/a"
    text = f"{100 * p:.1f} %"
    if low is not None:
        text += f" [{100 * low:.1f}, {100 * high:.1f}]"
    return text


def _value(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float, np.number)) else str(value)


def _cell_label(row, axes) -> str:
    return ", ".join(f"{axis} = {_value(row[axis])}" for axis in axes) or "all scenarios"


def _headline(summary: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    rows = []
    for _, row in summary.iterrows():
        stopped = 1.0 - row["status_OK"]
        rows.append({
            **({"cell": _cell_label(row, axes)} if axes else {}),
            "controller": row["controller"],
            "n": int(row["trajectories"]),
            "converged [95 % CI]": _share(row["success"], row["success_low"], row["success_high"]),
            "median convergence time [95 % CI]": f"{_seconds(row['convergence_time_q50'])} "
            f"[{_seconds(row['convergence_time_median_low'])}, "
            f"{_seconds(row['convergence_time_median_high'])}]",
            "median steady-state error [95 % CI]": f"{_number(row['steady_state_error_q50'])} "
            f"[{_number(row['steady_state_error_median_low'])}, "
            f"{_number(row['steady_state_error_median_high'])}]",
            "T-periodic": _share(row["periodic"]),
            "median control RMS": _number(row["control_rms_median"]),
            "stopped": _share(stopped),
        })  # fmt: skip
    return pd.DataFrame(rows)


def _cell_sentences(summary: pd.DataFrame, axes: list[str]) -> list[str]:
    sentences = []
    for _, group in summary.groupby("cell", sort=True):
        first = group.iloc[0]
        parts = []
        for _, row in group.iterrows():
            low, high = 100 * row["success_low"], 100 * row["success_high"]
            text = (
                f"{row['controller']} converged to the UPO in {_share(row['success'])} of "
                f"{int(row['trajectories'])} scenarios (95 % CI {low:.1f}-{high:.1f} %)"
            )
            if math.isfinite(row["convergence_time_q50"]):
                text += f", median {_seconds(row['convergence_time_q50'])} after switch-on"
            text += f"; its median steady-state error is {_number(row['steady_state_error_q50'])}"
            if row["periodic"] > row["success"] + 0.2:
                text += (f", although {_share(row['periodic'])} became T-periodic (median "
                         f"{_seconds(row['periodicity_time_median'])}): periodic, but not within "
                         "the tolerance of the UPO")  # fmt: skip
            stopped = 1.0 - row["status_OK"]
            if stopped > 0:
                text += f"; {_share(stopped)} of its runs stopped (diverged or left the model)"
            parts.append(text)
        label = _cell_label(first, axes)
        sentences.append(f"{label}: " + "; ".join(parts) + ".")
    return sentences


def _paired_sentences(paired: pd.DataFrame) -> list[str]:
    out = []
    for (first, second, metric), group in paired.groupby(["first", "second", "metric"], sort=False):
        name = aggregate.METRICS[metric].split(" [")[0].split(" (")[0]
        first_better = np.average(group["first_better"], weights=group["scenarios"])
        second_better = np.average(group["second_better"], weights=group["scenarios"])
        ties = np.average(group["ties"], weights=group["scenarios"])
        significant = (group["wilcoxon_p"] < 0.05).sum()
        tested = group["wilcoxon_p"].notna().sum()
        out.append(
            f"{name}: {first} is better than {second} on {_share(first_better)} of the paired "
            f"scenarios, worse on {_share(second_better)}, tied on {_share(ties)} (both never "
            f"converging counts as a tie); the Wilcoxon signed-rank test on the scenarios where "
            f"both are finite rejects equal medians at 5 % in {significant} of {tested} "
            "cell(s) where it could be run."
        )
    return out


def build(store: Path, k_worst: int = 5) -> list[Path]:
    """Write the report of the study in ``store``; return the files written."""
    store = Path(store)
    manifest = json.loads((store / "manifest.json").read_text())
    table = pd.read_parquet(store / "trajectories.parquet")
    samples = pd.read_parquet(store / "samples.parquet") if (store / "samples.parquet").exists() \
        else None  # fmt: skip
    seed = int(manifest.get("seed", 0))
    axes = aggregate.sweep_axes(table)
    controllers = list(dict.fromkeys(table["controller"]))
    summary = aggregate.summary(table, seed)
    paired = aggregate.paired(table, seed)
    worst = aggregate.worst_cases(table, store, k_worst)
    figures_dir = store / "figures"
    figures_dir.mkdir(exist_ok=True)
    written = []
    for name, frame in (("summary", summary), ("paired", paired), ("worst_cases", worst)):
        frame.to_csv(store / f"{name}.csv", index=False)
        written.append(store / f"{name}.csv")

    cell0 = manifest["cells"][0]
    blocks = [_Block("h1", f"Study {manifest['study']}")]
    blocks.append(_Block("h2", "What was run"))
    memory = cell0.get("memory", {})
    memory_text = memory.get("kind", "?")
    if memory.get("kind") == "compressed":
        memory_text += (f" (tolerance {memory['tolerance']:g}: L = {memory['exact_steps']}, "
                        f"K = {memory['modes']}, achieved weight error "
                        f"{memory['max_relative_weight_error']:.1e})")  # fmt: skip
    versions = manifest.get("versions", {})
    blocks.append(_Block("p", (
        f"Command: `{manifest.get('command') or 'fomc run'}`; study digest {manifest['digest']}, "
        f"seed {seed}; {manifest['trajectories_per_cell']} scenarios per cell x "
        f"{len(manifest['cells'])} cell(s) x {len(controllers)} controllers "
        f"({', '.join(controllers)}), every controller on the same scenarios. Plant "
        f"{cell0['system']} ({cell0['scenario']} scenario), alpha = {cell0['alpha']:g}, "
        f"T = {cell0['period']:.6g} s, dt = {cell0['dt']:.6g} s ({cell0['delay_steps']} steps "
        f"per T), horizon {cell0['t_end']:.6g} s ({cell0['steps']} steps), controllers on at "
        f"{cell0['control_on']:.6g} s. Engine memory: {memory_text}. Run "
        f"{manifest.get('started')} .. {manifest.get('finished')} "
        f"({manifest.get('seconds', float('nan')):.1f} s, of which the kernels "
        f"{manifest.get('kernel_seconds', float('nan')):.1f} s) on {versions.get('machine')} "
        f"with {manifest.get('threads')} threads ({manifest.get('arch')}); fomc "
        f"{versions.get('fomc')}, Taichi {versions.get('taichi')}, numpy {versions.get('numpy')}."
    )))  # fmt: skip
    blocks.append(_Block("p", (
        "Converged: the tracking error ||x - x*|| to the reference UPO stays below the metric "
        "tolerance from some time on until the horizon, and at least over the whole steady "
        "window (an error that dips below just before the horizon has not converged); "
        "convergence time: that time, in seconds "
        "after switch-on; steady-state error: RMS of ||x - x*|| over the steady window; "
        "T-periodic: the same with ||x(t) - x(t - T)|| instead. Intervals: Wilson for shares, "
        "percentile bootstrap (2000 resamples) for medians; a scenario that never converged "
        "counts as +infinity, so a median is 'not reached' when fewer than half converge."
    )))  # fmt: skip
    blocks.append(_Block("h2", "Headline"))
    blocks.append(_Block("table", table=_headline(summary, axes)))
    for sentence in _cell_sentences(summary, axes):
        blocks.append(_Block("p", sentence))

    half = summary["success_half_width"]
    blocks.append(_Block("h2", "Is the study big enough?"))
    blocks.append(_Block("p", (
        f"The success intervals above are {100 * half.min():.1f} to {100 * half.max():.1f} "
        f"percentage points wide on each side. Any success probability to within +-2 points at "
        f"95 % needs {int(summary['needed_for_2pct_any_p'].iloc[0])} scenarios per cell "
        f"(Hoeffding); at the observed probabilities, "
        f"{int(summary['needed_for_2pct'].min())} to {int(summary['needed_for_2pct'].max())} "
        f"(the Wilson interval's half-width at the observed share). This study has "
        f"{manifest['trajectories_per_cell']} per cell."
    )))  # fmt: skip

    blocks.append(_Block("h2", "Convergence time"))
    path = figures.ecdf(table, "convergence_time", "convergence time [s after switch-on]",
                        figures_dir / "convergence_time_ecdf.png", axes)  # fmt: skip
    blocks.append(_Block("figure", "Share of scenarios converged to the UPO by a given time "
                         "after switch-on; where a curve ends is the share that ever converged.",
                         path=path))  # fmt: skip
    blocks.append(_Block("h2", "Steady-state error"))
    path = figures.ecdf(table, "steady_state_error", "steady-state error (RMS ||x - x*||)",
                        figures_dir / "steady_state_error_ecdf.png", axes, log=True)  # fmt: skip
    lines = []
    for controller in controllers:
        part = summary[summary["controller"] == controller]
        lines.append(f"{controller}: median {_number(part['steady_state_error_q50'].median())}, "
                     f"90 % quantile {_number(part['steady_state_error_q90'].median())} "
                     "(medians over cells)")  # fmt: skip
    blocks.append(_Block("figure", "Distribution of the steady-state error (log scale); " +
                         "; ".join(lines) + ".", path=path))  # fmt: skip

    if len(controllers) >= 2:
        blocks.append(_Block("h2", "Paired comparison (same scenarios)"))
        path = figures.paired_scatter(table, controllers[0], controllers[1],
                                      figures_dir / "paired_steady_state_error.png")  # fmt: skip
        blocks.append(_Block("figure", " ".join(_paired_sentences(paired)), path=path))
        shown = paired[["cell", *axes, "first", "second", "metric", "first_better",
                        "second_better", "ties", "median_difference", "median_difference_low",
                        "median_difference_high", "wilcoxon_p"]].copy()  # fmt: skip
        blocks.append(_Block("table", table=shown.map(_format_difference)))

    for axis in axes:
        curves = aggregate.robustness(table, axis, seed)
        blocks.append(_Block("h2", f"Robustness against {axis}"))
        path = figures.robustness(curves, axis, figures_dir / f"robustness_{axis}.png")
        words = []
        for controller in controllers:
            part = curves[curves["controller"] == controller]
            words.append(f"{controller}: success {_share(part['success'].iloc[0])} at "
                         f"{_value(part[axis].iloc[0])} -> {_share(part['success'].iloc[-1])} "
                         f"at {_value(part[axis].iloc[-1])}, median error "
                         f"{_number(part['error_median'].iloc[0])} -> "
                         f"{_number(part['error_median'].iloc[-1])}")  # fmt: skip
        blocks.append(_Block("figure", "; ".join(words) + " (other axes pooled; bands: 95 % "
                             "intervals).", path=path))  # fmt: skip

    if samples is not None and len(samples):
        blocks.append(_Block("h2", "Example time series"))
        for cell in sorted(samples["cell"].unique())[:2]:
            path = figures.time_series(samples, int(cell), figures_dir / f"samples_cell{cell}.png")
            label = _cell_label(table[table["cell"] == cell].iloc[0], axes)
            row_text = []
            for index in sorted(samples[samples["cell"] == cell]["trajectory"].unique())[:3]:
                rows = table[(table["cell"] == cell) & (table["trajectory"] == index)]
                row_text.append(f"trajectory {index}: " + ", ".join(
                    f"{r.controller} {'converged' if r.converged else 'did not converge'}"
                    for r in rows.itertuples()))  # fmt: skip
            blocks.append(_Block("figure", f"x1(t) in {label}, the UPO dashed; "
                                 + "; ".join(row_text) + ".", path=path))  # fmt: skip

    blocks.append(_Block("h2", f"Worst cases ({k_worst} per controller)"))
    blocks.append(_Block("p", "Stopped runs first, then runs that never converged, then the "
                         "largest steady-state error. Each line's command replays it with the "
                         "full time series and figures."))  # fmt: skip
    sampled = [c for c in table.columns if c.startswith(("theta", "x0_", "disturbance1_"))]
    columns = ["controller", "cell", "trajectory", "status", "steady_state_error",
               "convergence_time", *sampled]  # fmt: skip
    blocks.append(_Block("table", table=worst[columns].map(_format_cell)))
    blocks.append(_Block("code", "\n".join(worst["replay"])))

    (store / "report.md").write_text(_markdown(blocks, store))
    (store / "report.html").write_text(_html(blocks, manifest["study"]))
    written += [store / "report.md", store / "report.html"]
    written += sorted(figures_dir.glob("*.png"))
    return written


def _format_difference(value):
    if isinstance(value, (float, np.floating)) and math.isinf(value):
        return "+inf" if value > 0 else "-inf"
    return _format_cell(value)


def _format_cell(value):
    if isinstance(value, (float, np.floating)):
        return _number(float(value))
    return value


def _markdown_table(frame: pd.DataFrame) -> str:
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    body = ["| " + " | ".join(str(v) for v in row) + " |" for row in frame.itertuples(index=False)]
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
            out.append(f"![{block.path.stem}]({block.path.relative_to(store)})\n\n{block.text}")
        elif block.kind == "code":
            out.append(f"```\n{block.text}\n```")
    return "\n\n".join(out) + "\n"


_STYLE = """body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;max-width:1100px;margin:2em
auto;padding:0 1em;color:#222;line-height:1.45}table{border-collapse:collapse;font-size:0.85em;
margin:1em 0}td,th{border:1px solid #ccc;padding:3px 6px;text-align:left}th{background:#f2f2f2}
img{max-width:100%}figure{margin:1.5em 0}figcaption{font-size:0.92em;color:#333}pre{background:
#f6f6f6;padding:0.8em;overflow-x:auto;font-size:0.85em}code{background:#f2f2f2}"""


def _inline(text: str) -> str:
    escaped = html.escape(text)
    parts = escaped.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _html(blocks: list[_Block], title: str) -> str:
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>"
           f"{html.escape(title)}</title><style>{_STYLE}</style></head><body>"]  # fmt: skip
    for block in blocks:
        if block.kind in ("h1", "h2"):
            out.append(f"<{block.kind}>{html.escape(block.text)}</{block.kind}>")
        elif block.kind == "p":
            out.append(f"<p>{_inline(block.text)}</p>")
        elif block.kind == "table":
            out.append(block.table.to_html(index=False, escape=True, border=0))
        elif block.kind == "figure":
            data = base64.b64encode(block.path.read_bytes()).decode()
            out.append(f"<figure><img alt='{html.escape(block.path.stem)}' "
                       f"src='data:image/png;base64,{data}'><figcaption>{_inline(block.text)}"
                       "</figcaption></figure>")  # fmt: skip
        elif block.kind == "code":
            out.append(f"<pre>{html.escape(block.text)}</pre>")
    out.append("</body></html>")
    return "\n".join(out)
