"""fomc from Python: load a study, run it, look at its results (the README's "From Python").

::

    import fomc

    study = fomc.load_study("studies/quickstart.toml")      # or fomc.Study.from_dict({...})
    results = fomc.run(study)                               # out=None: nothing left on disk
    results.table                                           # trajectories.parquet, a DataFrame
    results.summary                                         # one row per cell and controller
    results.report("runs/quickstart")                       # report.md, report.html, figures/

:func:`run` with ``out=None`` runs the study into a temporary results store, reads what the
results need into memory (the manifest, the table, the sample time series) and removes the
store: no results are left on disk (the orbit cache under ``$FOMC_CACHE_DIR`` and Taichi's
kernel cache are kept as by any run; ``use_cache=False`` skips the orbit cache).
:meth:`Results.report` then writes the store's files and the report into the folder it is
given, so that ``fomc report`` and the report's ``fomc simulate --from`` commands work there.
With ``out`` the run is ``fomc run --out``'s: a store there, resumable, reused when finished.

Nothing is printed: messages and progress go to the ``fomc`` logger (``logging.basicConfig(
level=logging.INFO)`` shows them), or ``progress=True`` draws a bar on stderr. Every mistake is
a :class:`~fomc.errors.FomcInputError` naming the study's field or the argument of these
functions (``out``, ``resume``, ``path``), never an option of the command line.
"""

from __future__ import annotations

import functools
import os
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fomc.errors import FomcInputError
from fomc.study.config import Study, load_study, study_from_mapping

__all__ = ["Results", "load_results", "run", "sensitivity", "write_report"]

#: Cells the repr of :class:`Results` lists (the rest are counted).
REPR_CELLS = 12


@dataclass(eq=False)
class Results:
    """A study's results: ``table`` (trajectories.parquet: one row per trajectory and
    controller, its columns in the README's table), ``summary`` (one row per cell and
    controller: success with its Wilson interval, quantiles, ...; computed on first use),
    ``samples`` (the decimated time series of the kept trajectories, or None), ``manifest`` (every
    resolved setting, the orbit and memory of each cell, versions, times), ``study`` and
    ``store`` (the results folder, or None for a run held in memory)."""

    study: Study
    manifest: dict
    table: Any = field(repr=False)  # pandas.DataFrame
    samples: Any = field(default=None, repr=False)  # pandas.DataFrame or None
    store: Path | None = None

    @functools.cached_property
    def summary(self):
        """One row per (cell, controller), the report's summary.csv as a DataFrame."""
        from fomc.report import aggregate

        cells = sorted(int(c) for c in self.table["cell"].unique())
        tolerance = aggregate.tolerances(self.manifest, cells)
        return aggregate.summary(self.table, self.study.seed, tolerance)

    def report(self, path: str | os.PathLike | None = None, *, worst: int = 5) -> list[Path]:
        """Write the report (report.md, report.html, figures/, summary.csv, paired.csv,
        worst_cases.csv) into ``path`` (default: the results store) and return the files
        written. A folder other than the store must be missing, empty, or a store of this same
        study: the store's files (manifest, table, samples) are written there first, so that it
        is a results store the report's replay commands and ``fomc report`` work on."""
        from fomc.study import store as stores

        if isinstance(worst, bool) or not isinstance(worst, int) or worst < 0:
            raise FomcInputError("worst", worst, "an integer >= 0 (worst cases per controller)")
        if path is None:
            if self.store is None:
                raise FomcInputError("path", None, "a folder to write the report into (these "
                                     "results were run with out=None: they have no store)")
            return write_report(self.store, k_worst=worst)
        path = Path(path)
        if self.store is not None and _same_folder(path, self.store):
            return write_report(self.store, k_worst=worst)
        previous = stores.open_for_writing(path)
        if previous is not None and previous.get("digest") != self.manifest.get("digest"):
            raise FomcInputError(
                "path", str(path), f"a missing or empty folder, or a results store of this study "
                f"(digest {self.manifest.get('digest')}): it holds the store of study "
                f"{previous.get('study')!r}, digest {previous.get('digest')}",
            )  # fmt: skip
        with stores.exclusive(path):
            if previous is None or not (path / stores.TABLE).is_file():
                self._write_store(path)
            return write_report(path, k_worst=worst)

    def _write_store(self, path: Path) -> None:
        """The results as a finished store at ``path``: manifest, table and samples."""
        from fomc.io.json_output import write_json
        from fomc.study import store as stores

        path.mkdir(parents=True, exist_ok=True)
        digest = self.manifest.get("digest")
        stores.write_parquet(self.table, path / stores.TABLE, {"digest": digest,
                             "rows": len(self.table)}, key=stores.TABLE_METADATA)  # fmt: skip
        if self.samples is not None:
            stores.write_parquet(self.samples, path / stores.SAMPLES, {"digest": digest},
                                 key=stores.SAMPLES_METADATA)  # fmt: skip
        write_json(path / stores.MANIFEST, {**self.manifest, stores.REPORT_FILES: []}, indent=1)

    def __repr__(self) -> str:
        where = f"store {self.store}" if self.store is not None else "in memory (no store)"
        controllers = [str(c) for c in dict.fromkeys(self.table["controller"])]
        cells = sorted(int(c) for c in self.table["cell"].unique())
        per_cell = self.table.groupby("cell")["trajectory"].nunique()
        n = int(per_cell.max()) if len(per_cell) else 0
        lines = [
            f"<fomc Results of study {self.study.name!r}: {len(cells)} cell(s) x {n} "
            f"trajectories x {len(controllers)} controller(s) = {len(self.table)} rows, {where}",
            "  converged (share of the cell's trajectories):",
        ]
        shares = self.table.groupby(["cell", "controller"], sort=False)["converged"].mean()
        axes = [column for column in self.table.columns if "." in column]
        first = self.table.drop_duplicates("cell").set_index("cell")
        for cell in cells[:REPR_CELLS]:
            where = ", ".join(f"{axis} = {_plain(first.at[cell, axis])}" for axis in axes)
            parts = ", ".join(f"{c} {100 * shares.get((cell, c), float('nan')):.1f} %"
                              for c in controllers)  # fmt: skip
            lines.append(f"  cell {cell}" + (f" ({where})" if where else "") + f": {parts}")
        if len(cells) > REPR_CELLS:
            lines.append(f"  ... and {len(cells) - REPR_CELLS} more cells (results.summary)")
        return "\n".join(lines) + ">"


def _plain(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == Path(b).resolve()
    except OSError:
        return False


def _as_study(study: Study | str | os.PathLike | Mapping) -> Study:
    if isinstance(study, Study):
        return study
    if isinstance(study, (str, os.PathLike)):
        return load_study(study)
    if isinstance(study, Mapping):
        return study_from_mapping(dict(study))
    raise FomcInputError("study", study, "a Study (fomc.load_study, fomc.Study.from_dict), the "
                         "path of a study file or the study's tables as a dict")  # fmt: skip


def run(
    study: Study | str | os.PathLike | Mapping,
    out: str | os.PathLike | None = None,
    *,
    resume: bool = False,
    force: bool = False,
    progress=None,
    use_cache: bool = True,
    workers: int | None = None,
    scheduler: str | None = None,
    arch: str | None = None,
) -> Results:
    """Run ``study`` (a :class:`Study`, a study file's path, or its tables as a dict) and return
    its :class:`Results`.

    ``out``: None runs in a temporary store, loads the results into memory and removes it
    (nothing is left on disk but the orbit and kernel caches); a folder: the results store of
    ``fomc run --out`` (missing, empty, or a store of fomc's: a finished store of the same study
    is reused, ``resume`` computes only its missing chunks, ``force`` starts over).
    ``progress``: None logs a line per chunk to the ``fomc.study.progress`` logger; True draws a
    bar on stderr; or an object with ``start(total_trajectories, already)``, ``advance(n)`` and
    ``finish()``. ``use_cache``: False recomputes each cell's orbit search. ``workers`` (a local
    Dask cluster of N processes) or ``scheduler`` (an existing one, ``tcp://HOST:PORT``) run the
    chunks there (the Dask extra). ``arch``: "cpu" or "cuda" for the engine (the backend this
    process already runs, else cpu)."""
    from fomc.engine.runtime import ensure_runtime
    from fomc.study import store as stores
    from fomc.study.progress import Progress
    from fomc.study.run import run_study

    study = _as_study(study)
    for name, value in (("resume", resume), ("force", force), ("use_cache", use_cache)):
        if not isinstance(value, bool):
            raise FomcInputError(name, value, "True or False")
    if resume and force:
        raise FomcInputError("resume", resume, "False with force=True (force starts over)")
    if out is None and (resume or force):
        name = "resume" if resume else "force"
        raise FomcInputError(name, True, "False with out=None (a run held in memory has no "
                             "store to resume or start over)")  # fmt: skip
    if workers is not None and scheduler is not None:
        raise FomcInputError("workers", workers, "None with scheduler (one cluster or the other)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise FomcInputError("workers", workers, "an integer >= 1 (worker processes), or None")
    if progress is True:
        progress = Progress(sys.stderr, bar=True)
    elif progress is False:
        progress = None
    if out is not None:
        stores.open_for_writing(Path(out))  # refused before Taichi or a cluster starts
    ensure_runtime(arch)
    cluster = None
    if scheduler is not None or workers is not None:
        from fomc.study.dask_cluster import Cluster

        cluster = Cluster.connect(scheduler) if scheduler is not None else Cluster.local(workers)
    try:
        if out is not None:
            out = Path(out)
            run_study(study, out, resume=resume, force=force, progress=progress,
                      cluster=cluster, use_cache=use_cache)  # fmt: skip
            return load_results(out, study=study)
        with tempfile.TemporaryDirectory(prefix="fomc-run-") as scratch:
            folder = Path(scratch) / "store"
            run_study(study, folder, progress=progress, cluster=cluster, use_cache=use_cache)
            results = load_results(folder, study=study)
            results.store = None
            return results
    finally:
        if cluster is not None:
            cluster.close()


def load_results(store: str | os.PathLike, *, study: Study | None = None) -> Results:
    """The :class:`Results` of the finished results store at ``store`` (written by ``fomc run``
    or :func:`run`), read into memory; ``study``: the study it ran (default: rebuilt from the
    manifest's source). A missing or corrupted store is a one-line error naming the path."""
    import pandas as pd

    from fomc.io.files import StoreError
    from fomc.study import store as stores

    store = Path(store)
    manifest = stores.read_manifest(store)
    if manifest.get("finished") is None:
        raise StoreError(store, "an unfinished run (no finished time in its manifest)",
                         "finish it first: fomc.run(study, out=..., resume=True)")  # fmt: skip
    if study is None:
        source = manifest.get("source")
        if not isinstance(source, dict):
            raise StoreError(store / stores.MANIFEST, "holds no study source",
                             "a store written by fomc run")  # fmt: skip
        study = study_from_mapping(source)
    table = stores.read_table(store)
    samples = None
    if (store / stores.SAMPLES).is_file():
        samples = pd.read_parquet(store / stores.SAMPLES)
    return Results(study=study, manifest=manifest, table=table, samples=samples, store=store)


def write_report(store: str | os.PathLike, *, k_worst: int = 5) -> list[Path]:
    """The report of the finished study in ``store``, its files listed in the manifest (so that
    ``fomc run --force`` may delete them). The manifest and the table are checked first: a
    missing or corrupted one is a one-line error, not a traceback from deep in the report. Only
    files the build created or changed are listed: a figure of the user's that it merely found
    is not."""
    from fomc.study.store import exclusive, read_manifest, read_table

    store = Path(store)
    read_manifest(store)
    with exclusive(store):  # no run (or other report) writes the store meanwhile
        read_table(store)
        return _write_report_locked(store, k_worst=k_worst)


def _write_report_locked(store: Path, **options) -> list[Path]:
    from fomc.report.render import build
    from fomc.study.store import record_report

    def state(path: Path):
        info = path.stat()
        return info.st_ino, info.st_mtime_ns, info.st_size

    before = {path: state(path) for path in Path(store).rglob("*") if path.is_file()}
    written = build(store, **options)
    record_report(store, [p for p in written if p.is_file() and before.get(p) != state(p)])
    return written


def sensitivity(study: Study | str | os.PathLike | Mapping, out: str | os.PathLike | None = None,
                **options):  # fmt: skip
    """Sobol' and Morris indices of ``study``'s uncertain quantities, per controller and metric
    (:func:`fomc.study.sensitivity.sensitivity`: ``options`` n, metrics, quantities,
    controllers, morris, levels, resamples, confidence, seed over the study file's
    ``[analysis.sensitivity]``), a :class:`~fomc.study.sensitivity.Sensitivity`; with ``out``,
    its folder too (sensitivity.csv, morris.csv, figures, report.md / report.html: ``fomc
    sensitivity --out``'s; checked before anything runs)."""
    from fomc.engine.runtime import ensure_runtime
    from fomc.io.output_folder import claim
    from fomc.report.sensitivity import COMMAND, write
    from fomc.study.sensitivity import analyse, closed_loop_model, settings_for

    study = _as_study(study)
    settings = settings_for(study, options)
    folder = claim(Path(out), COMMAND) if out is not None else None
    ensure_runtime(None)
    seed = study.seed if settings.seed is None else settings.seed
    result = analyse(closed_loop_model(study, settings), settings, seed)
    if folder is not None:
        write(result, folder)
    return result
