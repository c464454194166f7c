"""The fractional-order symmetric gyro of the paper (Section "FO Gyro System", eq. gyro_2).

    D^a x1 = x2
    D^a x2 = -psi1^2 (1 - cos x1)^2 / sin^3 x1 - psi2 x2 - psi3 x2^3 + beta sin x1
             + f_amp sin(omega t) sin x1 + d(t) + g(t, x) u

with theta = [psi1^2, psi2, psi3, beta] = [100, 0.5, 0.05, 1], the known part
f(t, x) = f_amp sin(omega t) sin x1 (f_amp = 35.5), g = 1 + x1^2. The regressor's first entry is
written as (1 - cos x)^2 / sin^3 x = tan(x/2) sec^2(x/2) / 2 (exact; no 0/0 at x = 0); it is
singular at |x1| = pi, where a trajectory stops with status SINGULAR.

The paper prints omega = 25 and T = 4 pi (text) or 2 pi (caption), and orders 0.98 (chaos) and
0.97 (controlled). See ``scenarios`` and reports/paper/README.md for which of these is chaotic.
"""

import math

import taichi as ti

from fomc.engine import trig
from fomc.engine.status import Status
from fomc.model.disturbance import Disturbance
from fomc.model.plants.base import Plant, PlantDefaults, Scenario

_SINGULAR = int(Status.SINGULAR)


@ti.func
def known(t, x, c):
    return c[0] * trig.sin(c[1] * t) * ti.sin(x[0])


@ti.func
def regressor(t, x, c):
    x1, x2 = x[0], x[1]
    half_cos = ti.cos(0.5 * x1)
    singular_term = 0.5 * ti.tan(0.5 * x1) / (half_cos * half_cos)
    return ti.Vector([-singular_term, -x2, -x2 * x2 * x2, ti.sin(x1)], dt=ti.f64)


@ti.func
def gain(t, x, c):
    return 1.0 + x[0] * x[0]


@ti.func
def admissible(x) -> ti.i32:
    code = 0
    if ti.abs(x[0]) >= math.pi:
        code = _SINGULAR
    return code


GYRO = Plant(
    name="gyro",
    n=2,
    theta_names=("psi1_sq", "psi2", "psi3", "beta"),
    theta=(100.0, 0.5, 0.05, 1.0),
    constant_names=("f_amp", "omega"),
    constants=(35.5, 25.0),
    known=known,
    regressor=regressor,
    gain=gain,
    period=4.0 * math.pi,
    alpha=0.97,
    initial_state=(0.15, 0.1),
    forcing_constant="omega",
    admissible=admissible,
    defaults=PlantDefaults(
        # copied verbatim from the Duffing example by the paper (NOTES.md)
        theta_hat0=(-1.5, 1.5, 0.2, 0.5),
        k_hat0=0.1,
        gamma=(2.0, 2.0, 2.0, 2.0),
        gamma_k=2.0,
        disturbance=Disturbance(bias=0.0, tones=((0.1, 1.0, 0.0),)),  # d = 0.1 sin t, k = 0.1
        dt=0.005,
        t_on_periods=4,
    ),
    scenarios={
        "paper": Scenario(
            "paper",
            0.97,
            4.0 * math.pi,
            (35.5, 25.0),
            "as printed: omega = 25, T = 4 pi (text), a = 0.97 (controlled equations); "
            "not chaotic: decays to x = 0",
        ),
        "chaotic": Scenario(
            "chaotic",
            0.97,
            2.0 * math.pi,
            (42.0, 2.0),
            "omega = 2 (Chen 2002), f_amp = 42: chaotic at a = 0.97 from x(0) = [0.15, 0.1] "
            "(fomc chaos: lambda = 0.23 1/s, K = 0.99); T = 2 pi = 2 forcing periods",
        ),
    },
    description="FO symmetric gyro with the paper's printed parameters",
)
