"""``fomc chaos``: its options, their checks (before Taichi starts) and the run, over
:mod:`fomc.analysis.chaos` (the verdict and the bifurcation diagram)."""

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fomc.analysis.chaos import (
    FREQUENCY_NAMES,
    _finite,
    bifurcation,
    chaos_test,
    forcing_period,
    parameter_names,
)
from fomc.errors import FomcInputError
from fomc.io.json_output import write_json
from fomc.model.plants.base import Plant
from fomc.model.setup import DEFAULT_SCENARIO, default_dt


def configure_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``chaos`` subcommand to ``subparsers`` (from ``add_subparsers``)."""
    from fomc.cli.checks import real, whole

    parser = subparsers.add_parser(
        "chaos",
        help="is the open loop chaotic? (Lyapunov exponent, 0-1 test, section) + bifurcation",
        description=(
            "Test the open loop (u = 0, no disturbance) of a plant for chaos from x(0) and, with "
            "--sweep, draw a stroboscopic bifurcation diagram. Also measures, with intervals "
            "from independent trajectories, the largest Lyapunov exponent (windows started on "
            "the attractor) and the 0-1 test's K (three verdicts). Writes verdict.json, "
            "instruments.png (and bifurcation_NAME.png/.csv) under --out."
        ),
    )
    parser.add_argument("--system", required=True, help="plant name (duffing, gyro)")
    parser.add_argument(
        "--scenario",
        default=None,
        help="named scenario of the plant for alpha and constants (default: paper)",
    )
    parser.add_argument("--alpha", type=real, default=None, help="order (default: the scenario's)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a constant or theta entry, e.g. --set omega=2 (repeatable)",
    )
    parser.add_argument(
        "--x0", default=None, metavar="X1,X2", help="initial state (default: the plant's)"
    )
    parser.add_argument(
        "--sweep",
        default=None,
        metavar="NAME:START:STOP:COUNT",
        help="bifurcation diagram over a constant, theta entry or alpha",
    )
    parser.add_argument("--t-end", type=real, default=600.0, help="test final time [s] (600)")
    parser.add_argument(
        "--transient",
        type=real,
        default=300.0,
        help="test transient, discarded by the 0-1 test and section [s] (300)",
    )
    parser.add_argument(
        "--dt", type=real, default=None, help="step [s] (default the plant's, 0.005; adjusted)"
    )
    parser.add_argument("--pairs", type=whole, default=3, help="nearby pairs for the Lyapunov fit")
    parser.add_argument(
        "--trajectories",
        type=whole,
        default=16,
        help="independent trajectories of the 0-1 test and windows of the Lyapunov estimate (16)",
    )
    parser.add_argument(
        "--window",
        type=real,
        default=60.0,
        help="length of each Lyapunov window [s] (60; fitted from one forcing period on)",
    )
    parser.add_argument(
        "--no-instruments",
        action="store_true",
        help="skip the spread instruments (0-1 test over trajectories, windowed Lyapunov)",
    )
    parser.add_argument(
        "--sweep-t-end", type=real, default=400.0, help="bifurcation final time [s] (400)"
    )
    parser.add_argument(
        "--sweep-transient", type=real, default=250.0, help="bifurcation transient [s] (250)"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default runs/chaos/SYSTEM)"
    )
    parser.add_argument("--no-test", action="store_true", help="only the bifurcation diagram")
    return parser


def parse_setting(text: str, allowed: Sequence[str]) -> tuple[str, float]:
    """``NAME=VALUE`` with NAME in ``allowed``."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep:
        raise FomcInputError("--set", text, "NAME=VALUE")
    if name not in allowed:
        raise FomcInputError("--set", name, ", ".join(allowed))
    return name, _finite(f"--set {name}", value)


def parse_sweep(text: str, allowed: Sequence[str]) -> tuple[str, np.ndarray]:
    """``NAME:START:STOP:COUNT`` -> (NAME, COUNT values from START to STOP)."""
    parts = text.split(":")
    if len(parts) != 4:
        raise FomcInputError("--sweep", text, "NAME:START:STOP:COUNT, e.g. omega:0.5:30:120")
    name = parts[0].strip()
    if name not in allowed:
        raise FomcInputError("--sweep", name, ", ".join(allowed))
    start, stop = _finite("--sweep START", parts[1]), _finite("--sweep STOP", parts[2])
    try:
        count = int(parts[3])
    except ValueError:
        raise FomcInputError("--sweep COUNT", parts[3], "an integer >= 2") from None
    if count < 2 or start == stop:
        raise FomcInputError("--sweep", text, "COUNT >= 2 and START != STOP")
    values = np.linspace(start, stop, count)
    if name == "alpha" and not np.all((values > 0) & (values <= 1)):
        raise FomcInputError("--sweep", text, "alpha values in 0 < alpha <= 1")
    if name in FREQUENCY_NAMES and not np.all(values > 0):
        raise FomcInputError("--sweep", text, f"{name} values > 0")
    return name, values


#: The most nearby pairs of the Lyapunov fit: each is one more trajectory of the batch, and the
#: fit averages their slopes (the default is 3).
MAX_PAIRS = 64
COMMAND = "chaos"
#: The most independent trajectories of the 0-1 test (each window of the Lyapunov estimate adds
#: three: a base and two partners).
MAX_TRAJECTORIES = 256
#: Library field -> the option of ``fomc chaos`` that sets it.
OPTIONS = {"alpha": "--alpha", "t_end": "--t-end", "transient": "--transient", "dt": "--dt",
           "pairs": "--pairs", "initial_state": "--x0", "constants": "--set",
           "theta": "--set", "trajectories": "--trajectories", "bases": "--trajectories",
           "window": "--window"}  # fmt: skip


def _check_grid(plant: Plant, constants: dict, theta: dict, alpha: float, x0, args,
                sweep) -> None:  # fmt: skip
    """The run's sizes within a study's bounds (:mod:`fomc.validate`): the order, the
    forcing frequency, the steps of a forcing period and of each horizon, the state bound, the
    sweep's values. Raises a FomcInputError naming the option."""
    from fomc import validate as limits
    from fomc.cli.checks import integer, number
    from fomc.grid import step_count

    number("--alpha", alpha, low=limits.MIN_ALPHA, high=1.0)
    for name, value in (*constants.items(), *theta.items()):
        number(f"--set {name}", value, low=-limits.MAX_STATE, high=limits.MAX_STATE)
    if plant.forcing_constant is not None:
        name = plant.forcing_constant
        number(f"--set {name}", constants[name], low=limits.FORCING_RANGE[0],
               high=limits.FORCING_RANGE[1])  # fmt: skip
    if x0 is not None:
        for value in x0:
            number("--x0", value, low=-limits.MAX_STATE, high=limits.MAX_STATE)
    integer("--pairs", args.pairs, 2, MAX_PAIRS)
    integer("--trajectories", args.trajectories, 2, MAX_TRAJECTORIES)
    periods = [forcing_period(plant, list(constants.values()))]
    if sweep is not None:
        name, values = sweep
        if name in FREQUENCY_NAMES:
            low, high = limits.FORCING_RANGE
            if not np.all((values >= low) & (values <= high)):
                raise FomcInputError("--sweep", args.sweep,
                                     f"{name} values in [{low:g}, {high:g}] rad/s")  # fmt: skip
            periods += [2 * math.pi / float(v) for v in (values.min(), values.max())]
        if name == "alpha" and not np.all(values >= limits.MIN_ALPHA):
            raise FomcInputError("--sweep", args.sweep,
                                 f"alpha values in [{limits.MIN_ALPHA:g}, 1]")  # fmt: skip
        elif name != "alpha" and not np.all(np.abs(values) <= limits.MAX_STATE):
            raise FomcInputError("--sweep", args.sweep,
                                 f"values of magnitude <= {limits.MAX_STATE:g}")  # fmt: skip
    shortest, longest = min(periods), max(periods)
    dt = number("--dt", default_dt(plant) if args.dt is None else args.dt,
                low=longest / limits.MAX_STEPS_PER_PERIOD, high=shortest)  # fmt: skip
    horizons = [("--t-end", "--transient", args.t_end, args.transient, 4)] if not args.no_test \
        else []  # fmt: skip
    if sweep is not None:
        horizons.append(("--sweep-t-end", "--sweep-transient", args.sweep_t_end,
                         args.sweep_transient, 1))  # fmt: skip
    if not args.no_test and not args.no_instruments:
        number("--window", args.window, low=2 * longest, high=limits.MAX_STEPS * dt)
        limits.check_steps("--window", args.window, step_count(args.window, dt), dt,
                           full_memory=True)  # fmt: skip
    for end_option, transient_option, t_end, transient, forcing_periods in horizons:
        number(end_option, t_end, low=dt, high=limits.MAX_STEPS * dt)
        # the open-loop runs keep full memory
        limits.check_steps(end_option, t_end, step_count(t_end, dt), dt, full_memory=True)
        least = forcing_periods * longest
        number(transient_option, transient, low=0.0, high=max(0.0, t_end - least))
        if t_end - transient < least:
            raise FomcInputError(
                end_option,
                t_end,
                f"at least {transient_option} + "
                f"{forcing_periods} forcing period(s) = {transient + least:.4g} s",
            )


def prepare_command(args: argparse.Namespace, stream: Any = None):
    """Check every option of ``fomc chaos`` and its output folder (no Taichi, nothing written);
    return the run (a function returning the exit status)."""
    from fomc.cli.checks import finite_values, lookup, named_as_options
    from fomc.io.output_folder import claim
    from fomc.model.plants import get_plant
    from fomc.study.config import MAX_CELLS  # a sweep has at most as many values as cells
    from fomc.validate import MAX_STATE

    stream = sys.stdout if stream is None else stream
    plant = lookup("--system", get_plant, args.system)
    scenario_name = args.scenario
    if scenario_name is None and DEFAULT_SCENARIO in plant.scenarios:
        scenario_name = DEFAULT_SCENARIO
    alpha, constants = plant.alpha, dict(zip(plant.constant_names, plant.constants, strict=True))
    if scenario_name is not None:
        scenario = lookup("--scenario", plant.scenario, scenario_name)
        alpha = scenario.alpha
        constants = dict(zip(plant.constant_names, scenario.constants, strict=True))
    if args.alpha is not None:
        alpha = args.alpha
    theta = dict(zip(plant.theta_names, plant.theta, strict=True))
    settable = (*plant.constant_names, *plant.theta_names)
    for text in args.set:
        name, value = parse_setting(text, settable)
        (constants if name in constants else theta)[name] = value
    x0 = None if args.x0 is None else finite_values("--x0", args.x0, plant.n, MAX_STATE)
    sweep = parse_sweep(args.sweep, parameter_names(plant)) if args.sweep else None
    if sweep is not None and sweep[1].size > MAX_CELLS:
        raise FomcInputError("--sweep COUNT", sweep[1].size, f"an integer in [2, {MAX_CELLS}] "
                             "(as many values as a study's sweep may have cells)")  # fmt: skip
    if args.no_test and sweep is None:
        raise FomcInputError("--no-test", True, "with --sweep (else there is nothing to run)")
    with named_as_options(OPTIONS):
        _check_grid(plant, constants, theta, alpha, x0, args, sweep)
    out = claim(Path(args.out) if args.out is not None else Path("runs/chaos") / plant.name,
                COMMAND)  # fmt: skip
    planned = [] if args.no_test else ["verdict.json"]
    if not args.no_test and not args.no_instruments:
        planned.append("instruments.png")
    if sweep is not None:
        planned += [f"bifurcation_{sweep[0]}.png", f"bifurcation_{sweep[0]}.csv"]

    def run() -> int:
        with named_as_options(OPTIONS):
            return _run(plant, scenario_name, alpha, constants, theta, x0, sweep, args, out,
                        planned, stream)  # fmt: skip

    return run


def _run(plant, scenario_name, alpha, constants, theta, x0, sweep, args, out, planned,
         stream) -> int:  # fmt: skip
    fixed = ", ".join(f"{k} = {v:g}" for k, v in constants.items())
    start = plant.initial_state if x0 is None else x0
    label = f"scenario {scenario_name}, " if scenario_name else ""
    if label and (args.set or args.alpha is not None):
        label = f"scenario {scenario_name} with overrides, "
    print(f"{plant.name} ({label}alpha = {alpha:g}, {fixed}, x(0) = {list(start)})", file=stream)
    written = []
    if not args.no_test:
        verdict = chaos_test(
            plant, alpha=alpha, constants=constants, theta=theta, initial_state=x0, dt=args.dt,
            t_end=args.t_end, transient=args.transient, pairs=args.pairs,
        )  # fmt: skip
        print(f"verdict: {verdict.verdict} (chaotic: {verdict.chaotic})", file=stream)
        print(f"reason: {verdict.reason}", file=stream)
        slopes = ", ".join(f"{s:.3g}" for s in verdict.lyapunov_slopes)
        counts = ", ".join(f"{k}: {v}" for k, v in verdict.status_counts.items())
        print(
            f"lambda per pair [1/s]: {slopes}; K per trajectory: "
            f"{', '.join(f'{k:.2f}' for k in verdict.k_values)} ({verdict.k_samples} samples "
            f"every {verdict.k_sample_interval:.4g} s); status: {counts}",
            file=stream,
        )
        document = verdict.to_dict()
        document["scenario"] = scenario_name
        instruments = None
        if not args.no_instruments:
            instruments = _instruments(plant, alpha, constants, theta, x0, args, stream)
            document["zero_one_spread"] = instruments[0].to_dict()
            document["lyapunov_windows"] = instruments[1] and instruments[1].to_dict()
        out.begin(planned)
        written.append(write_json(out.path / "verdict.json", document))
        if instruments is not None:
            from fomc.plots.chaos import plot_instruments

            written.append(plot_instruments(*instruments, out.path / "instruments.png",
                                            title=f"{plant.name}, alpha = {alpha:g}"))  # fmt: skip
    if sweep is not None:
        from fomc.plots.chaos import plot_bifurcation

        name, values = sweep
        base_constants = {k: v for k, v in constants.items() if k != name}
        result = bifurcation(
            plant, name, values, alpha=alpha, constants={**constants, **base_constants},
            theta=theta, initial_state=x0, dt=args.dt, t_end=args.sweep_t_end,
            transient=args.sweep_transient,
        )  # fmt: skip
        stopped = sum(any(s != "OK" for s in row) for row in result.status)
        print(f"bifurcation over {name}: {values.size} values, {stopped} with a stopped "
              f"trajectory", file=stream)  # fmt: skip
        out.begin(planned)
        written += [plot_bifurcation(result, out.path / f"bifurcation_{name}.png"),
                    result.to_csv(out.path / f"bifurcation_{name}.csv")]  # fmt: skip
    for path in out.finish(written):
        print(f"wrote {path}", file=stream)
    return 0


def _instruments(plant, alpha, constants, theta, x0, args, stream):
    """The 0-1 test over ``--trajectories`` independent trajectories (one engine call), then the
    Lyapunov windows started from their states at the transient (a second call)."""
    from fomc.analysis.chaos import zero_one_spread
    from fomc.analysis.lyapunov import lyapunov_exponent

    spread = zero_one_spread(
        plant, alpha=alpha, constants=constants, theta=theta, initial_state=x0, dt=args.dt,
        t_end=args.t_end, transient=args.transient, trajectories=args.trajectories,
    )  # fmt: skip
    print(f"0-1 test over {args.trajectories} trajectories: {spread.verdict}: {spread.reason}",
          file=stream)  # fmt: skip
    ok = np.all(np.isfinite(spread.starts), axis=1)
    if ok.sum() < 2:  # a trajectory that stopped is data: no windows to start from
        print(f"Lyapunov exponent: no windows ({int((~ok).sum())} of {ok.size} trajectories "
              f"stopped before t = {args.transient:g} s)", file=stream)  # fmt: skip
        return spread, None
    windows = lyapunov_exponent(
        plant, alpha=alpha, constants=constants, theta=theta, dt=args.dt,
        starts=spread.starts[ok], window=args.window, seed_time=args.transient,
    )  # fmt: skip
    print(f"Lyapunov exponent, windows from the states at t = {args.transient:g} s: "
          f"{windows.describe()}", file=stream)  # fmt: skip
    return spread, windows


def run_command(args: argparse.Namespace, stream: Any = None) -> int:
    """``fomc chaos``: print the verdict and its reason, write verdict.json (and the diagram)."""
    return prepare_command(args, stream)()
