"""Strict JSON for the files people and other tools read (metrics.json, orbits.json, verdict.json).

Python's json module writes NaN and Infinity, which JSON does not have; here they become null, and
NumPy scalars and arrays become plain numbers and lists. (The orbit cache keeps Python's own
format: it is read back only by fomc, which needs the infinities.)
"""

import json
import math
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


def write_json(path: Path, value: Any, *, indent: int = 2) -> Path:
    """Write ``plain(value)`` as strict JSON (``allow_nan=False``) and a final newline."""
    Path(path).write_text(
        json.dumps(plain(value), indent=indent, allow_nan=False, default=str) + "\n"
    )
    return Path(path)
