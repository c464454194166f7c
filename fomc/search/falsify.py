"""Falsification: search the uncertainty box for the scenario that maximises a metric, or for one
that violates a requirement: :func:`falsify`.

    import fomc
    result = fomc.falsify("studies/duffing_robustness.toml", controller="linear",
                          objective="steady_state_error", cell=5, budget=1200, seed=1)
    print(result)                       # the worst scenario, its metrics, closed loops used

The optimiser is CMA-ES (the ``cma`` package, Hansen's reference implementation) on the unit
cube of :class:`fomc.search.space.SearchSpace` with bounds [0, 1]: each generation is one
population, evaluated in one batch (:meth:`model.evaluate`: one :func:`fomc.evaluate` of the
whole population, never one scenario per kernel launch). The search stops when the next
generation would exceed ``budget`` closed loops, when the requirement ``until`` is violated
(the first generation holding a violation; the worst of its violating rows is reported), or when
a run stops (diverges): nothing is worse than a diverged run, so it is the worst case found.

What it cannot promise: the worst case found is a lower bound of the true worst case (a larger
value may hide where the search did not look); a different seed or budget may find a worse one.
Seeded: the same seed, model and budget give the same points and so the same answer (the
engine's rows do not depend on chunking: :func:`fomc.evaluate`); the random generator is CMA's
own, seeded, and numpy's global generator is restored afterwards.

:func:`random_search` spends the same budget on independent uniform points of the same cube: the
baseline a falsifier has to beat.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.search import failure
from fomc.search.model import StudyModel, objective_values
from fomc.search.space import DEFAULT_TAIL, SearchSpace

log = logging.getLogger(__name__)

#: The largest budget of closed loops one search may spend.
MAX_BUDGET = 10_000_000


@dataclass
class FalsifyResult:
    """What a search found. ``worst``: the worst scenario (quantity -> value); ``worst_row``: its
    metrics (the model's row); ``value``: its objective value (+inf: it diverged, or never
    converged for a time); ``closed_loops``: scenarios evaluated; ``history``: per generation,
    the closed loops so far, the generation's best and the best so far; ``violated``: whether
    ``until`` was violated (None without one); ``stopped``: why the search ended; ``space``: the
    quantities searched, with their ranges; ``notes``: what the reader must know (unbounded laws
    searched in probability space)."""

    objective: str
    until: str | None
    worst: dict
    worst_row: dict
    value: float
    closed_loops: int
    budget: int
    seed: int
    method: str
    history: pd.DataFrame
    violated: bool | None
    stopped: str
    space: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    model: str = ""

    def __repr__(self) -> str:
        scenario = ", ".join(f"{k} = {v:.6g}" for k, v in self.worst.items())
        verdict = (
            ""
            if self.violated is None
            else (f"; requirement {self.until!r} {'violated' if self.violated else 'held'}")
        )
        return (
            f"<FalsifyResult ({self.method}) {self.objective} = {self.value:.6g} after "
            f"{self.closed_loops} closed loops{verdict}: {scenario}>"
        )

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "objective": self.objective,
            "until": self.until,
            "model": self.model,
            "value": _json_number(self.value),
            "worst": self.worst,
            "worst_metrics": {k: _json_value(v) for k, v in self.worst_row.items()},
            "closed_loops": self.closed_loops,
            "budget": self.budget,
            "seed": self.seed,
            "generations": len(self.history),
            "violated": self.violated,
            "stopped": self.stopped,
            "space": self.space,
            "notes": self.notes,
        }


def _json_number(value: float):
    return value if math.isfinite(value) else ("inf" if value > 0 else "-inf")


def _json_value(value):
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return None if math.isnan(value) else _json_number(value)
    return value


def _model(model, controller, cell):
    if hasattr(model, "evaluate") and hasattr(model, "laws"):
        if controller is not None:
            raise FomcInputError(
                "controller", controller, "nothing with a model object (its controller is its own)"
            )
        return model
    if controller is None:
        raise FomcInputError("controller", None, "the name of one of the study's controllers")
    return StudyModel(model, controller, cell)


def _budget(budget) -> int:
    if (
        isinstance(budget, bool)
        or not isinstance(budget, int | np.integer)
        or not (1 <= budget <= MAX_BUDGET)
    ):
        raise FomcInputError("budget", budget, f"an integer in 1 .. {MAX_BUDGET} (closed loops)")
    return int(budget)


def _seed(seed) -> int:
    if (
        isinstance(seed, bool)
        or not isinstance(seed, int | np.integer)
        or not (0 <= seed < 2**32 - 1)
    ):
        raise FomcInputError("seed", seed, "an integer in 0 .. 2^32 - 2")
    return int(seed)


class _Scorer:
    """The number a search maximises, per row, and whether a row ends the search."""

    def __init__(self, model, objective, until) -> None:
        names = list(model.metrics)
        if objective is None and until is None:
            raise FomcInputError(
                "objective",
                None,
                f"a metric to maximise ({', '.join(names)}), or a requirement to violate (until)",
            )
        if objective is not None and objective not in names:
            raise FomcInputError("objective", objective, f"one of {', '.join(names)}")
        self.objective = objective
        self.until = None if until is None else failure.parse(until, names, "until")

    @property
    def name(self) -> str:
        return self.objective or f"margin of ({self.until.text})"

    def score(self, rows: pd.DataFrame) -> np.ndarray:
        if self.objective is not None:
            return objective_values(rows, self.objective)
        return self.until.margin(rows)

    def violated(self, rows: pd.DataFrame) -> np.ndarray:
        if self.until is None:
            return np.zeros(len(rows), dtype=bool)
        return self.until.holds(rows)


class _Search:
    """The bookkeeping both searches share: the best so far, the history, the stop."""

    def __init__(self, model, space, scorer, budget, seed, method) -> None:
        self.model, self.space, self.scorer = model, space, scorer
        self.budget, self.seed, self.method = budget, seed, method
        self.used = 0
        self.best_value, self.best_point, self.best_row = -math.inf, None, None
        self.history: list[dict] = []
        self.violated = False
        self.stopped = f"the budget of {budget} closed loops"

    def evaluate(self, units: np.ndarray) -> tuple[np.ndarray, bool]:
        """Score a population (unit-cube points); True when the search must stop."""
        design = self.space.from_unit(units)
        rows = self.model.evaluate(design)
        self.used += len(design)
        score = self.scorer.score(rows)
        violated = self.scorer.violated(rows)
        candidates = np.flatnonzero(violated) if violated.any() else np.arange(len(rows))
        finite = np.where(np.isnan(score), -math.inf, score)
        best = int(candidates[np.argmax(finite[candidates])])
        better = finite[best] > self.best_value or self.best_point is None
        if violated.any() and not self.violated:
            better = True  # the first violation is what the search was for
        if better:
            self.best_value = float(finite[best])
            self.best_point = design.iloc[best].to_dict()
            # the row's place in its generation says nothing: its scenario is ``worst``
            row = rows.iloc[best].to_dict()
            self.best_row = {k: v for k, v in row.items() if k not in ("cell", "trajectory")}
        self.history.append(
            {
                "generation": len(self.history),
                "closed_loops": self.used,
                "generation_best": float(finite.max()),
                "best": self.best_value,
            }
        )
        log.info(
            "generation %d: %d closed loops, best %s = %.6g",
            len(self.history) - 1,
            self.used,
            self.scorer.name,
            self.best_value,
        )
        if violated.any():
            self.violated = True
            self.stopped = f"the requirement {self.scorer.until.text!r} was violated"
            return score, True
        if self.best_value == math.inf:
            self.stopped = "a run stopped (diverged), or never reached its time: nothing is worse"
            return score, True
        return score, False

    def result(self) -> FalsifyResult:
        return FalsifyResult(
            objective=self.scorer.name,
            until=None if self.scorer.until is None else self.scorer.until.text,
            worst={k: float(v) for k, v in self.best_point.items()},
            worst_row=self.best_row,
            value=self.best_value,
            closed_loops=self.used,
            budget=self.budget,
            seed=self.seed,
            method=self.method,
            history=pd.DataFrame(self.history),
            stopped=self.stopped,
            violated=None if self.scorer.until is None else self.violated,
            space=self.space.describe(),
            notes=self.space.notes,
            model=model_description(self.model),
        )


def model_description(model) -> str:
    describe = getattr(model, "describe", None)
    return describe() if callable(describe) else repr(model)


def check_falsify(
    model,
    *,
    controller=None,
    objective=None,
    until=None,
    budget=600,
    seed=0,
    cell=0,
    popsize=None,
    sigma0=0.3,
    tail=DEFAULT_TAIL,
):
    """Every check of :func:`falsify`'s arguments, starting no engine (the command line calls it
    before Taichi starts): (model, scorer, space, budget, seed, popsize), or a FomcInputError."""
    model = _model(model, controller, cell)
    budget, seed = _budget(budget), _seed(seed)
    scorer = _Scorer(model, objective, until)
    space = SearchSpace(model.laws, tail=tail)
    if popsize is None:
        popsize = max(8, 4 + int(3 * math.log(max(space.d, 2))))
    if isinstance(popsize, bool) or not isinstance(popsize, int) or not 2 <= popsize <= budget:
        raise FomcInputError("popsize", popsize, f"an integer in 2 .. budget = {budget}")
    if not (isinstance(sigma0, float | int) and 0.0 < sigma0 <= 1.0):
        raise FomcInputError("sigma0", sigma0, "a step in (0, 1] of the unit cube")
    return model, scorer, space, budget, seed, popsize


def falsify(
    model,
    *,
    controller: str | None = None,
    objective: str | None = None,
    until: str | None = None,
    budget: int = 600,
    seed: int = 0,
    cell: int = 0,
    popsize: int | None = None,
    sigma0: float = 0.3,
    tail: float = DEFAULT_TAIL,
) -> FalsifyResult:
    """Search ``model``'s uncertainty box for its worst scenario by CMA-ES (module docstring).

    ``model``: a :class:`fomc.Study`, a study file's path (then ``controller`` names the
    controller and ``cell`` the sweep cell) or a model object (:mod:`fomc.search.model`).
    ``objective``: the metric to maximise (:data:`fomc.search.model.METRICS`); ``until``: a
    requirement expression (:mod:`fomc.search.failure`): the search stops at its first violation,
    and without an objective it climbs the expression's margin. ``budget``: the most closed
    loops; ``popsize``: scenarios per generation (default CMA's 4 + 3 ln d, at least 8);
    ``sigma0``: the initial step in the unit cube; ``tail``: the probability cut from each end of
    an unbounded law. A mistake raises :class:`~fomc.errors.FomcInputError` naming the argument."""
    import cma

    model, scorer, space, budget, seed, popsize = check_falsify(
        model,
        controller=controller,
        objective=objective,
        until=until,
        budget=budget,
        seed=seed,
        cell=cell,
        popsize=popsize,
        sigma0=sigma0,
        tail=tail,
    )
    d = space.d
    search = _Search(model, space, scorer, budget, seed, "CMA-ES")
    generator = np.random.default_rng([seed, 0xFA15])
    start = generator.uniform(0.25, 0.75, size=max(d, 2))  # CMA needs 2 dimensions at least
    state = np.random.get_state()
    try:
        strategy = cma.CMAEvolutionStrategy(
            start,
            float(sigma0),
            {
                "bounds": [0.0, 1.0],
                "popsize": popsize,
                "seed": seed + 1,
                "verbose": -9,
                "tolx": 1e-8,
                "tolfun": 0.0,
                "tolflatfitness": 10**6,
                "maxfevals": budget,
            },
        )
        while search.used + popsize <= budget:
            points = np.asarray(strategy.ask())
            score, stop = search.evaluate(points[:, :d])
            if stop:
                break
            # CMA minimises; a stopped run ended the search above, so every score is finite
            strategy.tell(list(points), list(-np.asarray(score, dtype=np.float64)))
            if strategy.stop():
                search.stopped = f"CMA-ES converged ({', '.join(strategy.stop())})"
                break
    finally:
        np.random.set_state(state)
    return search.result()


def random_search(
    model,
    *,
    controller: str | None = None,
    objective: str | None = None,
    until: str | None = None,
    budget: int = 600,
    seed: int = 0,
    cell: int = 0,
    batch: int = 1000,
    tail: float = DEFAULT_TAIL,
) -> FalsifyResult:
    """``budget`` independent uniform points of the same cube as :func:`falsify`, in batches of
    ``batch``: the baseline a falsifier must beat with the same budget."""
    model = _model(model, controller, cell)
    budget, seed = _budget(budget), _seed(seed)
    scorer = _Scorer(model, objective, until)
    space = SearchSpace(model.laws, tail=tail)
    search = _Search(model, space, scorer, budget, seed, "random sampling")
    generator = np.random.default_rng([seed, 0x5A3D])
    points = generator.random((budget, space.d))  # drawn whole: the same points for any batch
    for start in range(0, budget, batch):
        _, stop = search.evaluate(points[start : start + batch])
        if stop:
            break
    return search.result()
