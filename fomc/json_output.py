"""Strict JSON for the files people and other tools read (metrics.json, orbits.json, verdict.json).

Python's json module writes NaN and Infinity, which JSON does not have; here they become null, and
NumPy scalars and arrays become plain numbers and lists. (The orbit cache keeps Python's own
format: it is read back only by fomc, which needs the infinities.)

Every file goes through :func:`write_atomic`: written beside its target as ``.NAME.PID.tmp`` and
renamed over it, so a reader (or a resumed run) sees the old file or the new one, never a part.
"""

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` with dicts, sequences and arrays made plain and non-finite numbers made None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


def temporary_path(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place (same folder: rename is atomic)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_atomic(path: str | Path, write) -> Path:
    """``write(temporary)`` then rename onto ``path``; on any failure (a full disk, Ctrl-C) the
    temporary file is removed and ``path`` keeps what it held before."""
    path = Path(path)
    temporary = temporary_path(path)
    try:
        write(temporary)
        with open(temporary, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to a temporary file beside ``path`` and rename it onto ``path``: a
    reader sees the old file or the new one, never a part; on a failure (a full disk) the
    temporary file is removed and ``path`` is left as it was."""
    return write_atomic(Path(path), lambda temporary: temporary.write_text(text, encoding="utf-8"))


def write_json(path: Path, value: Any, *, indent: int = 2) -> Path:
    """Write ``plain(value)`` as strict JSON (``allow_nan=False``) and a final newline, atomically
    (:func:`write_text_atomic`)."""
    text = json.dumps(plain(value), indent=indent, allow_nan=False, default=str) + "\n"
    return write_text_atomic(Path(path), text)
