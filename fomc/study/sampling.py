"""Sampled scenarios: one trajectory's true plant, initial state, disturbance, and where a study
samples them, its order, switch-on time and controller settings.

How each quantity's values are made depends on the cell's design (:mod:`fomc.study.designs`):

- Monte Carlo: each trajectory draws from its own generator, ``PCG64(SeedSequence([seed, cell,
  index]))``, one draw per quantity whose law is not fixed, in the canonical order of
  :class:`~fomc.study.uncertainty.Uncertainty` (theta components, initial state components,
  bias, then amplitude, frequency and phase of each tone, then alpha, control_on, the
  controllers' settings): the order fomc always drew in, so a compact study draws what it drew;
- Latin hypercube, Sobol': rows [start, stop) of the cell's design, each column through its
  quantity's inverse CDF;
- a design file: its rows, as they are.

So a trajectory's values depend on (study seed, sweep cell, trajectory index) alone: not on the
batch, the chunking, the threads or the workers. Every controller of a cell runs on the same
scenarios (common random numbers: paired comparisons). A fixed quantity is its value exactly.
"""

from dataclasses import dataclass, field

import numpy as np

from fomc.model.disturbance import BLOCK, MAX_TONES, TONE_FIELDS
from fomc.model.plants import get_plant
from fomc.study.config import Cell
from fomc.study.designs import unit_rows
from fomc.study.uncertainty import Uncertainty


def generator(seed: int, cell: int, index: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, cell, index])))


@dataclass(frozen=True)
class Scenarios:
    """B sampled scenarios of trajectory ``indices`` (B,) of one cell: ``theta`` (B, m),
    ``initial_state`` (B, n), ``disturbance`` (B, block) parameter-row blocks, ``alpha`` (B,) and
    ``control_on`` (B,) [s], ``settings``: {controller: {setting: (B,)}} for the controller
    settings the study samples; ``declared``: the quantities the study names (their columns are
    always in the table); ``sampled``: the names of the alpha, control_on and setting quantities
    the study samples or names."""

    indices: np.ndarray
    theta: np.ndarray
    initial_state: np.ndarray
    disturbance: np.ndarray
    alpha: np.ndarray | None = None
    control_on: np.ndarray | None = None
    settings: dict = field(default_factory=dict)
    declared: frozenset = frozenset()
    extra: dict = field(default_factory=dict)

    def columns(self, plant) -> dict[str, np.ndarray]:
        """The sampled values as named table columns (the vocabulary's names)."""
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
            named = any(f"disturbance{k}_{name}" in self.declared for name in TONE_FIELDS)
            if named or any(np.any(column != 0.0) for column in tone.values()):
                for name, column in tone.items():
                    out[f"disturbance{k}_{name}"] = column
        out["disturbance_bound"] = np.abs(values["bias"]) + sum(
            np.abs(values[f"amplitude{k}"]) for k in range(1, MAX_TONES + 1)
        )
        out.update(self.extra)  # alpha, control_on, <controller>_<setting>, where named
        return out

    def rows(self, rows) -> "Scenarios":
        """The scenarios at positions ``rows``."""
        return Scenarios(
            indices=self.indices[rows], theta=self.theta[rows],
            initial_state=self.initial_state[rows], disturbance=self.disturbance[rows],
            alpha=None if self.alpha is None else self.alpha[rows],
            control_on=None if self.control_on is None else self.control_on[rows],
            settings={c: {k: v[rows] for k, v in s.items()} for c, s in self.settings.items()},
            declared=self.declared, extra={k: v[rows] for k, v in self.extra.items()},
        )  # fmt: skip


def values(seed: int, cell: Cell, indices) -> dict[str, np.ndarray]:
    """Every quantity of ``cell`` for trajectories ``indices``: {name: (B,) values}."""
    spec: Uncertainty = cell.uncertainty
    indices = np.asarray(indices, dtype=np.int64)
    batch = indices.shape[0]
    out = {q.name: np.full(batch, np.nan if law.value is None else law.value)
           for q, law in spec.quantities if law.is_fixed}  # fmt: skip
    drawn = spec.drawn
    design = spec.design
    if not isinstance(design, str):  # a design file: its rows, as they are
        for k, name in enumerate(design.columns):
            out[name] = design.values[indices, k].copy()
        return out
    if not drawn:
        return out
    if design == "monte-carlo":
        table = np.empty((batch, len(drawn)))
        for row, index in enumerate(indices):
            draws = generator(seed, cell.index, int(index))
            for k, (_, law) in enumerate(drawn):  # in the canonical order
                table[row, k] = law.draw(draws)
        for k, (quantity, _) in enumerate(drawn):
            out[quantity.name] = table[:, k]
        return out
    # a Latin hypercube or Sobol' design: contiguous rows of the cell's design (a chunk's range)
    if batch == 0:
        return {name: np.empty(0) for name in spec.names}
    start, stop = int(indices.min()), int(indices.max()) + 1
    unit = unit_rows(design, seed, cell.index, len(drawn), spec.points, start, stop)
    unit = unit[indices - start]
    for k, (quantity, law) in enumerate(drawn):
        out[quantity.name] = law.ppf(unit[:, k])
    return out


def sample(seed: int, cell: Cell, indices) -> Scenarios:
    """The scenarios of trajectories ``indices`` of ``cell``."""
    plant = get_plant(cell.system)
    spec: Uncertainty = cell.uncertainty
    indices = np.asarray(indices, dtype=np.int64)
    batch = indices.shape[0]
    drawn = values(seed, cell, indices)
    theta = np.empty((batch, plant.m))
    initial = np.empty((batch, plant.n))
    disturbance = np.zeros((batch, BLOCK.size))
    alpha = control_on = None
    settings: dict = {}
    extra = {}
    for quantity, _ in spec.quantities:
        column = drawn[quantity.name]
        target = quantity.target
        if target[0] == "theta":
            theta[:, target[1]] = column
        elif target[0] == "x0":
            initial[:, target[1]] = column
        elif target[0] == "disturbance":
            disturbance[:, BLOCK.offset(target[1])] = column
        else:
            extra[quantity.name] = column
            if target[0] == "alpha":
                alpha = column
            elif target[0] == "control_on":
                control_on = column
            else:
                settings.setdefault(target[1], {})[target[2]] = column
    return Scenarios(
        indices=indices, theta=theta, initial_state=initial, disturbance=disturbance,
        alpha=alpha, control_on=control_on, settings=settings, declared=spec.declared,
        extra=extra,
    )  # fmt: skip
