"""The fractional-order Duffing oscillator of the paper (Section "FO Duffing System", duffing_2).

    D^a x1 = x2
    D^a x2 = F(t, x)^T theta + d(t) + g(t, x) u,   F = [-x1, -x1^3, -x2, cos(w t)],   f = 0,
    g = 1 + x1^2,   theta = [-1, 1, 0.15, 0.3],   w = 1,   T = 2 pi.

The paper states chaos at a = 0.96 and controls at a = 0.98 (NOTES.md); the default is 0.98, the
order of every controlled run in the paper. This module is the worked example of adding a plant.
"""

import math

import taichi as ti

from fomc.engine import trig
from fomc.model.disturbance import Disturbance
from fomc.model.plants.base import Plant, PlantDefaults, Scenario


@ti.func
def known(t, x, c):
    return 0.0


@ti.func
def regressor(t, x, c):
    x1, x2 = x[0], x[1]
    return ti.Vector([-x1, -x1 * x1 * x1, -x2, trig.cos(c[0] * t)], dt=ti.f64)


@ti.func
def gain(t, x, c):
    return 1.0 + x[0] * x[0]


DUFFING = Plant(
    name="duffing",
    n=2,
    theta_names=("theta1", "theta2", "theta3", "theta4"),
    theta=(-1.0, 1.0, 0.15, 0.3),
    constant_names=("w",),
    constants=(1.0,),
    known=known,
    regressor=regressor,
    gain=gain,
    period=2.0 * math.pi,
    alpha=0.98,
    initial_state=(0.15, 0.1),
    forcing_constant="w",
    defaults=PlantDefaults(
        theta_hat0=(-1.5, 1.5, 0.2, 0.5),
        k_hat0=0.1,
        gamma=(5.0, 5.0, 5.0, 5.0),
        gamma_k=1.0,
        # d(t) = 0.2 cos 2t = 0.2 sin(2t + pi/2), k = 0.2
        disturbance=Disturbance(bias=0.0, tones=((0.2, 2.0, math.pi / 2),)),
        dt=0.005,
        t_on_periods=4,
    ),
    scenarios={
        "paper": Scenario(
            "paper", 0.98, 2.0 * math.pi, (1.0,), "the controlled equations, a = 0.98"
        ),
        "chaos-statement": Scenario(
            "chaos-statement", 0.96, 2.0 * math.pi, (1.0,), "the order of the chaos claim, a = 0.96"
        ),
    },
    description="FO Duffing oscillator x2' = x1 - x1^3 - 0.15 x2 + 0.3 cos t (+ d + g u)",
)
