"""``fomc falsify`` and ``fomc rare``: options wired to :mod:`fomc.search`.

Every option, the study file, the controller, the cell and the expressions are checked before
the engine starts (a mistake is one line naming the option, exit status 2); the output folder
is claimed then too.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from fomc.cli.checks import named_as_options, real, whole
from fomc.errors import FomcInputError

RUNS = Path("runs")

#: library argument -> the option that sets it
FALSIFY_OPTIONS = {
    "controller": "--controller",
    "cell": "--cell",
    "objective": "--objective",
    "until": "--until",
    "budget": "--budget",
    "seed": "--seed",
    "popsize": "--popsize",
    "sigma0": "--sigma0",
    "tail": "--tail",
}
RARE_OPTIONS = {
    "controller": "--controller",
    "cell": "--cell",
    "failure": "--failure",
    "samples": "--samples",
    "p0": "--p0",
    "seed": "--seed",
    "spread": "--spread",
    "max_levels": "--max-levels",
}


def configure(commands) -> None:
    falsify = commands.add_parser(
        "falsify", help="search a study's uncertainty box for the worst case (CMA-ES)"
    )
    falsify.add_argument("study", type=Path, help="study file (TOML)")
    falsify.add_argument("--controller", required=True, help="the study's controller to falsify")
    falsify.add_argument("--objective", help="metric to maximise (e.g. steady_state_error)")
    falsify.add_argument(
        "--until",
        help='stop at the first violation of this requirement, e.g. "steady_state_error > 0.1"',
    )
    falsify.add_argument("--budget", type=whole, default=600, help="closed loops at most (600)")
    falsify.add_argument("--seed", type=whole, default=0, help="seed of the search (0)")
    falsify.add_argument("--cell", type=whole, default=0, help="the sweep cell searched (0)")
    falsify.add_argument("--popsize", type=whole, help="scenarios per generation (CMA's default)")
    falsify.add_argument("--sigma0", type=real, default=0.3, help="initial step in the unit cube")
    falsify.add_argument(
        "--tail",
        type=real,
        default=1e-4,
        help="probability cut from each end of an unbounded law's range (1e-4)",
    )
    falsify.add_argument(
        "--compare",
        type=Path,
        help="a results store of the same study: its worst sampled "
        "value of the objective (this controller, this cell) is drawn for comparison",
    )
    falsify.add_argument("--out", type=Path, help="output folder (default runs/falsify/STUDY)")
    falsify.add_argument("--quiet", action="store_true", help="no progress output")
    rare = commands.add_parser(
        "rare", help="estimate a small failure probability (subset simulation)"
    )
    rare.add_argument("study", type=Path, help="study file (TOML)")
    rare.add_argument("--controller", required=True, help="the study's controller")
    rare.add_argument(
        "--failure", required=True, help='the failure, e.g. "steady_state_error > 0.1 or diverged"'
    )
    rare.add_argument("--samples", type=whole, default=1000, help="scenarios per level (1000)")
    rare.add_argument("--p0", type=real, default=0.1, help="level probability (0.1)")
    rare.add_argument("--seed", type=whole, default=0, help="seed (0)")
    rare.add_argument("--cell", type=whole, default=0, help="the sweep cell (0)")
    rare.add_argument("--spread", type=real, default=1.0, help="proposal std of the chains (1)")
    rare.add_argument("--max-levels", type=whole, default=12, help="levels at most (12)")
    rare.add_argument(
        "--crude",
        type=whole,
        default=0,
        help="also run crude Monte Carlo of N scenarios, the cross-check (0: none)",
    )
    rare.add_argument(
        "--method",
        choices=("subset", "monte-carlo"),
        default="subset",
        help="subset simulation (default), or crude Monte Carlo of --crude scenarios only",
    )
    rare.add_argument("--out", type=Path, help="output folder (default runs/rare/STUDY)")
    rare.add_argument("--quiet", action="store_true", help="no progress output")


def _model(args):
    from fomc.search.model import StudyModel
    from fomc.study.config import load_study

    study = load_study(args.study)
    with named_as_options(FALSIFY_OPTIONS):
        return StudyModel(study, args.controller, args.cell)


def _say(args) -> Callable[[str], None]:
    return (lambda message: None) if args.quiet else (lambda m: print(m, file=sys.stderr))


def prepare_falsify(args: argparse.Namespace) -> Callable[[], int]:
    from fomc.io.output_folder import claim
    from fomc.search.falsify import check_falsify

    model = _model(args)
    options = dict(
        objective=args.objective,
        until=args.until,
        budget=args.budget,
        seed=args.seed,
        popsize=args.popsize,
        sigma0=args.sigma0,
        tail=args.tail,
    )
    with named_as_options(FALSIFY_OPTIONS):
        check_falsify(model, **options)
    reference = None if args.compare is None else _worst_sampled(args, model)
    out = claim(args.out or RUNS / "falsify" / model.study.name, "falsify").path
    return lambda: _falsify(args, model, options, out, reference)


def _worst_sampled(args, model) -> tuple[float, str]:
    """The worst value of the objective among the sampled rows of ``--compare``'s table."""
    import pandas as pd

    from fomc.search.model import objective_values

    if args.objective is None:
        raise FomcInputError(
            "--compare", str(args.compare), "with --objective (the metric compared)"
        )
    path = args.compare / "trajectories.parquet"
    try:
        table = pd.read_parquet(path)
    except Exception as error:
        raise FomcInputError(
            "--compare",
            str(args.compare),
            f"a results store whose trajectories.parquet reads ({type(error).__name__})",
        ) from None
    rows = table[table["controller"] == args.controller]
    if "cell" in rows:
        rows = rows[rows["cell"] == args.cell] if len(model.source_study.cells) > 1 else rows
    if rows.empty or args.objective not in rows:
        raise FomcInputError(
            "--compare",
            str(args.compare),
            f"a store with rows of controller "
            f"{args.controller} in cell {args.cell} and a column "
            f"{args.objective}",
        )
    worst = float(objective_values(rows.reset_index(drop=True), args.objective).max())
    return worst, f"worst of the {len(rows)} sampled scenarios"


def _falsify(args, model, options, out: Path, reference) -> int:
    from fomc.search.falsify import falsify
    from fomc.search.output import write_falsify

    say = _say(args)
    say(f"falsify: {model.describe()}, budget {args.budget} closed loops")
    command = " ".join(["fomc", *sys.argv[1:]]) if sys.argv and sys.argv[0] else ""
    with named_as_options(FALSIFY_OPTIONS):
        result = falsify(model, **options)
    for path in write_falsify(result, model, out, command=command, reference=reference):
        if path.suffix in (".md", ".json"):
            print(f"wrote {path}")
    print(
        f"worst case found: {result.objective} = {result.value:.6g} after "
        f"{result.closed_loops} closed loops ({result.stopped})"
    )
    if reference is not None:
        print(f"{reference[1]}: {reference[0]:.6g}")
    return 0


def prepare_rare(args: argparse.Namespace) -> Callable[[], int]:
    from fomc.io.output_folder import claim
    from fomc.search.rare import check_rare

    model = _model(args)
    options = dict(
        failure=args.failure,
        samples=args.samples,
        p0=args.p0,
        seed=args.seed,
        spread=args.spread,
        max_levels=args.max_levels,
    )
    with named_as_options(RARE_OPTIONS):
        check_rare(model, **options)
    if not 0 <= args.crude <= 10**7 or (args.method == "monte-carlo" and args.crude < 1):
        raise FomcInputError(
            "--crude", args.crude, "an integer in 0 .. 10^7 (at least 1 with --method monte-carlo)"
        )
    out = claim(args.out or RUNS / "rare" / model.study.name, "rare").path
    return lambda: _rare(args, model, options, out)


def _rare(args, model, options, out: Path) -> int:
    from fomc.search.output import write_rare
    from fomc.search.rare import crude_monte_carlo, rare

    say = _say(args)
    say(f"rare: P({args.failure}), {model.describe()}")
    crude = None
    if args.crude:
        crude = crude_monte_carlo(model, failure=args.failure, samples=args.crude, seed=args.seed)
    result = crude if args.method == "monte-carlo" else rare(model, **options)
    for path in write_rare(result, out, crude=None if result is crude else crude):
        if path.suffix in (".md", ".json"):
            print(f"wrote {path}")
    low, high = result.interval
    print(
        f"P = {result.probability:.4g}, CoV {result.cov:.3g}, 95 % interval [{low:.3g}, "
        f"{high:.3g}], {result.closed_loops} closed loops ({result.method})"
    )
    if crude is not None and result is not crude:
        low, high = crude.interval
        print(
            f"crude Monte Carlo: P = {crude.probability:.4g}, 95 % interval [{low:.3g}, "
            f"{high:.3g}], {crude.closed_loops} closed loops"
        )
    return 0
