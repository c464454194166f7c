"""A forced fractional-order van der Pol oscillator, a fomc plant from a package of its own:

    D^a x1 = x2
    D^a x2 = theta1 (1 - x1^2) x2 - theta2 x1 + A cos(w t) + d(t) + g u,   g = 1,
    theta = (mu, k) = (1, 1),   A = 1.2,   w = 0.9,   T = 2 pi / w.

The contract is the one of fomc's own plants (``fomc/model/plants/base.py``); the package's
``pyproject.toml`` declares ``VAN_DER_POL`` under the entry-point group ``fomc.plants``.
"""

import math

import taichi as ti

from fomc.engine import trig
from fomc.model.disturbance import Disturbance
from fomc.model.plants.base import Plant, PlantDefaults, Scenario


@ti.func
def known(t, x, c):
    return c[0] * trig.cos(c[1] * t)  # A cos(w t): the known forcing (trig: base.py, 2.)


@ti.func
def regressor(t, x, c):
    return ti.Vector([(1.0 - x[0] * x[0]) * x[1], -x[0]], dt=ti.f64)


@ti.func
def gain(t, x, c):
    return 1.0


VAN_DER_POL = Plant(
    name="van_der_pol",
    n=2,
    theta_names=("mu", "k"),
    theta=(1.0, 1.0),
    constant_names=("A", "w"),
    constants=(1.2, 0.9),
    known=known,
    regressor=regressor,
    gain=gain,
    period=2 * math.pi / 0.9,
    alpha=0.98,
    initial_state=(0.5, 0.0),
    forcing_constant="w",
    defaults=PlantDefaults(
        theta_hat0=(0.5, 0.5),
        k_hat0=0.1,
        gamma=(1.0, 1.0),
        gamma_k=1.0,
        disturbance=Disturbance(0.0, ((0.1, 2.0, 0.0),)),
        dt=0.005,
        t_on_periods=4,
    ),
    scenarios={"paper": Scenario("paper", 0.98, 2 * math.pi / 0.9, (1.2, 0.9))},
    description="forced FO van der Pol oscillator x2' = mu (1 - x1^2) x2 - k x1 + A cos(w t)",
)
