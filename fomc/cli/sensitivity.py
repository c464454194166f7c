"""``fomc sensitivity STUDY.toml [--out DIR] [--n N] [--metrics a,b] [--quantities ...]
[--controllers ...] [--morris R] [--levels L] [--resamples B] [--confidence C] [--seed S]``:
Sobol' and Morris indices of a study's uncertain quantities, per controller and metric
(:mod:`fomc.study.sensitivity`), into ``runs/<study name>-sensitivity/`` unless ``--out`` says
otherwise (:mod:`fomc.report.sensitivity`: sensitivity.csv, morris.csv, figures, report.md/html).
The options override the study file's ``[analysis.sensitivity]`` table.
"""

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from fomc.cli.checks import named_as_options, real, whole
from fomc.cli.study import RUNS, default_out

#: The settings' keywords -> the options that set them (named in errors).
OPTIONS = {"n": "--n", "metrics": "--metrics", "quantities": "--quantities",
           "controllers": "--controllers", "morris": "--morris", "levels": "--levels",
           "resamples": "--resamples", "confidence": "--confidence", "seed": "--seed"}  # fmt: skip


def configure(commands) -> None:
    command = commands.add_parser(
        "sensitivity", help="Sobol' and Morris indices: which uncertain quantity decides each "
        "controller's metrics",
    )  # fmt: skip
    command.add_argument("study", type=Path, help="study file (TOML)")
    command.add_argument("--out", type=Path, help=f"output folder (default {RUNS}/<study "
                         "name>-sensitivity): new, empty, or an earlier fomc sensitivity output")
    command.add_argument("--n", type=whole, help="Sobol' base sample, a power of 2 (256): n (d "
                         "+ 2) runs per controller for d quantities")  # fmt: skip
    command.add_argument("--metrics", help="comma-separated metrics (default: converged, "
                         "steady_state_error, convergence_time, periodicity_time, control_rms)")
    command.add_argument("--quantities", help="comma-separated quantities (default: every one "
                         "the study draws from a law; the others keep their nominal values)")
    command.add_argument("--controllers", help="comma-separated controllers (default: all)")
    command.add_argument("--morris", type=whole, help="Morris trajectories (10; 0: none)")
    command.add_argument("--levels", type=whole, help="Morris grid levels (4)")
    command.add_argument("--resamples", type=whole, help="bootstrap resamples (1000)")
    command.add_argument("--confidence", type=real, help="the intervals' level (0.95)")
    command.add_argument("--seed", type=whole, help="design and bootstrap seed (the study's)")
    command.add_argument("--quiet", action="store_true", help="no progress output")


def _names(text):
    return None if text is None else [part.strip() for part in text.split(",")]


def prepare(args: argparse.Namespace) -> Callable[[], int]:
    """Check the study, the options and the output folder (no Taichi, nothing written); return
    the run."""
    from fomc.io.output_folder import claim
    from fomc.report.sensitivity import COMMAND
    from fomc.study.config import load_study
    from fomc.study.sensitivity import settings_for

    study = load_study(args.study)
    options = {"n": args.n, "metrics": _names(args.metrics),
               "quantities": _names(args.quantities), "controllers": _names(args.controllers),
               "morris": args.morris, "levels": args.levels, "resamples": args.resamples,
               "confidence": args.confidence, "seed": args.seed}  # fmt: skip
    with named_as_options(OPTIONS):
        settings = settings_for(study, options)
    if args.out is None:
        default_out(study)  # a study name that is no folder of its own is refused
        out = RUNS / f"{study.name}-sensitivity"
    else:
        out = args.out
    folder = claim(out, COMMAND)
    return lambda: _run(args, study, settings, folder)


def _run(args, study, settings, folder) -> int:
    from fomc.report.sensitivity import write
    from fomc.study.sensitivity import analyse, closed_loop_model

    seed = study.seed if settings.seed is None else settings.seed
    model = closed_loop_model(study, settings)
    d = len(model.quantities)
    if not args.quiet:
        print(f"study {study.name!r}: {d} quantities ({', '.join(n for n, _ in model.quantities)})"
              f" x {len(model.groups)} controller(s), n = {settings.n}: "
              f"{settings.n * (d + 2) + settings.morris * (d + 1)} scenarios per controller",
              file=sys.stderr)  # fmt: skip
    result = analyse(model, settings, seed)
    command = " ".join(["fomc", *sys.argv[1:]]) if sys.argv and sys.argv[0] else ""
    for path in write(result, folder, command):
        if path.suffix in (".md", ".html", ".csv"):
            print(f"wrote {path}")
    for row in result.outcomes.itertuples():
        if row.metric == result.outcomes["metric"].iloc[0]:
            print(f"{row.controller}: {row.stopped} of {row.runs} Sobol' runs stopped")
    print(f"{result.evaluations} closed loops in {result.seconds:.1f} s: {result.rate:.3g} closed "
          "loops per second")
    return 0
