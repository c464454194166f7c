"""A file or folder that is not what fomc needs there, said in one line naming the path; the
checks of an output folder's path; the atomic write whose error names its file.

Shared by a study's results store (:mod:`fomc.study.store`) and the output folders of the other
commands (:mod:`fomc.io.output_folder`), and by the figures of both; they live here, below both,
so that neither the plots nor the output folders import the study layer.
"""

from __future__ import annotations

import os
from pathlib import Path

from fomc.errors import FomcInputError
from fomc.io.json_output import write_atomic


class StoreError(FomcInputError):
    """A file or folder that is not what fomc needs there: ``PATH: what is wrong (what to do)``."""

    def __init__(self, path: str | Path, problem: str, remedy: str) -> None:
        super().__init__(str(path), problem, remedy)
        self.args = (f"{short_path(path)}: {problem} ({remedy})",)


def short_path(path: str | Path, limit: int = 200) -> str:
    """A path as printed in one error line: a 5,000-character name is cut in the middle."""
    text = str(path)
    return text if len(text) <= limit else f"{text[: limit // 2]}...{text[-limit // 2 :]}"


def write_file(path: str | Path, write) -> Path:
    """``write(temporary)`` then rename onto ``path`` (:func:`fomc.io.json_output.write_atomic`:
    on a failure the temporary is removed and ``path`` keeps what it held), with the path named in
    the error: pyarrow's and matplotlib's ``OSError`` of a full disk names no file."""
    try:
        return write_atomic(path, write)
    except OSError as error:
        if error.filename is not None:
            raise
        raise OSError(error.errno, error.strerror or first_line(error), str(path)) from error


def write_text(path: str | Path, text: str) -> Path:
    """``text`` (UTF-8) into ``path`` atomically, the path named in an error (write_file)."""
    return write_file(path, lambda temporary: Path(temporary).write_text(text, encoding="utf-8"))


def first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return short_path(text[0], 160) if text else "no message"


def check_folder_path(out: Path) -> None:
    """Refuse, as one StoreError naming the path, an output folder path that fomc could not
    create or write: a file, a path below a file, a folder (or the nearest existing parent of a
    missing one) fomc may not write to. Writes nothing. (Also used by ``fomc simulate``, ``upo``,
    ``chaos`` and ``example``: :mod:`fomc.io.output_folder`.)"""
    for parent in reversed(out.parents):  # the first ancestor that is a file blocks the path
        if parent.exists() and not parent.is_dir():
            raise StoreError(out, f"below {short_path(parent)}, which is a file",
                             "--out must be a folder path")  # fmt: skip
    if out.exists() and not out.is_dir():
        raise StoreError(out, "a file, not a folder", "--out must be a folder path")
    existing = next(p for p in (out, *out.parents) if p.exists()) if not out.exists() else out
    if not os.access(existing, os.W_OK | os.X_OK):
        raise StoreError(existing, "fomc may not write here (permission denied)",
                         "a folder you can write to (--out)")  # fmt: skip
