"""What a search evaluates: a *model* maps a design table (a column per quantity, a row per
scenario) to a table of metrics (a row per scenario, in the same order, with a ``status``
column), all rows in one batch.

:class:`StudyModel` is the closed loop of one controller in one cell of a study, evaluated by
:func:`fomc.evaluate` (the rows ``fomc run`` would write: the same chunks, bit for bit, so the
answer does not depend on the study's chunk size). Any object with the same members is a model
too (the tests run reference problems of the engine that way): ``laws`` ((name, law) pairs),
``metrics`` (the names a requirement may read), ``evaluate(design) -> DataFrame`` and
``closed_loops`` (the scenarios evaluated so far).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError

#: The metrics of trajectories.parquet a search may maximise or a requirement may read: those
#: of the vocabulary (:mod:`fomc.metrics`) that are numbers of a run.
METRICS = (
    "steady_state_error",
    "steady_state_error_max",
    "convergence_time",
    "periodicity_time",
    "periodicity_error",
    "periodicity_error_max",
    "control_rms",
    "control_peak",
    "control_steady_rms",
    "k_hat_final",
    "state_peak",
)


class StudyModel:
    """Controller ``controller`` in cell ``cell`` of ``study`` (a :class:`fomc.Study` or a study
    file's path): its uncertain quantities (``laws``: those the cell draws from a law) and their
    closed loops, in batches."""

    def __init__(self, study, controller: str, cell: int = 0) -> None:
        from fomc.study.config import Study, load_study

        if not isinstance(study, Study):
            if not isinstance(study, str | Path):
                raise FomcInputError(
                    "study", type(study).__name__, "a fomc.Study or the path of a study file"
                )
            study = load_study(study)
        if (
            isinstance(cell, bool)
            or not isinstance(cell, int | np.integer)
            or not (0 <= cell < len(study.cells))
        ):
            raise FomcInputError("cell", cell, f"a cell index in 0 .. {len(study.cells) - 1}")
        names = list(study.cells[cell].controllers)
        if not isinstance(controller, str) or controller not in names:
            raise FomcInputError("controller", controller, f"one of {', '.join(names)}")
        self.source_study = study
        self.cell = int(cell)
        self.controller = controller
        self.study = _one_cell(study, self.cell)
        self.laws = tuple((q.name, law) for q, law in self.study.cells[0].uncertainty.drawn)
        self.metrics = METRICS
        self.closed_loops = 0

    def __repr__(self) -> str:
        return (
            f"<StudyModel {self.study.name!r} cell {self.cell}, controller "
            f"{self.controller!r}: {len(self.laws)} uncertain quantities>"
        )

    def describe(self) -> str:
        cell = self.source_study.cells[self.cell]
        where = ", ".join(f"{k} = {v}" for k, v in cell.coordinates.items())
        return (
            f"study {self.study.name}, cell {self.cell}{f' ({where})' if where else ''}, "
            f"controller {self.controller}"
        )

    def evaluate(self, design: pd.DataFrame) -> pd.DataFrame:
        """The rows of ``design``'s scenarios under the controller, in design order."""
        from fomc.study.evaluate import evaluate

        rows = evaluate(self.study, design, controllers=[self.controller])
        rows = rows.sort_values("trajectory", kind="stable").reset_index(drop=True)
        self.closed_loops += len(design)
        return rows

    def study_of(self, design: pd.DataFrame, file: Path):
        """The one-cell study running ``design`` (written to ``file``, a CSV) as its design file:
        what ``fomc run`` runs into a store that ``fomc simulate --from`` replays."""
        from fomc.study.config import study_from_mapping

        file = Path(file).resolve()
        design.to_csv(file, index=False, float_format="%.17g")
        source = copy.deepcopy(self.study.source)
        uncertainty = dict(source.get("uncertainty") or {})
        uncertainty["design"] = {"file": str(file)}
        source["uncertainty"] = uncertainty
        source.setdefault("study", {})["trajectories"] = len(design)
        source["controllers"] = {self.controller: source["controllers"][self.controller]}
        engine = source.setdefault("engine", {})
        engine["samples"], engine["keep"] = len(design), []
        return study_from_mapping(source)


def _one_cell(study, cell: int):
    """``study`` reduced to its cell ``cell``: the sweep removed, the cell's values set."""
    if len(study.cells) == 1:
        return study
    values = {"sweep": None, **study.cells[cell].coordinates}
    return study.with_values(values)


def objective_values(rows: pd.DataFrame, metric: str) -> np.ndarray:
    """``metric`` of every row as the worse-is-larger number a falsifier maximises: a run that
    stopped is +inf (the worst case), and so is a NaN of a run that did not (a time that never
    came: never converged)."""
    value = pd.to_numeric(rows[metric], errors="coerce").to_numpy(dtype=np.float64)
    stopped = (rows["status"].astype(str) != "OK").to_numpy() if "status" in rows else False
    return np.where(stopped | np.isnan(value), np.inf, value)
