"""Sampled scenarios: one trajectory's true plant, initial state and disturbance.

Each trajectory draws from its own generator, ``PCG64(SeedSequence([seed, cell, index]))``, in a
fixed order (theta components, initial state components, bias, then amplitude, frequency and
phase of each disturbance component), so a trajectory's values depend on (study seed, sweep cell,
trajectory index) alone: not on the batch, the chunking, the threads or the workers. Every
controller of a cell runs on the same scenarios (common random numbers: paired comparisons).
"""

from dataclasses import dataclass

import numpy as np

from fomc.model.disturbance import BLOCK, MAX_TONES, TONE_FIELDS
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
        values = BLOCK.decode(self.disturbance)
        out["disturbance_bias"] = values["bias"]
        for k in range(1, MAX_TONES + 1):
            tone = {name: values[f"{name}{k}"] for name in TONE_FIELDS}
            if any(np.any(column != 0.0) for column in tone.values()):
                for name, column in tone.items():
                    out[f"disturbance{k}_{name}"] = column
        out["disturbance_bound"] = np.abs(values["bias"]) + sum(
            np.abs(values[f"amplitude{k}"]) for k in range(1, MAX_TONES + 1)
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
    disturbance = np.zeros((batch, BLOCK.size))
    bias_at = BLOCK.offset("bias")
    tone_at = [[BLOCK.offset(f"{name}{k + 1}") for name in TONE_FIELDS] for k in range(MAX_TONES)]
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
        disturbance[row, bias_at] = spec.bias.draw(draws)
        for k in range(spec.components):  # drawn in this order: amplitude, frequency, phase
            amplitude_at, frequency_at, phase_at = tone_at[k]
            disturbance[row, amplitude_at] = spec.amplitude.draw(draws)
            disturbance[row, frequency_at] = spec.frequency.draw(draws)
            disturbance[row, phase_at] = spec.phase.draw(draws)
    return Scenarios(indices=indices, theta=theta, initial_state=initial, disturbance=disturbance)
