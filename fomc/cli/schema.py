"""``fomc schema [--plant P] [--controller K] [--json]``: every field of a study file, with its
kind, default, unit and allowed range (:mod:`fomc.study.schema`); ``fomc new NAME --plant P``: a
commented starter study that validates (:mod:`fomc.study.starter`). Neither starts Taichi."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from fomc.errors import FomcInputError
from fomc.io.files import short_path


def configure(commands) -> None:
    schema = commands.add_parser(
        "schema", help="every field of a study file: kind, default, unit, allowed range"
    )
    schema.add_argument("--plant", help="show the defaults, scenarios and sampled quantities of "
                        "this plant")  # fmt: skip
    schema.add_argument("--controller", help="show this controller kind's settings only")
    schema.add_argument("--json", action="store_true", help="the schema as JSON")
    new = commands.add_parser("new", help="write a commented starter study that validates")
    new.add_argument("name", help="the study's name (letters, digits, _ - .)")
    new.add_argument("--plant", default="duffing", help="the plant (default duffing)")
    new.add_argument("--scenario", help="the plant's scenario (default: its default one)")
    new.add_argument("--out", type=Path, help="the file to write (default NAME.toml here; a "
                     "folder: NAME.toml in it); an existing file is never replaced")  # fmt: skip


def _plant(name: str | None, option: str = "--plant"):
    from fomc.model.plants import get_plant, plant_names

    if name is None:
        return None
    if name not in plant_names():
        raise FomcInputError(option, name, " or ".join(repr(p) for p in plant_names()))
    return get_plant(name)


def run_schema(args: argparse.Namespace) -> int:
    from fomc.model.controllers import controller_names
    from fomc.study import schema

    plant = _plant(args.plant)
    if args.controller is not None and args.controller not in controller_names():
        raise FomcInputError("--controller", args.controller,
                             " or ".join(repr(k) for k in controller_names()))  # fmt: skip
    if args.json:
        print(json.dumps(schema.as_data(plant), indent=1))
    else:
        print(schema.text(plant, args.controller), end="")
    return 0


def run_new(args: argparse.Namespace) -> int:
    from fomc.study.starter import starter

    try:
        text = starter(args.name, args.plant, args.scenario)
    except FomcInputError as error:  # the library names its arguments; say the options
        option = {"name": "NAME", "plant": "--plant", "scenario": "--scenario"}[error.field]
        raise FomcInputError(option, error.given, error.allowed) from None
    target = args.out if args.out is not None else Path(f"{args.name}.toml")
    if target.is_dir():
        target = target / f"{args.name}.toml"
    write_new(target, text, "--out" if args.out is not None else "NAME")
    print(f"wrote {short_path(target)}: check it with `fomc validate {short_path(target)}`, "
          f"run it with `fomc run {short_path(target)}`")
    return 0


def write_new(target: Path, text: str, option: str = "--out") -> None:
    """Write ``text`` to ``target`` whole or not at all, never over an existing file: written
    under a temporary name, then linked to ``target`` (which fails if it exists). A refusal
    names ``option``, the argument that chose ``target``."""
    exists = "a file that does not exist yet (fomc new never replaces a file)"
    if target.exists() or target.is_symlink():
        raise FomcInputError(option, short_path(target), exists)
    folder = target.parent
    if not folder.is_dir():
        raise FomcInputError(option, short_path(target), "a file in an existing folder")
    handle, temporary = tempfile.mkstemp(prefix=".fomc-new-", suffix=".toml", dir=folder)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        try:
            os.link(temporary, target)
        except FileExistsError:
            raise FomcInputError(option, short_path(target), exists) from None
        except OSError:  # a file system without hard links: create it exclusively
            with open(target, "x", encoding="utf-8") as stream:
                stream.write(text)
    finally:
        os.unlink(temporary)
