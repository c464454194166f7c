"""A study's results store on disk: its layout, whose it is, and what in it can be trusted.

Layout of a store (a folder; ``fomc run`` defaults to ``runs/<study name>/``)::

    manifest.json                           {"fomc_store": 1, ...}: the marker, the study, the plan
    chunks/cellCCCC_trajTTTTTTTT.parquet    one per chunk of the plan
    trajectories.parquet                    every chunk, gathered (labelled "fomc_table")
    samples.parquet                         decimated time series for the report's figures
                                            (labelled "fomc_samples")
    report.md, report.html, *.csv, figures/ the report (the files are listed in the manifest)
    .fomc.lock                              held (flock) by the one command writing the store

Concurrency: ``fomc run`` and ``fomc report`` hold the store's lock while they write it; a second
one started meanwhile stops with one line (:func:`exclusive`). The lock dies with its process,
so a killed run blocks nothing (its lock file is reused and removed by the next run).

Ownership: fomc writes only into a folder that is missing, empty, or a store of its own (a
``manifest.json`` carrying the ``fomc_store`` marker; a manifest written before the marker existed,
format 0, is recognised by its keys and may only be started over). ``--force`` deletes what the
previous manifest says fomc wrote there (the planned chunk files, the table, the samples, the
report files it lists) and nothing else: any other file, under ``chunks/`` too, stays.

Every file is written under a temporary name ``.NAME.PID.tmp`` beside it and renamed into place,
so a file that exists is complete; temporaries left by a kill or a full disk are removed when the
next run starts. A chunk file carries its identity (study digest, cell, trajectory range, the
columns written) in the parquet key-value metadata, and a resumed run reuses a chunk only if the
file reads back as that chunk of this study: a corrupted, truncated or foreign one is named and
recomputed.

A problem with what is on disk (a corrupted manifest, a missing one, a folder that holds a user's
files) is a :class:`StoreError`: one line naming the path, exit status 2 on the command line.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

# the path errors, checks and writes shared with the other commands' output folders (moved below
# the study layer; still importable from here)
from fomc.io.files import StoreError, check_folder_path, first_line, write_file
from fomc.io.json_output import is_temporary, write_json

STORE_FORMAT = 1  # the layout and manifest keys above; a store of another format is not resumed
MARKER = "fomc_store"
MANIFEST = "manifest.json"
TABLE = "trajectories.parquet"
SAMPLES = "samples.parquet"
CHUNKS = "chunks"
FIGURES = "figures"  # the report's figures
CHUNK_METADATA = b"fomc_chunk"
TABLE_METADATA = b"fomc_table"
SAMPLES_METADATA = b"fomc_samples"
REPORT_FILES = "report_files"  # manifest key: the report's files, relative to the store
LOCK = ".fomc.lock"  # held (flock) by the one fomc command writing the store; removed after

#: The names the report gives its figures (in ``figures/``): only files matching these are ever
#: removed as stale, and in a store of format 0 (whose manifest lists no report files) they and
#: the report's own names are the report's files.
FIGURE_PATTERNS = ("convergence_time_ecdf.png", "periodicity_time_ecdf.png",
                   "steady_state_error_ecdf.png", "steady_state_error_max_ecdf.png",
                   "paired_*.png", "robustness_*.png", "samples_cell*.png")  # fmt: skip
REPORT_NAMES = ("report.md", "report.html", "summary.csv", "paired.csv", "worst_cases.csv")

_LEGACY_KEYS = {"study", "digest", "chunks", "cells", "source"}


# -- writing -----------------------------------------------------------------------------------


def write_parquet(
    frame, path: str | Path, metadata: dict | None = None, key: bytes = CHUNK_METADATA
) -> Path:
    """``frame`` (no index) as parquet, atomically, with ``metadata`` as JSON under ``key``
    (``fomc_chunk`` or ``fomc_table``) of the file's key-value metadata when given."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    if metadata is not None:
        table = table.replace_schema_metadata(
            {**(table.schema.metadata or {}), key: json.dumps(metadata).encode()}
        )
    return write_file(path, lambda temporary: pq.write_table(table, temporary))


# -- reading -----------------------------------------------------------------------------------


def read_json(path: str | Path, what: str, remedy: str) -> dict:
    """A JSON object from ``path``; a missing, unreadable or malformed file is a StoreError."""
    path = Path(path)
    if not path.is_file():
        raise StoreError(path, f"no {what} here" if not path.exists() else "not a file", remedy)
    try:
        value = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise StoreError(path, f"not a valid {what} (truncated or corrupted: {error})",
                         remedy) from None  # fmt: skip
    if not isinstance(value, dict):
        raise StoreError(path, f"not a valid {what} (not a JSON object)", remedy)
    return value


def read_manifest(store: str | Path) -> dict:
    """The manifest of the store at ``store`` (a folder written by ``fomc run``)."""
    store = Path(store)
    if not store.is_dir():
        raise StoreError(store, "not a folder" if store.exists() else "no such folder",
                         "a study's results folder, written by fomc run")  # fmt: skip
    manifest = read_json(store / MANIFEST, "manifest of a fomc results store",
                         "a study's results folder, written by fomc run; run the study again "
                         "into another --out")  # fmt: skip
    if store_format(manifest) is None:
        raise StoreError(store / MANIFEST, "not the manifest of a fomc results store",
                         "a study's results folder, written by fomc run")  # fmt: skip
    cells = manifest.get("cells")
    missing = sorted(_LEGACY_KEYS - manifest.keys())
    if missing or not isinstance(cells, list) or not cells or not all(
            isinstance(cell, dict) for cell in cells):  # fmt: skip
        raise StoreError(store / MANIFEST, "a fomc manifest without " + (
            ", ".join(missing) if missing else "its cells") + " (edited or damaged)",
            "a study's results folder, written by fomc run")  # fmt: skip
    return manifest


def read_table(store: str | Path, name: str = TABLE):
    """``store/name`` as a DataFrame; a missing or corrupted file is a StoreError."""
    import pandas as pd

    path = Path(store) / name
    remedy = "rerun the study into this folder (fomc run STUDY --out DIR --resume) to rebuild it"
    if not path.is_file():
        raise StoreError(path, "missing" if not path.exists() else "not a file", remedy)
    try:
        return pd.read_parquet(path)
    except OSError:
        raise
    except Exception as error:  # pyarrow's ArrowInvalid and kin: the bytes are not a table
        raise StoreError(path, f"not a readable parquet table ({type(error).__name__}: "
                         f"{first_line(error)})", remedy) from None  # fmt: skip


def labelled_as(path: Path, key: bytes, digest: str) -> bool:
    """Whether ``path`` is a parquet file that reads back whole and is labelled (under ``key``)
    as written for the study with ``digest``: only such a file is reused as it is."""
    if not path.is_file():
        return False
    frame, label = _read_labelled(path, key)
    return not isinstance(frame, str) and isinstance(label, dict) and label.get(
        "digest") == digest  # fmt: skip


def store_format(manifest: dict) -> int | None:
    """The store format of a manifest: its marker, 0 for a fomc manifest from before the marker,
    None for a file that is not a fomc manifest."""
    marker = manifest.get(MARKER)
    if isinstance(marker, int) and not isinstance(marker, bool):
        return marker
    if marker is None and _LEGACY_KEYS <= manifest.keys():
        return 0
    return None


# -- ownership ---------------------------------------------------------------------------------


def _holds_nothing(folder: Path) -> bool:
    """Nothing but fomc's own temporaries and empty ``chunks/`` (what a run that failed before its
    manifest was written can leave)."""
    for entry in folder.iterdir():
        if is_temporary(entry) or (entry.name == LOCK and entry.is_file()):
            continue
        if entry.name == CHUNKS and entry.is_dir() and _holds_nothing(entry):
            continue
        return False
    return True


def open_for_writing(out: str | Path) -> dict | None:
    """Check that fomc may write the store at ``out`` and return its manifest (None for a new or
    empty folder). Writes nothing. Refused, each as one StoreError naming the path: a file, a
    path below a file, a folder fomc cannot write to, a folder that holds files and no fomc
    manifest, a corrupted manifest."""
    out = Path(out)
    check_folder_path(out)
    if not out.exists() or _holds_nothing(out):
        return None
    if not (out / MANIFEST).exists():
        raise StoreError(out, "holds files and no fomc manifest.json: fomc writes only into an "
                         "empty folder or a results store of its own",
                         "another --out, or an empty folder")  # fmt: skip
    manifest = read_json(
        out / MANIFEST,
        "fomc manifest",
        "another --out; fomc cannot tell which files in this folder it wrote",
    )
    if store_format(manifest) is None:
        raise StoreError(out / MANIFEST, "not a fomc results store's manifest: fomc writes only "
                         "into an empty folder or a results store of its own",
                         "another --out, or an empty folder")  # fmt: skip
    return manifest


_HELD: dict[str, int] = {}  # the stores this process holds the lock of, and how often


@contextmanager
def exclusive(out: str | Path) -> Iterator[None]:
    """Hold the store's lock (``out/.fomc.lock``, an advisory ``flock``) while writing to it: a
    second fomc command writing the same store at the same time is refused with one line instead
    of removing the first one's temporary files and overwriting its manifest. The lock dies with
    its process (a killed run leaves a file that locks nothing); it is re-entrant within one
    process. Creates ``out`` (and removes it again if it is still empty at the end)."""
    out = Path(out)
    key = os.path.realpath(out)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    try:
        import fcntl
    except ImportError:  # not a POSIX system: no lock (nothing else changes)
        yield
        return
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK
    while True:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(descriptor)
            raise StoreError(
                out,
                f"another fomc command is writing this store now (it holds {LOCK})",
                "wait for it to end, or use another --out",
            ) from None
        try:  # the holder before us may have removed the file we opened: lock the new one
            if os.stat(path).st_ino == os.fstat(descriptor).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(descriptor)
    _HELD[key] = 1
    try:
        yield
    finally:
        del _HELD[key]
        path.unlink(missing_ok=True)  # while still locked: a waiter re-checks the inode
        os.close(descriptor)
        if created:
            try:
                out.rmdir()  # only if nothing was written
            except OSError:
                pass


def remove_stale_temporaries(out: Path) -> list[Path]:
    """Remove the temporary files (``.NAME.PID.tmp``) an interrupted write left in the store, its
    ``chunks/`` and ``figures/``; return them."""
    removed = []
    for folder in (out, out / CHUNKS, out / FIGURES):
        if folder.is_dir():
            for entry in sorted(folder.iterdir()):
                if is_temporary(entry):
                    entry.unlink(missing_ok=True)
                    removed.append(entry)
    return removed


def listed(manifest: dict, key: str) -> list[str]:
    """The names a manifest lists under ``key`` (a list of strings; anything else lists none)."""
    value = manifest.get(key)
    return [name for name in value if isinstance(name, str)] if isinstance(value, list) else []


def _inside(out: Path, relative: str) -> Path | None:
    """``out / relative`` if it stays inside ``out`` (a manifest's list is not trusted further)."""
    candidate = Path(relative)
    if candidate.is_absolute() or ".." in candidate.parts or not candidate.parts:
        return None
    return out / candidate


def files_written(out: Path, manifest: dict) -> list[Path]:
    """The files a store's manifest says fomc wrote (the planned chunks, the table, the samples,
    the listed report files; in a format-0 store the report's files by their names), those that
    exist."""
    names = [f"{CHUNKS}/{name}" for name in listed(manifest, "chunks") if "/" not in name]
    names += [TABLE, SAMPLES]
    names += listed(manifest, REPORT_FILES)
    if store_format(manifest) == 0:  # written before the report's files were listed: its names
        names += list(REPORT_NAMES)
        names += [f"{FIGURES}/{path.name}" for pattern in FIGURE_PATTERNS
                  for path in sorted((out / FIGURES).glob(pattern))]  # fmt: skip
    paths = [_inside(out, name) for name in names]
    return [path for path in dict.fromkeys(paths) if path is not None and path.is_file()]


def discard(out: Path, manifest: dict) -> list[Path]:
    """``--force``: delete the files fomc wrote into the store (see :func:`files_written`)."""
    removed = files_written(out, manifest)
    for path in removed:
        path.unlink(missing_ok=True)
    return removed


def relative_report_files(out: Path, paths: Iterable[Path]) -> list[str]:
    """The report's files as the manifest lists them: relative to the store, inside it."""
    listed = []
    for path in paths:
        try:
            listed.append(Path(path).resolve().relative_to(Path(out).resolve()).as_posix())
        except ValueError:
            continue  # written elsewhere: not the store's to delete
    return listed


def record_report(out: Path, paths: Iterable[Path]) -> None:
    """Add the report's files to the manifest, so that ``--force`` may delete them later (only in
    a store of the current format: an older manifest is left as it is)."""
    manifest = read_manifest(out)
    if manifest.get(MARKER) != STORE_FORMAT:
        return
    names = listed(manifest, REPORT_FILES)
    names += [name for name in relative_report_files(out, paths) if name not in names]
    manifest[REPORT_FILES] = names
    write_json(Path(out) / MANIFEST, manifest, indent=1)


def _read_labelled(path: Path, key: bytes):
    """(DataFrame, the JSON label under ``key`` or None) of a parquet file, or (why it cannot be
    read, None)."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
        frame = table.to_pandas()
    except OSError as error:
        if error.errno is not None:
            raise  # the system's error (a disk, a permission), not a bad file: stop with it
        return f"not a readable parquet file ({first_line(error)})", None
    except Exception as error:  # ArrowInvalid and kin
        return f"not a readable parquet file ({first_line(error)})", None
    raw = (table.schema.metadata or {}).get(key)
    try:
        label = json.loads(raw) if raw is not None else None
    except (json.JSONDecodeError, UnicodeDecodeError):
        label = None
    return frame, label


def complete_table(path: Path, digest: str, trajectories: int, cells: list[int],
                   controllers: list[str]):  # fmt: skip
    """The gathered table at ``path`` if it is the whole table of the study with ``digest``
    (labelled so by fomc, every cell x controller x trajectory once), else None."""
    if not path.is_file():
        return None
    frame, label = _read_labelled(path, TABLE_METADATA)
    if isinstance(frame, str) or not isinstance(label, dict) or label.get("digest") != digest:
        return None
    if len(frame) != trajectories * len(cells) * len(controllers):
        return None
    # that many rows, each (cell, controller, trajectory) of the study at most once: all of them
    if not {"cell", "controller", "trajectory"} <= set(frame.columns):
        return None
    inside = (
        frame["cell"].isin(cells).all()
        and frame["controller"].isin(controllers).all()
        and frame["trajectory"].between(0, trajectories - 1).all()
    )
    if not inside or frame.duplicated(["cell", "controller", "trajectory"]).any():
        return None
    return frame


# -- chunk files -------------------------------------------------------------------------------


def chunk_identity(digest: str, cell: int, start: int, stop: int, columns: list[str]) -> dict:
    """What a chunk file says about itself (the parquet key-value metadata ``fomc_chunk``)."""
    return {"digest": digest, "cell": cell, "start": start, "stop": stop, "columns": columns}


def chunk_problem(path: Path, digest: str, cell: int, start: int, stop: int,
                  controllers: list[str]) -> str | None:  # fmt: skip
    """Why the file at ``path`` is not chunk (cell, start..stop) of the study with ``digest`` run
    with ``controllers`` (None: it is, and may be reused)."""
    import numpy as np

    frame, identity = _read_labelled(path, CHUNK_METADATA)
    if isinstance(frame, str):
        return frame
    if not isinstance(identity, dict):
        return "no fomc chunk identity (written by an older fomc, or not by fomc)"
    if identity.get("digest") != digest:
        return f"a chunk of another study (digest {identity.get('digest')}, this is {digest})"
    if [identity.get(k) for k in ("cell", "start", "stop")] != [cell, start, stop]:
        return (
            f"chunk cell {identity.get('cell')} trajectories {identity.get('start')}.."
            f"{identity.get('stop')}, expected cell {cell} trajectories {start}..{stop}"
        )
    if list(frame.columns) != identity.get("columns"):
        return "its columns are not those fomc wrote"
    if not {"cell", "controller", "trajectory"} <= set(frame.columns):
        return "no cell, controller and trajectory columns"
    expected_rows = (stop - start) * len(controllers)
    if len(frame) != expected_rows:
        return f"{len(frame)} rows, expected {expected_rows}"
    if not (frame["cell"] == cell).all():
        return f"rows of another cell than {cell}"
    wanted = np.arange(start, stop)
    for controller in controllers:
        rows = frame.loc[frame["controller"] == controller, "trajectory"].to_numpy()
        if not np.array_equal(np.sort(rows), wanted):
            return f"controller {controller!r} lacks trajectories of {start}..{stop}"
    if set(frame["controller"]) != set(controllers):
        return f"controllers {sorted(set(frame['controller']))}, expected {sorted(controllers)}"
    return None
