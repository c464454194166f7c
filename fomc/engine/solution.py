"""The result of one engine run: saved states, per-trajectory status and the run's counters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from fomc.engine.status import Status, describe


@dataclass(frozen=True)
class Solution:
    """What :func:`fomc.engine.solve` computed for a batch of B trajectories.

    Attributes
    ----------
    t : (S,) saved times [s], every ``save_every`` grid steps from 0.
    y : (B, S, n_state) saved states; NaN after a trajectory stopped.
    aux : (B, S, n_aux) the problem's recorded signals (a control input, say) at the saved times,
        named by ``aux_names``; NaN after a trajectory stopped.
    observed : (B, n_observed) what the run's observer accumulated over the accepted steps,
        named by ``observed_names`` (empty when it observes nothing).
    final_state : (B, n_state) last accepted state of each trajectory.
    status : (B,) int32 :class:`~fomc.engine.status.Status` codes.
    steps_completed : (B,) int32 steps accepted (``n_steps`` when status is OK).
    dt : step used [s]; ``n_steps * dt`` is the final time.
    wall_seconds : wall time of the kernel launch; on the first launch of a kernel in a process it
        includes compiling it (``counters["wall_includes_compile"]``).
    """

    problem: str
    state_names: tuple[str, ...]
    alpha: float
    dt: float
    n_steps: int
    t: np.ndarray
    y: np.ndarray
    aux: np.ndarray
    aux_names: tuple[str, ...]
    observed: np.ndarray
    observed_names: tuple[str, ...]
    final_state: np.ndarray
    status: np.ndarray
    steps_completed: np.ndarray
    memory: dict[str, Any]
    corrector_iterations: int
    wall_seconds: float
    threads: int
    counters: dict[str, Any] = field(default_factory=dict)

    @property
    def batch(self) -> int:
        return int(self.status.shape[0])

    @property
    def t_end(self) -> float:
        return self.n_steps * self.dt

    @property
    def ok(self) -> np.ndarray:
        """(B,) bool: trajectories that reached the final time."""
        return self.status == Status.OK

    @property
    def trajectory_steps_per_second(self) -> float:
        """Accepted steps of all trajectories divided by the wall time of the kernel launch."""
        return float(self.steps_completed.sum()) / self.wall_seconds if self.wall_seconds else 0.0

    def status_counts(self) -> dict[str, int]:
        codes, counts = np.unique(self.status, return_counts=True)
        return {describe(int(c)): int(k) for c, k in zip(codes, counts, strict=True)}

    def to_pandas(self) -> pd.DataFrame:
        """Long table: one row per (trajectory, saved time), one column per state and aux signal."""
        batch, saved, n_state = self.y.shape
        values = np.concatenate([self.y, self.aux], axis=2).reshape(batch * saved, -1)
        frame = pd.DataFrame(values, columns=[*self.state_names, *self.aux_names])
        frame.insert(0, "t", np.tile(self.t, batch))
        frame.insert(0, "trajectory", np.repeat(np.arange(batch), saved))
        return frame

    def summary(self) -> str:
        counts = ", ".join(f"{name}: {count}" for name, count in self.status_counts().items())
        return (
            f"{self.problem}: {self.batch} trajectories, alpha = {self.alpha:g}, "
            f"dt = {self.dt:.6g} s, {self.n_steps} steps to t = {self.t_end:.6g} s, "
            f"memory = {self.memory['kind']}, PE(CE)^{self.corrector_iterations}\n"
            f"status: {counts}\n"
            f"wall time {self.wall_seconds:.3f} s on {self.threads} threads, "
            f"{self.trajectory_steps_per_second:.3g} trajectory-steps/s"
            + (
                " (includes compiling the kernel)"
                if self.counters.get("wall_includes_compile")
                else ""
            )
        )

    def __str__(self) -> str:
        return self.summary()
