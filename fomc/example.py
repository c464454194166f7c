"""``fomc example``: a batch of open-loop FO Duffing oscillators from the paper, on the engine.

B trajectories start at the paper's x(0) = [0.15, 0.1] plus a uniform perturbation of +-spread per
component, drawn from a generator keyed by (seed, trajectory index) only. The run prints the batch
summary and writes, to the output folder, ``final_states.csv`` and ``duffing_open_loop.png``
(phase portraits of the first trajectories and the ensemble spread of x1 over time).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fomc.engine import Solution, solve
from fomc.engine.status import describe
from fomc.errors import FomcInputError
from fomc.problems import get_problem


@dataclass(frozen=True)
class ExampleRun:
    solution: Solution
    outputs: tuple[Path, ...]


def trajectory_draws(seed: int, count: int, spread: float) -> np.ndarray:
    """(count, 2) initial-state perturbations; row i depends on (seed, i) alone."""
    return np.array(
        [np.random.default_rng([seed, index]).uniform(-spread, spread, 2) for index in range(count)]
    )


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
    if batch < 1:
        raise FomcInputError("batch", batch, "an integer >= 1")
    if not spread >= 0:
        raise FomcInputError("spread", spread, "a number >= 0")
    problem = get_problem("duffing_open_loop")
    initial = np.asarray(problem.default_initial_state) + trajectory_draws(seed, batch, spread)
    save_every = max(1, round(0.05 / dt))
    solution = solve(
        problem, initial, problem.default_params, alpha=alpha, dt=dt, t_end=t_end,
        save_every=save_every,
    )  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    table = solution.to_pandas()
    final = table[table["t"] == solution.t[-1]].assign(
        status=[describe(int(code)) for code in solution.status]
    )
    csv_path = out_dir / "final_states.csv"
    final.to_csv(csv_path, index=False)
    outputs = [csv_path]
    if plot:
        outputs.append(_plot(solution, out_dir / "duffing_open_loop.png", spread))
    return ExampleRun(solution=solution, outputs=tuple(outputs))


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
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
