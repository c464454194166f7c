"""The adaptive delayed feedback sliding-mode controller (ADFC) of Theorem 1.

    e = x(t) - x(t - T),   S = e_n + sum_i eta_i I^a e_i                       (eq. sliding_surface)
    u = u_eq + u_ad + u_s                                                 (eq. control_input_0)
    u_eq = -( sum_i eta_i e_i + f(t,x) - f(t-T,x~) - lambda g(t-T,x~) u(t-T) ) / g(t,x)      (_1)
    u_ad = -( F(t,x)^T theta_hat(t) - F(t-T,x~)^T theta_hat(t-T) + 2 k_hat sw(S) ) / g(t,x)  (_2)
    u_s  = -( (M + mu) sw(S) ) / g(t,x),   or Remark 3: -mu sw(S) / g(t,x)                  (_3)
    D^a theta_hat_i = gamma_i S (F_i(t,x) - F_i(t-T,x~)),   D^a k_hat = 2 gamma_k |S|   (adaptation)

with sw = sgn, sat(S/delta) or tanh(S/delta) (Remark 4). The memory factor lambda (1 in the paper)
scales the delayed-control term; I^a e_i is the fractional state z_i with D^a z_i = e_i, z_i(0) = 0.
Controller states: theta_hat (m), k_hat, z (n).

Default eta = [4, 4]: s^(2a) + 4 s^a + 4 = (s^a + 2)^2, a double root s^a = -2 at arg pi, inside
Matignon's region |arg| > a pi/2 for every a < 2; M = 0.5, mu = 0.5: "M sufficiently large" has no
value in the paper; sat with delta = 0.05: the boundary layer satisfies the chatter rule of thumb
(2 k_hat + M + mu) h^a / delta <= 1 for k_hat up to ~2 at h ~ 0.005 (NOTES.md).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import taichi as ti

from fomc.errors import FomcInputError
from fomc.model.controllers.base import Controller, setting
from fomc.model.params import Block
from fomc.validate import MAX_SETTING, check_flag, check_vector

SWITCHING = {"sgn": 0, "sat": 1, "tanh": 2}


def matignon_roots(eta, alpha: float) -> tuple[np.ndarray, float]:
    """Roots lambda = s^a of lambda^n + eta_n lambda^(n-1) + ... + eta_1 and the margin
    min |arg lambda| - a pi / 2 (> 0: the sliding dynamics D^a e_n = -sum eta_i e_i are stable)."""
    coefficients = [1.0, *reversed([float(v) for v in eta])]
    roots = np.roots(coefficients)
    margin = float(np.min(np.abs(np.angle(roots)))) - alpha * math.pi / 2
    return roots, margin


@ti.func
def switch(s, kind, delta):
    value = 0.0
    if kind == 0:
        value = ti.math.sign(s)
    elif kind == 1:
        value = ti.min(ti.max(s / delta, -1.0), 1.0)
    else:
        value = ti.tanh(s / delta)
    return value


@dataclass(frozen=True)
class Adaptive(Controller):
    """Settings of the ADFC. ``gamma``, ``theta_hat0``, ``k_hat0``, ``gamma_k`` default to the
    paper's values for the plant (``plant.defaults``)."""

    name: ClassVar[str] = "adaptive"

    eta: tuple[float, ...] | None = setting(
        None, doc="sliding-surface gains eta_1 .. eta_n (eq. sliding_surface); none: 4 each",
        allowed="n numbers > 0 whose sliding dynamics are stable (Matignon: the roots of "
        "lambda^n + eta_n lambda^(n-1) + ... + eta_1 have |arg| > alpha pi / 2)",
    )  # fmt: skip
    mu: float = setting(0.5, low=0.0, low_open=True, high=MAX_SETTING,
                        doc="reaching gain mu of u_s (eq. control_input_3)")  # fmt: skip
    M: float = setting(0.5, low=0.0, high=MAX_SETTING,
                       doc="disturbance bound M of u_s (eq. control_input_3)")  # fmt: skip
    gamma: tuple[float, ...] | None = setting(
        None, allowed="m numbers >= 0",
        doc="adaptation rates gamma_1 .. gamma_m of theta_hat; none: the plant's paper values",
    )  # fmt: skip
    gamma_k: float | None = setting(
        None, low=0.0, high=MAX_SETTING,
        doc="adaptation rate of k_hat; none: the plant's paper value",
    )  # fmt: skip
    theta_hat0: tuple[float, ...] | None = setting(
        None, allowed="m finite numbers", doc="theta_hat(0); none: the plant's paper values",
    )  # fmt: skip
    k_hat0: float | None = setting(None, low=0.0, high=MAX_SETTING,
                                   doc="k_hat(0); none: the plant's paper value")  # fmt: skip
    switching: str = setting(
        "sat", allowed=" or ".join(repr(k) for k in SWITCHING),
        doc="sw(S): sgn, sat(S / delta) or tanh(S / delta) (Remark 4); in a study also "
        "switching = { kind, delta }",
    )  # fmt: skip
    delta: float = setting(0.05, low=0.0, low_open=True, high=MAX_SETTING,
                           doc="boundary-layer width of sat / tanh", unit="of S")  # fmt: skip
    remark3: bool = setting(False, allowed="true or false",
                            doc="u_s = -mu sw(S) / g (Remark 3) instead of -(M + mu) sw(S) / g")
    memory_factor: float = setting(
        1.0, low=0.0, high=1.0,
        doc="lambda, the weight of the delayed control u(t - T) in u_eq (1 in the paper)",
    )  # fmt: skip

    @classmethod
    def state_names(cls, plant) -> tuple[str, ...]:
        return (
            *(f"theta_hat{j + 1}" for j in range(plant.m)),
            "k_hat",
            *(f"z{i + 1}" for i in range(plant.n)),
        )

    @classmethod
    def blocks(cls, plant) -> list[Block]:
        """One block ``adaptive``: eta (n), gamma (m), mu, M, switching (the code of
        :data:`SWITCHING`), delta, remark3 (0/1), memory_factor, gamma_k."""
        return [
            Block(
                "adaptive", ("eta", plant.n), ("gamma", plant.m), "mu", "M", "switching", "delta",
                "remark3", "memory_factor", "gamma_k",
            )
        ]  # fmt: skip

    def resolved(self, plant) -> "Adaptive":
        """These settings with the plant's paper defaults (``plant.defaults``, a
        :class:`~fomc.model.plants.base.PlantDefaults`) filled in; a plant without a paper value
        leaves the setting None, which :meth:`check` refuses."""
        from dataclasses import replace

        paper = plant.defaults
        return replace(
            self,
            eta=self.eta if self.eta is not None else (4.0,) * plant.n,
            gamma=self.gamma if self.gamma is not None else paper.gamma,
            gamma_k=self.gamma_k if self.gamma_k is not None else paper.gamma_k,
            theta_hat0=self.theta_hat0 if self.theta_hat0 is not None else paper.theta_hat0,
            k_hat0=self.k_hat0 if self.k_hat0 is not None else paper.k_hat0,
        )

    def check(self, plant, alpha: float | None = None) -> None:
        super().check(plant, alpha)
        s = self.resolved(plant)
        eta = check_vector("adaptive.eta", s.eta, plant.n)
        check_vector("adaptive.gamma", s.gamma, plant.m, nonnegative=True)
        check_vector("adaptive.theta_hat0", s.theta_hat0, plant.m)
        # gamma_k, k_hat0 (filled in), mu, M, delta, memory_factor: their declared ranges (delta:
        # a boundary layer wider than the largest state the engine keeps means sw = S / delta)
        self.check_declared(s)
        check_flag("adaptive.remark3", s.remark3)
        if not isinstance(s.switching, str) or s.switching not in SWITCHING:
            raise FomcInputError("adaptive.switching", s.switching, ", ".join(SWITCHING))
        alpha = plant.alpha if alpha is None else alpha
        roots, margin = matignon_roots(eta, alpha)
        if margin <= 0:
            raise FomcInputError(
                "adaptive.eta",
                eta,
                f"positive gains whose roots of lambda^n + eta_n lambda^(n-1) + ... + eta_1 have "
                f"|arg| > alpha pi/2 = {alpha * math.pi / 2:.4g} (Matignon); these have "
                f"min |arg| = {margin + alpha * math.pi / 2:.4g}",
            )
        check_vector("adaptive.eta", eta, plant.n, positive=True)  # the paper's eta_i > 0

    def resolved_settings(self, plant) -> dict:
        """Every setting with the plant's paper defaults filled in (eta, gamma, gamma_k,
        theta_hat0, k_hat0), as JSON-able data."""
        return super(Adaptive, self.resolved(plant)).resolved_settings(plant)

    def encode(self, plant, context) -> dict:
        s = self.resolved(plant)
        return {
            "adaptive": {
                "eta": s.eta,
                "gamma": s.gamma,
                "mu": s.mu,
                "M": s.M,
                "switching": float(SWITCHING[s.switching]),
                "delta": s.delta,
                "remark3": 1.0 if s.remark3 else 0.0,
                "memory_factor": s.memory_factor,
                "gamma_k": s.gamma_k,
            }
        }

    def initial_extra(self, plant) -> tuple[float, ...]:
        s = self.resolved(plant)
        return (*s.theta_hat0, s.k_hat0, *(0.0,) * plant.n)

    @classmethod
    def build_law(cls, plant, loop) -> Callable:
        n, m = plant.n, plant.m
        at = {name: loop.at("adaptive", name) for name in cls.blocks(plant)[0].field_names}
        eta_at, gamma_at, mu_at, big_m_at = at["eta"], at["gamma"], at["mu"], at["M"]
        switching_at, delta_at, remark3_at = at["switching"], at["delta"], at["remark3"]
        memory_factor_at, gamma_k_at = at["memory_factor"], at["gamma_k"]
        theta_hat_channel, k_hat_channel, z_channel = n, n + m, n + m + 1
        constants, delay, delayed, delayed_input = loop.readers()
        known, regressor, gain = plant.known, plant.regressor, plant.gain
        vector_x = ti.types.vector(n, ti.f64)
        vector_theta = ti.types.vector(m, ti.f64)
        vector_out = ti.types.vector(2 + m + 1 + n, ti.f64)

        @ti.func
        def law(t, y, traj, step, params: ti.template(), past: ti.template()):
            c = constants(traj, params)
            delay_steps, period = delay(traj, params)
            x = vector_x(0.0)
            x_delayed = vector_x(0.0)
            z_sum = 0.0
            eta_e = 0.0
            for i in ti.static(range(n)):
                x[i] = y[i]
                x_delayed[i] = delayed(past, traj, step, delay_steps, i)
                z_sum += params[traj, eta_at + i] * y[z_channel + i]
                eta_e += params[traj, eta_at + i] * (x[i] - x_delayed[i])
            theta_hat = vector_theta(0.0)
            theta_hat_delayed = vector_theta(0.0)
            for j in ti.static(range(m)):
                theta_hat[j] = y[theta_hat_channel + j]
                theta_hat_delayed[j] = delayed(past, traj, step, delay_steps, theta_hat_channel + j)
            k_hat = y[k_hat_channel]
            error = x - x_delayed
            surface = error[n - 1] + z_sum

            mu, big_m = params[traj, mu_at], params[traj, big_m_at]
            kind, delta = ti.i32(params[traj, switching_at]), params[traj, delta_at]
            remark3, memory_factor = params[traj, remark3_at], params[traj, memory_factor_at]
            sw = switch(surface, kind, delta)

            t_delayed = t - period
            g_now = gain(t, x, c)
            g_delayed = gain(t_delayed, x_delayed, c)
            regressor_now = regressor(t, x, c)
            regressor_delayed = regressor(t_delayed, x_delayed, c)
            u_delayed = delayed_input(past, traj, step, delay_steps)
            u_eq = (
                -(
                    eta_e
                    + known(t, x, c)
                    - known(t_delayed, x_delayed, c)
                    - memory_factor * g_delayed * u_delayed
                )
                / g_now
            )
            u_ad = (
                -(
                    regressor_now.dot(theta_hat)
                    - regressor_delayed.dot(theta_hat_delayed)
                    + 2.0 * k_hat * sw
                )
                / g_now
            )
            switching_gain = mu + big_m
            if remark3 > 0.5:
                switching_gain = mu
            u_s = -switching_gain * sw / g_now

            out = vector_out(0.0)
            out[0] = u_eq + u_ad + u_s
            out[1] = surface
            for j in ti.static(range(m)):
                out[2 + j] = (
                    params[traj, gamma_at + j] * surface * (regressor_now[j] - regressor_delayed[j])
                )
            out[2 + m] = 2.0 * params[traj, gamma_k_at] * ti.abs(surface)
            for i in ti.static(range(n)):
                out[3 + m + i] = error[i]
            return out

        return law
