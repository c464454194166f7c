"""The hand-over experiment: the linear controller from ``t_on`` until ``t_handover``, the adaptive
(ADFC) law from then on.

It separates "cannot reach the UPO" from "cannot hold it": the linear law (which knows the UPO)
brings the loop near the orbit; at ``t_handover`` [s] the adaptive law of Theorem 1 takes over,
its states starting then from their initial values (theta_hat(0), k_hat(0), I^a e = 0: their
derivatives are held at zero before the hand-over). Its delayed terms read the loop's own past, so
at the hand-over u(t - T) is the linear controller's control one period earlier.

Settings: the adaptive controller's (:class:`~fomc.model.controllers.adaptive.Adaptive`), the
linear one's ``gains`` / ``bandwidth`` / ``divide_by_g`` (prefixed ``linear_`` here), and
``t_handover``. States: the adaptive law's.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import taichi as ti

from fomc.errors import FomcInputError
from fomc.model.controllers.adaptive import Adaptive
from fomc.model.controllers.base import setting
from fomc.model.controllers.linear import Linear
from fomc.model.params import Block
from fomc.validate import MAX_SECONDS, MAX_SETTING, check_number


@dataclass(frozen=True)
class Handover(Adaptive):
    """Linear control on [t_on, t_handover), the adaptive law after (module docstring)."""

    name: ClassVar[str] = "handover"
    needs_orbit: ClassVar[bool] = True

    t_handover: float | None = setting(
        None, unit="s", low=0.0, high=MAX_SECONDS,
        doc="when the adaptive law takes over from the linear one (absolute time; must be "
        "after t_on)",
    )  # fmt: skip
    linear_gains: tuple[float, ...] | None = setting(
        None, allowed='n numbers >= 0, or "auto"', doc="the linear phase's gains (auto: its rule)",
    )  # fmt: skip
    linear_bandwidth: float = setting(2.0, low=0.0, low_open=True, high=MAX_SETTING,
                                      unit="rad/s", doc="the linear phase's gain-rule bandwidth")
    linear_divide_by_g: bool = setting(True, allowed="true or false",
                                       doc="the linear phase divides by g(t, x)")

    def linear(self) -> Linear:
        return Linear(t_on=self.t_on, u_max=self.u_max, gains=self.linear_gains,
                      bandwidth=self.linear_bandwidth, divide_by_g=self.linear_divide_by_g)

    def check(self, plant, alpha: float | None = None) -> None:
        super().check(plant, alpha)
        self.linear().check(plant, alpha)
        handover = check_number("handover.t_handover", self.t_handover, low=0.0, high=MAX_SECONDS)
        if self.t_on is not None and handover < self.t_on:
            raise FomcInputError("handover.t_handover", self.t_handover,
                                 f"a time >= t_on = {self.t_on:g} s")  # fmt: skip

    @classmethod
    def blocks(cls, plant) -> list[Block]:
        """The adaptive block first (its law reads ``blocks(plant)[0]``), the linear law's and
        ``handover`` (t_handover)."""
        return [*Adaptive.blocks(plant), *Linear.blocks(plant), Block("handover", "t_handover")]

    def encode(self, plant, context) -> dict:
        return {**super().encode(plant, context), **self.linear().encode(plant, context),
                "handover": {"t_handover": float(self.t_handover)}}  # fmt: skip

    def resolved_settings(self, plant) -> dict:
        out = super().resolved_settings(plant)
        if self.linear_gains is None:
            out["linear_gains"] = "auto"
        return out

    @classmethod
    def build_tables(cls, plant, loop):
        """The linear phase's table of the target orbit (:meth:`Linear.build_tables`)."""
        return Linear.build_tables(plant, loop)

    @classmethod
    def build_law(cls, plant, loop) -> Callable:
        adaptive = super().build_law(plant, loop)
        linear = Linear.build_law(plant, loop)
        handover_at = loop.at("handover", "t_handover")
        width = 2 + len(cls.state_names(plant))  # [u, S, D^a of the adaptive states]

        @ti.func
        def law(t, y, traj, step, params: ti.template(), past: ti.template()):
            out = adaptive(t, y, traj, step, params, past)
            if t < params[traj, handover_at]:
                out[0] = linear(t, y, traj, step, params, past)[0]
                for k in ti.static(range(1, width)):  # the adaptive states wait; S reads 0
                    out[k] = 0.0
            return out

        return law
