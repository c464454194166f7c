"""Run a design matrix made elsewhere (SALib, OpenTURNS, a colleague's CSV) in the batched engine:
:func:`evaluate`.

    import fomc, pandas as pd
    study = fomc.load_study("studies/quickstart.toml")
    design = pd.DataFrame({"theta3": [0.1, 0.15, 0.2], "x0_1": [0.0, 0.5, -0.5]})
    rows = fomc.evaluate(study, design)            # 3 scenarios x 2 controllers x 2 cells

The design's columns are quantities of the study, by their names in ``trajectories.parquet``
(:mod:`fomc.study.uncertainty`); row i is scenario (trajectory) i. A quantity that is not a column
takes the study's value: its fixed value where the study fixes it, its nominal value where the
study draws it from a law (theta: the plant's nominal parameters, x0: the plant's initial state,
the disturbance: none, alpha, control_on and the controllers' settings: the study's). The result
is the rows ``fomc run`` writes to ``trajectories.parquet`` (one per scenario, controller and sweep
cell, in the table's order: cell, controller, trajectory), computed by the same chunks
(:func:`fomc.study.run.run_chunk`) from the same study with this table as its design: bit for bit
what ``fomc run`` gives for the study with ``[uncertainty] design = { file = ... }`` holding the
table (``tests/test_designs.py``). Nothing is written but the caches every run keeps (the orbit
search's, Taichi's kernels); progress goes to the ``fomc.study.evaluate`` logger.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import replace
from pathlib import Path

import pandas as pd

from fomc.errors import FomcInputError
from fomc.study.config import Study, StudyErrors, load_study, study_from_mapping
from fomc.study.designs import table_from_frame

log = logging.getLogger(__name__)

#: The design table's name in messages.
SOURCE = "the design DataFrame"


def evaluate(study: Study | str | Path, design: pd.DataFrame, controllers=None, *,
             use_cache: bool = True) -> pd.DataFrame:  # fmt: skip
    """The rows of every scenario of ``design`` under every controller of ``study`` (a
    :class:`Study` or a study file's path), or those named in ``controllers``, in every sweep
    cell (see the module docstring). A mistake (an unknown, repeated or non-numeric column, a
    value out of its quantity's range, an unknown controller) raises a
    :class:`~fomc.errors.FomcInputError` naming ``design`` or ``controllers``. ``use_cache``:
    False recomputes the orbit searches."""
    from fomc.study.run import Chunk, _gather_frames, _prepare_cell, run_chunk

    if not isinstance(study, Study):
        study = load_study(study)
    chosen = _chosen(study, controllers)
    runnable = with_design(study, table_from_frame(design, SOURCE, "design"))
    runnable = replace(runnable, cells=tuple(
        replace(cell, controllers={name: cell.controllers[name] for name in chosen})
        for cell in runnable.cells))  # fmt: skip
    frames = []
    for cell in runnable.cells:
        prepared = _prepare_cell(cell, log.info, use_cache=use_cache)
        for start in range(0, runnable.trajectories, runnable.chunk):
            chunk = Chunk(cell.index, start, min(start + runnable.chunk, runnable.trajectories))
            log.info("cell %d: scenarios %d .. %d", cell.index, chunk.start, chunk.stop - 1)
            frame, _ = run_chunk(runnable, prepared, chunk)
            frames.append(frame)
    return _gather_frames(runnable, frames)


def with_design(study: Study, table) -> Study:
    """``study`` with the design ``table`` (a :class:`fomc.study.designs.DesignTable`) in every
    cell, the quantities it lacks at their fixed or nominal values, as many trajectories as it has
    rows and no time series: the study validated again, so that every rule of a design file holds
    (a mistake names ``design``)."""
    source = copy.deepcopy({k: v for k, v in study.source.items() if k != "uncertainty"})
    uncertainty = dict(study.source.get("uncertainty") or {})
    uncertainty["design"] = replace(table, complete=False)
    source["uncertainty"] = uncertainty
    source.setdefault("study", {})["trajectories"] = table.rows
    engine = source.setdefault("engine", {})
    engine["samples"], engine["keep"] = 0, []
    try:
        return study_from_mapping(source)
    except StudyErrors as errors:
        raise StudyErrors([_named(error) for error in errors.errors]) from None
    except FomcInputError as error:
        raise _named(error) from None


def _named(error: FomcInputError) -> FomcInputError:
    """An error about the design names the argument ``design``, not a study-file field."""
    if error.field.startswith("uncertainty.design"):
        return FomcInputError("design", error.given, error.allowed)
    return error


def _chosen(study: Study, controllers) -> list[str]:
    names = list(study.cells[0].controllers)
    if controllers is None:
        return names
    if isinstance(controllers, str):
        controllers = [controllers]
    try:
        chosen = list(dict.fromkeys(controllers))
    except TypeError:
        allowed = f"names among {', '.join(names)}"
        raise FomcInputError("controllers", controllers, allowed) from None
    unknown = [c for c in chosen if c not in names]
    if unknown or not chosen:
        raise FomcInputError("controllers", unknown or chosen, f"names among {', '.join(names)}")
    return chosen
