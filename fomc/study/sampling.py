"""Sampled scenarios: one trajectory's true plant, initial state and disturbance.

Each trajectory draws from its own generator, ``PCG64(SeedSequence([seed, cell, index]))``, in a
fixed order (theta components, initial state components, bias, then amplitude, frequency and
phase of each disturbance component), so a trajectory's values depend on (study seed, sweep cell,
trajectory index) alone: not on the batch, the chunking, the threads or the workers. Every
controller of a cell runs on the same scenarios (common random numbers: paired comparisons).
"""

from dataclasses import dataclass

import numpy as np

from fomc.model.disturbance import BLOCK_SIZE
from fomc.model.plants import get_plant
from fomc.study.config import Cell


@dataclass(frozen=True)
class Scenarios:
    """B sampled scenarios: ``theta`` (B, m), ``initial_state`` (B, n), ``disturbance`` (B,
    block) parameter-row blocks, for trajectory ``indices`` (B,) of one cell."""

    indices: np.ndarray
    theta: np.ndarray
    initial_state: np.ndarray
    disturbance: np.ndarray

    def columns(self, plant) -> dict[str, np.ndarray]:
        """The sampled values as named table columns."""
        out = {
            name if name.startswith("theta") else f"theta_{name}": self.theta[:, j]
            for j, name in enumerate(plant.theta_names)
        }
        for i in range(plant.n):
            out[f"x0_{i + 1}"] = self.initial_state[:, i]
        out["disturbance_bias"] = self.disturbance[:, 0]
        tones = (self.disturbance.shape[1] - 1) // 3
        for k in range(tones):
            if np.any(self.disturbance[:, 1 + 3 * k : 4 + 3 * k] != 0.0):
                for j, name in enumerate(("amplitude", "frequency", "phase")):
                    out[f"disturbance{k + 1}_{name}"] = self.disturbance[:, 1 + 3 * k + j]
        out["disturbance_bound"] = np.abs(self.disturbance[:, 0]) + sum(
            np.abs(self.disturbance[:, 1 + 3 * k]) for k in range(tones)
        )
        return out


def generator(seed: int, cell: int, index: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, cell, index])))


def sample(seed: int, cell: Cell, indices) -> Scenarios:
    """The scenarios of trajectories ``indices`` of ``cell``."""
    plant = get_plant(cell.system)
    spec = cell.uncertainty
    indices = np.asarray(indices, dtype=np.int64)
    batch = indices.shape[0]
    nominal = np.asarray(plant.theta, dtype=np.float64)
    theta = np.empty((batch, plant.m))
    initial = np.empty((batch, plant.n))
    disturbance = np.zeros((batch, BLOCK_SIZE))
    for row, index in enumerate(indices):
        draws = generator(seed, cell.index, int(index))
        if spec.theta_kind == "uniform":
            factor = 1.0 + draws.uniform(-spec.theta_relative, spec.theta_relative, plant.m)
        elif spec.theta_kind == "normal":
            factor = 1.0 + draws.normal(0.0, spec.theta_relative, plant.m)
        else:
            factor = np.ones(plant.m)
        theta[row] = nominal * factor
        initial[row] = [component.draw(draws) for component in spec.initial_state]
        disturbance[row, 0] = spec.bias.draw(draws)
        for k in range(spec.components):
            disturbance[row, 1 + 3 * k] = spec.amplitude.draw(draws)
            disturbance[row, 2 + 3 * k] = spec.frequency.draw(draws)
            disturbance[row, 3 + 3 * k] = spec.phase.draw(draws)
    return Scenarios(indices=indices, theta=theta, initial_state=initial, disturbance=disturbance)
