"""Classical delayed feedback (Pyragas 1992): u = -K^T (x(t) - x(t - T)) [/ g(t, x)].

Like the adaptive controller it needs only the period T; unlike it, it knows nothing of the model.
On the exact UPO the delay error vanishes and so does u: the orbit is stabilised, not moved.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from fomc.model.controllers.base import Controller, setting
from fomc.model.params import Block
from fomc.validate import check_flag, check_vector


@dataclass(frozen=True)
class Pyragas(Controller):
    """``gains`` K (n entries, >= 0; default 0 on x1 and 1.0 on x_n); ``divide_by_g``: apply
    u = -K^T e / g(t, x) so that the plant sees the force -K^T e."""

    name: ClassVar[str] = "pyragas"

    gains: tuple[float, ...] | None = setting(
        None, allowed="n numbers >= 0",
        doc="delayed-feedback gains K on e = x(t) - x(t - T); none: 0 on x1 .. x_(n-1), 1 on x_n",
    )  # fmt: skip
    divide_by_g: bool = setting(True, allowed="true or false",
                                doc="u = -K^T e / g(t, x): the plant sees the force -K^T e")

    def resolved_gains(self, plant) -> tuple[float, ...]:
        if self.gains is not None:
            return tuple(self.gains)
        return (*(0.0,) * (plant.n - 1), 1.0)

    def check(self, plant, alpha: float | None = None) -> None:
        super().check(plant, alpha)
        gains = self.gains if self.gains is not None else self.resolved_gains(plant)
        check_vector("pyragas.gains", gains, plant.n, nonnegative=True)
        check_flag("pyragas.divide_by_g", self.divide_by_g)

    def resolved_settings(self, plant) -> dict:
        """Every setting, the default gains filled in."""
        return {**super().resolved_settings(plant), "gains": list(self.resolved_gains(plant))}

    @classmethod
    def blocks(cls, plant) -> list[Block]:
        """``pyragas``: the gains K (n) and divide_by_g (0/1)."""
        return [Block("pyragas", ("gains", plant.n), "divide_by_g")]

    def encode(self, plant, context) -> dict:
        divide = 1.0 if self.divide_by_g else 0.0
        return {"pyragas": {"gains": self.resolved_gains(plant), "divide_by_g": divide}}

    @classmethod
    def build_law(cls, plant, loop) -> Callable:
        n = plant.n
        gains_at, flag_at = loop.at("pyragas", "gains"), loop.at("pyragas", "divide_by_g")
        constants, delay, delayed, _ = loop.readers()
        gain = plant.gain
        vector_x = ti.types.vector(n, ti.f64)

        @ti.func
        def law(t, y, traj, step, params: ti.template(), past: ti.template()):
            delay_steps, _period = delay(traj, params)
            x = vector_x(0.0)
            feedback = 0.0
            for i in ti.static(range(n)):
                x[i] = y[i]
                feedback += params[traj, gains_at + i] * (
                    y[i] - delayed(past, traj, step, delay_steps, i)
                )
            u = -feedback
            if params[traj, flag_at] > 0.5:
                u = u / gain(t, x, constants(traj, params))
            return ti.Vector([u, ti.math.nan], dt=ti.f64)

        return law
