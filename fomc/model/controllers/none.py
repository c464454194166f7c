"""Open loop: u = 0 (the plant's own, presumably chaotic, motion)."""

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from fomc.model.controllers.base import Controller


@dataclass(frozen=True)
class OpenLoop(Controller):
    name: ClassVar[str] = "none"

    @classmethod
    def blocks(cls, plant) -> list:
        return []

    def encode(self, plant, context) -> dict:
        return {}

    @classmethod
    def build_law(cls, plant, loop) -> Callable:
        @ti.func
        def law(t, y, traj, step, params: ti.template(), past: ti.template()):
            return ti.Vector([0.0, ti.math.nan], dt=ti.f64)

        return law
