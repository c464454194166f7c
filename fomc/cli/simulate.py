"""Command-line wiring of ``fomc simulate`` and ``fomc upo``: options -> config -> library."""

import argparse
import math
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from fomc.cli.checks import lookup, named_as_options, real, whole
from fomc.errors import FomcInputError
from fomc.io.json_output import write_json


def parse_value(text: str):
    """'1.5' -> 1.5, '1,2' -> (1.0, 2.0), 'true' -> True, 'sat' -> 'sat', 'none' -> None."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    try:
        if "," in text:
            return tuple(float(v) for v in text.split(",") if v.strip())
        return float(text)
    except ValueError:
        return text


def parse_settings(items: list[str]) -> dict[str, dict[str, object]]:
    """``["adaptive.mu=1", "constants.omega=2"]`` -> ``{"adaptive": {"mu": 1.0}, ...}``; a
    malformed item (no '=', no GROUP.NAME, a number beyond the float range) is a FomcInputError
    naming it."""
    out: dict[str, dict[str, object]] = {}
    for item in items:
        key, sep, text = item.partition("=")
        group, dot, name = key.strip().partition(".")
        if not (sep and dot and group and name and name.isidentifier()):
            raise FomcInputError(
                "--set", item, "GROUP.NAME=VALUE, e.g. adaptive.mu=1 or constants.omega=2"
            )
        value = parse_value(text)
        numbers = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, float) and not math.isfinite(v) for v in numbers):
            raise FomcInputError(f"--set {key.strip()}", text, "finite numbers")
        if name in out.get(group, {}):
            raise FomcInputError(f"--set {key.strip()}", text, "each GROUP.NAME at most once")
        out.setdefault(group, {})[name] = value
    return out


def parse_memory(text: str) -> str | dict:
    """``full``, ``compressed`` or ``compressed:TOLERANCE`` as a memory specification (the kind
    and the tolerance's range are checked by the engine's :func:`~fomc.engine.memory_strategy`
    before the run)."""
    kind, _, tolerance = text.partition(":")
    if not tolerance:
        return kind  # the engine names the allowed kinds if this is none of them
    try:
        value = float(tolerance)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"got {text!r}; allowed: full, compressed or compressed:TOLERANCE (e.g. 1e-10)"
        ) from None
    return {"kind": kind, "tolerance": value}


def add_common(parser: argparse.ArgumentParser) -> None:
    from fomc.model.plants import plant_names

    parser.add_argument("--system", default="duffing", help=f"plant: {', '.join(plant_names())}")
    parser.add_argument(
        "--scenario", default="paper", help="the plant's named scenario (default paper)"
    )
    parser.add_argument("--alpha", type=real, help="order (default: the scenario's)")
    parser.add_argument("--period", type=real, help="UPO period T [s] (default: the scenario's)")
    parser.add_argument("--harmonics", type=whole, default=32, help="harmonics of the orbit search")
    parser.add_argument(
        "--rule", default="shadowed", help="target orbit rule: shadowed, largest, smallest, index:K"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="GROUP.NAME=VALUE",
        help="override: constants.NAME, theta.NAME, or CONTROLLER.FIELD (repeatable)",
    )


def configure(commands) -> None:
    simulate = commands.add_parser("simulate", help="one plant, one scenario, several controllers")
    add_common(simulate)
    simulate.add_argument(
        "--controllers",
        default="adaptive,linear",
        help="comma-separated: adaptive, linear, pyragas, none (default adaptive,linear)",
    )
    simulate.add_argument("--t-end", type=real, default=150.0, help="final time [s] (default 150)")
    simulate.add_argument(
        "--dt", type=real, help="requested step [s] (adjusted to T / round(T / dt))"
    )
    simulate.add_argument(
        "--tolerance", type=real, default=0.05, help="convergence tolerance (default 0.05)"
    )
    simulate.add_argument("--no-disturbance", action="store_true", help="d(t) = 0")
    simulate.add_argument(
        "--save-every", type=whole, default=4, help="keep every k-th step in the time series"
    )
    simulate.add_argument(
        "--memory",
        type=parse_memory,
        default="full",
        help="engine memory: full (default), compressed (tolerance 1e-10) or compressed:TOLERANCE",
    )
    simulate.add_argument("--out", type=Path, help="output folder (default runs/simulate/SYSTEM)")
    simulate.add_argument("--no-plot", action="store_true", help="skip the figures")
    simulate.add_argument(
        "--from", dest="from_store", type=Path,
        help="replay one trajectory of a study's results folder (with --trajectory, --controller)",
    )  # fmt: skip
    simulate.add_argument("--trajectory", type=whole, help="with --from: the trajectory index")
    simulate.add_argument("--controller", help="with --from: the controller's name in the study")
    simulate.add_argument("--cell", type=whole, default=0, help="with --from: the sweep cell")

    upo = commands.add_parser("upo", help="find the period-T orbits of a plant and draw them")
    add_common(upo)
    upo.add_argument("--out", type=Path, help="output folder (default runs/upo/SYSTEM)")
    upo.add_argument("--no-cache", action="store_true", help="recompute even if cached")


#: Library field -> the option that sets it (errors of fomc.apps.simulate named as the user
#: typed them).
SIMULATE_OPTIONS = {
    "system": "--system", "scenario": "--scenario", "alpha": "--alpha", "period": "--period",
    "dt": "--dt", "t_end": "--t-end", "tolerance": "--tolerance", "save_every": "--save-every",
    "orbit_rule": "--rule", "harmonics": "--harmonics", "memory.kind": "--memory",
    "memory.tolerance": "--memory", "controllers": "--controllers",
    "constants": "--set constants", "theta": "--set theta",
}  # fmt: skip


def _plant_overrides(plant, scenario, overrides):
    """``--set constants.*`` / ``theta.*`` as full tuples, None where nothing was set."""
    from fomc.model.plants.base import named_values

    constants, theta = overrides.pop("constants", None), overrides.pop("theta", None)
    with named_as_options({"constants": "--set constants", "theta": "--set theta"}):
        if constants:
            constants = named_values(
                "constants", plant.constant_names, scenario.constants, constants
            )
        if theta:
            theta = named_values("theta", plant.theta_names, plant.theta, theta)
    return constants or None, theta or None


def _controllers(args: argparse.Namespace, overrides: dict) -> tuple:
    """The ``--controllers`` list with their ``--set NAME.FIELD`` settings (not yet checked
    against the plant: :func:`fomc.apps.simulate.check_config` does that)."""
    from fomc.model.controllers import controller_class, controller_names
    from fomc.study.config import MAX_CONTROLLERS

    names = [n.strip() for n in args.controllers.split(",") if n.strip()]
    if not names or len(names) != len(set(names)) or len(names) > MAX_CONTROLLERS:
        raise FomcInputError("--controllers", args.controllers,
                             f"distinct names among {', '.join(controller_names())}")  # fmt: skip
    controllers = []
    for name in names:
        cls = lookup("--controllers", controller_class, name)
        options = overrides.pop(name, {})
        known = {f.name for f in fields(cls)}  # t_on too: a switch-on of its own (reports/paper)
        for key in options:
            if key not in known:
                raise FomcInputError(f"--set {name}.{key}", options[key], ", ".join(sorted(known)))
        try:
            controllers.append(cls(**options))
        except (TypeError, ValueError, OverflowError) as error:  # a type the settings refuse
            raise FomcInputError(f"--set {name}.*", options, f"valid settings ({error})") from None
    if overrides:
        group = next(iter(overrides))
        raise FomcInputError(
            f"--set {group}.*", group, "constants, theta, or one of the chosen controllers"
        )
    return tuple(controllers)


def _out(args: argparse.Namespace, default: Path, command: str):
    """The output folder (``--out`` or ``default``), claimed for ``command``: refused before the
    run if fomc may not write there."""
    from fomc.io.output_folder import claim

    return claim(args.out or default, command)


def prepare_simulate(args: argparse.Namespace) -> Callable[[], int]:
    """Check every option of ``fomc simulate`` and its output folder (no Taichi, nothing
    written); return the run."""
    from fomc.apps.simulate import COMMAND, SimulationConfig, check_config
    from fomc.model.disturbance import Disturbance
    from fomc.model.plants import get_plant

    if args.from_store is not None:
        return _prepare_replay(args)
    for option in ("trajectory", "controller"):
        if getattr(args, option) is not None:
            raise FomcInputError(f"--{option}", getattr(args, option), "only with --from STORE")
    plant = lookup("--system", get_plant, args.system)
    scenario = lookup("--scenario", plant.scenario, args.scenario)
    overrides = parse_settings(args.set)
    constants, theta = _plant_overrides(plant, scenario, overrides)
    controllers = _controllers(args, overrides)
    config = SimulationConfig(
        system=plant.name,
        scenario=scenario.name,
        controllers=controllers,
        alpha=args.alpha,
        period=args.period,
        constants=constants,
        theta=theta,
        dt=args.dt,
        t_end=args.t_end,
        tolerance=args.tolerance,
        orbit_rule=args.rule,
        harmonics=args.harmonics,
        disturbance=Disturbance() if args.no_disturbance else None,
        save_every=args.save_every,
        memory=args.memory,
    )
    options = {**SIMULATE_OPTIONS, **{c.name: f"--set {c.name}" for c in controllers}}
    with named_as_options(options):
        check_config(config)
    out = _out(args, Path("runs/simulate") / plant.name, COMMAND)
    return lambda: _simulate_and_write(config, out.path, plot=not args.no_plot)


def _simulate_and_write(config, out: Path, *, plot: bool) -> int:
    from fomc.apps.simulate import simulate

    result = simulate(config)  # its messages are logged: fomc.cli.messages shows them
    print(result.summary())
    for path in result.write(out, plot=plot):
        print(f"wrote {path}")
    return 0


def _prepare_replay(args: argparse.Namespace) -> Callable[[], int]:
    from fomc.apps.simulate import COMMAND, SimulationConfig, check_config
    from fomc.study.replay import replay_config

    if args.trajectory is None or args.controller is None:
        raise FomcInputError("--from", str(args.from_store), "with --trajectory I --controller C")
    for option, value in (("--cell", args.cell), ("--trajectory", args.trajectory)):
        if value < 0:  # the store's study names the upper end (replay_config)
            raise FomcInputError(option, value, "an integer >= 0")
    if args.set:
        raise FomcInputError("--set", args.set, "nothing with --from: the store's study decides")
    with named_as_options(REPLAY_OPTIONS):
        setup = replay_config(
            args.from_store, cell=args.cell, trajectory=args.trajectory, controller=args.controller
        )
    config = SimulationConfig.from_setup(setup, save_every=1)  # the study row's run, every step
    check_config(config)
    out = _out(args, Path(args.from_store) / "replay" / (
        f"cell{args.cell}_trajectory{args.trajectory}_{args.controller}"), COMMAND)  # fmt: skip
    return lambda: _simulate_and_write(config, out.path, plot=not args.no_plot)


def run_simulate(args: argparse.Namespace) -> int:
    """``fomc simulate`` from parsed arguments (the engine already started)."""
    return prepare_simulate(args)()


#: Arguments of :func:`fomc.study.replay.replay_config` -> options of fomc simulate --from.
REPLAY_OPTIONS = {"cell": "--cell", "trajectory": "--trajectory", "controller": "--controller"}
#: Library field -> option of fomc upo (dt: the orbit search's step follows from --period).
UPO_OPTIONS = {"alpha": "--alpha", "period": "--period", "dt": "--period",
               "harmonics": "--harmonics", "orbit_rule": "--rule",
               "constants": "--set constants", "theta": "--set theta"}  # fmt: skip
UPO_COMMAND = "upo"
UPO_FILES = ("orbits.json", "orbits.png", "stability.json")


def prepare_upo(args: argparse.Namespace) -> Callable[[], int]:
    """Check every option of ``fomc upo`` and its output folder (no Taichi, nothing written);
    return the run."""
    from fomc.model.plants import get_plant
    from fomc.model.setup import resolve_setup

    plant = lookup("--system", get_plant, args.system)
    scenario = lookup("--scenario", plant.scenario, args.scenario)
    overrides = parse_settings(args.set)
    constants, theta = _plant_overrides(plant, scenario, overrides)
    if overrides:
        raise FomcInputError(f"--set {next(iter(overrides))}.*", args.set, "constants, theta")
    with named_as_options(UPO_OPTIONS):
        # the checks of fomc simulate, on the same plant and period; the orbits are the model's:
        # --set theta is the theta they assume
        setup = resolve_setup(
            plant, scenario=scenario.name, alpha=args.alpha, period=args.period,
            constants=constants, theta=theta, nominal_theta=theta, harmonics=args.harmonics,
            orbit_rule=args.rule,
        )  # fmt: skip
    out = _out(args, Path("runs/upo") / plant.name, UPO_COMMAND)

    def run() -> int:
        from fomc.orbits import find_orbits
        from fomc.plots.orbits import plot_orbits

        search = find_orbits(
            plant, alpha=setup.alpha, period=setup.period, theta=setup.nominal_theta,
            constants=setup.constants, harmonics=setup.harmonics, rule=setup.orbit_rule,
            rule_field="--rule", dt=setup.dt_requested, use_cache=not args.no_cache,
        )  # fmt: skip
        from fomc.analysis.floquet import stability_of_search, stability_table

        print(search.table())
        if search.from_cache:
            print("(from the cache; --no-cache recomputes)")
        stability = stability_of_search(plant, search)
        print(stability_table(search, stability))
        out.begin(UPO_FILES)
        written = [write_json(out.path / "orbits.json", search.to_dict(), indent=1),
                   plot_orbits(search, out.path / "orbits.png"),
                   write_json(out.path / "stability.json",
                              [result.to_dict() for result in stability], indent=1)]  # fmt: skip
        for path in out.finish(written):
            print(f"wrote {path}")
        return 0 if search.target_index is not None else 1

    return run


def run_upo(args: argparse.Namespace) -> int:
    """``fomc upo`` from parsed arguments (the engine already started)."""
    return prepare_upo(args)()


__all__ = ["configure", "prepare_simulate", "prepare_upo", "run_simulate", "run_upo"]
