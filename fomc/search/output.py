"""The output folders of ``fomc falsify`` and ``fomc rare`` (:func:`write_falsify`,
:func:`write_rare`), written under the rules of :mod:`fomc.io.output_folder` (a missing or empty
folder, or an earlier output of the same command).

A falsification of a study's closed loop also leaves ``replay/``: a results store of the worst
scenario alone (``fomc run`` of the study with that one row as its design file,
``worst_scenario.csv``), so that ``fomc simulate --from OUT/replay --trajectory 0 --controller
C`` replays it with the full time series; the row that store holds is the check that the worst
case is what the search saw (``replayed_value`` in ``result.json``).
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import pandas as pd

from fomc.io.json_output import write_atomic, write_json
from fomc.search.model import StudyModel, objective_values

FALSIFY_FILES = (
    "result.json",
    "history.csv",
    "worst_scenario.csv",
    "convergence.png",
    "worst_case.png",
    "report.md",
)
RARE_FILES = ("result.json", "levels.csv", "levels.png", "report.md")


def _number(value: float) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "diverged or never (+inf)" if value > 0 else "n/a"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _csv(frame: pd.DataFrame, path: Path) -> Path:
    return write_atomic(
        path, lambda temporary: frame.to_csv(temporary, index=False, float_format="%.17g")
    )


def write_falsify(result, model, out, *, command: str = "", reference=None) -> list[Path]:
    """Write ``result`` (a :class:`fomc.search.falsify.FalsifyResult` of ``model``) into ``out``;
    ``reference``: an optional (value, label) drawn in the convergence figure and stated in the
    report (a sample's worst). Returns the files written."""
    from fomc.io.output_folder import claim
    from fomc.plots.search import plot_convergence, plot_worst_case

    folder = claim(out, "falsify")
    out = folder.path
    folder.begin(FALSIFY_FILES)
    written, summary = [], result.to_dict()
    written.append(_csv(result.history, out / "history.csv"))
    design = pd.DataFrame([result.worst])
    replay = None
    if isinstance(model, StudyModel):
        replay = _replay(result, model, design, out, command)
        summary.update(replay["summary"])
        written.append(out / "worst_scenario.csv")
    else:
        written.append(_csv(design, out / "worst_scenario.csv"))
    if reference is not None:
        summary["reference"] = {"value": reference[0], "label": reference[1]}
    written.append(write_json(out / "result.json", summary, indent=1))
    title = f"{result.method}: {result.model}"
    written.append(
        plot_convergence(
            result.history,
            out / "convergence.png",
            objective=result.objective,
            title=title,
            reference=reference,
        )
    )
    if replay is not None and replay["frame"] is not None:
        written.append(
            plot_worst_case(
                replay["frame"],
                out / "worst_case.png",
                title=f"worst case found: {result.objective} = {_number(result.value)}",
                t_on=replay["t_on"],
            )
        )
    report = _falsify_report(result, summary, reference, has_series=replay is not None)
    written.append(
        write_atomic(out / "report.md", lambda temporary: Path(temporary).write_text(report))
    )
    return folder.finish(written)


def _replay(result, model: StudyModel, design: pd.DataFrame, out: Path, command: str) -> dict:
    from fomc.apps.simulate import simulate
    from fomc.study.replay import replay_config
    from fomc.study.run import run_study

    study = model.study_of(design, out / "worst_scenario.csv")
    store = (out / "replay").resolve()
    run_study(study, store, force=True, command=command)
    rows = pd.read_parquet(store / "trajectories.parquet")
    replayed = None
    if result.until is None and result.objective in rows:
        replayed = float(objective_values(rows, result.objective)[0])
    replay_command = shlex.join(
        [
            "fomc",
            "simulate",
            "--from",
            str(store),
            "--trajectory",
            "0",
            "--controller",
            model.controller,
        ]
    )
    frame, t_on = None, None
    try:
        setup = replay_config(store, cell=0, trajectory=0, controller=model.controller)
        frame = simulate(setup).frame
        t_on = setup.controllers[0].t_on
    except Exception as error:  # the figure is extra; the store and its command are the result
        frame = None
        replay_command += f"  # (the time series could not be drawn here: {error})"
    return {
        "frame": frame,
        "t_on": t_on,
        "summary": {
            "replay_command": replay_command,
            "replay_store": str(store),
            "replayed_value": None if replayed is None or not math.isfinite(replayed) else replayed,
        },
    }


def _falsify_report(result, summary: dict, reference, *, has_series: bool) -> str:
    lines = [f"# fomc falsify: {result.model}", ""]
    lines += [
        f"Searched by {result.method} (seed {result.seed}) for the scenario that maximises "
        f"**{result.objective}**"
        + (f", stopping at the first violation of `{result.until}`" if result.until else "")
        + f", with a budget of {result.budget} "
        "closed loops, one batched evaluation per generation.",
        "",
    ]
    lines += [
        "| quantity | law | searched | low | high | worst case found |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for dim in result.space:
        name = dim["quantity"]
        lines.append(
            f"| `{name}` | {dim['law']} | {dim['searched']} | {dim['low']:.6g} | "
            f"{dim['high']:.6g} | {result.worst[name]:.6g} |"
        )
    lines.append("")
    for note in result.notes:
        lines.append(f"- {note}")
    verdict = (
        ""
        if result.violated is None
        else (
            f" The requirement `{result.until}` was "
            f"{'violated' if result.violated else 'not violated'} within the budget."
        )
    )
    lines += [
        "",
        f"**Worst case found: {result.objective} = {_number(result.value)}** after "
        f"{result.closed_loops} closed loops ({len(result.history)} generations; the search "
        f"ended on {result.stopped}).{verdict}",
        "",
    ]
    if reference is not None:
        lines += [f"For comparison: {reference[1]} = {reference[0]:.6g}.", ""]
    if summary.get("replay_command"):
        replayed = summary.get("replayed_value")
        lines += [
            "Replay it with the full time series (the store `replay/` holds its row"
            + (f"; its {result.objective} there is {replayed:.6g}" if replayed is not None else "")
            + "):",
            "",
            "```bash",
            summary["replay_command"],
            "```",
            "",
        ]
    metrics = {
        k: v
        for k, v in result.worst_row.items()
        if k not in result.worst and k not in ("trajectory", "cell")
    }
    lines += ["Its metrics:", "", "| metric | value |", "| --- | --- |"]
    lines += [
        f"| `{k}` | {_number(v) if isinstance(v, float) else v} |" for k, v in metrics.items()
    ]
    lines += ["", "![convergence](convergence.png)", ""]
    if has_series:
        lines += ["![worst case](worst_case.png)", ""]
    lines += [
        "What this cannot promise: the worst case found is a lower bound of the true worst "
        "case inside the box. The search looked at "
        f"{result.closed_loops} scenarios; a worse one may lie where it did not look, and "
        "another seed or a larger budget may find it.",
        "",
    ]
    return "\n".join(lines)


def write_rare(result, out, *, crude=None) -> list[Path]:
    """Write ``result`` (a :class:`fomc.search.rare.RareResult`) into ``out``; ``crude``: an
    optional crude Monte Carlo result of the same failure, the cross-check."""
    from fomc.io.output_folder import claim
    from fomc.plots.search import plot_levels

    folder = claim(out, "rare")
    out = folder.path
    folder.begin(RARE_FILES)
    summary = result.to_dict()
    if crude is not None:
        summary["crude_monte_carlo"] = crude.to_dict()
    written = [
        _csv(result.levels, out / "levels.csv"),
        write_json(out / "result.json", summary, indent=1),
    ]
    band = None if crude is None else (crude.probability, *crude.interval)
    written.append(
        plot_levels(
            result.levels,
            out / "levels.png",
            title=f"P({result.failure}): {result.model}",
            crude=band,
        )
    )
    report = _rare_report(result, crude)
    written.append(
        write_atomic(out / "report.md", lambda temporary: Path(temporary).write_text(report))
    )
    return folder.finish(written)


def _rare_report(result, crude) -> str:
    def estimate(r) -> str:
        low, high = r.interval
        return (
            f"P = {r.probability:.4g}, CoV {r.cov:.3g}, 95 % interval [{low:.3g}, "
            f"{high:.3g}], {r.closed_loops} closed loops ({r.method})"
        )

    lines = [
        f"# fomc rare: P({result.failure})",
        "",
        f"{result.model}.",
        "",
        f"**{estimate(result)}**.",
        "",
    ]
    if result.method == "subset simulation":
        equivalent = result.crude_equivalent
        if math.isfinite(equivalent):
            lines += [
                f"Crude Monte Carlo would need about {equivalent:.3g} closed loops for the "
                f"same CoV, {equivalent / result.closed_loops:.3g} times as many.",
                "",
            ]
        lines += [
            f"{result.samples_per_level} scenarios per level, level probability p0 = "
            f"{result.p0:g}, seed {result.seed}:",
            "",
            "| level | threshold of the margin | conditional probability | CoV | gamma | "
            "closed loops so far |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for row in result.levels.to_dict("records"):
            lines.append(
                f"| {row['level']} | {row['threshold']:.4g} | {row['probability']:.4g} "
                f"| {row['cov']:.3g} | {row['gamma']:.3g} | {row['closed_loops']} |"
            )
        lines.append("")
    if crude is not None:
        lines += [f"Cross-check: {estimate(crude)}.", ""]
    lines += [f"- {note}" for note in result.notes]
    lines += [
        "",
        "![levels](levels.png)",
        "",
        "The CoV of subset simulation is Au & Beck's estimate, the levels taken as "
        "uncorrelated: it is an estimate, usually somewhat optimistic; the interval is "
        "lognormal with that CoV. A run that stopped (diverged) counts as a failure.",
        "",
    ]
    return "\n".join(lines)
