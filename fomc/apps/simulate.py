"""``fomc simulate``: one plant, one scenario, several controllers on identical plants.

config (SimulationConfig) -> target UPO (fomc.orbits) -> one engine run per controller
(fomc.model.loop.run_loop) -> metrics (fomc.metrics.from_series) -> SimulationResult -> files:
timeseries.parquet, metrics.json and the figures (states, control and S, k_hat, errors), in a
folder of fomc simulate's own (marked by fomc-output.json: :mod:`fomc.io.output_folder`).
"""

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError
from fomc.io.json_output import write_atomic, write_json
from fomc.metrics.from_series import convergence_time, delay_error, trajectory_metrics
from fomc.model.controllers import Controller, controller_class
from fomc.model.controllers.base import Context
from fomc.model.disturbance import Disturbance
from fomc.model.loop import adjusted_step, run_loop, switch_on_time
from fomc.model.plants import get_plant
from fomc.orbits import OrbitSearch, find_orbits

#: The command whose output folders these are (the marker of :mod:`fomc.io.output_folder`).
COMMAND = "simulate"
#: Every file a run may write (the figures drawn depend on the controllers).
OUTPUT_FILES = (
    "timeseries.parquet", "metrics.json", "states.png", "control_and_surface.png", "k_hat.png",
    "tracking_errors.png", "errors_log.png",
)  # fmt: skip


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
    tolerance: float = 0.05
    steady_periods: int = 5
    orbit_rule: str = "shadowed"
    harmonics: int = 32
    save_every: int = 4
    memory: str | dict = "full"  # the engine's memory strategy (fomc.engine.memory_strategy)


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
        r = self.resolved
        lines = [
            f"{r['system']} ({r['scenario']}): alpha = {r['alpha']:g}, T = {r['period']:.6g} s, "
            f"dt = {r['dt']:.6g} s (adjusted from {r['dt_requested']:g} so that T = "
            f"{r['delay_steps']} steps), t_end = {r['t_end']:g} s, disturbance bound k = "
            f"{r['disturbance_bound']:g}",
            self.orbits.table(),
            "",
            f"{'controller':10s} {'status':8s} {'t_conv(delay)':>13s} {'t_conv(UPO)':>11s} "
            f"{'rms(delay)':>10s} {'max(delay)':>10s} {'rms(UPO)':>9s} {'max(UPO)':>9s} "
            f"{'rms u':>8s} {'peak u':>8s} {'k_hat':>7s}",
        ]
        missing = []
        for name, m in self.metrics.items():
            lines.append(
                f"{name:10s} {m['status']:8s} {_time(m['delay_error_convergence_after_on']):>13s} "
                f"{_time(m.get('tracking_convergence_after_on', math.nan)):>11s} "
                f"{m['delay_error_steady_rms']:10.3g} {m['periodicity_error_max']:10.3g} "
                f"{m.get('tracking_steady_rms', math.nan):9.3g} "
                f"{m.get('steady_state_error_max', math.nan):9.3g} "
                f"{m['u_rms']:8.3g} {m['u_peak']:8.3g} {m.get('k_hat_final', math.nan):7.3g}"
            )
            for label, key in (("(delay)", "periodicity_time_missing_reason"),
                               ("(UPO)", "convergence_time_missing_reason")):  # fmt: skip
                if m.get(key):
                    missing.append(f"{name} t_conv{label}: none: {m[key]}")
        lines.append(
            f"(convergence times in s after switch-on at t_on = {r['t_on']:g} s, tolerance "
            f"{self.config.tolerance:g}: the error below it from then on and over the whole "
            f"steady window, the last {self.config.steady_periods} periods; rms and max over "
            "that window)"
        )
        lines.extend(missing)
        return "\n".join(lines)


def _time(seconds: float) -> str:
    """A convergence time for the summary table: ``none`` where there is none (the reason is
    printed below the table)."""
    return "none" if math.isnan(seconds) else f"{seconds:.3g}"


@dataclass(frozen=True)
class _Inputs:
    """A SimulationConfig checked and resolved: the defaults filled in, dt adjusted."""

    plant: Any
    scenario: Any
    alpha: float
    period: float
    constants: tuple[float, ...]
    theta: tuple[float, ...]
    nominal: tuple[float, ...]
    x0: tuple[float, ...]
    disturbance: Disturbance
    dt_requested: float
    dt: float
    delay_steps: int
    controllers: tuple[Controller, ...]


def check_config(config: SimulationConfig) -> None:
    """Refuse a config :func:`simulate` cannot run, as a :class:`FomcInputError` naming the
    field (``alpha``, ``t_end``, ``dt``, ``constants.omega``, ``adaptive.mu``, ...) and its allowed
    range. Starts no Taichi and computes nothing long: ``fomc simulate`` calls it before the engine
    starts. The bounds are a study's (:mod:`fomc.study.config`): the order, the steps of the
    horizon and of a period, the size of the time series, the state bound."""
    _inputs(config)


def _inputs(config: SimulationConfig) -> _Inputs:
    from fomc import validate as limits
    from fomc.grid import step_count
    from fomc.model.plants.base import named_values
    from fomc.orbits.search import parse_orbit_rule
    from fomc.validate import check_number, check_vector

    plant = get_plant(config.system)
    scenario = plant.scenario(config.scenario)
    alpha = scenario.alpha if config.alpha is None else config.alpha
    alpha = check_number("alpha", alpha, low=limits.MIN_ALPHA, high=1.0)
    constants = named_values(
        "constants", plant.constant_names, scenario.constants,
        scenario.constants if config.constants is None else config.constants,
    )  # fmt: skip
    for name, value in zip(plant.constant_names, constants, strict=True):
        check_number(f"constants.{name}", value, low=-limits.MAX_STATE, high=limits.MAX_STATE)
    if plant.forcing_constant is not None:  # first: the forcing period divides by it
        name = plant.forcing_constant
        check_number(f"constants.{name}", constants[plant.constant_names.index(name)],
                     low=limits.FORCING_RANGE[0], high=limits.FORCING_RANGE[1])  # fmt: skip
    forcing_period = plant.forcing_period(constants)
    period = check_number(
        "period", scenario.period if config.period is None else config.period, low=0.0,
        low_open=True, high=limits.MAX_SECONDS,
    )  # fmt: skip
    if forcing_period is not None:
        multiple = period / forcing_period
        k = round(multiple)
        if not (1 <= k <= limits.MAX_FORCING_PERIODS and abs(multiple - k) <= 1e-3 * k):
            raise FomcInputError(
                "period", period,
                f"k forcing periods 2 pi / {plant.forcing_constant} = {forcing_period:.6g} s with "
                f"k = 1 .. {limits.MAX_FORCING_PERIODS} (a forced system's periodic orbits)",
            )  # fmt: skip
    theta = check_vector("theta", plant.theta if config.theta is None else config.theta, plant.m,
                         high=limits.MAX_STATE)  # fmt: skip
    nominal = check_vector(
        "nominal_theta", plant.theta if config.nominal_theta is None else config.nominal_theta,
        plant.m, high=limits.MAX_STATE,
    )  # fmt: skip
    x0 = check_vector(
        "initial_state", plant.initial_state if config.initial_state is None
        else config.initial_state, plant.n, high=limits.MAX_STATE,
    )  # fmt: skip
    disturbance = config.disturbance or plant.defaults.disturbance
    dt_requested = check_number(
        "dt", plant.defaults.dt if config.dt is None else config.dt,
        low=period / limits.MAX_STEPS_PER_PERIOD, high=period,
    )  # fmt: skip
    dt, delay_steps = adjusted_step(period, dt_requested)
    t_end = check_number("t_end", config.t_end, low=dt, high=limits.MAX_STEPS * dt)
    steps = step_count(t_end, dt)
    memory_kind = config.memory.get("kind") if isinstance(config.memory, dict) else config.memory
    limits.check_steps("t_end", config.t_end, steps, dt, full_memory=memory_kind == "full")
    check_number("tolerance", config.tolerance, low=0.0, low_open=True, high=limits.MAX_STATE)
    for name, value in (("save_every", config.save_every),
                        ("steady_periods", config.steady_periods)):  # fmt: skip
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise FomcInputError(name, value, "an integer >= 1")
    parse_orbit_rule(config.orbit_rule, "orbit_rule")
    harmonics = config.harmonics  # find_orbits' range (it checks again, after the engine starts)
    if isinstance(harmonics, bool) or not isinstance(harmonics, int) or not 4 <= harmonics <= 256:
        raise FomcInputError("harmonics", harmonics, "an integer in [4, 256]")
    controllers = config.controllers or (
        controller_class("adaptive")(),
        controller_class("linear")(),
    )
    if len({c.name for c in controllers}) != len(controllers):
        raise FomcInputError(
            "controllers", [c.name for c in controllers], "each controller at most once"
        )
    rows = (steps // config.save_every + 1) * len(controllers)
    if rows > limits.MAX_SERIES_ROWS:
        raise FomcInputError(
            "save_every", config.save_every,
            f"an integer that keeps at most {limits.MAX_SERIES_ROWS:.0e} time-series rows (time "
            f"points x controllers = {rows:.3g}); or a shorter t_end",
        )  # fmt: skip
    for c in controllers:  # a switch-on of its own: a time inside the horizon, as in a study
        if c.t_on is not None:
            check_number(f"{c.name}.t_on", c.t_on, low=0.0, high=t_end - dt)
    controllers = tuple(replace(c, t_on=switch_on_time(c, plant, period)) for c in controllers)
    for c in controllers:
        c.check(plant, alpha)  # the order matters to Matignon's condition on eta
    from fomc.engine import memory_strategy

    memory_strategy(config.memory)  # a bad memory setting fails here, before the orbit search
    return _Inputs(
        plant=plant, scenario=scenario, alpha=alpha, period=period, constants=tuple(constants),
        theta=theta, nominal=nominal, x0=x0, disturbance=disturbance, dt_requested=dt_requested,
        dt=dt, delay_steps=delay_steps, controllers=controllers,
    )  # fmt: skip


def simulate(config: SimulationConfig, *, progress=None) -> SimulationResult:
    """Run every controller of ``config`` on the same plant, scenario, disturbance and x(0)."""
    inputs = _inputs(config)
    plant, scenario, alpha, period = inputs.plant, inputs.scenario, inputs.alpha, inputs.period
    constants, theta, nominal, x0 = inputs.constants, inputs.theta, inputs.nominal, inputs.x0
    disturbance, dt_requested = inputs.disturbance, inputs.dt_requested
    dt, delay_steps, controllers = inputs.dt, inputs.delay_steps, inputs.controllers
    say = progress or (lambda message: None)
    say(f"searching period-{period:.4g} orbits of {plant.name} (harmonic balance)...")
    orbits = find_orbits(
        plant,
        alpha=alpha,
        period=period,
        theta=nominal,
        constants=constants,
        harmonics=config.harmonics,
        rule=config.orbit_rule,
        dt=dt_requested,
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
            t_end=config.t_end,
            theta=theta,
            constants=constants,
            disturbances=disturbance,
            period=period,
            context=context,
            memory=config.memory,
        )
        solutions[settings.name] = solution
        metrics[settings.name] = _controller_metrics(
            plant, settings, solution, orbits, context, config, delay_steps
        )
        frames.append(_frame(plant, settings, solution, target, config.save_every, delay_steps))
    resolved = {
        "system": plant.name,
        "scenario": scenario.name,
        "alpha": alpha,
        "period": period,
        "dt": dt,
        "dt_requested": dt_requested,
        "delay_steps": delay_steps,
        "t_end": config.t_end,
        "t_on": controllers[0].t_on,
        "constants": dict(zip(plant.constant_names, constants, strict=True)),
        "theta": dict(zip(plant.theta_names, theta, strict=True)),
        "nominal_theta": dict(zip(plant.theta_names, nominal, strict=True)),
        "initial_state": x0,
        "disturbance": {"bias": disturbance.bias, "tones": disturbance.tones},
        "disturbance_bound": disturbance.bound,
        "tolerance": config.tolerance,
        "steady_periods": config.steady_periods,
        "orbit_rule": config.orbit_rule,
        "controllers": {c.name: c.settings() for c in controllers},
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
    from fomc.engine.status import describe

    x = solution.y[0, :, : plant.n]
    u = solution.aux[0, :, 0]
    reference = context.orbit(solution.t) if context.orbit is not None else None
    out: dict[str, Any] = {
        "status": describe(int(solution.status[0])),
        "steps_completed": int(solution.steps_completed[0]),
    }
    stopped_at = None if solution.ok[0] else float(solution.steps_completed[0] * solution.dt)
    out.update(
        trajectory_metrics(
            solution.t,
            x,
            u,
            delay_steps=delay_steps,
            reference=reference,
            t_on=settings.t_on,
            tolerance=config.tolerance,
            steady_periods=config.steady_periods,
            stopped_at=stopped_at,
        )
    )
    names = list(solution.state_names)
    final = dict(zip(names, solution.final_state[0].tolist(), strict=True))
    if "k_hat" in final:
        k_hat = solution.y[0, :, names.index("k_hat")]
        out["k_hat_final"] = final["k_hat"]
        out["k_hat_peak"] = float(np.nanmax(k_hat))
        # settled: within 2 % of the total change k_hat(end) - k_hat(0), from then on
        band = 0.02 * max(abs(k_hat[-1] - k_hat[0]), 1e-12)
        out["k_hat_settle_after_on"] = (
            convergence_time(solution.t, np.abs(k_hat - k_hat[-1]), band, settings.t_on)
            - settings.t_on
        )
        out["theta_hat_final"] = [final[f"theta_hat{j + 1}"] for j in range(plant.m)]
    # which orbit of the plant the loop ended on, if any (the repetitive-control term can move it)
    last = slice(x.shape[0] - delay_steps, x.shape[0])
    out["distance_to_orbits_last_period"] = [
        float(np.nanmax(np.linalg.norm(x[last] - found.orbit(solution.t[last]), axis=1)))
        for found in orbits.orbits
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
