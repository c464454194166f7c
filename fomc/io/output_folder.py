"""Output folders of ``fomc simulate``, ``upo``, ``chaos`` and ``example``: whose files are whose.

A command writes into its folder (``--out``) only when the folder is missing, empty (but for
fomc's own temporary files), or holds the marker ``fomc-output.json`` of the same command::

    {"fomc_output": 1, "command": "simulate", "files": ["timeseries.parquet", "metrics.json", ...]}

The marker lists the files the command wrote, by name, inside the folder. A rerun replaces the
files it writes again and deletes the files of its earlier run that it does not write this time
(a ``k_hat.png`` of an adaptive run, rerun with the linear controller only); any other file in the
folder stays as it is. A folder that holds files and no marker (the user's files, a study's results
store, another command's output) is refused with one line, before anything is computed.

A study's results store has its own marker (``manifest.json``, :mod:`fomc.study.store`); the
path checks (a file, below a file, read-only) are shared with it:
:func:`fomc.io.files.check_folder_path`.

Order of a run, so that one killed half-way leaves a folder the next run still recognises as its
own: :func:`claim` (checks only, writes nothing) -> :meth:`OutputFolder.begin` (the marker lists
the earlier run's files and every file this run may write) -> each file written atomically
(:func:`fomc.io.json_output.write_atomic`) -> :meth:`OutputFolder.finish` (the earlier or planned
files not written this time are deleted; the marker lists exactly what was written).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from fomc.io.files import StoreError, check_folder_path
from fomc.io.json_output import is_temporary, write_json

MARKER_FILE = "fomc-output.json"
MARKER = "fomc_output"
FORMAT = 1
_REMEDY = "another --out, or an empty folder"


def _plain_name(name: object) -> bool:
    """A file name directly inside the folder (a marker's list is not trusted further)."""
    return isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name


@dataclass(frozen=True)
class OutputFolder:
    """A folder ``command`` may write: ``earlier`` are the files its marker lists (none for a new
    or empty folder)."""

    path: Path
    command: str
    earlier: tuple[str, ...] = ()

    def begin(self, planned: Iterable[str]) -> None:
        """Create the folder, remove fomc's stale temporary files in it, and write the marker
        listing the earlier files and every file of ``planned`` (names) this run may write."""
        self.path.mkdir(parents=True, exist_ok=True)
        for entry in self.path.iterdir():
            if is_temporary(entry):
                entry.unlink(missing_ok=True)
        names = list(dict.fromkeys([*self.earlier, *planned]))
        self._write_marker(names)

    def finish(self, written: Iterable[Path]) -> list[Path]:
        """Delete the files of the earlier run (and of the plan) that this run did not write,
        write the marker listing ``written`` (paths inside the folder), return ``written``."""
        written = [Path(path) for path in written]
        names = [path.name for path in written if path.parent.resolve() == self.path.resolve()]
        marker = self._read_names()
        for name in [*self.earlier, *marker]:
            if name not in names and name != MARKER_FILE:
                (self.path / name).unlink(missing_ok=True)
        self._write_marker(names)
        return written

    def _read_names(self) -> list[str]:
        try:
            value = json.loads((self.path / MARKER_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return []
        files = value.get("files") if isinstance(value, dict) else None
        return [name for name in files if _plain_name(name)] if isinstance(files, list) else []

    def _write_marker(self, names: list[str]) -> None:
        write_json(self.path / MARKER_FILE, {MARKER: FORMAT, "command": self.command,
                                             "files": names}, indent=1)  # fmt: skip


def claim(out: str | Path, command: str) -> OutputFolder:
    """Check that ``fomc COMMAND`` may write its output into ``out``; writes nothing. Refused,
    each as one :class:`~fomc.io.files.StoreError` naming the path: a file, a path below a
    file, a folder fomc may not write to, a folder holding files and no ``fomc-output.json``, a
    marker of another command, a damaged marker."""
    out = Path(out)
    check_folder_path(out)
    if not out.exists() or all(is_temporary(entry) for entry in out.iterdir()):
        return OutputFolder(out, command)
    marker = out / MARKER_FILE
    if not marker.is_file():
        raise StoreError(out, f"holds files and no {MARKER_FILE}: fomc {command} writes only into "
                         "an empty folder or one of its own earlier outputs", _REMEDY)  # fmt: skip
    try:
        value = json.loads(marker.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        value = None
    if not (isinstance(value, dict) and value.get(MARKER) == FORMAT
            and isinstance(value.get("files"), list)):  # fmt: skip
        raise StoreError(marker, "not a fomc output marker (damaged or edited): fomc cannot tell "
                         "which files in this folder it wrote", _REMEDY)  # fmt: skip
    if value.get("command") != command:
        raise StoreError(out, f"holds the output of fomc {value.get('command')}, not of fomc "
                         f"{command}", _REMEDY)  # fmt: skip
    names = tuple(name for name in value["files"] if _plain_name(name) and name != MARKER_FILE)
    return OutputFolder(out, command, names)
