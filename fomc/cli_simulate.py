"""Command-line wiring of ``fomc simulate`` and ``fomc upo``: options -> config -> library."""

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from fomc.errors import FomcInputError
from fomc.json_output import write_json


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
    """``["adaptive.mu=1", "constants.omega=2"]`` -> ``{"adaptive": {"mu": 1.0}, ...}``."""
    out: dict[str, dict[str, object]] = {}
    for item in items:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise FomcInputError(
                "--set", item, "GROUP.NAME=VALUE, e.g. adaptive.mu=1 or constants.omega=2"
            )
        key, value = item.split("=", 1)
        group, name = key.split(".", 1)
        out.setdefault(group, {})[name] = parse_value(value)
    return out


def parse_memory(text: str) -> str | dict:
    """``full``, ``compressed`` or ``compressed:TOLERANCE`` as a memory specification."""
    kind, _, tolerance = text.partition(":")
    if not tolerance:
        return kind  # the engine names the allowed kinds if this is none of them
    try:
        value = float(tolerance)
    except ValueError:
        raise FomcInputError("--memory", text, "full, compressed or compressed:1e-10") from None
    return {"kind": kind, "tolerance": value}


def add_common(parser: argparse.ArgumentParser) -> None:
    from fomc.plants import plant_names

    parser.add_argument("--system", default="duffing", help=f"plant: {', '.join(plant_names())}")
    parser.add_argument(
        "--scenario", default="paper", help="the plant's named scenario (default paper)"
    )
    parser.add_argument("--alpha", type=float, help="order (default: the scenario's)")
    parser.add_argument("--period", type=float, help="UPO period T [s] (default: the scenario's)")
    parser.add_argument("--harmonics", type=int, default=32, help="harmonics of the orbit search")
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
    simulate.add_argument("--t-end", type=float, default=150.0, help="final time [s] (default 150)")
    simulate.add_argument(
        "--dt", type=float, help="requested step [s] (adjusted to T / round(T / dt))"
    )
    simulate.add_argument(
        "--tolerance", type=float, default=0.05, help="convergence tolerance (default 0.05)"
    )
    simulate.add_argument("--no-disturbance", action="store_true", help="d(t) = 0")
    simulate.add_argument(
        "--save-every", type=int, default=4, help="keep every k-th step in the time series"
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
    simulate.add_argument("--trajectory", type=int, help="with --from: the trajectory index")
    simulate.add_argument("--controller", help="with --from: the controller's name in the study")
    simulate.add_argument("--cell", type=int, default=0, help="with --from: the sweep cell")

    upo = commands.add_parser("upo", help="find the period-T orbits of a plant and draw them")
    add_common(upo)
    upo.add_argument("--out", type=Path, help="output folder (default runs/upo/SYSTEM)")
    upo.add_argument("--no-cache", action="store_true", help="recompute even if cached")


def _plant_overrides(plant, scenario, overrides):
    """``--set constants.*`` / ``theta.*`` as full tuples, None where nothing was set."""
    from fomc.plants.base import named_values

    constants, theta = overrides.pop("constants", None), overrides.pop("theta", None)
    if constants:
        constants = named_values("constants", plant.constant_names, scenario.constants, constants)
    if theta:
        theta = named_values("theta", plant.theta_names, plant.theta, theta)
    return constants or None, theta or None


def run_simulate(args: argparse.Namespace) -> int:
    from fomc.controllers import controller_class
    from fomc.disturbance import Disturbance
    from fomc.plants import get_plant
    from fomc.simulate import SimulationConfig, simulate

    if args.from_store is not None:
        return _replay(args)
    plant = get_plant(args.system)
    scenario = plant.scenario(args.scenario)
    overrides = parse_settings(args.set)
    constants, theta = _plant_overrides(plant, scenario, overrides)
    controllers = []
    for name in [n.strip() for n in args.controllers.split(",") if n.strip()]:
        cls = controller_class(name)
        options = overrides.pop(name, {})
        known = {f.name for f in fields(cls)}
        for key in options:
            if key not in known:
                raise FomcInputError(f"{name}.{key}", options[key], ", ".join(sorted(known)))
        controllers.append(cls(**options))
    if overrides:
        group = next(iter(overrides))
        raise FomcInputError(
            f"--set {group}.*", group, "constants, theta, or one of the chosen controllers"
        )
    config = SimulationConfig(
        system=plant.name,
        scenario=scenario.name,
        controllers=tuple(controllers),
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
    if args.save_every < 1:
        raise FomcInputError("--save-every", args.save_every, "an integer >= 1")
    result = simulate(config, progress=lambda m: print(m, file=sys.stderr))
    out = args.out or Path("runs/simulate") / plant.name
    print(result.summary())
    for path in result.write(out, plot=not args.no_plot):
        print(f"wrote {path}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from fomc.simulate import simulate
    from fomc.study.replay import replay_config

    if args.trajectory is None or args.controller is None:
        raise FomcInputError("--from", str(args.from_store), "with --trajectory I --controller C")
    config = replay_config(
        args.from_store, cell=args.cell, trajectory=args.trajectory, controller=args.controller
    )
    result = simulate(config, progress=lambda m: print(m, file=sys.stderr))
    out = args.out or Path(args.from_store) / "replay" / (
        f"cell{args.cell}_trajectory{args.trajectory}_{args.controller}"
    )
    print(result.summary())
    for path in result.write(out, plot=not args.no_plot):
        print(f"wrote {path}")
    return 0


def run_upo(args: argparse.Namespace) -> int:
    from fomc.orbits import find_orbits
    from fomc.orbits.plot import plot_orbits
    from fomc.plants import get_plant

    plant = get_plant(args.system)
    scenario = plant.scenario(args.scenario)
    constants, theta = _plant_overrides(plant, scenario, parse_settings(args.set))
    search = find_orbits(
        plant,
        alpha=scenario.alpha if args.alpha is None else args.alpha,
        period=scenario.period if args.period is None else args.period,
        theta=theta,
        constants=constants or scenario.constants,
        harmonics=args.harmonics,
        rule=args.rule,
        rule_field="--rule",
        use_cache=not args.no_cache,
    )
    print(search.table())
    if search.from_cache:
        print("(from the cache; --no-cache recomputes)")
    out = args.out or Path("runs/upo") / plant.name
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "orbits.json", search.to_dict(), indent=1)
    print(f"wrote {out / 'orbits.json'}")
    print(f"wrote {plot_orbits(search, out / 'orbits.png')}")
    return 0 if search.target_index is not None else 1


__all__ = ["configure", "run_simulate", "run_upo"]
