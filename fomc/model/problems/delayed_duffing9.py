"""A 9-state delayed system shaped like the paper's adaptive closed loop, for benchmarks and tests.

The adaptive loop of Theorem 1 on the Duffing plant has n + m + 1 + n = 2 + 4 + 1 + 2 = 9
fractional states and reads x(t - T). This stand-in has the same size and the same history access,
without the controller's logic (the next issue builds that):

    D^a x1 = x2
    D^a x2 = x1 - x1^3 - 0.15 x2 + 0.3 cos t - K e2,         e = x(t) - x(t - T)  (Pyragas term)
    D^a z_i = e_i                                              i = 1, 2   (I^a e, as in eq. S)
    D^a w_j = -w_j + e2 F_j(x),  F = [-x1, -x1^3, -x2, cos t]  j = 1..4  (filtered regressor)
    D^a v   = -v + |e2|

Params row: ``[K, D]``: the gain and the delay in grid steps, D = round(T / dt) with T = 2 pi
(the Duffing UPO's period); :func:`params_for` builds it. Delays enter parameter rows as step
counts because only the caller knows dt.
"""

import math

import taichi as ti

from fomc.engine.problem import FractionalProblem, past_value
from fomc.model.params import Block

_vector9 = ti.types.vector(9, ti.f64)
PERIOD = 2.0 * math.pi
#: the feedback gain K and the delay T in whole steps of dt
PARAMS = Block("delayed_duffing9", "K", "delay_steps")
_GAIN, _DELAY_STEPS = PARAMS.offset("K"), PARAMS.offset("delay_steps")


@ti.func
def delayed_duffing9_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    gain = params[traj, _GAIN]
    delay_steps = ti.i32(params[traj, _DELAY_STEPS])
    x1, x2 = y[0], y[1]
    e1 = x1 - past_value(past, traj, 0, step - delay_steps)
    e2 = x2 - past_value(past, traj, 1, step - delay_steps)
    regressor = ti.Vector([-x1, -x1 * x1 * x1, -x2, ti.cos(t)])
    out = _vector9(0.0)
    out[0] = x2
    out[1] = x1 - x1 * x1 * x1 - 0.15 * x2 + 0.3 * ti.cos(t) - gain * e2
    out[2] = e1
    out[3] = e2
    for j in ti.static(range(4)):
        out[4 + j] = -y[4 + j] + e2 * regressor[j]
    out[8] = -y[8] + ti.abs(e2)
    return out


DELAYED_DUFFING9 = FractionalProblem(
    name="delayed_duffing9",
    n_state=9,
    n_params=PARAMS.size,
    rhs=delayed_duffing9_rhs,
    state_names=("x1", "x2", "z1", "z2", "w1", "w2", "w3", "w4", "v"),
    param_names=("K", "delay_steps"),
    max_delay=PERIOD,
    description="9-state delayed stand-in for the adaptive closed loop (benchmark)",
    default_initial_state=(0.15, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
)


def params_for(dt: float, gain: float = 0.5) -> tuple[float, float]:
    """The params row (:data:`PARAMS`: K, round(T / dt)) for step ``dt``."""
    return tuple(PARAMS.encode({"K": gain, "delay_steps": float(round(PERIOD / dt))}))
