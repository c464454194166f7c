"""The time grid: the one place that turns seconds into step counts (no Taichi, no NumPy).

Every module that needs how many steps a horizon has, or the step that puts x(t - T) on the
grid, asks here, so the engine, the study store, the manifest and the throughput figures agree
on one count.
"""

from __future__ import annotations

import math

from fomc.errors import FomcInputError

# t_end / dt computed in floating point may land a hair below an integer it equals exactly
# (100 / (T / 1257) and the like): without the slack a horizon would lose its last step.
STEP_SLACK = 1e-9


def adjusted_step(period: float, dt: float) -> tuple[float, int]:
    """The step ``T / round(T / dt)`` that puts x(t - T) on the grid, and ``round(T / dt)``."""
    if not (math.isfinite(dt) and dt > 0):
        raise FomcInputError("dt", dt, "a number > 0")
    delay_steps = max(1, round(period / dt))
    return period / delay_steps, delay_steps


def step_count(t_end: float, dt: float) -> int:
    """The number of steps the engine takes to reach ``t_end``: ``floor(t_end / dt + 1e-9)``
    (the grid is t_k = k dt, k = 0 .. step_count)."""
    return int(math.floor(t_end / dt + STEP_SLACK))
