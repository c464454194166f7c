"""Fractional relaxation D^a y = -lambda y, y(0) = y0: exact solution y0 E_a(-lambda t^a).

Params row: ``[lambda]`` (1/s^a). One state. Every component of a vector state relaxes alike, so
the same problem with several states is available through :func:`relaxation_problem`.
"""

from functools import cache

import taichi as ti

from fomc.engine.problem import FractionalProblem


@cache
def relaxation_problem(n_state: int = 1) -> FractionalProblem:
    vector = ti.types.vector(n_state, ti.f64)

    @ti.func
    def rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
        rate = params[traj, 0]
        out = vector(0.0)
        for i in ti.static(range(n_state)):
            out[i] = -rate * y[i]
        return out

    return FractionalProblem(
        name="relaxation" if n_state == 1 else f"relaxation{n_state}",
        n_state=n_state,
        n_params=1,
        rhs=rhs,
        state_names=tuple(f"y{i + 1}" for i in range(n_state)),
        param_names=("lambda",),
        description="D^a y = -lambda y (exact: Mittag-Leffler)",
        default_params=(1.0,),
        default_initial_state=(1.0,) * n_state,
    )


RELAXATION = relaxation_problem(1)
