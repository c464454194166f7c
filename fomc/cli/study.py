"""``fomc validate STUDY.toml``, ``fomc run STUDY.toml [--out DIR] [--resume | --force]``,
``fomc report DIR`` and ``fomc regress STUDY.toml GOLDEN.json``.

``fomc run`` writes to ``runs/<study name>/`` (gitignored) unless ``--out`` says otherwise; the
committed reports under ``reports/`` are rebuilt only by ``scripts/rebuild_reports.sh``.
"""

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from fomc.cli.checks import named_as_options
from fomc.errors import FomcInputError

RUNS = Path("runs")  # where commands write by default (gitignored): never the committed reports
#: Arguments of :func:`fomc.study.run.run_study` (named in its errors) -> fomc run's options.
RUN_OPTIONS = {"resume": "--resume", "out": "--out", "force": "--force"}
#: Arguments of :class:`fomc.study.dask_cluster.Cluster` (named in its errors) -> the options.
CLUSTER_OPTIONS = {"scheduler": "--scheduler", "workers": "--workers",
                   "cluster": "--scheduler/--workers"}  # fmt: skip


def configure(commands) -> None:
    validate = commands.add_parser("validate", help="check a study file without running it")
    validate.add_argument("study", type=Path, help="study file (TOML)")
    run = commands.add_parser("run", help="run a Monte Carlo study into a results store")
    run.add_argument("study", type=Path, help="study file (TOML)")
    run.add_argument(
        "--out", type=Path, help=f"results folder (default {RUNS}/<study name>): a new or empty "
        "folder, or a fomc results store",
    )  # fmt: skip
    group = run.add_mutually_exclusive_group()
    group.add_argument("--resume", action="store_true", help="compute only the missing chunks")
    group.add_argument(
        "--force", action="store_true",
        help="start over: delete the files the previous run wrote in --out (and only those)",
    )  # fmt: skip
    run.add_argument(
        "--no-cache", action="store_true", help="recompute each cell's orbit search, not cached"
    )
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument("--no-report", action="store_true", help="skip report.md / report.html")
    where = run.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", help="run the chunks on an existing Dask cluster (tcp://HOST:PORT)"
    )
    where.add_argument(
        "--workers", type=int, help="run the chunks on a local Dask cluster of N processes"
    )
    regress = commands.add_parser(
        "regress", help="run a study and compare its summary metrics with a golden file"
    )
    regress.add_argument("study", type=Path, help="study file (TOML)")
    regress.add_argument("golden", type=Path, help="golden summary metrics (JSON)")
    regress.add_argument(
        "--update", action="store_true",
        help="(re)write the golden file, running the study twice more with its memory perturbed "
        "to find the metrics rounding decides (three runs in all); without it a missing golden "
        "file is an error",
    )  # fmt: skip
    regress.add_argument("--out", type=Path, help="keep the run's store here (default: a temp dir)")
    report = commands.add_parser("report", help="(re)build the report of a study's results")
    report.add_argument("store", type=Path, help="the study's results folder")
    report.add_argument("--worst", type=int, default=5, help="worst cases per controller (5)")


def _describe(study) -> str:
    cell = study.cells[0]
    axes = ", ".join(f"{path} in {len({c.coordinates[path] for c in study.cells})} values"
                     for path in cell.coordinates) or "no sweep"  # fmt: skip
    return (
        f"study {study.name!r}: {study.trajectories} trajectories x {len(study.cells)} cell(s) "
        f"({axes}) x {len(cell.controllers)} controller(s) ({', '.join(cell.controllers)}); "
        f"{cell.system}, alpha = {cell.alpha:g}, T = {cell.period:.6g} s, dt = {cell.dt:.6g} s "
        f"({cell.delay_steps} steps per T), t_end = {cell.t_end:.6g} s, control on at "
        f"{cell.control_on:.6g} s; {_sampled(cell.uncertainty)}; seed {study.seed}, digest "
        f"{study.digest}"
    )


def _sampled(uncertainty) -> str:
    """What a cell samples, in words: the design and the drawn quantities."""
    design = uncertainty.design
    name = design if isinstance(design, str) else f"design file {design.source}"
    drawn = [q.name for q, _ in uncertainty.drawn]
    if not drawn:
        return "nothing sampled (every quantity fixed)"
    shown = ", ".join(drawn[:6]) + (f", ... ({len(drawn)} in all)" if len(drawn) > 6 else "")
    return f"{name} design of {len(drawn)} uncertain quantities ({shown})"


def run_regress(args: argparse.Namespace) -> int:
    from fomc.report.regress import regress

    return regress(args.study, args.golden, update=args.update, out=args.out, arch=args.arch)


def _build_report(store: Path, **options) -> list[Path]:
    """The report of the finished study in ``store`` (:func:`fomc.api.write_report`: the
    manifest and the table checked first, the files written listed in the manifest)."""
    from fomc.api import write_report

    return write_report(store, **options)


def run_report(args: argparse.Namespace) -> int:
    if args.worst < 0:
        raise FomcInputError("--worst", args.worst, "an integer >= 0 (worst cases per controller)")
    for path in _build_report(args.store, k_worst=args.worst):
        print(f"wrote {path}")
    return 0


def default_out(study) -> Path:
    """``runs/<study name>``; a name that is no folder of its own ('.', '..') is refused."""
    if study.name in (".", "..") or "/" in study.name or "\\" in study.name:
        raise FomcInputError("study.name", study.name, "a name that is a folder of its own (not "
                             "'.' or '..'): it names runs/<name>; or give --out")  # fmt: skip
    return RUNS / study.name


def run_validate(args: argparse.Namespace) -> int:
    from fomc.study.config import load_study

    study = load_study(args.study)
    print(f"ok: {_describe(study)}")
    return 0


def prepare_run(args: argparse.Namespace) -> Callable[[], int]:
    """Check ``fomc run``'s options, its study file and its results folder (no Taichi, nothing
    written); return the run."""
    from fomc.study.config import load_study
    from fomc.study.store import open_for_writing

    if args.workers is not None and args.workers < 1:
        raise FomcInputError(
            "--workers", args.workers, "an integer >= 1 (worker processes of a local Dask "
            "cluster; leave it out to run in this process)",
        )  # fmt: skip
    study = load_study(args.study)
    out = args.out or default_out(study)
    # a folder fomc may not write is refused before Taichi or a cluster starts
    open_for_writing(out)
    return lambda: _run(args, study, out)


def _run(args: argparse.Namespace, study, out: Path) -> int:
    from fomc.study.progress import Progress
    from fomc.study.run import run_study
    from fomc.study.store import exclusive

    # the library's messages and progress lines are logged (fomc.cli.messages shows them on
    # stderr); the command's own lines are printed here
    say = (lambda message: None) if args.quiet else (lambda m: print(m, file=sys.stderr))
    say(_describe(study))
    command = " ".join(["fomc", *sys.argv[1:]]) if sys.argv and sys.argv[0] else ""
    # the store stays locked from here to the end of its report (a second run into it now is
    # refused with one line)
    with exclusive(out):
        cluster = None
        if args.scheduler is not None or args.workers is not None:
            from fomc.study.dask_cluster import Cluster

            with named_as_options(CLUSTER_OPTIONS):
                cluster = (Cluster.connect(args.scheduler) if args.scheduler
                           else Cluster.local(args.workers))  # fmt: skip
        try:
            with named_as_options(RUN_OPTIONS):
                summary = run_study(
                    study, out, resume=args.resume, force=args.force,
                    progress=None if args.quiet else Progress(), command=command,
                    cluster=cluster, use_cache=not args.no_cache,
                )  # fmt: skip
        finally:
            if cluster is not None:
                cluster.close()
        if not args.no_report:
            say("report ...")
            for path in _build_report(out):
                if path.suffix in (".md", ".html"):
                    print(f"wrote {path}")
    share = summary.kernel_seconds / summary.seconds if summary.seconds else 0.0
    kernels = (
        f"of which the engine's kernels {summary.kernel_seconds:.1f} s ({100 * share:.0f} %"
        if cluster is None
        else f"the workers' kernels {summary.kernel_seconds:.1f} s in all (per worker"
    )
    speed = f", {kernels}, {summary.rate:.3g} trajectory-steps/s)" if summary.chunks_run else (
        ": every chunk reused, nothing computed")  # fmt: skip
    print(
        f"wrote {out / 'trajectories.parquet'}: {summary.rows} rows ({summary.chunks_run} chunks "
        f"run, {summary.chunks_reused} reused) in {summary.seconds:.1f} s{speed}"
    )
    return 0
