"""Linear state feedback on the error to an explicitly computed UPO, after Rahimi et al. (2012).

    u = -K^T (x(t) - x*(t)) [/ g(t, x)]

x*(t) is the harmonic-balance orbit (:mod:`fomc.orbits`), handed to the kernel as Fourier
coefficients in the parameter row; the law reads it from a table of one period on the grid, which
the engine fills from the series once per trajectory (:meth:`Linear.build_tables`). Unlike the
adaptive controller, it needs the orbit and the nominal model: that asymmetry is the paper's point.

Gain rule (when ``gains`` is not given), from the frozen-time linearisation along the orbit with
the nominal theta: the error obeys D^a e = A(t) e - b g_eff(t) K^T e, A(t) the companion matrix
with last row a_i(t) = d(f + F^T theta)/dx_i at x*(t), g_eff = 1 with ``divide_by_g`` (default)
or g(t, x*(t)). Take the target polynomial (lambda + bandwidth)^n = lambda^n + c_n lambda^(n-1) +
... + c_1 and k_i = max(0, max_t (a_i(t) + c_i) / g_eff(t)): every frozen-time polynomial then has
coefficients >= c_i. Matignon's criterion |arg(eig)| > a pi / 2 is then checked at every time of the
orbit and its smallest margin reported (:func:`gain_rule`); with n = 2, positive coefficients make
every frozen matrix Hurwitz, so the margin is at least pi/2 (1 - a) > 0.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import taichi as ti

from fomc.engine.problem import periodic_value
from fomc.errors import FomcInputError
from fomc.model import orbit_series as series
from fomc.model.controllers.base import Controller, setting
from fomc.model.params import Block
from fomc.model.plants.base import drift, evaluate_plant
from fomc.validate import MAX_SETTING, check_flag, check_vector


def linearisation(plant, orbit, t: np.ndarray, theta=None, constants=None) -> np.ndarray:
    """(len(t), n): a_i(t) = d(f + F^T theta)/dx_i along the orbit (central differences)."""
    states = orbit(t)
    partials = np.empty((t.shape[0], plant.n))
    for i in range(plant.n):
        step = 1e-6 * np.maximum(1.0, np.abs(states[:, i]))
        up, down = states.copy(), states.copy()
        up[:, i] += step
        down[:, i] -= step
        partials[:, i] = (
            drift(plant, t, up, theta, constants) - drift(plant, t, down, theta, constants)
        ) / (2 * step)
    return partials


def gain_rule(
    plant,
    orbit,
    *,
    alpha: float,
    bandwidth: float = 2.0,
    divide_by_g: bool = True,
    gains=None,
    theta=None,
    constants=None,
) -> tuple[tuple[float, ...], float]:
    """The gains (given, or by the rule of the module docstring) and the Matignon margin
    min over the orbit of min |arg eig(A(t) - b g_eff K^T)| - a pi / 2 [rad]."""
    t = np.linspace(0.0, orbit.period, 720, endpoint=False)
    partials = linearisation(plant, orbit, t, theta, constants)
    if divide_by_g:
        g_eff = np.ones_like(t)
    else:
        g_eff = evaluate_plant(plant, t, orbit(t), constants)[2]
    n = plant.n
    target = [math.comb(n, i) * bandwidth ** (n - i) for i in range(n)]  # c_1 .. c_n
    if gains is None:
        gains = tuple(
            float(max(0.0, np.max((partials[:, i] + target[i]) / g_eff))) for i in range(n)
        )
    margin = math.inf
    for index in range(t.shape[0]):
        matrix = np.zeros((n, n))
        matrix[np.arange(n - 1), np.arange(1, n)] = 1.0
        matrix[n - 1] = partials[index] - g_eff[index] * np.asarray(gains)
        angles = np.abs(np.angle(np.linalg.eigvals(matrix)))
        margin = min(margin, float(np.min(angles)) - alpha * math.pi / 2)
    return tuple(gains), margin


@dataclass(frozen=True)
class Linear(Controller):
    """``gains`` K (n entries >= 0) or None for the rule with ``bandwidth`` (> 0);
    ``divide_by_g``: u = -K^T e / g(t, x). Needs the target orbit (``context.orbit``)."""

    name: ClassVar[str] = "linear"
    needs_orbit: ClassVar[bool] = True

    gains: tuple[float, ...] | None = setting(
        None, allowed='n numbers >= 0, or "auto"',
        doc='feedback gains K on e = x - x_upo; "auto" (none): the rule with bandwidth sets them '
        "from the target orbit (Rahimi et al. 2012)",
    )  # fmt: skip
    bandwidth: float = setting(
        2.0, low=0.0, low_open=True, high=MAX_SETTING, unit="rad/s",
        doc="the gain rule's closed-loop bandwidth (used when gains are auto)",
    )  # fmt: skip
    divide_by_g: bool = setting(True, allowed="true or false",
                                doc="u = -K^T e / g(t, x): the plant sees the force -K^T e")

    def check(self, plant, alpha: float | None = None) -> None:
        super().check(plant, alpha)
        if self.gains is not None:
            check_vector("linear.gains", self.gains, plant.n, nonnegative=True)
        check_flag("linear.divide_by_g", self.divide_by_g)

    def resolved_settings(self, plant) -> dict:
        """Every setting; ``gains`` "auto" when the gain rule sets them from the target orbit (the
        gains used are known only then: :meth:`design`)."""
        out = super().resolved_settings(plant)
        if self.gains is None:
            out["gains"] = "auto"
        return out

    @classmethod
    def blocks(cls, plant) -> list[Block]:
        """``linear``: the gains (n) and divide_by_g (0/1); ``orbit``: the target UPO's series."""
        return [Block("linear", ("gains", plant.n), "divide_by_g"), series.block("orbit", plant.n)]

    def design(self, plant, context) -> tuple[tuple[float, ...], float]:
        """(gains, Matignon margin) for the context's orbit, order and nominal model."""
        return gain_rule(
            plant,
            context.orbit,
            alpha=context.alpha,
            bandwidth=self.bandwidth,
            divide_by_g=self.divide_by_g,
            gains=self.gains,
            theta=context.nominal_theta,
            constants=context.constants,
        )

    def encode(self, plant, context) -> dict:
        if context is None or getattr(context, "orbit", None) is None:
            raise FomcInputError(
                "linear", "no orbit", "a target UPO (the linear controller needs it)"
            )
        gains, _ = self.design(plant, context)
        return {
            "linear": {"gains": gains, "divide_by_g": 1.0 if self.divide_by_g else 0.0},
            "orbit": series.encode(context.orbit, plant.n),
        }

    @classmethod
    def build_tables(cls, plant, loop) -> tuple[int, Callable]:
        """The target orbit x*(t), n signals, tabulated over one period of the grid."""
        reference = series.series_function(plant.n, loop.at("orbit"))

        @ti.func
        def tabulate(t, traj, params: ti.template()):
            return reference(t, traj, params)

        return plant.n, tabulate

    @classmethod
    def build_law(cls, plant, loop) -> Callable:
        n = plant.n
        gains_at, divide_at = loop.at("linear", "gains"), loop.at("linear", "divide_by_g")
        w0_at = loop.at("orbit", "w0")
        constants, delay, _, _ = loop.readers()
        gain = plant.gain
        vector_x = ti.types.vector(n, ti.f64)
        reference = series.series_function(n, loop.at("orbit"))
        # the table of x* (build_tables) follows the history's channels (states, u, S)
        table_at = loop.n_channels

        @ti.func
        def law(t, y, traj, step, params: ti.template(), past: ti.template()):
            x = vector_x(0.0)
            for i in ti.static(range(n)):
                x[i] = y[i]
            delay_steps, period = delay(traj, params)
            target = vector_x(0.0)
            if series.repeats_every(params[traj, w0_at], period):
                # t = step dt: x*(t) is the table's entry at step mod T/dt
                for i in ti.static(range(n)):
                    target[i] = periodic_value(past, traj, table_at + i, step, delay_steps)
            else:
                target = reference(t, traj, params)
            feedback = 0.0
            for i in ti.static(range(n)):
                feedback += params[traj, gains_at + i] * (x[i] - target[i])
            u = -feedback
            if params[traj, divide_at] > 0.5:
                u = u / gain(t, x, constants(traj, params))
            return ti.Vector([u, ti.math.nan], dt=ti.f64)

        return law
