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

from fomc.engine import trig
from fomc.errors import FomcInputError
from fomc.model.params import Block

MAX_TONES = 3
TONE_FIELDS = ("amplitude", "frequency", "phase")
#: One disturbance in a parameter row: the bias, then amplitude, frequency and phase of each tone
#: (``amplitude1``, ``frequency1``, ``phase1``, ``amplitude2``, ...).
BLOCK = Block(
    "disturbance", "bias", *(f"{name}{k + 1}" for k in range(MAX_TONES) for name in TONE_FIELDS)
)
BLOCK_SIZE = BLOCK.size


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
        values = {name: 0.0 for name in BLOCK.field_names}
        values["bias"] = self.bias
        for index, tone in enumerate(self.tones):
            for name, value in zip(TONE_FIELDS, tone, strict=True):
                values[f"{name}{index + 1}"] = value
        return BLOCK.encode(values)

    @classmethod
    def from_row(cls, row) -> "Disturbance":
        """The disturbance whose :meth:`row` is ``row`` (tones of amplitude 0 dropped)."""
        values = BLOCK.decode(row)
        tones = tuple(
            tuple(values[f"{name}{k + 1}"] for name in TONE_FIELDS)
            for k in range(MAX_TONES)
            if values[f"amplitude{k + 1}"] != 0.0
        )
        return cls(bias=values["bias"], tones=tones)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        value = np.full_like(t, self.bias)
        for amplitude, frequency, phase in self.tones:
            value = value + amplitude * np.sin(frequency * t + phase)
        return value


def disturbance_function(start: int) -> Callable:
    """A ``ti.func d(t, traj, params)`` reading the disturbance :data:`BLOCK` that starts at
    column ``start`` of the row."""
    bias_at = start + BLOCK.offset("bias")
    amplitude_at, frequency_at, phase_at = (
        [start + BLOCK.offset(f"{name}{k + 1}") for k in range(MAX_TONES)] for name in TONE_FIELDS
    )

    @ti.func
    def disturbance(t, traj, params: ti.template()):
        value = params[traj, bias_at]
        for j in ti.static(range(MAX_TONES)):
            amplitude = params[traj, amplitude_at[j]]
            # an unused slot (amplitude 0) would add exactly 0 after a sine: skip the sine
            if amplitude != 0.0:
                phase = params[traj, frequency_at[j]] * t + params[traj, phase_at[j]]
                value += amplitude * trig.sin(phase)
        return value

    return disturbance
