"""The ``fomc`` command line: wires files and options to the library, nothing more."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import fomc
from fomc.cli.checks import Parser, UsageError, named_as_options, real, whole
from fomc.errors import FomcInputError


def _parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="fomc",
        description=(
            "Monte Carlo robustness studies of controllers for fractional-order (Caputo) chaotic "
            "systems, on a batched Taichi PECE engine."
        ),
    )
    parser.add_argument("--version", action="version", version=f"fomc {fomc.__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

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

    from fomc.cli import simulate as cli_simulate

    cli_simulate.configure(commands)
    from fomc.cli import chaos

    chaos.configure_parser(commands)
    from fomc.cli import study as cli_study

    cli_study.configure(commands)
    for name, command in commands.choices.items():
        if name in KERNEL_COMMANDS or name == "regress":  # validate and report run no kernel
            command.add_argument(
                "--arch", choices=("cpu", "cuda"), default="cpu",
                help="Taichi backend of the engine (default cpu)",
            )  # fmt: skip
    return parser


# Commands that run kernels start Taichi first, so that every kernel runs on --arch; validate and
# report run none and start nothing; regress starts it itself once its inputs are checked.
KERNEL_COMMANDS = frozenset({"run", "example", "bench", "simulate", "upo", "chaos"})


def _os_error_line(error: OSError) -> str:
    """An operating-system error (a full disk, a read-only folder, a name too long) as one line:
    what failed, on which path."""
    from fomc.io.files import short_path

    reason = error.strerror or str(error) or type(error).__name__
    paths = [short_path(p) for p in (error.filename, error.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


def _prepare_example(args: argparse.Namespace) -> Callable[[], int]:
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


def _prepare_bench(args: argparse.Namespace) -> Callable[[], int]:
    from fomc.engine.memory import memory_strategy

    with named_as_options({"memory.tolerance": "--tolerance"}):  # the memory's own bounds
        memory_strategy({"kind": "compressed", "tolerance": args.tolerance})

    def run() -> int:
        from fomc.apps.bench import run_benchmark

        run_benchmark(quick=args.quick, arch=args.arch, tolerance=args.tolerance,
                      stream=sys.stdout)  # fmt: skip
        return 0

    return run


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``fomc ARGV``; return the exit status (2 for a user error, printed as one line)."""
    try:
        return _main(argv)
    except UsageError as error:
        print(f"fomc: error: {error}", file=sys.stderr)
        return 2
    except FomcInputError as error:
        for line in str(error).splitlines():
            print(f"fomc: error: {line}", file=sys.stderr)
        return 2
    except OSError as error:  # the file system said no: the user's to fix, not a bug of fomc's
        print(f"fomc: error: {_os_error_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fomc: interrupted", file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from fomc.cli import chaos
    from fomc.cli import simulate as cli_simulate
    from fomc.cli import study as cli_study

    # these check every argument and claim the output folder first (no Taichi, nothing written),
    # then start the engine and run
    prepared = {
        "example": _prepare_example,
        "bench": _prepare_bench,
        "simulate": cli_simulate.prepare_simulate,
        "upo": cli_simulate.prepare_upo,
        "chaos": chaos.prepare_command,
    }
    handlers = {
        "validate": cli_study.run_validate,
        "run": cli_study.run_run,
        "report": cli_study.run_report,
        "regress": cli_study.run_regress,
    }
    run = prepared[args.command](args) if args.command in prepared else None
    if args.command in KERNEL_COMMANDS:
        from fomc.engine.runtime import ensure_runtime

        ensure_runtime(args.arch)  # first, so that every kernel of the command runs there
    return run() if run is not None else handlers[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
