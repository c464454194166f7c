"""Run a study: sampled scenarios -> the engine in chunks -> per-trajectory rows -> the store.

The results store (``runs/<name>/`` from the command line unless told otherwise; its layout,
ownership marker and checks: :mod:`fomc.study.store`):

- ``manifest.json``: the marker ``"fomc_store": 1``, the resolved study and its digest, versions,
  platform, the step used and the orbit of every cell, the chunk plan, start and end times;
- ``chunks/cellCCCC_trajTTTTTTTT.parquet``: one file per chunk (a range of trajectory indices of
  one cell, every controller), written to a temporary name and renamed, so that a file that
  exists is complete whatever happens to the process, and labelled with the chunk it is;
- ``trajectories.parquet``: every chunk gathered in plan order (one row per trajectory and
  controller), written the same way at the end, labelled with the study's digest;
- ``samples.parquet``: decimated time series of the first ``engine.samples`` trajectories of each
  cell and of those listed in ``engine.keep``, for the report's figures.

Times in the table (``convergence_time``: tracking error to the reference UPO below the tolerance
for good; ``periodicity_time``: the same for ||x(t) - x(t - T)||) are seconds after the
controller's switch-on, NaN when it never happens within the horizon.

``--resume`` (or running the same study into a store that holds it) reuses every chunk file
that reads back as the chunk of this study it should be and computes the rest (a corrupted or
foreign file is named and recomputed; a store of a different study, of another store format or
written by another fomc version is refused; ``--force`` starts over); the table it gathers is
the one an uninterrupted run writes, bit for bit, because a trajectory depends on (seed, cell,
index) alone and the engine's result for a trajectory does not depend on the batch it runs in.
A finished store whose chunk files are gone (they are not committed) but whose table is the
whole table of the same study is reused as it is.

Everything that can fail before the first result (the folder checks, each cell's orbit search
and memory) is done before anything is written, so a refused or failed start leaves no half
store.

Messages (the orbit search of each cell, what a resumed run reuses) go to the ``fomc.study.run``
logger at INFO, the progress of the chunks to ``fomc.study.progress``
(:class:`fomc.study.progress.Progress`): nothing is printed unless logging is configured (the
command line shows both on stderr).
"""

from __future__ import annotations

import logging
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.grid import step_count
from fomc.io.json_output import write_json
from fomc.study import store
from fomc.study.config import RESOLVED_FORMAT, Cell, Study
from fomc.study.sampling import sample
from fomc.study.store import MANIFEST, SAMPLES, TABLE

__all__ = ["MANIFEST", "SAMPLES", "TABLE", "Chunk", "RunSummary", "plan", "run_chunk",
           "run_study"]  # fmt: skip

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Chunk:
    cell: int
    start: int
    stop: int

    @property
    def file_name(self) -> str:
        return f"cell{self.cell:04d}_traj{self.start:08d}.parquet"


@dataclass
class RunSummary:
    """What :func:`run_study` did: the store, the table's rows, the chunks computed and reused,
    the wall-clock seconds, the kernels' seconds and the trajectory-steps they ran."""

    out: Path
    rows: int
    chunks_run: int
    chunks_reused: int
    seconds: float
    kernel_seconds: float
    trajectory_steps: int

    @property
    def rate(self) -> float:
        return self.trajectory_steps / self.kernel_seconds if self.kernel_seconds else 0.0


def plan(study: Study) -> list[Chunk]:
    return [
        Chunk(cell.index, start, min(start + study.chunk, study.trajectories))
        for cell in study.cells
        for start in range(0, study.trajectories, study.chunk)
    ]


@dataclass
class _CellContext:
    """What a chunk of ``cell`` needs: the plant, the controllers' context and the reference orbit
    at the cell's order, the orbit's description for the manifest, and ``orders``: {alpha:
    (context, reference)} for every order the cell samples (empty when it samples none)."""

    cell: Cell
    plant: object
    context: object
    reference: object
    orbit: dict
    orders: dict = field(default_factory=dict)

    def at(self, alpha: float) -> tuple:
        """(context, reference orbit) at the order ``alpha`` (one the cell samples, where it
        samples any)."""
        if self.orders:
            return self.orders[alpha]
        return self.context, self.reference


def _search(cell: Cell, plant, alpha: float, use_cache: bool):
    from fomc.orbits import find_orbits

    return find_orbits(
        plant, alpha=alpha, period=cell.period, theta=plant.theta, constants=cell.constants,
        harmonics=cell.harmonics, rule=cell.orbit_rule, dt=cell.dt, use_cache=use_cache,
    )  # fmt: skip


def _sampled_orders(cell: Cell) -> tuple[float, ...]:
    """The orders the cell samples (empty when alpha is not a sampled quantity)."""
    if "alpha" not in cell.uncertainty.declared:
        return ()
    return cell.uncertainty.orders(cell.alpha)


def _check_targets(cell: Cell, plant, alpha: float, target) -> None:
    for name, settings in cell.controllers.items():
        if settings.needs_orbit and target is None:
            where = ", ".join(f"{path} = {value!r}" for path, value in cell.coordinates.items())
            raise FomcInputError(
                f"controllers.{name}", f"kind = {settings.name!r} (it tracks the UPO)",
                f"a controller that needs no orbit, or a plant with an unstable period-T orbit: "
                f"the orbit search of {plant.name} at alpha = {alpha:g}, T = "
                f"{cell.period:.6g} s found none in cell {cell.index}"
                + (f" ({where})" if where else "") + " (see fomc upo)",
            )  # fmt: skip


def _orbit_description(search) -> dict:
    target = search.target if search.target_index is not None else None
    orbit = {"found": len(search.orbits)}  # and the target's index and shape, where there is one
    if target is not None:
        orbit.update(target_index=search.target_index, harmonics=target.harmonics,
                     residual=target.residual, amplitude=target.amplitude())  # fmt: skip
    return orbit


def _prepare_cell(cell: Cell, say: Callable[[str], None], use_cache: bool = True) -> _CellContext:
    from fomc.model.plants import get_plant

    plant = get_plant(cell.system)
    say(f"cell {cell.index}: period-{cell.period:.4g} orbits of {plant.name} (harmonic balance)")
    search = _search(cell, plant, cell.alpha, use_cache)
    target = search.target if search.target_index is not None else None
    orders = _sampled_orders(cell)
    if not orders:  # the cell's own order runs: its controllers need its orbit
        _check_targets(cell, plant, cell.alpha, target)
    orbit = _orbit_description(search)
    targets = {}
    for alpha in orders:  # each sampled order: its own orbit (the UPO depends on the order)
        if alpha == cell.alpha:
            found = search
        else:
            say(f"cell {cell.index}: orbits at the sampled order alpha = {alpha:g}")
            found = _search(cell, plant, alpha, use_cache)
        targets[alpha] = found.target if found.target_index is not None else None
        _check_targets(cell, plant, alpha, targets[alpha])
        orbit.setdefault("orders", {})[repr(alpha)] = _orbit_description(found)
    return cell_context(cell, target, orbit, targets=targets)


def cell_context(cell: Cell, target, orbit: dict | None = None, *, targets=None,
                 use_cache: bool = True) -> _CellContext:  # fmt: skip
    """What a chunk of ``cell`` needs, given the cell's target orbit (found by the client): the
    same object whether the chunk runs here or on a cluster worker. ``targets``: {alpha: orbit}
    for the orders the cell samples (None: searched here, from the orbit cache where it holds
    them)."""
    from fomc.model.controllers.base import Context
    from fomc.model.plants import get_plant

    plant = get_plant(cell.system)
    context = Context(orbit=target, alpha=cell.alpha, nominal_theta=plant.theta,
                      constants=cell.constants)  # fmt: skip
    orders = {}
    for alpha in _sampled_orders(cell):
        if targets is not None and alpha in targets:
            found = targets[alpha]
        else:
            search = _search(cell, plant, alpha, use_cache)
            found = search.target if search.target_index is not None else None
        orders[alpha] = (Context(orbit=found, alpha=alpha, nominal_theta=plant.theta,
                                 constants=cell.constants), found)  # fmt: skip
    return _CellContext(cell, plant, context, target, orbit or {}, orders)


@dataclass(frozen=True)
class _Launch:
    """One run_loop call of a chunk: the positions ``rows`` of its scenarios that share the order
    ``alpha``, with the context and the reference orbit(s) at that order."""

    rows: np.ndarray
    alpha: float
    context: object
    reference: object
    found: np.ndarray


def _launches(cell: Cell, prepared: _CellContext, scenarios, own: bool) -> list[_Launch]:
    """The chunk's scenarios grouped by order (one group when the cell samples none): the engine
    marches one order per launch. ``own``: each scenario's own orbit as its reference."""
    batch = len(scenarios.indices)
    if scenarios.alpha is None or "alpha" not in cell.uncertainty.declared:
        groups = [(np.arange(batch), cell.alpha)]
    else:
        groups = [(np.flatnonzero(scenarios.alpha == a), float(a))
                  for a in dict.fromkeys(scenarios.alpha.tolist())]  # fmt: skip
    out = []
    for rows, alpha in groups:
        context, reference = prepared.at(alpha)
        if own and reference is not None:
            reference = _own_orbits(cell, prepared.plant, reference, scenarios.theta[rows],
                                    alpha)  # fmt: skip
        found = np.array([orbit is not None for orbit in reference], dtype=bool) if isinstance(
            reference, list) else np.full(len(rows), reference is not None)  # fmt: skip
        out.append(_Launch(rows, alpha, context, reference, found))
    return out


def _each(controller, name: str, scenarios, rows):
    """The settings of controller ``name`` for the scenarios at ``rows``: ``controller`` itself
    when no scenario changes it, else one settings object per scenario (its control_on and the
    settings the study samples)."""
    from dataclasses import replace

    changes = dict(scenarios.settings.get(name, {}))
    if scenarios.control_on is not None and "control_on" in scenarios.declared:
        changes["t_on"] = scenarios.control_on
    if not changes:
        return controller
    cache = {}
    out = []
    for row in rows:
        key = tuple((setting, float(values[row])) for setting, values in changes.items())
        if key not in cache:
            cache[key] = replace(controller, **dict(key))
        out.append(cache[key])
    return out


def _run_scenarios(study: Study, prepared: _CellContext, controller, scenarios, *,
                   launch: _Launch | None = None, **options):  # fmt: skip
    """One controller on sampled scenarios of a cell at one order: the one run_loop call of a
    study (the chunks and the sample series differ only in ``options``). ``controller``: one
    settings object or one per scenario; ``launch``: the order and its context (None: the
    cell's)."""
    from fomc.model.loop import run_loop

    cell = prepared.cell
    alpha, context = (cell.alpha, prepared.context) if launch is None else \
        (launch.alpha, launch.context)  # fmt: skip
    return run_loop(
        prepared.plant, controller, initial_states=scenarios.initial_state, alpha=alpha,
        dt=cell.dt, t_end=cell.t_end, theta=scenarios.theta, constants=cell.constants,
        disturbances=scenarios.disturbance, period=cell.period, context=context,
        memory=study.memory, **options,
    )  # fmt: skip


def _subset(solution, rows):
    """The solution of the trajectories at ``rows`` (what summarize reads)."""
    from dataclasses import replace

    return replace(solution, y=solution.y[rows], aux=solution.aux[rows],
                   observed=solution.observed[rows], final_state=solution.final_state[rows],
                   status=solution.status[rows],
                   steps_completed=solution.steps_completed[rows])  # fmt: skip


def _metrics(solution, cell: Cell, each, controller, found) -> dict:
    """The in-kernel metrics of one launch, times after each scenario's own switch-on."""
    from fomc.metrics import in_kernel as loop_metrics

    if not isinstance(each, list):
        return loop_metrics.summarize(solution, dt=cell.dt, t_on=controller.t_on,
                                      has_reference=found, dwell=cell.steady_steps)  # fmt: skip
    t_on = np.array([settings.t_on for settings in each])
    out: dict = {}
    for value in dict.fromkeys(t_on.tolist()):  # one summary per distinct switch-on time
        rows = np.flatnonzero(t_on == value)
        part = loop_metrics.summarize(_subset(solution, rows), dt=cell.dt, t_on=value,
                                      has_reference=found[rows], dwell=cell.steady_steps)
        for name, column in part.items():
            out.setdefault(name, np.full(solution.batch, np.nan))[rows] = column
    return out


def run_chunk(study: Study, prepared: _CellContext, chunk: Chunk) -> tuple[pd.DataFrame, float]:
    """The rows of one chunk (every controller on the same scenarios) and the kernel seconds.

    The chunk's scenarios run in one launch per controller, or, where the cell samples the order,
    one per controller and distinct order (the engine marches one order per launch); the rows
    come back in trajectory order."""
    from fomc.engine.status import describe
    from fomc.metrics import in_kernel as loop_metrics

    cell, plant = prepared.cell, prepared.plant
    scenarios = sample(study.seed, cell, np.arange(chunk.start, chunk.stop))
    sampled = scenarios.columns(plant)
    settings = loop_metrics.MetricSettings(cell.tolerance, cell.steady_steps)
    launches = _launches(cell, prepared, scenarios, own=cell.reference == "own")
    batch = len(scenarios.indices)
    found = np.empty(batch, dtype=bool)
    for launch in launches:
        found[launch.rows] = launch.found
    frames, kernel_seconds = [], 0.0
    for name, controller in cell.controllers.items():
        parts = []
        for launch in launches:
            part = scenarios if len(launches) == 1 else scenarios.rows(launch.rows)
            each = _each(controller, name, scenarios, launch.rows)
            solution = _run_scenarios(
                study, prepared, each, part, launch=launch,
                save_every=step_count(cell.t_end, cell.dt),
                observe=loop_metrics.LoopMetrics(settings, launch.reference),
            )  # fmt: skip
            kernel_seconds += solution.wall_seconds
            # times after switch-on: what a comparison across switch-on times needs
            parts.append((launch, solution, _metrics(solution, cell, each, controller,
                                                     launch.found)))  # fmt: skip
        columns = _rows_of(parts, batch)
        frames.append(pd.DataFrame({
            "cell": np.full(batch, cell.index),
            **{path: np.full(batch, value) for path, value in cell.coordinates.items()},
            "trajectory": scenarios.indices,
            "controller": np.full(batch, name),
            "status": np.array([describe(int(code)) for code in columns["status"]]),
            "reference_found": found,
            "converged": np.isfinite(columns["convergence_time"]),
            **{metric: columns[metric] for metric in _METRICS},
            "k_hat_final": np.where(columns["status"] == 0, columns["k_hat"], np.nan),
            "state_peak": columns["state_peak"],
            "steps_completed": columns["steps_completed"],
            **_own_columns(sampled, name, cell),
        }))  # fmt: skip
    return pd.concat(frames, ignore_index=True), kernel_seconds


#: The metrics of a row between ``converged`` and ``k_hat_final``, in the table's order.
_METRICS = ("convergence_time", "periodicity_time", "steady_state_error", "steady_state_error_max",
            "periodicity_error", "periodicity_error_max", "control_rms", "control_peak",
            "control_steady_rms")  # fmt: skip


def _rows_of(parts, batch: int) -> dict[str, np.ndarray]:
    """The launches' results as (B,) columns in trajectory order: status, k_hat, steps_completed
    and the metrics (NaN where a launch has none: no reference orbit)."""
    out: dict[str, np.ndarray] = {}
    for launch, solution, metrics in parts:
        k_hat = np.full(solution.batch, np.nan)
        if "k_hat" in solution.state_names:
            k_hat = solution.final_state[:, solution.state_names.index("k_hat")]
        values = {"status": solution.status, "k_hat": k_hat,
                  "steps_completed": solution.steps_completed, **metrics}  # fmt: skip
        if len(parts) == 1:  # one launch: its arrays as they are
            out = dict(values)
            break
        for name, column in values.items():
            if name not in out:
                out[name] = np.full(batch, np.nan) if column.dtype.kind == "f" else \
                    np.zeros(batch, dtype=column.dtype)  # fmt: skip
            out[name][launch.rows] = column
    for name in ("convergence_time", "steady_state_error", "steady_state_error_max"):
        out.setdefault(name, np.full(batch, np.nan))  # no reference in any launch
    return out


def _own_columns(sampled: dict, controller: str, cell: Cell) -> dict:
    """The sampled columns of a row of ``controller``: a sampled setting of another controller is
    NaN in its rows (it did not act there)."""
    out = {}
    for column, values in sampled.items():
        target = None
        if column in cell.uncertainty.declared:
            target = cell.uncertainty.quantity(column).target
        if target is not None and target[0] == "setting" and target[1] != controller:
            values = np.full(len(values), np.nan)
        out[column] = values
    return out


def _own_orbits(cell: Cell, plant, nominal, thetas: np.ndarray, alpha: float | None = None):
    """Each sampled plant's own period-T orbit, by batched Newton from the nominal UPO (None where
    it does not converge: the perturbation moved the orbit too far, or destroyed it)."""
    from fomc.orbits.harmonic_balance import solve_harmonic_balance_batch

    return solve_harmonic_balance_batch(
        plant, nominal.coefficients[0], period=cell.period,
        alpha=cell.alpha if alpha is None else alpha, thetas=thetas, constants=cell.constants,
    )  # fmt: skip


def _memory_description(memory, cell: Cell) -> dict:
    """What the engine's memory is for this cell: for compressed, L, K and the weight error (a
    quantity that does not apply, the trapezoid step of alpha = 1's exact kernel, left out)."""
    from fomc.engine import memory_strategy

    strategy = memory_strategy(memory)
    strategy.prepare(cell.alpha, step_count(cell.t_end, cell.dt), 1, 1)
    return {key: value for key, value in strategy.describe().items() if value is not None}


def _controllers_as_run(prepared: _CellContext) -> dict:
    """Each controller's settings in this cell as the run uses them: the resolved settings,
    with the linear controller's automatic gains ("auto" until the target orbit is known)
    replaced by the gains its rule gave on this cell's orbit (``gains_setting`` keeps "auto"),
    and the design's Matignon margin where the controller has a design."""
    cell = prepared.cell
    settings = cell.resolved()["controllers"]
    for name, controller in cell.controllers.items():
        design = getattr(controller, "design", None)
        if design is None or prepared.reference is None:
            continue
        gains, margin = design(prepared.plant, prepared.context)
        entry = settings[name]
        if entry.get("gains") == "auto":
            entry["gains"] = [float(g) for g in gains]
            entry["gains_setting"] = "auto"
        if margin is not None and math.isfinite(margin):
            entry["matignon_margin_rad"] = float(margin)
    return settings


def _versions() -> dict:
    import taichi as ti

    import fomc

    return {
        "fomc": fomc.__version__,
        "taichi": ".".join(map(str, ti.__version__)),
        "numpy": np.__version__,
        "pandas": pd.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _check_resumable(previous: dict, study: Study, out: Path, field: str) -> None:
    """Refuse to continue a store of another format, fomc version or study (one line each),
    naming ``field``: the argument of :func:`run_study` that asked for it, ``resume`` or ``out``
    (the command line names its options: ``--resume``, ``--out``); the remedy names the
    arguments in backquotes (`out`, `force`), which the command line reads as its options."""
    import fomc

    written = store.store_format(previous)
    if written != store.STORE_FORMAT:
        raise FomcInputError(
            field, str(out), f"a results store of format {store.STORE_FORMAT} to continue: this "
            f"one is of format {written} (written by an older fomc); start over with `force`",
        )  # fmt: skip
    versions = previous.get("versions")
    version = versions.get("fomc") if isinstance(versions, dict) else None
    if version != fomc.__version__:
        raise FomcInputError(
            field, str(out), f"a store written by this fomc version to continue: it was written "
            f"by fomc {version}, this is fomc {fomc.__version__} (continue it with that version, "
            "run into another `out`, or start over with `force`)",
        )  # fmt: skip
    if previous.get("digest") != study.digest:
        raise FomcInputError(
            field, str(out), f"a store of the same study: it holds digest "
            f"{previous.get('digest')}, this study is {study.digest} (the study changed; run it "
            "into another `out`, or start over with `force`)",
        )  # fmt: skip


def _reusable_chunks(study: Study, chunk_plan: list[Chunk], chunks_dir: Path) -> tuple[set, list]:
    """The planned chunk files that read back as the chunk of this study they should be, and a
    line for each other one that exists (it is recomputed)."""
    controllers = list(study.cells[0].controllers)
    reusable, rejected = set(), []
    for chunk in chunk_plan:
        path = chunks_dir / chunk.file_name
        if not path.exists():
            continue
        problem = store.chunk_problem(
            path, study.digest, chunk.cell, chunk.start, chunk.stop, controllers
        )
        if problem is None:
            reusable.add(chunk.file_name)
        else:
            rejected.append(f"{path}: {problem}: recomputing it")
    return reusable, rejected


def _continuing_line(out: Path, found: int, planned: int) -> str:
    """What a resumed run found: 'found 2 of 2 chunks complete: reusing them'."""
    if found == planned:
        what = "reusing them"
    elif found == 0:
        what = "computing them all"
    else:
        what = f"reusing them, computing the other {planned - found}"
    return f"{out} holds a run of this study: found {found} of {planned} chunks complete: {what}"


def run_study(
    study: Study,
    out: Path,
    *,
    resume: bool = False,
    force: bool = False,
    progress=None,
    say: Callable[[str], None] | None = None,
    command: str = "",
    cluster=None,
    use_cache: bool = True,
) -> RunSummary:
    """Run (or resume) ``study`` into the store at ``out``; see the module docstring.

    ``cluster``: None (in this process), or a :class:`fomc.study.dask_cluster.Cluster` whose
    workers compute the chunks; this process writes them, so the store is the same.
    ``use_cache``: False recomputes every cell's orbit search instead of reading the cache.
    ``progress``: an object with ``start(total_trajectories, already)``, ``advance(n)`` and
    ``finish()`` (:class:`fomc.study.progress.Progress`); None logs a line per chunk to the
    ``fomc.study.progress`` logger. Messages go to the ``fomc.study.run`` logger (INFO), and to
    ``say`` as well when it is given.

    The store is locked (:func:`fomc.study.store.exclusive`) for the whole run: a second run into
    the same folder at the same time is refused with one line."""
    out = Path(out)
    store.open_for_writing(out)  # a path fomc may not write is refused before a folder is made
    if progress is None:
        from fomc.study.progress import Progress

        progress = Progress(bar=False)  # a line per chunk, to the logger

    def told(message: str) -> None:
        _log.info(message)
        if say is not None:
            say(message)

    with store.exclusive(out):
        return _run_locked(study, out, resume=resume, force=force, progress=progress, say=told,
                           command=command, cluster=cluster, use_cache=use_cache)  # fmt: skip


def _run_locked(study: Study, out: Path, *, resume: bool, force: bool, progress, say,
                command: str, cluster, use_cache: bool) -> RunSummary:  # fmt: skip
    """:func:`run_study` once the store's lock is held."""
    from fomc.engine.runtime import ensure_runtime

    started = time.perf_counter()
    chunks_dir = out / store.CHUNKS
    manifest_path = out / MANIFEST
    # 1. everything that can refuse or fail, before anything is written
    previous = store.open_for_writing(out)
    continuing = previous is not None and not force
    if continuing:
        _check_resumable(previous, study, out, "resume" if resume else "out")
    elif resume and previous is None:
        say(f"nothing to resume in {out}: starting")
    runtime = ensure_runtime()
    chunk_plan = plan(study)
    prepared, cells = {}, []
    for cell in study.cells:
        prepared[cell.index] = _prepare_cell(cell, say, use_cache=use_cache)
        cells.append(
            {
                "index": cell.index, "coordinates": cell.coordinates, "system": cell.system,
                "scenario": cell.scenario, "alpha": cell.alpha, "period": cell.period,
                "dt": cell.dt, "delay_steps": cell.delay_steps, "t_end": cell.t_end,
                "control_on": cell.control_on, "steps": step_count(cell.t_end, cell.dt),
                "orbit": prepared[cell.index].orbit,
                "memory": _memory_description(study.memory, cell),
                "controllers": _controllers_as_run(prepared[cell.index]),
            }
        )  # fmt: skip
    manifest = {
        store.MARKER: store.STORE_FORMAT,
        "study": study.name,
        "digest": study.digest,
        "command": command,
        "resolved": {"format": RESOLVED_FORMAT, **study.resolved()},  # every setting as run
        "source": study.source,  # what a replay or a cluster worker rebuilds the study from
        "seed": study.seed,
        "trajectories_per_cell": study.trajectories,
        "controllers": list(study.cells[0].controllers),
        "memory": study.memory,
        "sweep": [list(paths) for paths in study.sweep],  # each axis: the paths varying together
        "versions": _versions(),
        "arch": runtime.arch,
        "executor": "in-process" if cluster is None else cluster.describe(),
        "threads": runtime.threads,
        "orbit_cache": use_cache,
        "started": _now(),
        "finished": None,
        "cells": cells,
        "chunks": [chunk.file_name for chunk in chunk_plan],
        # the report's files survive a resume (they are fomc's, for --force to delete)
        store.REPORT_FILES: store.listed(previous, store.REPORT_FILES) if continuing else [],
    }

    # 2. the store: stale temporaries out, the previous run's files out on --force, the manifest
    out.mkdir(parents=True, exist_ok=True)
    stale = store.remove_stale_temporaries(out)
    if stale:
        say(
            f"removed {len(stale)} temporary file(s) left by an interrupted write: "
            f"{', '.join(p.name for p in stale[:3])}{' ...' if len(stale) > 3 else ''}"
        )
    if force and previous is not None:
        removed = store.discard(out, previous)
        say(f"--force: removed the {len(removed)} file(s) the previous run wrote in {out}")
    done, table = set(), None
    if continuing:
        done, rejected = _reusable_chunks(study, chunk_plan, chunks_dir)
        if len(done) < len(chunk_plan) and not rejected and previous.get("finished") is not None:
            # the chunk files are gone (they are not committed) but the finished table is here;
            # a chunk file that is there but broken is named and recomputed, not hidden by it
            table = store.complete_table(
                out / TABLE, study.digest, study.trajectories, [c.index for c in study.cells],
                list(study.cells[0].controllers),
            )  # fmt: skip
        if table is not None:
            say(f"{out} holds a finished run of this study: found its table ({len(table)} rows) "
                f"and {len(done)} of {len(chunk_plan)} chunk files: reusing the table "
                "(--force starts over)")  # fmt: skip
            done = {chunk.file_name for chunk in chunk_plan}
        else:
            for line in rejected:
                say(line)
            say(_continuing_line(out, len(done), len(chunk_plan)) + " (--force starts over)")
    write_json(manifest_path, manifest, indent=1)
    chunks_dir.mkdir(exist_ok=True)

    # 3. the chunks
    reused = len(done)
    kernel_seconds, trajectory_steps, finished = 0.0, 0, 0
    if progress is not None:
        progress.start(total_trajectories=study.trajectories * len(study.cells), already=sum(
            c.stop - c.start for c in chunk_plan if c.file_name in done))  # fmt: skip
    pending = [chunk for chunk in chunk_plan if chunk.file_name not in done]
    if cluster is None:
        results = ((chunk, *run_chunk(study, prepared[chunk.cell], chunk)) for chunk in pending)
    else:  # the cluster's workers compute them (Cluster.run_chunks calls run_chunk there)
        targets = {index: context.reference for index, context in prepared.items()}
        results = cluster.run_chunks(study, pending, targets, say)
    try:
        for chunk, frame, seconds in results:  # in the order chunks complete
            identity = store.chunk_identity(study.digest, chunk.cell, chunk.start, chunk.stop,
                                            list(frame.columns))  # fmt: skip
            store.write_parquet(frame, chunks_dir / chunk.file_name, identity)
            cell = prepared[chunk.cell].cell
            kernel_seconds += seconds
            steps = (chunk.stop - chunk.start) * len(cell.controllers)
            trajectory_steps += steps * step_count(cell.t_end, cell.dt)
            finished += 1
            if progress is not None:
                progress.advance(chunk.stop - chunk.start)
    finally:
        results.close()  # an interrupted run cancels its cluster tasks now, not at collection
    if progress is not None:
        progress.finish()

    # 4. the table and the sample series
    if table is None:
        table = _gather(study, [chunks_dir / chunk.file_name for chunk in chunk_plan])
        label = {"digest": study.digest, "rows": len(table)}
        store.write_parquet(table, out / TABLE, label, key=store.TABLE_METADATA)
    # a finished run of the same study left its sample series: they are the same, keep them
    samples_kept = continuing and previous.get("finished") is not None and store.labelled_as(
        out / SAMPLES, store.SAMPLES_METADATA, study.digest)  # fmt: skip
    if study.series_indices and samples_kept:
        say(f"time series of trajectories {study.series_indices}: reusing {out / SAMPLES}")
    elif study.series_indices:
        say(f"time series of trajectories {study.series_indices} of each cell, every "
            f"{study.sample_every} steps")  # fmt: skip
        store.write_parquet(_samples(study, prepared), out / SAMPLES, {"digest": study.digest},
                            key=store.SAMPLES_METADATA)  # fmt: skip
    seconds = time.perf_counter() - started
    manifest.update(
        finished=_now(), seconds=seconds, chunks_run=finished, chunks_reused=reused,
        kernel_seconds=kernel_seconds, rows=len(table),
    )  # fmt: skip
    write_json(manifest_path, manifest, indent=1)
    return RunSummary(out, len(table), finished, reused, seconds, kernel_seconds, trajectory_steps)


def _gather(study: Study, paths: list[Path]) -> pd.DataFrame:
    """Every chunk, in the canonical order: cell, controller (study order), trajectory."""
    return _gather_frames(study, [pd.read_parquet(path) for path in paths])


def _gather_frames(study: Study, frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Chunks' rows in the canonical order: cell, controller (study order), trajectory."""
    table = pd.concat(frames, ignore_index=True)
    order = {name: position for position, name in enumerate(study.cells[0].controllers)}
    table["_controller_order"] = table["controller"].map(order)
    table = table.sort_values(["cell", "_controller_order", "trajectory"], kind="stable")
    return table.drop(columns="_controller_order").reset_index(drop=True)


def _samples(study: Study, prepared: dict) -> pd.DataFrame:
    """Decimated time series of the kept trajectories of every cell, every controller."""
    from fomc.metrics import in_kernel as loop_metrics

    frames = []
    for cell_context in prepared.values():
        cell, plant = cell_context.cell, cell_context.plant
        scenarios = sample(study.seed, cell, study.series_indices)
        # the chunks' kernel (with the metrics observer, whose output is dropped here): the
        # observer only reads the state, so the series are the same bit for bit, and a study
        # compiles one kernel per controller instead of two
        settings = loop_metrics.MetricSettings(cell.tolerance, cell.steady_steps)
        launches = _launches(cell, cell_context, scenarios, own=False)
        for name, controller in cell.controllers.items():
            series = {}
            for launch in launches:
                part = scenarios if len(launches) == 1 else scenarios.rows(launch.rows)
                solution = _run_scenarios(
                    study, cell_context, _each(controller, name, scenarios, launch.rows), part,
                    launch=launch, save_every=study.sample_every,
                    observe=loop_metrics.LoopMetrics(settings, launch.reference),
                )  # fmt: skip
                reference = None
                if launch.reference is not None:
                    reference = launch.reference(solution.t)
                for b, index in enumerate(part.indices):
                    frame = {
                        "cell": cell.index, "trajectory": int(index), "controller": name,
                        "t": solution.t,
                    }  # fmt: skip
                    for i in range(plant.n):
                        frame[f"x{i + 1}"] = solution.y[b, :, i]
                        if reference is not None:
                            frame[f"x{i + 1}_upo"] = reference[:, i]
                    frame["u"] = solution.aux[b, :, 0]
                    series[int(index)] = pd.DataFrame(frame)
            frames.extend(series[int(index)] for index in scenarios.indices)  # trajectory order
    return pd.concat(frames, ignore_index=True)
