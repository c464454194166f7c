"""Strict JSON for the files people and other tools read (metrics.json, orbits.json, verdict.json,
fomc-output.json, a study's manifest.json, the golden files of ``fomc regress``).

One encoding of the numbers JSON does not have, in every one of these files (Python's json module
would write ``Infinity`` and ``NaN``, which strict JSON readers refuse):

* ``+inf`` is the string ``"inf"`` and ``-inf`` the string ``"-inf"``: "never" (a convergence
  time of a run that never converged, a distance to no orbit) is an infinity, and stays one;
* NaN is ``null``: "not a number", no value at all (a metric of a run that stopped first);
* NumPy scalars and arrays become plain numbers and lists.

``float(x)`` of a value read back gives the number again for a string (``float("inf")``), and
:func:`number` turns every value back, null included (NaN). (The orbit cache keeps Python's own
format: it is read back only by fomc, which needs the infinities.)

Every file goes through :func:`write_atomic`: written beside its target as ``.NAME.PID.tmp`` and
renamed over it, so a reader (or a resumed run) sees the old file or the new one, never a part.
"""

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

#: How the infinities are written (and read back by :func:`number`).
INFINITY, MINUS_INFINITY = "inf", "-inf"


def plain(value: Any) -> Any:
    """``value`` with dicts, sequences and arrays made plain, +-inf made ``"inf"`` / ``"-inf"``
    and NaN made None (see the module docstring)."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        if math.isnan(value):
            return None
        if math.isinf(value):
            return INFINITY if value > 0 else MINUS_INFINITY
        return value
    return value


def number(value: Any) -> Any:
    """A number as :func:`plain` wrote it, back: ``"inf"`` / ``"-inf"`` -> +-inf, None -> NaN;
    anything else is returned as it is."""
    if value is None:
        return math.nan
    if isinstance(value, str) and value in (INFINITY, MINUS_INFINITY):
        return float(value)
    return value


def temporary_path(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place (same folder: rename is atomic)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


_TEMPORARY = re.compile(r"^\..+\.\d+\.tmp$")  # what temporary_path makes, and nothing else


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is a file named as :func:`temporary_path` names them (left by a kill)."""
    return _TEMPORARY.match(path.name) is not None and path.is_file()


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
