"""Global sensitivity of a study: which uncertain quantity decides each controller's metrics.

::

    import fomc
    result = fomc.sensitivity("studies/duffing_sensitivity.toml", n=256)   # fomc.api
    result.sobol          # tidy: controller, metric, quantity, S1 [low, high], ST [low, high], n
    result.morris         # controller, metric, quantity, mu_star [low, high], sigma, r

What is run (:func:`analyse`, one code path for every model):

1. the quantities are those the study draws from a law (:attr:`Uncertainty.drawn
   <fomc.study.uncertainty.Uncertainty.drawn>`; ``quantities`` may name a subset, the others
   then keep their nominal values), d of them;
2. SALib's Saltelli design of base sample n on a scrambled Sobol' sequence (n (d + 2) points of
   [0, 1)^d) and, unless ``morris = 0``, r Morris trajectories (r (d + 1) points;
   :mod:`fomc.study.indices`, the one module that calls SALib), each column mapped through its
   quantity's inverse CDF (:meth:`Distribution.ppf <fomc.study.uncertainty.Distribution.ppf>`):
   the design follows the study's laws, a choice law (the order alpha) included;
3. the points are evaluated as one design by the batched engine (:func:`fomc.study.evaluate.
   evaluate`: one row per scenario and controller, bit for bit what ``fomc run`` gives for a
   design file of the same points);
4. each metric is reduced to one finite number per run (below: censored and stopped runs have a
   value, none is dropped), and SALib's estimators give, per controller and metric, the
   first-order and total Sobol' indices with bootstrap intervals and Morris's mu* and sigma.

How the metrics enter (:data:`fomc.study.sensitivity_settings.METRICS`): ``converged`` as 1 or 0
(a stopped run: 0); ``steady_state_error`` and the control effort ``control_rms`` on a log10
scale (both span decades: on a linear scale the few runs far from the orbit, or with a large
control, would carry all the variance and the intervals would be useless); the times
``convergence_time`` and ``periodicity_time`` censored at the horizon: a run that never converged
enters at t_end - t_on, the longest time after switch-on a run of the design can show (t_on the
earliest switch-on of the design where control_on is uncertain: one value for every "never", so
that a run switched on later does not look faster for having had less time); a converged run's
time is at most t_end - its t_on - steady window, so the censored value sits above every
observed one and keeps their order (never is later than any time seen). Sobol' estimators
need a value at every design point (the A, B and A_B^j matrices are paired row by row: dropping
one run breaks the estimate of every index that uses its row), and an infinite time has no
variance, so the horizon, a lower bound of the true time, stands in: the index then measures
"how long until convergence, never counted as the horizon", which mixes whether and how fast
(read it beside the index of ``converged``). A run that stopped (OUT_OF_BOUNDS, NON_FINITE,
SINGULAR: a diverged run is data) enters at the worst value of the runs that finished: not
converged, the horizon for the times, the largest log10 error and log10 control effort of the
finished runs (a diverged run is at least as bad as the worst finished one; a number such as the
state bound, 1e6, would instead dwarf the spread of the others and give a handful of diverged
runs all the variance). Each (controller, metric) counts its stopped and censored runs
(:attr:`Sensitivity.outcomes`, and the columns ``stopped`` and ``censored`` of the table). A metric
that does not vary over the design (every run failed) has no index: its row says so (NaN).

The built-in test problems go through the same :func:`analyse`: :func:`ishigami` (the
Ishigami function, exact indices known) and :func:`relaxation_model` (the engine's fractional
relaxation y(t) = x0 E_a(-lambda t^a), reference indices by quadrature in the tests).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.study import indices
from fomc.study.config import Study, load_study
from fomc.study.sensitivity_settings import (
    METRICS,
    SensitivitySettings,
    check_names,
    parse,
)
from fomc.study.uncertainty import Distribution
from fomc.validate import MAX_TRAJECTORIES

log = logging.getLogger(__name__)

#: The floor of an error or a control effort before the log (exactly 0 would be -inf).
FLOOR = 1e-16
#: The largest bootstrap half-width of an index below which the intervals separate quantities
#: whose indices differ by a tenth of the variance; above it the report warns.
USEFUL_HALF_WIDTH = 0.1
#: The spawn key of the sensitivity seeds (apart from a study's own draws).
SEED_KEY = 0x5E5
SOBOL_COLUMNS = ("controller", "metric", "quantity", "S1", "S1_low", "S1_high", "ST", "ST_low",
                 "ST_high", "n", "evaluations", "stopped", "censored")  # fmt: skip
MORRIS_COLUMNS = ("controller", "metric", "quantity", "mu_star", "mu_star_low", "mu_star_high",
                  "sigma", "mu", "r")  # fmt: skip


@dataclass(frozen=True)
class Response:
    """What a model gives for a design: per (group, metric) one finite number per design row
    (``values``), the rows that stopped and that entered at a censored value (``stopped``,
    ``censored``: one bool per row), the runs made (``evaluations``) and, for a study, the rows
    of the table (``rows``)."""

    values: dict[tuple[str, str], np.ndarray]
    stopped: dict[tuple[str, str], np.ndarray]  # (rows,) bool
    censored: dict[tuple[str, str], np.ndarray]  # (rows,) bool
    evaluations: int
    rows: pd.DataFrame | None = None


@dataclass(frozen=True)
class Model:
    """What :func:`analyse` analyses: its ``quantities`` (name, law), ``groups`` (the
    controllers; one group for a test problem), ``metrics`` and ``evaluate``: a design (a
    DataFrame, a column per quantity, a row per scenario) -> :class:`Response`. ``unit``: what
    one evaluation is, for the cost line."""

    name: str
    quantities: tuple[tuple[str, Distribution], ...]
    groups: tuple[str, ...]
    metrics: tuple[str, ...]
    evaluate: Callable[[pd.DataFrame], Response]
    unit: str = "closed loops"
    description: dict = field(default_factory=dict)


@dataclass(eq=False)
class Sensitivity:
    """The indices of one analysis: ``sobol`` (:data:`SOBOL_COLUMNS`, one row per controller,
    metric and quantity), ``morris`` (:data:`MORRIS_COLUMNS`; empty without screening),
    ``outcomes`` (per controller and metric: whether it varies, its stopped and censored runs,
    its mean and range), the ``quantities`` with their laws, the ``settings``, the runs made and
    their wall time (``seconds``, compile and orbit searches included) and the evaluated ``rows``
    (a study's table rows, design included)."""

    name: str
    settings: SensitivitySettings
    quantities: tuple[tuple[str, str], ...]
    sobol: pd.DataFrame
    morris: pd.DataFrame
    outcomes: pd.DataFrame
    evaluations: int
    seconds: float
    seed: int
    unit: str = "closed loops"
    rows: pd.DataFrame | None = field(default=None, repr=False)
    description: dict = field(default_factory=dict)

    @property
    def rate(self) -> float:
        """Evaluations (closed loops) per second of the run."""
        return self.evaluations / self.seconds if self.seconds > 0 else math.inf

    def to_pandas(self) -> pd.DataFrame:
        return self.sobol.copy()

    def __repr__(self) -> str:
        groups = list(dict.fromkeys(self.sobol["controller"]))
        return (f"<fomc Sensitivity of {self.name!r}: {len(self.quantities)} quantities x "
                f"{len(groups)} controller(s) x {self.sobol['metric'].nunique()} metric(s), "
                f"n = {self.settings.n}, {self.evaluations} {self.unit} in {self.seconds:.1f} s "
                f"({self.rate:.3g}/s)>")  # fmt: skip


def _seed(seed: int, purpose: int) -> int:
    sequence = np.random.SeedSequence([seed, purpose], spawn_key=(SEED_KEY,))
    return int(sequence.generate_state(1, np.uint32)[0]) + 1


def analyse(model: Model, settings: SensitivitySettings, seed: int) -> Sensitivity:
    """Sobol' indices (and Morris's, unless ``settings.morris`` is 0) of every metric of
    ``model`` for each of its groups (see the module docstring)."""
    names = [name for name, _ in model.quantities]
    d = len(names)
    n, r, levels = settings.n, settings.morris, settings.levels
    unit_sobol = indices.sobol_design(d, n, _seed(seed, 1))
    unit_morris = indices.morris_design(d, r, levels, _seed(seed, 2)) if r else np.zeros((0, d))
    probabilities = np.vstack([unit_sobol, indices.stratum_centres(unit_morris, levels)])
    design = pd.DataFrame({name: law.ppf(probabilities[:, j])
                           for j, (name, law) in enumerate(model.quantities)})  # fmt: skip
    log.info("%s: %d quantities, %d Sobol' points (n = %d) and %d Morris points (r = %d) x %d "
             "group(s)", model.name, d, len(unit_sobol), n, len(unit_morris), r,
             len(model.groups))  # fmt: skip
    started = time.perf_counter()
    response = model.evaluate(design)
    seconds = time.perf_counter() - started
    sobol_rows, morris_rows, outcome_rows = [], [], []
    split = len(unit_sobol)
    for group in model.groups:
        for metric in model.metrics:
            key = (group, metric)
            values = np.asarray(response.values[key], dtype=np.float64)
            y, y_morris = values[:split], values[split:]
            stopped = np.asarray(response.stopped[key], dtype=bool)
            censored = np.asarray(response.censored[key], dtype=bool)
            varies = bool(np.ptp(y) > 0) if len(y) else False
            if censored[:split].all():
                varies, reason = False, "every run entered at a censored or stand-in value"
            else:
                reason = "" if varies else f"every run has the value {y[0]:.6g}"
            counts = {"stopped": int(stopped[:split].sum()),
                      "censored": int(censored[:split].sum())}  # fmt: skip
            outcome_rows.append({
                "controller": group, "metric": metric, "varies": varies, "reason": reason,
                "runs": split, **counts,
                "morris_runs": len(values) - split,
                "morris_stopped": int(stopped[split:].sum()),
                "morris_censored": int(censored[split:].sum()),
                "mean": float(np.mean(y)), "min": float(np.min(y)), "max": float(np.max(y)),
            })  # fmt: skip
            common = {"n": n, "evaluations": split, **counts}
            if varies:
                found = indices.sobol_indices(y, d, resamples=settings.resamples,
                                              confidence=settings.confidence,
                                              seed=_seed(seed, 3))  # fmt: skip
            for j, name in enumerate(names):
                row = {"controller": group, "metric": metric, "quantity": name}
                if varies:
                    s1, c1, st, ct = (found.S1[j], found.S1_conf[j], found.ST[j], found.ST_conf[j])
                    row.update(S1=s1, S1_low=s1 - c1, S1_high=s1 + c1, ST=st, ST_low=st - ct,
                               ST_high=st + ct)  # fmt: skip
                else:
                    row.update({k: math.nan for k in SOBOL_COLUMNS[3:9]})
                sobol_rows.append({**row, **common})
            if r:
                screened = indices.morris_indices(unit_morris, y_morris, levels,
                                                  resamples=settings.resamples,
                                                  confidence=settings.confidence,
                                                  seed=_seed(seed, 4))  # fmt: skip
                for j, name in enumerate(names):
                    mu_star, half = screened.mu_star[j], screened.mu_star_conf[j]
                    morris_rows.append({
                        "controller": group, "metric": metric, "quantity": name,
                        "mu_star": mu_star, "mu_star_low": mu_star - half,
                        "mu_star_high": mu_star + half, "sigma": screened.sigma[j],
                        "mu": screened.mu[j], "r": r,
                    })  # fmt: skip
    return Sensitivity(
        name=model.name, settings=settings,
        quantities=tuple((name, law.text()) for name, law in model.quantities),
        sobol=pd.DataFrame(sobol_rows, columns=list(SOBOL_COLUMNS)),
        morris=pd.DataFrame(morris_rows, columns=list(MORRIS_COLUMNS)),
        outcomes=pd.DataFrame(outcome_rows), evaluations=response.evaluations,
        seconds=seconds, seed=seed, unit=model.unit, rows=response.rows,
        description=dict(model.description),
    )  # fmt: skip


# -- metrics of a study's rows ----------------------------------------------------------------

def metric_values(rows: pd.DataFrame, metric: str, t_end: float,
                  control_on: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """One finite number per row (a controller's rows in design order) for ``metric``, which
    rows stopped and which entered at a censored or stand-in value (module docstring)."""
    stopped = (rows["status"] != "OK").to_numpy()
    if metric == "converged":
        values = rows["converged"].to_numpy(dtype=np.float64)
        values[stopped] = 0.0
        return values, stopped, stopped.copy()
    raw = rows[metric].to_numpy(dtype=np.float64).copy()
    missing = ~np.isfinite(raw) | stopped
    if metric in ("convergence_time", "periodicity_time"):
        switch_on = rows["control_on"].to_numpy(dtype=np.float64) if "control_on" in rows \
            else np.full(len(rows), control_on)  # fmt: skip
        values = np.where(missing, t_end - switch_on.min(), raw)
    else:  # errors and control effort, on a log10 scale; a missing value: the worst finished
        logged = np.log10(np.maximum(np.where(missing, 1.0, raw), FLOOR))
        worst = float(logged[~missing].max()) if (~missing).any() else 0.0
        values = np.where(missing, worst, logged)
    return values, stopped, missing


def closed_loop_model(study: Study, settings: SensitivitySettings) -> Model:
    """The study's closed loops as a :class:`Model` of its drawn quantities (or
    ``settings.quantities``) and controllers (or ``settings.controllers``)."""
    from fomc.study.evaluate import evaluate

    cell = study.cells[0]
    drawn = [(q.name, law) for q, law in cell.uncertainty.drawn]
    chosen = settings.quantities or tuple(name for name, _ in drawn)
    quantities = tuple((name, law) for name, law in drawn if name in chosen)
    controllers = tuple(settings.controllers or cell.controllers)

    def run(design: pd.DataFrame) -> Response:
        rows = evaluate(study, design, list(controllers))
        values, stopped, censored = {}, {}, {}
        for controller in controllers:
            mine = rows[rows["controller"] == controller].sort_values("trajectory")
            for metric in settings.metrics:
                key = (controller, metric)
                values[key], stopped[key], censored[key] = metric_values(
                    mine, metric, cell.t_end, cell.control_on)  # fmt: skip
        return Response(values, stopped, censored, len(rows), rows)

    fixed = [f"{q.name} = {law.text()}" for q, law in cell.uncertainty.quantities
             if q.name not in chosen and not law.is_fixed]  # fmt: skip
    description = {"study": study.name, "system": cell.system, "alpha": cell.alpha,
                   "t_end": cell.t_end, "control_on": cell.control_on, "period": cell.period,
                   "tolerance": cell.tolerance, "nominal": fixed,
                   "digest": study.digest}  # fmt: skip
    return Model(study.name, quantities, controllers, tuple(settings.metrics), run,
                 description=description)  # fmt: skip


def settings_for(study: Study, options: dict | None = None, prefix: str = ""
                 ) -> SensitivitySettings:  # fmt: skip
    """The study file's ``[analysis.sensitivity]`` with ``options`` (keywords of
    :data:`fomc.study.sensitivity_settings.KEYS`, None: the file's) over it, checked against
    the study (a mistake in ``options`` names ``prefix + key``)."""
    table = (study.source.get("analysis") or {}).get("sensitivity") or {}
    settings = parse(table, "analysis.sensitivity.")
    settings = parse({k: v for k, v in (options or {}).items() if v is not None}, prefix,
                     settings)  # fmt: skip
    if len(study.cells) > 1:
        raise FomcInputError("sweep", f"{len(study.cells)} cells", "a study without [sweep] (one "
                             "sensitivity analysis per cell: set the swept value and run each)")
    cell = study.cells[0]
    check_names(settings, [q.name for q, _ in cell.uncertainty.drawn], list(cell.controllers),
                prefix)  # fmt: skip
    d = len(settings.quantities or cell.uncertainty.drawn)
    points = settings.n * (d + 2) + settings.morris * (d + 1)
    if points > MAX_TRAJECTORIES:
        raise FomcInputError(f"{prefix}n", settings.n, f"a base sample with n (d + 2) + morris "
                             f"(d + 1) <= {MAX_TRAJECTORIES} scenarios (d = {d}: {points})")
    return settings


def sensitivity(study: Study | str | Path, **options) -> Sensitivity:
    """The sensitivity analysis of ``study`` (a :class:`Study` or a study file's path) with
    ``options`` (n, metrics, quantities, controllers, morris, levels, resamples, confidence,
    seed) over its ``[analysis.sensitivity]`` table. Nothing is written (fomc.sensitivity with
    ``out`` writes the report)."""
    if not isinstance(study, Study):
        study = load_study(study)
    settings = settings_for(study, options)
    seed = study.seed if settings.seed is None else settings.seed
    return analyse(closed_loop_model(study, settings), settings, seed)


# -- built-in test problems --------------------------------------------------------------------

def ishigami(a: float = 7.0, b: float = 0.1) -> Model:
    """The Ishigami function sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi): for a = 7,
    b = 0.1, S1 = (0.3139, 0.4424, 0) and ST = (0.5576, 0.4424, 0.2437)."""
    law = Distribution("uniform", low=-math.pi, high=math.pi)

    def run(design: pd.DataFrame) -> Response:
        x1, x2, x3 = (design[f"x{i}"].to_numpy() for i in (1, 2, 3))
        y = np.sin(x1) + a * np.sin(x2) ** 2 + b * x3**4 * np.sin(x1)
        key, none = ("ishigami", "y"), np.zeros(len(y), dtype=bool)
        return Response({key: y}, {key: none}, {key: none}, len(y))

    return Model("ishigami", tuple((f"x{i}", law) for i in (1, 2, 3)), ("ishigami",), ("y",),
                 run, unit="evaluations")  # fmt: skip


def relaxation_model(x0: Distribution, rate: Distribution, *, alpha: float, t_end: float,
                     dt: float) -> Model:  # fmt: skip
    """The engine's fractional relaxation D^a y = -lambda y, y(0) = x0, observed at ``t_end``:
    y = x0 E_a(-lambda t_end^a), with x0 and lambda (``rate``) uncertain; every design point is
    one trajectory of one batched :func:`fomc.engine.solve` (full memory)."""
    from fomc.engine import solve
    from fomc.model.problems import get_problem

    def run(design: pd.DataFrame) -> Response:
        start = design["x0"].to_numpy()[:, None]
        params = design["lambda"].to_numpy()[:, None]
        solution = solve(get_problem("relaxation"), start, params, alpha=alpha, dt=dt,
                         t_end=t_end, save_every=10**9)  # fmt: skip
        stopped = solution.status != 0
        key = ("relaxation", "y")
        return Response({key: solution.final_state[:, 0]}, {key: stopped}, {key: stopped},
                        len(start))  # fmt: skip

    return Model("relaxation", (("x0", x0), ("lambda", rate)), ("relaxation",), ("y",), run,
                 unit="trajectories")  # fmt: skip


__all__ = ["METRICS", "Model", "Response", "Sensitivity", "SensitivitySettings", "analyse",
           "closed_loop_model", "ishigami", "metric_values", "relaxation_model", "sensitivity",
           "settings_for"]  # fmt: skip
