"""The ``fomc`` command line: its entry point. Each command's options, checks and run are in its
own module (:mod:`fomc.cli.apps`: example, bench; :mod:`fomc.cli.simulate`: simulate, upo;
:mod:`fomc.cli.chaos`; :mod:`fomc.cli.study`: validate, run, report, regress;
:mod:`fomc.cli.schema`: schema, new; :mod:`fomc.cli.search`: falsify, rare), which wire files
and options to the library, nothing more."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import fomc
from fomc.cli.checks import Parser, UsageError
from fomc.errors import FomcInputError

#: Commands that run kernels: they take ``--arch``, and Taichi is started on it once the command's
#: arguments are checked (by :func:`main`, between a command's prepare and its run; by regress
#: itself, once its study and golden file are: it always runs the study). validate and report
#: run no kernel, nor do schema and new: they take no ``--arch`` and never start Taichi.
KERNEL_COMMANDS = frozenset({"run", "regress", "example", "bench", "simulate", "upo", "chaos",
                             "falsify", "rare", "sensitivity"})  # fmt: skip
#: Commands that run no kernel: no ``--arch``, no Taichi runtime.
PLAIN_COMMANDS = frozenset({"validate", "report", "schema", "new"})


def _parser() -> argparse.ArgumentParser:
    from fomc.cli import apps, chaos, schema, search, sensitivity, simulate, study

    parser = Parser(
        prog="fomc",
        description=(
            "Monte Carlo robustness studies of controllers for fractional-order (Caputo) chaotic "
            "systems, on a batched Taichi PECE engine."
        ),
    )
    parser.add_argument("--version", action="version", version=f"fomc {fomc.__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    apps.configure(commands)
    simulate.configure(commands)
    chaos.configure_parser(commands)
    study.configure(commands)
    schema.configure(commands)
    search.configure(commands)
    sensitivity.configure(commands)
    for name, command in commands.choices.items():
        if name in KERNEL_COMMANDS:
            command.add_argument(
                "--arch", choices=("cpu", "cuda"), default="cpu",
                help="Taichi backend of the engine (default cpu)",
            )  # fmt: skip
    return parser


def _os_error_line(error: OSError) -> str:
    """An operating-system error (a full disk, a read-only folder, a name too long) as one line:
    what failed, on which path."""
    from fomc.io.files import short_path

    reason = error.strerror or str(error) or type(error).__name__
    paths = [short_path(p) for p in (error.filename, error.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {reason}" if paths else reason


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
    except BrokenPipeError:  # the reader went away (fomc schema | head): nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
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
    from fomc.cli.messages import shown_on_stderr

    # the library logs its messages and progress (the fomc logger): shown on stderr, as they
    # were printed; regress prints its comparison alone (its study runs unseen, as it always did)
    quiet = getattr(args, "quiet", False) or args.command == "regress"
    with shown_on_stderr(quiet=quiet):
        return _command(args)


def _command(args: argparse.Namespace) -> int:
    from fomc.cli import apps, chaos, schema, search, sensitivity, simulate, study

    # the kernel commands check every argument and claim their output folder first (no Taichi,
    # nothing written), then start the engine and run
    prepared = {
        "example": apps.prepare_example,
        "bench": apps.prepare_bench,
        "simulate": simulate.prepare_simulate,
        "upo": simulate.prepare_upo,
        "chaos": chaos.prepare_command,
        "run": study.prepare_run,
        "falsify": search.prepare_falsify,
        "rare": search.prepare_rare,
        "sensitivity": sensitivity.prepare,
    }
    if args.command in prepared:
        run = prepared[args.command](args)
        from fomc.engine.runtime import ensure_runtime

        ensure_runtime(args.arch)  # first, so that every kernel of the command runs there
        return run()
    # regress starts the engine itself once its study and golden file are checked
    handlers = {
        "validate": study.run_validate,
        "report": study.run_report,
        "regress": study.run_regress,
        "schema": schema.run_schema,
        "new": schema.run_new,
    }
    return handlers[args.command](args)

if __name__ == "__main__":
    sys.exit(main())
