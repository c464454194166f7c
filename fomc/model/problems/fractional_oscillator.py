"""The linear fractional oscillator, forced: an exact frequency response to check searches against.

    D^a x1 = x2
    D^a x2 = -k x1 - c x2 + A sin(w t),     x(0) = 0

Its steady state (the response once the transient has died out) is x1(t) = X sin(w t + phi) with
the fractional frequency response (the Weyl derivative of a sinusoid: D^a e^(i w t) =
(i w)^a e^(i w t))

    X = A / |(i w)^(2a) + c (i w)^a + k|            (:func:`steady_amplitude`).

The transient decays two ways: the modes of the poles s^a = z, z^2 + c z + k = 0, as
exp(Re(z^(1/a)) t) (for a = 0.9, k = 1, c = 0.2: Re = -0.28 1/s), and a branch-point tail that
decays only algebraically, as t^(-1-a) (the Laplace transform of a Caputo system is not rational
in s). A search over a finite horizon measures the amplitude over its last forcing period; the
horizon has to let both die out at the smallest damping searched (``tests/test_falsify.py`` says
which horizon and why it suffices).

Params row: ``[k, c, A, w]`` (stiffness, damping, forcing amplitude, forcing frequency [rad/s]).
"""

import taichi as ti

from fomc.engine.problem import FractionalProblem
from fomc.model.params import Block

_vector2 = ti.types.vector(2, ti.f64)
#: stiffness k, damping c, forcing amplitude A and angular frequency w [rad/s]
PARAMS = Block("fractional_oscillator", "k", "c", "A", "w")
_K, _C, _A, _W = (PARAMS.offset(name) for name in ("k", "c", "A", "w"))


@ti.func
def oscillator_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    forcing = params[traj, _A] * ti.sin(params[traj, _W] * t)
    return _vector2(y[1], -params[traj, _K] * y[0] - params[traj, _C] * y[1] + forcing)


def steady_amplitude(alpha: float, k: float, c: float, amplitude: float, w: float) -> float:
    """X = A / |(i w)^(2 alpha) + c (i w)^alpha + k|: the steady amplitude of x1."""
    s_a = (1j * w) ** alpha
    return amplitude / abs(s_a * s_a + c * s_a + k)


FRACTIONAL_OSCILLATOR = FractionalProblem(
    name="fractional_oscillator",
    n_state=2,
    n_params=PARAMS.size,
    rhs=oscillator_rhs,
    state_names=("x1", "x2"),
    param_names=("k", "c", "A", "w"),
    description="linear fractional oscillator D^a x1 = x2, D^a x2 = -k x1 - c x2 + A sin(w t)",
    default_params=tuple(PARAMS.encode({"k": 1.0, "c": 0.2, "A": 0.1, "w": 1.0})),
    default_initial_state=(0.0, 0.0),
)
