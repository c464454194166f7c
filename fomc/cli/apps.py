"""Command-line wiring of ``fomc example`` and ``fomc bench``: options -> checks -> library
(:mod:`fomc.apps.example`, :mod:`fomc.apps.bench`)."""

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from fomc.cli.checks import named_as_options, real, whole


def configure(commands) -> None:
    example = commands.add_parser(
        "example", help="run a batch of open-loop FO Duffing oscillators and plot them"
    )
    example.add_argument("--batch", type=whole, default=256, help="trajectories (default 256)")
    example.add_argument("--t-end", type=real, default=100.0, help="final time [s] (default 100)")
    example.add_argument("--alpha", type=real, default=0.98, help="order (default 0.98)")
    example.add_argument("--dt", type=real, default=0.005, help="step [s] (default 0.005)")
    example.add_argument("--seed", type=whole, default=20261214, help="seed of the initial states")
    example.add_argument(
        "--out", type=Path, default=Path("runs/example"), help="output folder (runs/example)"
    )
    example.add_argument("--no-plot", action="store_true", help="skip the figure")

    bench = commands.add_parser(
        "bench",
        help="full vs compressed memory on the adaptive closed loop, and against the NumPy "
        "implementation and pycaputo",
    )
    bench.add_argument(
        "--quick", action="store_true", help="small sizes only (a smoke run, not the figures)"
    )
    bench.add_argument(
        "--tolerance",
        type=real,
        default=1e-10,
        help="compressed memory's relative weight tolerance (default 1e-10)",
    )


def prepare_example(args: argparse.Namespace) -> Callable[[], int]:
    """Check every option of ``fomc example`` and its output folder (no Taichi, nothing written);
    return the run."""
    from fomc.apps.example import COMMAND, check_example, run_example
    from fomc.io.output_folder import claim

    options = {"batch": "--batch", "t_end": "--t-end", "alpha": "--alpha", "dt": "--dt",
               "seed": "--seed"}  # fmt: skip
    with named_as_options(options):
        check_example(batch=args.batch, t_end=args.t_end, alpha=args.alpha, dt=args.dt,
                      seed=args.seed, spread=0.05)  # fmt: skip
    claim(args.out, COMMAND)

    def run() -> int:
        example = run_example(
            batch=args.batch, t_end=args.t_end, alpha=args.alpha, dt=args.dt, seed=args.seed,
            out_dir=args.out, plot=not args.no_plot,
        )  # fmt: skip
        print(example.solution.summary())
        for path in example.outputs:
            print(f"wrote {path}")
        return 0

    return run


def prepare_bench(args: argparse.Namespace) -> Callable[[], int]:
    """Check ``fomc bench --tolerance`` (no Taichi); return the run."""
    from fomc.engine.memory import memory_strategy

    with named_as_options({"memory.tolerance": "--tolerance"}):  # the memory's own bounds
        memory_strategy({"kind": "compressed", "tolerance": args.tolerance})

    def run() -> int:
        from fomc.apps.bench import run_benchmark

        run_benchmark(quick=args.quick, arch=args.arch, tolerance=args.tolerance,
                      stream=sys.stdout)  # fmt: skip
        return 0

    return run
