"""``fomc simulate``: one plant, one scenario, several controllers on identical plants.

config (SimulationConfig) -> target UPO (fomc.orbits) -> one engine run per controller
(fomc.model.loop.run_loop) -> metrics (fomc.metrics.from_series) -> SimulationResult -> files:
timeseries.parquet, metrics.json and the figures (states, control and S, k_hat, errors), in a
folder of fomc simulate's own (marked by fomc-output.json: :mod:`fomc.io.output_folder`).

What it is doing (the orbit search, each controller's run) is logged to ``fomc.apps.simulate``
(INFO), and given to ``progress`` too where it is given.
"""

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.io.json_output import write_atomic, write_json
from fomc.metrics import METRICS
from fomc.metrics.from_series import delay_error, first_time_below, trajectory_metrics
from fomc.model.controllers import Controller, controller_class
from fomc.model.controllers.base import Context
from fomc.model.disturbance import Disturbance
from fomc.model.loop import run_loop
from fomc.model.setup import (
    DEFAULT_HARMONICS,
    DEFAULT_ORBIT_RULE,
    DEFAULT_TOLERANCE,
    LoopSetup,
    resolve_setup,
)
from fomc.orbits import OrbitSearch, find_orbits

#: The command whose output folders these are (the marker of :mod:`fomc.io.output_folder`).
COMMAND = "simulate"
#: Every file a run may write (the figures drawn depend on the controllers).
OUTPUT_FILES = (
    "timeseries.parquet", "metrics.json", "states.png", "control_and_surface.png", "k_hat.png",
    "tracking_errors.png", "errors_log.png",
)  # fmt: skip

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimulationConfig:
    """One scenario. ``None`` fields take the plant's (scenario's) defaults.

    ``theta``: the true plant parameters (default nominal); ``nominal_theta``: what the model-based
    parts (the UPO and the linear controller) assume (default nominal). Times in seconds.
    """

    system: str = "duffing"
    scenario: str = "paper"
    controllers: tuple[Controller, ...] = ()
    alpha: float | None = None
    period: float | None = None
    constants: tuple[float, ...] | None = None
    theta: tuple[float, ...] | None = None
    nominal_theta: tuple[float, ...] | None = None
    initial_state: tuple[float, ...] | None = None
    disturbance: Disturbance | None = None
    dt: float | None = None
    t_end: float = 150.0
    #: the switch-on of every controller that names none (None: the plant's default)
    t_on: float | None = None
    tolerance: float = DEFAULT_TOLERANCE
    steady_periods: int = 5
    #: the steady window in grid steps, in place of ``steady_periods`` (a study's window, which
    #: need not be whole periods: a replayed row)
    steady_steps: int | None = None
    orbit_rule: str = DEFAULT_ORBIT_RULE
    harmonics: int = DEFAULT_HARMONICS
    save_every: int = 4
    memory: str | dict = "full"  # the engine's memory strategy (fomc.engine.memory_strategy)

    @classmethod
    def from_setup(cls, setup: LoopSetup, *, save_every: int = 1) -> "SimulationConfig":
        """The config whose resolution is ``setup`` (every value spelled out, the steady window in
        steps: nothing is rounded), kept every ``save_every`` steps. A controller that switches on
        at the setup's ``t_on`` is given without its own (``t_on`` says it, which may lie past the
        horizon, where a controller's own switch-on may not)."""
        controllers = tuple(
            replace(c, t_on=None) if c.t_on == setup.t_on else c for c in setup.controllers
        )
        return cls(
            system=setup.plant.name, scenario=setup.scenario.name, controllers=controllers,
            alpha=setup.alpha, period=setup.period, constants=setup.constants, theta=setup.theta,
            nominal_theta=setup.nominal_theta, initial_state=setup.x0,
            disturbance=setup.disturbance, dt=setup.dt_requested, t_end=setup.t_end,
            t_on=setup.t_on, tolerance=setup.tolerance,
            # the window is steady_steps; steady_periods only names it in the summary
            steady_periods=max(1, round(setup.steady_steps / setup.delay_steps)),
            steady_steps=setup.steady_steps, orbit_rule=setup.orbit_rule,
            harmonics=setup.harmonics, save_every=save_every, memory=setup.memory,
        )  # fmt: skip


@dataclass
class SimulationResult:
    config: SimulationConfig
    resolved: dict[str, Any]
    orbits: OrbitSearch
    solutions: dict[str, Any]
    metrics: dict[str, dict[str, Any]]
    frame: pd.DataFrame = field(repr=False)

    def to_pandas(self) -> pd.DataFrame:
        return self.frame

    def write(self, out_dir: Path, *, plot: bool = True) -> list[Path]:
        """Write timeseries.parquet, metrics.json and (``plot``) the figures into ``out_dir``, a
        folder that is missing, empty or an earlier output of ``fomc simulate``
        (:mod:`fomc.io.output_folder`: files of an earlier run not written again, such as a
        k_hat.png, are removed; nobody else's file is touched). Returns the files written."""
        from fomc.io.output_folder import claim

        folder = claim(out_dir, COMMAND)
        folder.begin(OUTPUT_FILES)
        outputs = []
        series = write_atomic(
            out_dir / "timeseries.parquet",
            lambda temporary: self.frame.to_parquet(temporary, index=False),
        )
        outputs.append(series)
        metrics = write_json(
            out_dir / "metrics.json",
            {
                "scenario": self.resolved,
                "orbits": self.orbits.table().splitlines(),
                "controllers": self.metrics,
            },
        )
        outputs.append(metrics)
        if plot:
            from fomc.plots.simulate import plot_simulation

            outputs.extend(plot_simulation(self, out_dir))
        return folder.finish(outputs)

    def summary(self) -> str:
        """The run as text: the scenario, the orbit table, and a table of the metrics (one row
        per metric, named and in the units of the vocabulary, :mod:`fomc.metrics`; one column per
        controller), with the reason for each missing time below it."""
        r = self.resolved
        width = max([10, *(len(name) for name in self.metrics)])
        lines = [
            f"{r['system']} ({r['scenario']}): alpha = {r['alpha']:g}, T = {r['period']:.6g} s, "
            f"dt = {r['dt']:.6g} s (adjusted from {r['dt_requested']:g} so that T = "
            f"{r['delay_steps']} steps), t_end = {r['t_end']:g} s, disturbance bound k = "
            f"{r['disturbance_bound']:g}",
            self.orbits.table(),
            "",
            f"{'metric':23s} {'unit':17s}" + "".join(f" {name:>{width}s}" for name in self.metrics),
        ]
        for key in SUMMARY_METRICS:
            cells = [_cell(key, m.get(key, math.nan)) for m in self.metrics.values()]
            lines.append(f"{key:23s} {METRICS[key].unit:17s}"
                         + "".join(f" {cell:>{width}s}" for cell in cells))  # fmt: skip
        lines.append(
            f"(times in s after switch-on at t_on = {r['t_on']:g} s, tolerance "
            f"{self.config.tolerance:g}: the error below it from then on and over the whole "
            f"steady window, the last {r['steady_window']:.4g} s; RMS and max over "
            "that window; every name is defined in fomc.metrics)"
        )
        for name, m in self.metrics.items():
            for key in ("convergence_time", "periodicity_time"):
                if m.get(f"{key}_missing_reason"):
                    lines.append(f"{name} {key}: none: {m[f'{key}_missing_reason']}")
        return "\n".join(lines)


#: The rows of :meth:`SimulationResult.summary`'s table.
SUMMARY_METRICS = (
    "status", "periodicity_time", "convergence_time", "periodicity_error", "periodicity_error_max",
    "steady_state_error", "steady_state_error_max", "control_rms", "control_peak",
    "control_steady_rms", "k_hat_final", "state_peak",
)  # fmt: skip


def _cell(key: str, value) -> str:
    """One value of the summary table: a time is ``none`` where there is none (the reason is
    printed below the table), another missing number ``n/a``."""
    if isinstance(value, str):
        return value
    if value is None or math.isnan(value):
        return "none" if key.endswith("_time") else "n/a"
    return f"{value:.3g}"


def check_config(config: SimulationConfig) -> None:
    """Refuse a config :func:`simulate` cannot run, as a :class:`FomcInputError` naming the
    field (``alpha``, ``t_end``, ``dt``, ``constants.omega``, ``adaptive.mu``, ...) and its allowed
    range. Starts no Taichi and computes nothing long: ``fomc simulate`` calls it before the engine
    starts. The checks are :func:`fomc.model.setup.resolve_setup`'s (a study's bounds: the order,
    the steps of the horizon and of a period, the state bound) and the size of the time series."""
    _inputs(config)


def _inputs(config: SimulationConfig) -> LoopSetup:
    """The config's :class:`~fomc.model.setup.LoopSetup` (fomc simulate's own defaults: the
    adaptive and the linear controller), and the time series' size checked."""
    from fomc import validate as limits

    controllers = config.controllers or (
        controller_class("adaptive")(),
        controller_class("linear")(),
    )
    setup = resolve_setup(
        config.system, scenario=config.scenario, alpha=config.alpha, period=config.period,
        constants=config.constants, theta=config.theta, nominal_theta=config.nominal_theta,
        initial_state=config.initial_state, disturbance=config.disturbance, dt=config.dt,
        t_end=config.t_end, t_on=config.t_on, controllers=controllers, tolerance=config.tolerance,
        steady_periods=config.steady_periods, steady_steps=config.steady_steps,
        orbit_rule=config.orbit_rule, harmonics=config.harmonics, memory=config.memory,
    )  # fmt: skip
    save_every = config.save_every
    if isinstance(save_every, bool) or not isinstance(save_every, int) or save_every < 1:
        raise FomcInputError("save_every", save_every, "an integer >= 1")
    rows = (setup.steps // save_every + 1) * len(setup.controllers)
    if rows > limits.MAX_SERIES_ROWS:
        raise FomcInputError(
            "save_every", save_every,
            f"an integer that keeps at most {limits.MAX_SERIES_ROWS:.0e} time-series rows (time "
            f"points x controllers = {rows:.3g}); or a shorter t_end",
        )  # fmt: skip
    return setup


def simulate(
    config: SimulationConfig | LoopSetup, *, progress=None, save_every: int | None = None
) -> SimulationResult:
    """Run every controller of ``config`` on the same plant, scenario, disturbance and x(0).
    ``config``: the user's choices, or a resolved :class:`~fomc.model.setup.LoopSetup` (a replayed
    study row: :func:`fomc.study.replay.replay_config`), run with ``save_every`` (default 1)."""
    if isinstance(config, LoopSetup):
        config = SimulationConfig.from_setup(config, save_every=save_every or 1)
    elif save_every is not None:
        config = replace(config, save_every=save_every)
    setup = _inputs(config)
    # the config as it runs: its steady window in grid steps (what the metrics read)
    config = replace(config, steady_steps=setup.steady_steps)
    plant, alpha, period = setup.plant, setup.alpha, setup.period
    constants, theta, nominal, x0 = setup.constants, setup.theta, setup.nominal_theta, setup.x0
    disturbance, controllers = setup.disturbance, setup.controllers
    dt, delay_steps = setup.dt, setup.delay_steps

    def say(message: str) -> None:
        _log.info(message)
        if progress is not None:
            progress(message)

    say(f"searching period-{period:.4g} orbits of {plant.name} (harmonic balance)...")
    orbits = find_orbits(
        plant,
        alpha=alpha,
        period=period,
        theta=nominal,
        constants=constants,
        harmonics=setup.harmonics,
        rule=setup.orbit_rule,
        dt=setup.dt_requested,
    )
    target = orbits.target if orbits.target_index is not None else None
    context = Context(orbit=target, alpha=alpha, nominal_theta=nominal, constants=constants)

    solutions, metrics, frames = {}, {}, []
    for settings in controllers:
        if settings.needs_orbit and target is None:
            raise FomcInputError(settings.name, "no unstable orbit found", "a target UPO")
        say(f"simulating {settings.name} ...")
        solution = run_loop(
            plant,
            settings,
            initial_states=np.array(x0)[None],
            alpha=alpha,
            dt=dt,
            t_end=setup.t_end,
            theta=theta,
            constants=constants,
            disturbances=disturbance,
            period=period,
            context=context,
            memory=setup.memory,
        )
        solutions[settings.name] = solution
        metrics[settings.name] = _controller_metrics(
            plant, settings, solution, orbits, context, config, delay_steps
        )
        frames.append(_frame(plant, settings, solution, target, config.save_every, delay_steps))
    resolved = {
        **setup.resolved(),
        "steady_periods": config.steady_periods,
        "memory": next(iter(solutions.values())).memory,
    }
    return SimulationResult(
        config=config,
        resolved=resolved,
        orbits=orbits,
        solutions=solutions,
        metrics=metrics,
        frame=pd.concat(frames, ignore_index=True),
    )


def _controller_metrics(plant, settings, solution, orbits, context, config, delay_steps) -> dict:
    """The controller's block of metrics.json: first the columns of a study's table that one run
    has, under the same names, units and definitions (the vocabulary, :mod:`fomc.metrics`), then
    fomc simulate's own keys."""
    from fomc.engine.status import describe

    x = solution.y[0, :, : plant.n]
    u = solution.aux[0, :, 0]
    reference = context.orbit(solution.t) if context.orbit is not None else None
    ok = bool(solution.ok[0])
    stopped_at = None if ok else float(solution.steps_completed[0] * solution.dt)
    found = trajectory_metrics(
        solution.t,
        x,
        u,
        delay_steps=delay_steps,
        reference=reference,
        t_on=settings.t_on,
        tolerance=config.tolerance,
        steady_steps=config.steady_steps,
        stopped_at=stopped_at,
    )
    names = list(solution.state_names)
    final = dict(zip(names, solution.final_state[0].tolist(), strict=True))
    nan = math.nan
    out: dict[str, Any] = {
        "status": describe(int(solution.status[0])),
        "reference_found": reference is not None,
        "converged": math.isfinite(found.get("convergence_time", nan)),
    }
    for name in ("convergence_time", "periodicity_time", "steady_state_error",
                 "steady_state_error_max", "periodicity_error", "periodicity_error_max",
                 "control_rms", "control_peak", "control_steady_rms"):  # fmt: skip
        out[name] = found.get(name, nan)  # the tracking metrics: NaN without a reference
    out["k_hat_final"] = final["k_hat"] if "k_hat" in final and ok else nan
    out["state_peak"] = found["state_peak"]
    out["steps_completed"] = int(solution.steps_completed[0])
    out["convergence_time_missing_reason"] = found.get(
        "convergence_time_missing_reason",
        "there is no reference orbit: the orbit search found no unstable period-T orbit",
    )
    out["periodicity_time_missing_reason"] = found["periodicity_time_missing_reason"]
    if "k_hat" in final:
        k_hat = solution.y[0, :, names.index("k_hat")]
        out["k_hat_peak"] = float(np.nanmax(k_hat))
        # settled: within 2 % of the total change k_hat(end) - k_hat(0), from then on
        band = 0.02 * max(abs(k_hat[-1] - k_hat[0]), 1e-12)
        out["k_hat_settle_time"] = (
            first_time_below(solution.t, np.abs(k_hat - k_hat[-1]), band, settings.t_on)
            - settings.t_on
        )
        out["theta_hat_final"] = [final[f"theta_hat{j + 1}"] for j in range(plant.m)]
    # which orbit of the plant the loop ended on, if any (the repetitive-control term can move it)
    last = slice(x.shape[0] - delay_steps, x.shape[0])
    out["distance_to_orbits_last_period"] = [
        float(np.nanmax(np.linalg.norm(x[last] - found_orbit.orbit(solution.t[last]), axis=1)))
        for found_orbit in orbits.orbits
    ]
    if settings.name == "linear" and context.orbit is not None:
        gains, margin = settings.design(plant, context)
        out["linear_gains"] = list(gains)
        out["matignon_margin_rad"] = margin
    out["wall_seconds"] = solution.wall_seconds
    return out


def _frame(plant, settings, solution, target, save_every: int, delay_steps: int) -> pd.DataFrame:
    rows = slice(None, None, save_every)
    names = solution.state_names
    data = {"controller": settings.name, "t": solution.t[rows]}
    for index, name in enumerate(names):
        if name in plant.state_names or name == "k_hat" or name.startswith("theta_hat"):
            data[name] = solution.y[0, rows, index]
    for j in range(plant.m):
        data.setdefault(f"theta_hat{j + 1}", np.nan)
    data.setdefault("k_hat", np.nan)
    x = solution.y[0, :, : plant.n]
    data["delay_error"] = delay_error(x, delay_steps)[rows]
    data["u"] = solution.aux[0, rows, 0]
    data["S"] = solution.aux[0, rows, 1]
    if target is not None:
        reference = target(solution.t[rows])
        for i in range(plant.n):
            data[f"x{i + 1}_upo"] = reference[:, i]
            data[f"e{i + 1}"] = solution.y[0, rows, i] - reference[:, i]
        data["tracking_error"] = np.linalg.norm(solution.y[0, rows, : plant.n] - reference, axis=1)
    return pd.DataFrame(data)
