"""The one vocabulary of fomc's outputs: every column of a study's ``trajectories.parquet``, every
key of a ``fomc simulate`` ``metrics.json`` (its per-controller block) and every column of its
``timeseries.parquet``, each with its unit, a one-line definition and the function that computes
it (``module.function``).

One name, one quantity: a metric that both a study and ``fomc simulate`` compute has the same name,
unit and definition in both files (``convergence_time`` in a row of the table is
``convergence_time`` in metrics.json, in seconds after switch-on, and ``fomc simulate --from``
gives the row's value: ``tests/test_study.py``). A study computes it inside the kernel
(:mod:`fomc.metrics.in_kernel`), ``fomc simulate`` from the stored series
(:mod:`fomc.metrics.from_series`); ``tests/test_loop_metrics.py`` checks that both agree.

Shared conventions:

- the *tracking error* is ||x(t) - x*(t)||_2, x* the reference orbit (the target UPO); the
  *periodicity error* is ||x(t) - x(t - T)||_2, undefined (and counted as above the tolerance)
  for t < T; both over the plant's states;
- the *tolerance* is ``[metrics] tolerance`` of a study, ``--tolerance`` of ``fomc simulate``;
- the *steady window* is the last grid points of the run: ``[metrics] steady_window`` of a study,
  the last ``--steady-periods`` periods T in ``fomc simulate``;
- ``t_on`` is the controller's switch-on time; every time named ``*_time`` is in seconds after
  it, NaN (``null`` in JSON) when it never happens within the horizon;
- a run that stopped before the horizon (``status`` other than OK) has NaN for every metric but
  ``state_peak`` and ``steps_completed``.

The README's tables of these names are :func:`markdown_table`'s output
(``tests/test_metric_vocabulary.py`` checks that they agree, and that every column of a study's
table and every key fomc simulate writes is here). :data:`FORMER_NAMES` maps the metrics.json
keys of fomc before this vocabulary to their names now.
"""

import re
from dataclasses import dataclass

#: The files the vocabulary describes.
TABLE = "trajectories.parquet"
METRICS_JSON = "metrics.json"
SERIES = "timeseries.parquet"
OUTPUTS = (TABLE, METRICS_JSON, SERIES)


@dataclass(frozen=True)
class Metric:
    """One name of fomc's outputs.

    ``name``: the column or key, or for a family of them a template such as ``x0_<i>`` (matched
    by ``pattern``, a regular expression of the whole name). ``computed_in``: for each output
    file the name appears in, the functions (``module.function``) that compute its value there,
    in the order they act (``convergence_time`` in the table: the kernel's summary, then the
    study's shift to after switch-on)."""

    name: str
    unit: str
    definition: str
    computed_in: tuple[tuple[str, tuple[str, ...]], ...]
    pattern: str | None = None

    @property
    def outputs(self) -> tuple[str, ...]:
        return tuple(output for output, _ in self.computed_in)

    def functions(self, output: str) -> tuple[str, ...]:
        """The functions computing this name's value in ``output`` (empty: not in it)."""
        return dict(self.computed_in).get(output, ())

    def matches(self, name: str) -> bool:
        if self.pattern is None:
            return name == self.name
        return re.fullmatch(self.pattern, name) is not None


_KERNEL = "fomc.metrics.in_kernel.summarize"
_CHUNK = "fomc.study.run.run_chunk"
_SAMPLED = "fomc.study.sampling.Scenarios.columns"
_FROM_SERIES = "fomc.metrics.from_series.trajectory_metrics"
_CONTROLLER = "fomc.apps.simulate._controller_metrics"
_FRAME = "fomc.apps.simulate._frame"
#: A sampled controller setting's column: the controller's name, "_", one of the scalar settings
#: of fomc's controllers (fomc.study.uncertainty.scalar_settings).
_SETTING = (r"[A-Za-z0-9_][A-Za-z0-9_-]*_(u_max|bandwidth|mu|M|delta|gamma_k|k_hat0|"
            r"memory_factor)")


def _metric(name, unit, definition, *, table=(), json=(), series=(), pattern=None) -> Metric:
    where = ((TABLE, table), (METRICS_JSON, json), (SERIES, series))
    computed = tuple((output, tuple(f)) for output, f in where if f)
    return Metric(name, unit, definition, computed, pattern)


_ENTRIES = (
    # -- which run a row is ------------------------------------------------------------------
    _metric("cell", "-", "index of the sweep cell (one combination of the sweep values; 0 "
            "without a sweep)", table=(_CHUNK,)),
    _metric("<section.key>", "the setting's", "a sweep coordinate: the value of the swept study "
            "setting in this cell (a column per sweep axis, named by its dotted path)",
            table=("fomc.study.config.study_from_mapping", _CHUNK), pattern=r"[^.]+(\.[^.]+)+"),
    _metric("trajectory", "-", "index of the sampled scenario in its cell: (seed, cell, "
            "trajectory) alone determine it, and every controller runs on it",
            table=("fomc.study.sampling.sample", _CHUNK)),
    _metric("controller", "-", "the controller's name (its [controllers.NAME] in a study, its "
            "kind in fomc simulate)", table=(_CHUNK,), series=(_FRAME,)),
    _metric("status", "-", "how the run ended: OK (reached the horizon), OUT_OF_BOUNDS, "
            "NON_FINITE or SINGULAR (stopped before it)",
            table=("fomc.engine.status.describe", _CHUNK),
            json=("fomc.engine.status.describe", _CONTROLLER)),
    _metric("reference_found", "-", "whether the run has a reference orbit x* (the target UPO; "
            "in a study with metrics.reference = \"own\", whether the Newton search found the "
            "sampled plant's own orbit); without one the tracking metrics are NaN",
            table=(_CHUNK,), json=(_CONTROLLER,)),
    _metric("converged", "-", "whether convergence_time is finite (the tracking error settled "
            "below the tolerance within the horizon)", table=(_CHUNK,), json=(_CONTROLLER,)),
    # -- the closed loop's metrics -----------------------------------------------------------
    _metric("convergence_time", "s after switch-on", "first grid time t >= t_on after which the "
            "tracking error stays below the tolerance until the horizon, and at least over the "
            "steady window, minus t_on", table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("periodicity_time", "s after switch-on", "the same rule for the periodicity error "
            "||x(t) - x(t - T)||: when the motion became T-periodic", table=(_KERNEL, _CHUNK),
            json=(_FROM_SERIES,)),
    _metric("steady_state_error", "state units", "RMS of the tracking error over the steady "
            "window", table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("steady_state_error_max", "state units", "maximum of the tracking error over the "
            "steady window: converged exactly when it is below the tolerance (a window after "
            "t_on)", table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("periodicity_error", "state units", "RMS of the periodicity error over the steady "
            "window (its points with t < T skipped)", table=(_KERNEL, _CHUNK),
            json=(_FROM_SERIES,)),
    _metric("periodicity_error_max", "state units", "maximum of the periodicity error over the "
            "steady window: periodicity_time is finite exactly when it is below the tolerance",
            table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("control_rms", "control units", "RMS of the control u over t >= t_on",
            table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("control_peak", "control units", "maximum of |u| over t >= t_on",
            table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("control_steady_rms", "control units", "RMS of u over the steady window",
            table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("k_hat_final", "disturbance units", "the adaptive controller's estimate k_hat of the "
            "disturbance bound at the horizon (NaN for other controllers)", table=(_CHUNK,),
            json=(_CONTROLLER,)),
    _metric("state_peak", "state units", "maximum of |x_i| over the plant's states and every "
            "step the run completed (also for a run that stopped: how far it went)",
            table=(_KERNEL, _CHUNK), json=(_FROM_SERIES,)),
    _metric("steps_completed", "steps", "grid steps the engine completed (the horizon's step "
            "count when status is OK)", table=("fomc.engine.pece.solve", _CHUNK),
            json=("fomc.engine.pece.solve", _CONTROLLER)),
    # -- the sampled scenario ----------------------------------------------------------------
    _metric("theta<j> / theta_<name>", "the plant's", "the sampled true plant parameter (one "
            "column per unknown parameter of the plant, named after it)",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=r"theta(\d+|_\w+)"),
    _metric("x0_<i>", "state units", "the sampled initial state x_i(0)",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=r"x0_\d+"),
    _metric("disturbance_bias", "disturbance units", "the sampled constant part of the "
            "disturbance d(t) = bias + sum_k amplitude_k sin(frequency_k t + phase_k)",
            table=("fomc.study.sampling.sample", _SAMPLED)),
    _metric("disturbance<k>_amplitude", "disturbance units", "the sampled amplitude of tone k of "
            "d(t) (columns only for tones the study draws)",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=r"disturbance\d+_amplitude"),
    _metric("disturbance<k>_frequency", "rad/s", "the sampled angular frequency of tone k",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=r"disturbance\d+_frequency"),
    _metric("disturbance<k>_phase", "rad", "the sampled phase of tone k",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=r"disturbance\d+_phase"),
    _metric("disturbance_bound", "disturbance units", "k = |bias| + sum_k |amplitude_k|, the "
            "bound on |d(t)| that k_hat estimates",
            table=(_SAMPLED,)),
    _metric("alpha", "-", "the sampled order of the plant and of the controllers' fractional "
            "operators, with the reference orbit and the controllers' design at that order (a "
            "column only where the study samples it: [uncertainty.quantities] or a design file)",
            table=("fomc.study.sampling.sample", _SAMPLED)),
    _metric("control_on", "s", "the sampled switch-on time t_on of every controller, from t = 0 "
            "(a column only where the study samples it)",
            table=("fomc.study.sampling.sample", _SAMPLED)),
    _metric("<controller>_<setting>", "the setting's", "a sampled scalar setting of one "
            "controller (linear_bandwidth, adaptive_mu, ...): the value in that controller's "
            "rows, NaN in the other controllers' (a column only where the study samples it)",
            table=("fomc.study.sampling.sample", _SAMPLED), pattern=_SETTING),
    # -- fomc simulate's own keys (metrics.json) ---------------------------------------------
    _metric("convergence_time_missing_reason", "-", "why convergence_time is null, as a "
            "sentence (the run stopped, the error was never below the tolerance, it was above "
            "it at the end, or the horizon is too short for the steady window); null with a time",
            json=("fomc.metrics.from_series.missing_time_reason", _FROM_SERIES)),
    _metric("periodicity_time_missing_reason", "-", "why periodicity_time is null, as a sentence "
            "(the same reasons); null with a time",
            json=("fomc.metrics.from_series.missing_time_reason", _FROM_SERIES)),
    _metric("k_hat_peak", "disturbance units", "maximum of k_hat over the run (adaptive "
            "controllers only)", json=(_CONTROLLER,)),
    _metric("k_hat_settle_time", "s after switch-on", "first time t >= t_on after which k_hat "
            "stays within 2 % of its total change from its final value, minus t_on (adaptive "
            "controllers only)", json=("fomc.metrics.from_series.first_time_below", _CONTROLLER)),
    _metric("theta_hat_final", "the plant's", "the adaptive controller's parameter estimates at "
            "the horizon, one per unknown parameter (adaptive controllers only)",
            json=(_CONTROLLER,)),
    _metric("distance_to_orbits_last_period", "state units", "for each orbit of metrics.json's "
            "orbit table, the maximum of ||x - x*_j|| over the last period: which orbit the "
            "loop ended on", json=(_CONTROLLER,)),
    _metric("linear_gains", "-", "the gains K of the linear controller u = -K (x - x*) / g "
            "(linear controller only)",
            json=("fomc.model.controllers.linear.gain_rule", _CONTROLLER)),
    _metric("matignon_margin_rad", "rad", "the linear design's Matignon margin: min over "
            "the orbit of min |arg eig| - alpha pi / 2 of the frozen-time error dynamics (linear "
            "controller only)",
            json=("fomc.model.controllers.linear.gain_rule", _CONTROLLER)),
    _metric("wall_seconds", "s", "wall-clock time of the controller's engine run",
            json=("fomc.engine.pece.solve", _CONTROLLER)),
    # -- fomc simulate's time series (timeseries.parquet) -------------------------------------
    _metric("t", "s", "the grid time (every save_every-th step)", series=(_FRAME,)),
    _metric("x<i>", "state units", "the plant state x_i(t)", series=(_FRAME,), pattern=r"x\d+"),
    _metric("theta_hat<j>", "the plant's", "the adaptive controller's estimate of theta_j (NaN "
            "for other controllers)", series=(_FRAME,), pattern=r"theta_hat\d+"),
    _metric("k_hat", "disturbance units", "the adaptive controller's estimate of the "
            "disturbance bound (NaN for other controllers)", series=(_FRAME,)),
    _metric("delay_error", "state units", "the periodicity error ||x(t) - x(t - T)|| at t (NaN "
            "for t < T), the series behind periodicity_time and periodicity_error",
            series=("fomc.metrics.from_series.delay_error", _FRAME)),
    _metric("u", "control units", "the control u(t)", series=(_FRAME,)),
    _metric("S", "state units", "the adaptive controller's sliding variable S = e_n + sum_i "
            "eta_i I^a e_i, e = x(t) - x(t - T) (NaN for controllers without one)",
            series=(_FRAME,)),
    _metric("x<i>_upo", "state units", "the reference orbit x*_i(t) (with a target UPO only)",
            series=(_FRAME,), pattern=r"x\d+_upo"),
    _metric("e<i>", "state units", "x_i(t) - x*_i(t) (with a target UPO only)", series=(_FRAME,),
            pattern=r"e\d+"),
    _metric("tracking_error", "state units", "the tracking error ||x(t) - x*(t)|| at t, the "
            "series behind convergence_time and steady_state_error (with a target UPO only)",
            series=(_FRAME,)),
)  # fmt: skip

#: Every name, by name (templates under their template).
METRICS: dict[str, Metric] = {metric.name: metric for metric in _ENTRIES}

#: The metrics.json keys of fomc before this vocabulary (the per-controller block) and their
#: names now; None: dropped (the time from t = 0, which is t_on + the time after switch-on).
FORMER_NAMES: dict[str, str | None] = {
    "delay_error_convergence_time": None,
    "delay_error_convergence_after_on": "periodicity_time",
    "delay_error_steady_rms": "periodicity_error",
    "tracking_convergence_time": None,
    "tracking_convergence_after_on": "convergence_time",
    "tracking_steady_rms": "steady_state_error",
    "u_rms": "control_rms",
    "u_peak": "control_peak",
    "u_steady_rms": "control_steady_rms",
    "k_hat_settle_after_on": "k_hat_settle_time",
}


def lookup(name: str, output: str | None = None) -> Metric | None:
    """The vocabulary's entry for the column or key ``name`` (of ``output``, one of
    :data:`OUTPUTS`, or of any), None if it has none. An exact name wins over a template."""
    candidates = [m for m in _ENTRIES if output is None or output in m.outputs]
    for metric in candidates:
        if metric.pattern is None and metric.name == name:
            return metric
    return next((m for m in candidates if m.pattern is not None and m.matches(name)), None)


def names(output: str) -> list[str]:
    """The names (and templates) of ``output``, in the vocabulary's order."""
    return [metric.name for metric in _ENTRIES if output in metric.outputs]


def markdown_table(output: str) -> str:
    """The README's table of ``output``: name, unit, meaning, computed in."""
    head = "key" if output == METRICS_JSON else "column"
    lines = [f"| {head} | unit | meaning | computed in |", "| --- | --- | --- | --- |"]
    for metric in _ENTRIES:
        functions = metric.functions(output)
        if functions:
            where = ", then ".join(f"`{f}`" for f in functions)
            meaning = metric.definition.replace("|", "\\|")  # a norm's bars are no cell's end
            lines.append(f"| `{metric.name}` | {metric.unit} | {meaning} | {where} |")
    return "\n".join(lines)
