"""A sensitivity analysis (:class:`fomc.study.sensitivity.Sensitivity`) -> its folder:
``sensitivity.csv`` (the tidy Sobol' table), ``morris.csv``, ``outcomes.csv`` (per controller and
metric: stopped and censored runs, whether it varies), ``evaluations.parquet`` (every evaluated
row, design included), ``sensitivity_<metric>.png`` and ``report.md`` / ``report.html``, whose
sentences are computed from the numbers (:func:`blocks`: the section "Global sensitivity").

The folder is claimed like the other commands' (:mod:`fomc.io.output_folder`: missing, empty, or
an earlier output of ``fomc sensitivity``; a rerun replaces its own files and nothing else).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from fomc.io.files import write_file, write_text
from fomc.io.output_folder import OutputFolder
from fomc.plots import sensitivity as figures
from fomc.plots.report import NotDrawn
from fomc.report.render import _Block, _html, _markdown
from fomc.study.sensitivity import USEFUL_HALF_WIDTH, Sensitivity
from fomc.study.sensitivity_settings import METRICS

COMMAND = "sensitivity"
#: A total index whose upper bound is below this is "negligible" in the sentences.
NEGLIGIBLE = 0.05
CSV = "sensitivity.csv"


def planned(result: Sensitivity) -> list[str]:
    metrics = list(dict.fromkeys(result.sobol["metric"]))
    return [CSV, "morris.csv", "outcomes.csv", "evaluations.parquet", "report.md", "report.html",
            *(figure_name(m) for m in metrics)]  # fmt: skip


def figure_name(metric: str) -> str:
    return f"sensitivity_{metric}.png"


def write(result: Sensitivity, folder: OutputFolder, command: str = "") -> list[Path]:
    """Every file of the analysis into ``folder`` (claimed by :func:`fomc.io.output_folder.
    claim`); the files written."""
    out = folder.path
    folder.begin(planned(result))
    written = []
    for name, frame in ((CSV, result.sobol), ("morris.csv", result.morris),
                        ("outcomes.csv", result.outcomes)):  # fmt: skip
        write_file(out / name, lambda path, f=frame: f.to_csv(path, index=False))
        written.append(out / name)
    if result.rows is not None:
        write_file(out / "evaluations.parquet",
                   lambda path: result.rows.to_parquet(path, index=False))  # fmt: skip
        written.append(out / "evaluations.parquet")
    section = blocks(result, out, command)
    title = f"Global sensitivity: {result.name}"
    write_text(out / "report.md", _markdown([_Block("h1", title), *section], out))
    write_text(out / "report.html", _html([_Block("h1", title), *section], title))
    written += [out / "report.md", out / "report.html"]
    written += [b.path for b in section if b.kind == "figure"]
    return folder.finish(written)


# -- words ------------------------------------------------------------------------------------

def _i(value: float) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.2f}"


def interval(row, name: str) -> str:
    """``0.62 [0.55, 0.69]``; ``n/a`` without an index."""
    if not math.isfinite(row[name]):
        return "n/a"
    return f"{_i(row[name])} [{_i(row[f'{name}_low'])}, {_i(row[f'{name}_high'])}]"


def _share(part: int, whole: int) -> str:
    return f"{part} of {whole}"


def widest(result: Sensitivity) -> tuple[float, str]:
    """The largest half-width of an interval of the table, and where it is."""
    table = result.sobol.dropna(subset=["ST"])
    best, where = 0.0, ""
    for row in table.itertuples():
        for name in ("S1", "ST"):
            half = 0.5 * (getattr(row, f"{name}_high") - getattr(row, f"{name}_low"))
            if half > best:
                best = half
                where = f"{name} of {row.quantity} for {row.controller}'s {row.metric}"
    return best, where


def metric_sentences(result: Sensitivity, controller: str, metric: str) -> list[str]:
    """The sentences of one controller's metric: what decides it, the sum checks, the runs that
    entered at a censored value."""
    rows = result.sobol[(result.sobol["controller"] == controller) &
                        (result.sobol["metric"] == metric)]  # fmt: skip
    outcome = result.outcomes[(result.outcomes["controller"] == controller) &
                              (result.outcomes["metric"] == metric)].iloc[0]  # fmt: skip
    runs, stopped, censored = int(outcome["runs"]), int(outcome["stopped"]), \
        int(outcome["censored"])  # fmt: skip
    out = []
    if not bool(outcome["varies"]):
        out.append(f"{controller}'s {metric} has no index: {outcome['reason']} (over the "
                   f"{runs} Sobol' runs), so no quantity moves it within these laws.")
    else:
        ranked = rows.sort_values("ST", ascending=False)
        top = ranked.iloc[0]
        text = (f"{controller}'s {metric} is decided most by {top['quantity']}: total index "
                f"{interval(top, 'ST')}, first order {interval(top, 'S1')}")  # fmt: skip
        if len(ranked) > 1:
            second = ranked.iloc[1]
            if second["ST_high"] >= top["ST_low"]:
                text += (f"; {second['quantity']} (total {interval(second, 'ST')}) cannot be told "
                         "apart from it at this n")  # fmt: skip
            else:
                text += f"; then {second['quantity']} (total {interval(second, 'ST')})"
        out.append(text + ".")
        small = [r["quantity"] for _, r in ranked.iterrows() if r["ST_high"] < NEGLIGIBLE]
        if small:
            out.append(f"Total index below {NEGLIGIBLE:g} with its whole interval (negligible): "
                       f"{', '.join(small)}.")  # fmt: skip
        s1_sum, st_sum = float(rows["S1"].sum()), float(rows["ST"].sum())
        inverted = [r["quantity"] for _, r in rows.iterrows() if r["ST_high"] < r["S1_low"]]
        check = (f"Sum checks: the first-order indices add up to {s1_sum:.2f} (the rest, "
                 f"{1 - s1_sum:.2f}, is variance that only interactions explain; a sum above 1 is "
                 f"estimator error) and the total indices to {st_sum:.2f} (>= the first-order "
                 "sum when quantities interact); ")  # fmt: skip
        if inverted:
            check += (f"ST < S1 beyond both intervals for {', '.join(inverted)}: estimator error, "
                      "a larger n is needed.")  # fmt: skip
        else:
            check += "ST >= S1 for every quantity within the intervals."
        out.append(check)
        if st_sum > 2 and s1_sum < 0.5:
            out.append(f"Interactions dominate: no quantity decides {metric} alone (first-order "
                       f"sum {s1_sum:.2f}) while the total indices add up to {st_sum:.2f}: each "
                       "quantity acts through the others, as in a function sensitive to all of "
                       "them at once (which end state a chaotic transient settles on).")
    if metric in ("convergence_time", "periodicity_time") and censored:
        out.append(f"{_share(censored, runs)} runs never reached it and enter at the horizon "
                   f"(t_end - the earliest t_on){f', {stopped} of them stopped' if stopped else ''}"
                   ".")
    elif metric == "converged" and stopped:
        out.append(f"{_share(stopped, runs)} runs stopped and enter as not converged.")
    elif stopped or censored:
        out.append(f"{_share(censored, runs)} runs have no value of their own ({stopped} "
                   "stopped) and enter at the worst value a finished run can have (see the "
                   "definitions).")  # fmt: skip
    return out


def _wide(rows: pd.DataFrame, controllers: list[str], quantities: list[str],
          columns) -> pd.DataFrame:  # fmt: skip
    table = {"quantity": quantities}
    for controller in controllers:
        mine = rows[rows["controller"] == controller].set_index("quantity")
        for label, render in columns:
            table[f"{controller} {label}"] = [render(mine.loc[q]) if q in mine.index else "n/a"
                                              for q in quantities]  # fmt: skip
    return pd.DataFrame(table)


def blocks(result: Sensitivity, out: Path, command: str = "") -> list[_Block]:
    """The section "Global sensitivity" of a report, figures drawn into ``out``."""
    settings = result.settings
    controllers = list(dict.fromkeys(result.sobol["controller"]))
    metrics = list(dict.fromkeys(result.sobol["metric"]))
    quantities = [name for name, _ in result.quantities]
    d = len(quantities)
    section = [_Block("h2", "What was run")]
    info = result.description
    where = (f"study `{info['study']}` ({info['system']}, alpha = {info['alpha']:g}, t_end = "
             f"{info['t_end']:.6g} s, nominal switch-on {info['control_on']:.6g} s, tolerance "
             f"{info['tolerance']:g}; digest {info['digest']})" if info.get("study") else
             f"the test problem `{result.name}`")  # fmt: skip
    section.append(_Block("p", (
        f"Global sensitivity of {where} over {d} uncertain quantities, each with its own law "
        f"(below), for {', '.join(controllers)}. Sobol' indices from SALib's Saltelli design on "
        f"a scrambled Sobol' sequence, base sample n = {settings.n}: n (d + 2) = "
        f"{settings.n * (d + 2)} runs per controller, every design column mapped through its "
        "quantity's inverse CDF; first-order indices S1 by the Saltelli (2010) estimator, total "
        f"indices ST by Jansen's, each with a {100 * settings.confidence:g} % bootstrap interval "
        f"({settings.resamples} resamples)"
        + (f"; Morris screening with r = {settings.morris} trajectories on {settings.levels} "
           f"levels (r (d + 1) = {settings.morris * (d + 1)} runs)" if settings.morris else "")
        + f". Seed {result.seed}.")))  # fmt: skip
    section.append(_Block("table", table=pd.DataFrame(
        {"quantity": quantities, "law": [law for _, law in result.quantities]})))
    if info.get("nominal"):
        section.append(_Block("p", "Drawn by the study but held at their nominal values here: "
                              + "; ".join(info["nominal"]) + "."))
    section.append(_Block("p", (
        f"Cost: {result.evaluations} {result.unit} in {result.seconds:.1f} s, "
        f"{result.rate:.3g} {result.unit} per second (wall time of the batched evaluation, "
        "kernel compiles and orbit searches included).")))  # fmt: skip
    if command:
        section.append(_Block("code", command))
    section.append(_Block("p", (
        "Reading the indices: S1 of a quantity is the share of the metric's variance that it "
        "explains alone (the variance of the conditional mean E[Y | X_i] over Var Y); ST the "
        "share that would remain unexplained if every other quantity were known (its own effect "
        "and all its interactions). ST close to 0 means the quantity could be fixed anywhere in "
        "its range without changing the metric; ST much above S1 means it acts through "
        "interactions. How each metric enters: "
        + "; ".join(f"`{m}`: {METRICS.get(m, 'the value')}" for m in metrics) + ".")))

    half, where_wide = widest(result)
    if half > USEFUL_HALF_WIDTH:
        section.append(_Block("p", (
            f"Warning: the sample is too small for some intervals to be useful: the widest is "
            f"+-{half:.2f} ({where_wide}), above {USEFUL_HALF_WIDTH:g}; indices that differ by "
            "less than that cannot be ranked. The half-width shrinks as 1 / sqrt(n): n = "
            f"{4 * settings.n} would halve it.")))  # fmt: skip

    stopped_total = result.outcomes.groupby("controller")["stopped"].max()
    section.append(_Block("h2", "Runs that stopped"))
    section.append(_Block("p", "; ".join(
        f"{c}: {int(stopped_total.get(c, 0))} of {int(result.outcomes[result.outcomes['controller'] == c]['runs'].max())}"  # noqa: E501
        for c in controllers) + " runs stopped before the horizon (diverged: they are counted, "
        "and enter every metric at its worst value, never dropped)."))

    for metric in metrics:
        section.append(_Block("h2", f"Sobol' indices of {metric}"))
        rows = result.sobol[result.sobol["metric"] == metric]
        for controller in controllers:
            for sentence in metric_sentences(result, controller, metric):
                section.append(_Block("p", sentence))
        section.append(_Block("table", table=_wide(rows, controllers, quantities, (
            ("S1", lambda r: interval(r, "S1")), ("ST", lambda r: interval(r, "ST"))))))
        notes = {c: f"no index: {metric} does not vary" for c in controllers}
        try:
            path = figures.indices(result.sobol, metric, out / figure_name(metric),
                                   title=f"{result.name}: Sobol' indices of {metric}, n = "
                                   f"{settings.n}", words=METRICS.get(metric, ""),
                                   notes=notes)  # fmt: skip
            section.append(_Block("figure", (
                f"First-order (light) and total (dark) Sobol' indices of {metric} with their "
                f"{100 * settings.confidence:g} % bootstrap intervals, one panel per "
                "controller."), path=path))  # fmt: skip
        except NotDrawn as reason:
            section.append(_Block("p", f"No figure: {reason}."))

    if settings.morris and len(result.morris):
        section.append(_Block("h2", "Morris screening"))
        section.append(_Block("p", (
            f"Elementary effects over r = {settings.morris} trajectories ({settings.levels} "
            "levels, at the centres of equal-probability strata of each law): mu* is the mean "
            "absolute change of the metric per unit step of the quantity's probability scale, "
            "sigma the spread of those changes (non-linearity or interactions). A screening: "
            "cheap, and for ranking only.")))  # fmt: skip
        for metric in metrics:
            rows = result.morris[result.morris["metric"] == metric]
            words = []
            for controller in controllers:
                mine = rows[rows["controller"] == controller]
                sobol = result.sobol[(result.sobol["controller"] == controller) &
                                     (result.sobol["metric"] == metric)].dropna(subset=["ST"])  # noqa: E501
                if mine.empty or mine["mu_star"].max() <= 0:
                    words.append(f"{controller}: no effect seen")
                    continue
                top = mine.sort_values("mu_star", ascending=False).iloc[0]
                text = f"{controller}: largest mu* {top['mu_star']:.3g} for {top['quantity']}"
                if len(sobol):
                    leader = sobol.sort_values("ST", ascending=False).iloc[0]["quantity"]
                    text += (" (the Sobol' total index agrees)" if leader == top["quantity"]
                             else f" (the Sobol' total index ranks {leader} first)")
                words.append(text)
            section.append(_Block("p", f"{metric}: " + "; ".join(words) + "."))
            section.append(_Block("table", table=_wide(rows, controllers, quantities, (
                ("mu*", lambda r: f"{r['mu_star']:.3g}"), ("sigma", lambda r: f"{r['sigma']:.3g}")
            ))))  # fmt: skip
    return section
