"""``fomc example``: a batch of open-loop FO Duffing oscillators from the paper, on the engine.

B trajectories start at the paper's x(0) = [0.15, 0.1] plus a uniform perturbation of +-spread per
component, drawn from a generator keyed by (seed, trajectory index) only. The run prints the batch
summary and writes, to the output folder, ``final_states.csv`` and ``duffing_open_loop.png``
(phase portraits of the first trajectories and the ensemble spread of x1 over time), and the
marker ``fomc-output.json`` that says they are fomc's (:mod:`fomc.io.output_folder`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fomc.engine import Solution, solve
from fomc.engine.status import describe
from fomc.errors import FomcInputError
from fomc.model.problems import get_problem


@dataclass(frozen=True)
class ExampleRun:
    solution: Solution
    outputs: tuple[Path, ...]


def trajectory_draws(seed: int, count: int, spread: float) -> np.ndarray:
    """(count, 2) initial-state perturbations; row i depends on (seed, i) alone."""
    return np.array(
        [np.random.default_rng([seed, index]).uniform(-spread, spread, 2) for index in range(count)]
    )


#: The command whose output folders these are (the marker of :mod:`fomc.io.output_folder`).
COMMAND = "example"
OUTPUT_FILES = ("final_states.csv", "duffing_open_loop.png")
#: Time between kept samples of the table and figure [s].
SAMPLE_INTERVAL = 0.05
#: Largest seed (NumPy's generators take any integer >= 0; this keeps it a 64-bit word).
MAX_SEED = 2**64 - 1


def check_example(*, batch: int, t_end: float, alpha: float, dt: float, spread: float,
                  seed: int) -> None:  # fmt: skip
    """Refuse inputs :func:`run_example` cannot run, as a FomcInputError naming the argument and
    its range (a study's bounds, :mod:`fomc.study.config`: the order, the steps of the horizon,
    the rows kept and the full memory's size). Starts no Taichi."""
    from fomc import validate as limits
    from fomc.grid import step_count
    from fomc.validate import check_number

    problem = get_problem("duffing_open_loop")
    if isinstance(batch, bool) or not isinstance(batch, int) or not 1 <= batch <= \
            limits.MAX_TRAJECTORIES:  # fmt: skip
        raise FomcInputError("batch", batch, f"an integer in [1, {limits.MAX_TRAJECTORIES:.0e}]")
    check_number("alpha", alpha, low=limits.MIN_ALPHA, high=1.0)
    # a study's rule for its disturbance, frequency <= pi / dt, here for the fastest forcing
    # (w = 1 and w_d = 2 rad/s): dt <= pi / 2 s
    from fomc.model.problems.duffing import PARAMS

    defaults = PARAMS.decode(problem.default_params)
    fastest = max(defaults["w"], defaults["w_d"])
    check_number("dt", dt, low=0.0, low_open=True, high=math.pi / fastest)
    check_number("t_end", t_end, low=dt, high=limits.MAX_STEPS * dt)
    check_number("spread", spread, low=0.0, high=limits.MAX_STATE)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise FomcInputError("seed", seed, "an integer in [0, 2**64 - 1]")
    steps = step_count(t_end, dt)
    limits.check_steps("t_end", t_end, steps, dt, full_memory=True)  # the example keeps full memory
    rows = batch * (steps // _save_every(dt) + 1)
    if rows > limits.MAX_SERIES_ROWS:
        raise FomcInputError("batch", batch, f"at most {limits.MAX_SERIES_ROWS:.0e} rows kept "
                             f"(trajectories x time points every {SAMPLE_INTERVAL:g} s = "
                             f"{rows:.3g}): fewer trajectories or a shorter t_end")  # fmt: skip
    memory = 8 * len(problem.default_initial_state) * (steps + 1) * batch
    if memory > limits.MAX_CHUNK_BYTES:
        raise FomcInputError("batch", batch, f"a batch whose full memory fits in "
                             f"{limits.MAX_CHUNK_BYTES // 2**30} GiB (this one: "
                             f"{memory / 2**30:.3g} GiB): fewer trajectories or a shorter t_end")


def _save_every(dt: float) -> int:
    return max(1, round(SAMPLE_INTERVAL / dt))


def run_example(
    *,
    batch: int = 256,
    t_end: float = 100.0,
    alpha: float = 0.98,
    dt: float = 0.005,
    spread: float = 0.05,
    seed: int = 20261214,
    out_dir: Path = Path("runs/example"),
    plot: bool = True,
) -> ExampleRun:
    """Run the batch and write its files into ``out_dir`` (missing, empty, or an earlier output
    of ``fomc example``: :mod:`fomc.io.output_folder`)."""
    from fomc.io.json_output import write_atomic
    from fomc.io.output_folder import claim

    check_example(batch=batch, t_end=t_end, alpha=alpha, dt=dt, spread=spread, seed=seed)
    folder = claim(out_dir, COMMAND)
    problem = get_problem("duffing_open_loop")
    initial = np.asarray(problem.default_initial_state) + trajectory_draws(seed, batch, spread)
    solution = solve(
        problem, initial, problem.default_params, alpha=alpha, dt=dt, t_end=t_end,
        save_every=_save_every(dt),
    )  # fmt: skip
    folder.begin(OUTPUT_FILES)
    table = solution.to_pandas()
    final = table[table["t"] == solution.t[-1]].assign(
        status=[describe(int(code)) for code in solution.status]
    )
    csv_path = write_atomic(
        out_dir / "final_states.csv", lambda temporary: final.to_csv(temporary, index=False)
    )
    outputs = [csv_path]
    if plot:
        outputs.append(_plot(solution, out_dir / "duffing_open_loop.png", spread))
    return ExampleRun(solution=solution, outputs=tuple(folder.finish(outputs)))


def _plot(solution: Solution, path: Path, spread: float) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (phase, ensemble) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    for trajectory in range(min(4, solution.batch)):
        phase.plot(solution.y[trajectory, :, 0], solution.y[trajectory, :, 1], lw=0.6)
    phase.set(xlabel="x1", ylabel="x2", title="phase portraits (first 4 trajectories)")
    x1 = solution.y[:, :, 0]
    for low, high, shade in ((5, 95, 0.25), (25, 75, 0.45)):
        ensemble.fill_between(
            solution.t, np.nanpercentile(x1, low, axis=0), np.nanpercentile(x1, high, axis=0),
            alpha=shade, color="C0", lw=0, label=f"{low}-{high}% of {solution.batch}",
        )  # fmt: skip
    ensemble.plot(solution.t, np.nanmedian(x1, axis=0), color="C0", lw=1, label="median")
    ensemble.set(xlabel="t [s]", ylabel="x1", title="ensemble spread of x1 (open loop)")
    ensemble.legend(loc="upper right", fontsize=8)
    figure.suptitle(
        f"FO Duffing, open loop, alpha = {solution.alpha:g}, dt = {solution.dt:g} s "
        f"({solution.batch} starts within +-{spread:g} of x(0) = [0.15, 0.1])"
    )
    from fomc.io.json_output import write_atomic

    write_atomic(path, lambda temporary: figure.savefig(temporary, dpi=120, format="png"))
    plt.close(figure)
    return path
