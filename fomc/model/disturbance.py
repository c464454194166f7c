"""External disturbances d(t): a constant bias plus a sum of sinusoids, one set per trajectory.

    d(t) = bias + sum_j amplitude_j sin(frequency_j t + phase_j),    j = 1 .. MAX_TONES

The paper's d = 0.2 cos 2t (Duffing) is one tone (0.2, 2, pi/2); d = 0.1 sin t (Gyro) is
(0.1, 1, 0). The bound k = |bias| + sum_j |amplitude_j| is known to the study (it is reported
beside k_hat) and never to the controller.
"""

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import taichi as ti

from fomc.errors import FomcInputError

MAX_TONES = 3
#: parameters of one disturbance in a parameter row: bias, then (amplitude, frequency, phase) x 3
BLOCK_SIZE = 1 + 3 * MAX_TONES


@dataclass(frozen=True)
class Disturbance:
    """``bias`` plus ``tones``: (amplitude, angular frequency [rad/s], phase [rad]) triples."""

    bias: float = 0.0
    tones: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        if len(self.tones) > MAX_TONES:
            raise FomcInputError(
                "disturbance.tones", f"{len(self.tones)} tones", f"at most {MAX_TONES}"
            )
        for index, tone in enumerate(self.tones):
            if len(tone) != 3 or not all(math.isfinite(v) for v in tone):
                raise FomcInputError(
                    f"disturbance.tones[{index}]",
                    tone,
                    "three finite numbers (amplitude, frequency, phase)",
                )
        if not math.isfinite(self.bias):
            raise FomcInputError("disturbance.bias", self.bias, "a finite number")

    @classmethod
    def from_mapping(cls, spec: Mapping[str, Any]) -> "Disturbance":
        return cls(
            bias=float(spec.get("bias", 0.0)),
            tones=tuple(tuple(float(v) for v in tone) for tone in spec.get("tones", ())),
        )

    @property
    def bound(self) -> float:
        """k: the least upper bound of |d(t)| this form guarantees."""
        return abs(self.bias) + sum(abs(a) for a, _, _ in self.tones)

    def row(self) -> np.ndarray:
        """The disturbance's block of a parameter row, shape (BLOCK_SIZE,)."""
        row = np.zeros(BLOCK_SIZE)
        row[0] = self.bias
        for index, tone in enumerate(self.tones):
            row[1 + 3 * index : 4 + 3 * index] = tone
        return row

    @classmethod
    def from_row(cls, row) -> "Disturbance":
        """The disturbance whose :meth:`row` is ``row`` (tones of amplitude 0 dropped)."""
        row = np.asarray(row, dtype=np.float64)
        tones = tuple(
            tuple(float(v) for v in row[1 + 3 * k : 4 + 3 * k])
            for k in range(MAX_TONES)
            if row[1 + 3 * k] != 0.0
        )
        return cls(bias=float(row[0]), tones=tones)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        value = np.full_like(t, self.bias)
        for amplitude, frequency, phase in self.tones:
            value = value + amplitude * np.sin(frequency * t + phase)
        return value


def disturbance_function(offset: int) -> Callable:
    """A ``ti.func d(t, traj, params)`` reading the disturbance block at column ``offset``."""

    @ti.func
    def disturbance(t, traj, params: ti.template()):
        value = params[traj, offset]
        for j in ti.static(range(MAX_TONES)):
            base = offset + 1 + 3 * j
            value += params[traj, base] * ti.sin(
                params[traj, base + 1] * t + params[traj, base + 2]
            )
        return value

    return disturbance
