"""The fractional-order Duffing oscillator of the paper without control (Section 4, example 1).

    D^a x1 = x2
    D^a x2 = F(t, x)^T theta + d(t),   F = [-x1, -x1^3, -x2, cos(w t)],   d(t) = k cos(w_d t)

The right side is the plant's own (``fomc.model.plants.duffing``) with u = 0 and a one-tone
disturbance.
Params row: :data:`PARAMS`, ``[theta1, theta2, theta3, theta4, w, k, w_d]``; the paper's values are
theta = [-1, 1, 0.15, 0.3], w = 1 and d = 0.2 cos 2t, i.e. x2' = x1 - x1^3 - 0.15 x2 + 0.3 cos t
+ 0.2 cos 2t (NOTES.md, "The examples"). Initial state x(0) = [0.15, 0.1].
"""

import taichi as ti

from fomc.engine.problem import FractionalProblem
from fomc.model.params import Block
from fomc.model.plants.duffing import known, regressor

_vector2 = ti.types.vector(2, ti.f64)
#: theta (4), the forcing frequency w [rad/s], the disturbance amplitude k and frequency w_d
PARAMS = Block("duffing_open_loop", ("theta", 4), "w", "k", "w_d")
_THETA, _W = PARAMS.offset("theta"), PARAMS.offset("w")
_K, _W_D = PARAMS.offset("k"), PARAMS.offset("w_d")


@ti.func
def duffing_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    # the dynamics are the plant's (fomc/model/plants/duffing.py); only the parameter row differs
    x = _vector2(y[0], y[1])
    theta = ti.Vector([params[traj, _THETA + j] for j in ti.static(range(4))], dt=ti.f64)
    constants = ti.Vector([params[traj, _W]], dt=ti.f64)
    disturbance = params[traj, _K] * ti.cos(params[traj, _W_D] * t)
    drift = known(t, x, constants) + regressor(t, x, constants).dot(theta)
    return _vector2(y[1], drift + disturbance)


DUFFING_OPEN_LOOP = FractionalProblem(
    name="duffing_open_loop",
    n_state=2,
    n_params=PARAMS.size,
    rhs=duffing_rhs,
    state_names=("x1", "x2"),
    param_names=("theta1", "theta2", "theta3", "theta4", "w", "k", "w_d"),
    description="FO Duffing oscillator, open loop (paper, example 1)",
    default_params=tuple(
        PARAMS.encode({"theta": (-1.0, 1.0, 0.15, 0.3), "w": 1.0, "k": 0.2, "w_d": 2.0})
    ),
    default_initial_state=(0.15, 0.1),
)
