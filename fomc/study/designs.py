"""Designs: how a cell's uncertain quantities are sampled, and design files.

- ``"monte-carlo"`` (the default): each trajectory draws from its own generator
  ``PCG64(SeedSequence([seed, cell, index]))`` (:mod:`fomc.study.sampling`);
- ``"latin-hypercube"``: ``scipy.stats.qmc.LatinHypercube(d, scramble=True)`` with n = the
  study's trajectories: every quantity's n values fall one in each of n equal-probability strata.
  The design needs its whole n at once: a chunk takes rows [start, stop) of it, so n is bounded
  (:data:`MAX_LATIN_HYPERCUBE`);
- ``"sobol"``: the scrambled Sobol' sequence ``scipy.stats.qmc.Sobol(d, scramble=True)``; a chunk
  takes rows [start, stop) by ``fast_forward(start)``. Its balance properties hold for n a power
  of 2 (a warning scipy gives otherwise is silenced: any n runs).

Both are keyed by (study seed, cell) through :func:`design_generator`, so that chunking, threads
and workers never change a number, and both map their points in [0, 1)^d through each quantity's
inverse CDF (:meth:`fomc.study.uncertainty.Distribution.ppf`), d being the quantities whose law
is not fixed, in the canonical order of :class:`fomc.study.uncertainty.Uncertainty` (which also
checks a design table's values against the quantities: its ``check_design``).

- ``{ file = "design.parquet" }`` (or ``.csv``; a path relative to the study file): a table whose
  named columns are quantities of the study (``theta1``, ``x0_2``, ``disturbance1_amplitude``,
  ``alpha``, ``linear_bandwidth``, ...), one row per scenario, the row's position its trajectory
  index; a quantity the study draws from a law must be a column, one it fixes may be. Its content
  (columns and values, not the file's name) enters the study's digest. Every problem with it
  (unreadable, not a table, a missing or unknown column, a value that is not a number or out of
  the quantity's range, the wrong number of rows) is one line naming the file and the column.
"""

from __future__ import annotations

import functools
import hashlib
import os
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fomc.errors import FomcInputError, shown

#: The most scenarios a Latin hypercube may have: it is built whole for every chunk's process
#: (1e6 x 10 quantities is 80 MB and ~1 s).
MAX_LATIN_HYPERCUBE = 1_000_000
#: The largest design file read: 1e6 scenarios of 20 quantities as CSV is ~400 MB.
MAX_DESIGN_BYTES = 512 * 2**20
#: Design files read per process, kept by (path, size, mtime): a sweep reads its file once.
_CACHE_SIZE = 4
#: The spawn key that tells a cell's design generator from its trajectories' generators
#: (SeedSequence([seed, cell]) alone equals SeedSequence([seed, cell, 0]): the entropy is padded
#: with zeros).
DESIGN_KEY = 0x5D


def design_generator(seed: int, cell: int) -> np.random.Generator:
    """The generator a cell's Latin hypercube or Sobol' scrambling draws from."""
    sequence = np.random.SeedSequence([seed, cell], spawn_key=(DESIGN_KEY,))
    return np.random.Generator(np.random.PCG64(sequence))


def unit_rows(design: str, seed: int, cell: int, d: int, n: int, start: int, stop: int):
    """Rows [start, stop) of the cell's ``design`` ("latin-hypercube" or "sobol") of n points in
    [0, 1)^d: exactly rows [start, stop) of what scipy.stats.qmc gives for the whole n."""
    if d == 0:
        return np.zeros((stop - start, 0))
    if design == "latin-hypercube":
        return _latin_hypercube(seed, cell, d, n)[start:stop]
    from scipy.stats import qmc

    engine = qmc.Sobol(d, scramble=True, **random_source(design_generator(seed, cell)))
    with warnings.catch_warnings():  # n not a power of 2: a balance warning, not an error
        warnings.simplefilter("ignore")
        if start:
            engine.fast_forward(start)
        return engine.random(stop - start)


def random_source(generator: np.random.Generator) -> dict:
    """The keyword scipy.stats.qmc takes a generator by: ``rng`` (scipy >= 1.15), ``seed``
    before."""
    import inspect

    from scipy.stats import qmc

    keyword = "rng" if "rng" in inspect.signature(qmc.Sobol.__init__).parameters else "seed"
    return {keyword: generator}


@functools.lru_cache(maxsize=2)
def _latin_hypercube(seed: int, cell: int, d: int, n: int) -> np.ndarray:
    from scipy.stats import qmc

    source = random_source(design_generator(seed, cell))
    points = qmc.LatinHypercube(d, scramble=True, **source).random(n)
    points.setflags(write=False)
    return points


def check_generated(check, design: str, uncertainty, trajectories: int | None) -> None:
    """A generated design's limits: a Latin hypercube of at most MAX_LATIN_HYPERCUBE points."""
    if design == "latin-hypercube" and trajectories is not None and \
            trajectories > MAX_LATIN_HYPERCUBE:  # fmt: skip
        check.fail("uncertainty.design", design, f"'sobol' or 'monte-carlo' for more than "
                   f"{MAX_LATIN_HYPERCUBE} trajectories (a Latin hypercube is built whole: "
                   f"study.trajectories = {trajectories})")  # fmt: skip


# -- design tables -----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class DesignTable:
    """A design's scenarios: ``columns`` (quantity names) and ``values`` (n, k) float64, row i
    trajectory i; ``source``: the file (or "the design DataFrame"), for messages; ``sha256``: of
    the columns and the values' bytes (what enters the study's digest); ``complete``: whether
    every quantity the study draws from a law must be a column (a file's rule), else those it
    lacks take their nominal values (:func:`fomc.study.evaluate.evaluate`'s)."""

    source: str
    columns: tuple[str, ...]
    values: np.ndarray
    sha256: str
    complete: bool = True  # False: the quantities it lacks take their nominal values (evaluate)

    @property
    def rows(self) -> int:
        return int(self.values.shape[0])

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]

    def resolved(self) -> dict[str, Any]:
        name = Path(self.source).name if self.complete else self.source
        return {"file": name, "rows": self.rows, "columns": list(self.columns),
                "sha256": self.sha256}  # fmt: skip


def _digest(columns, values: np.ndarray) -> str:
    text = "\n".join(columns).encode()
    return hashlib.sha256(text + b"\0" + np.ascontiguousarray(values).tobytes()).hexdigest()[:16]


def table_from_frame(frame, source: str, field: str) -> DesignTable:
    """A DataFrame's named numeric columns as a design (FomcInputError naming ``field``, the
    source and the column otherwise)."""
    import pandas as pd

    if not isinstance(frame, pd.DataFrame):
        raise FomcInputError(field, f"a {type(frame).__name__}", "a pandas DataFrame (one row "
                             "per scenario, a column per quantity)")  # fmt: skip
    if frame.shape[0] == 0:
        raise FomcInputError(field, f"{source}: no rows", "at least one scenario (row)")
    columns = []
    for column in frame.columns:
        if not isinstance(column, str):
            raise FomcInputError(field, f"{source}: column {shown(column, 40)}",
                                 "columns named by quantity (text)")  # fmt: skip
        columns.append(column)
    if len(set(columns)) != len(columns):
        repeated = next(c for c in columns if columns.count(c) > 1)
        raise FomcInputError(field, f"{source}: column {repeated!r} twice", "each quantity once")
    values = np.empty((frame.shape[0], len(columns)))
    for k, column in enumerate(columns):
        series = frame[column]
        if series.dtype == bool or not (pd.api.types.is_numeric_dtype(series.dtype)):
            raise FomcInputError(field, f"{source}: column {column!r} of {series.dtype}",
                                 "numbers in every column")  # fmt: skip
        try:
            values[:, k] = series.to_numpy(dtype=np.float64, na_value=np.nan)
        except (TypeError, ValueError, OverflowError):
            raise FomcInputError(field, f"{source}: column {column!r}",
                                 "numbers in every column") from None  # fmt: skip
        bad = np.flatnonzero(~np.isfinite(values[:, k]))
        if bad.size:
            raise FomcInputError(field, f"{source}: column {column!r} row {int(bad[0])} is "
                                 f"{values[bad[0], k]!r}", "a finite number in every row (no "
                                 "empty, NaN or infinite value)")  # fmt: skip
    values = values + 0.0  # -0.0 as 0.0, as a study file's numbers
    values.setflags(write=False)
    return DesignTable(source, tuple(columns), values, _digest(columns, values))


def read_design(path_text: str, field: str) -> DesignTable:
    """The design file at ``path_text`` (.parquet or .csv), or one FomcInputError naming it."""
    path = Path(path_text)
    where = str(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".pq", ".csv"):
        raise FomcInputError(field, where, "a .parquet or .csv file")
    try:
        info = os.stat(path)
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise FomcInputError(field, where, f"a readable design file ({reason})") from None
    if not stat.S_ISREG(info.st_mode):
        raise FomcInputError(field, where, "a regular file (not a folder, a pipe or a device)")
    if info.st_size > MAX_DESIGN_BYTES:
        raise FomcInputError(field, where, f"a design file of at most "
                             f"{MAX_DESIGN_BYTES // 2**20} MB (it has {info.st_size} bytes)")
    return _read_cached(str(path.resolve()), info.st_size, info.st_mtime_ns, suffix, where, field)


@functools.lru_cache(maxsize=_CACHE_SIZE)
def _read_cached(resolved: str, size: int, mtime: int, suffix: str, where: str,
                 field: str) -> DesignTable:  # fmt: skip
    import pandas as pd

    try:
        if suffix == ".csv":
            # every number as written, to the last bit: pandas 3's parser is exact, pandas 2's
            # only with round_trip (which pandas 3 deprecates)
            exact = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 \
                else {}  # fmt: skip
            frame = pd.read_csv(resolved, encoding="utf-8", skipinitialspace=True, **exact)
        else:
            frame = pd.read_parquet(resolved)
    except MemoryError:
        raise FomcInputError(field, where, "a design file that fits in memory") from None
    except Exception as error:  # every parser's own error: junk, truncation, encodings
        reason = shown(str(error).splitlines()[0] if str(error) else type(error).__name__, 120)
        kind = "CSV" if suffix == ".csv" else "parquet"
        raise FomcInputError(field, where, f"a {kind} table of numbers ({reason})") from None
    unnamed = [c for c in frame.columns if isinstance(c, str) and c.startswith("Unnamed: ")]
    if unnamed:
        raise FomcInputError(field, f"{where}: column {unnamed[0]!r}", "a header naming every "
                             "column (an index written with the table? write it with "
                             "index=False)")  # fmt: skip
    return table_from_frame(frame, where, field)


def parse_design_file(check, spec: dict, path: str, trajectories: int | None):
    """``design = { file = "..." }`` -> its :class:`DesignTable` (None, mistakes recorded)."""
    spec = check.table(spec, path, ("file",), required=("file",))
    name = spec.get("file")
    if "file" not in spec:
        return None
    if not isinstance(name, str) or not name or "\0" in name:
        check.fail(f"{path}.file", name, "the path of a .parquet or .csv design file")
        return None
    try:
        table = read_design(name, f"{path}.file")
    except FomcInputError as error:
        check.errors.append(error)
        return None
    if trajectories is not None and table.rows != trajectories:
        check.fail(f"{path}.file", f"{name} ({table.rows} rows)", f"a table of "
                   f"study.trajectories = {trajectories} rows (one per scenario)")  # fmt: skip
    return table


def absolute_paths(data: Any, folder: Path) -> Any:
    """A parsed study file with its design file's path (``uncertainty.design.file``, and the
    values a sweep gives it) made absolute against ``folder``, the study file's: a design file is
    named relative to the study that uses it, and the study's source (which a replay or a worker
    rebuilds the study from) then names it from anywhere. Anything else is left as it is."""
    def absolute(value):
        if isinstance(value, str) and value and "\0" not in value:
            try:
                return str(folder / value) if not Path(value).is_absolute() else value
            except (OSError, ValueError):
                return value
        return value

    if not isinstance(data, dict):
        return data
    out = dict(data)
    uncertainty = out.get("uncertainty")
    if isinstance(uncertainty, dict) and isinstance(uncertainty.get("design"), dict):
        design = dict(uncertainty["design"])
        design["file"] = absolute(design.get("file"))
        out["uncertainty"] = {**uncertainty, "design": design}
    sweep = out.get("sweep")
    if isinstance(sweep, dict) and isinstance(sweep.get("uncertainty.design.file"), list):
        out["sweep"] = {**sweep, "uncertainty.design.file": [
            absolute(v) for v in sweep["uncertainty.design.file"]]}  # fmt: skip
    return out

