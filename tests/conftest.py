"""Shared fixtures: problems used across the engine tests."""

import numpy as np
import pytest
import taichi as ti

from fomc.engine import FractionalProblem, past_value
from fomc.engine.runtime import ensure_runtime

ensure_runtime("cpu")

_vector2 = ti.types.vector(2, ti.f64)
_vector1 = ti.types.vector(1, ti.f64)


@ti.func
def _recorded_input_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    # D^a y1 = y2, D^a y2 = -y1 - 0.2 y2 + u(t - D dt): reads the aux channel's past.
    delay = ti.i32(params[traj, 1])
    delayed_input = past_value(past, traj, 2, step - delay)
    return _vector2(y[1], -y[0] - 0.2 * y[1] + delayed_input)


@ti.func
def _recorded_input(t, y, traj, step, params: ti.template(), past: ti.template()):
    # u(t) = -K (x1(t) - x1(t - D dt)) + 0.1 cos t, recorded on the grid as channel 2
    delay = ti.i32(params[traj, 1])
    return _vector1(
        -params[traj, 0] * (y[0] - past_value(past, traj, 0, step - delay)) + 0.1 * ti.cos(t)
    )


RECORDED_INPUT = FractionalProblem(
    name="recorded_input",
    n_state=2,
    n_params=2,
    rhs=_recorded_input_rhs,
    state_names=("y1", "y2"),
    param_names=("K", "delay_steps"),
    max_delay=1.0,
    n_aux=1,
    aux=_recorded_input,
)


@ti.func
def _blow_up_rhs(t, y, traj, step, params: ti.template(), past: ti.template()):
    return _vector1(params[traj, 0] * y[0] * y[0])


#: D^a y = c y^2: finite-time blow-up for c y0 > 0, decay for c y0 < 0.
BLOW_UP = FractionalProblem(
    name="blow_up", n_state=1, n_params=1, rhs=_blow_up_rhs, state_names=("y",),
    param_names=("c",),
)  # fmt: skip


@ti.func
def _unit_ball_check(t, y, traj, params: ti.template()) -> ti.i32:
    code = 0
    if ti.abs(y[0]) >= 1.0:
        code = 16
    return code


#: D^a y = c y^2 again, but |y| >= 1 is declared a singularity of the model (status 16).
BLOW_UP_SINGULAR = FractionalProblem(
    name="blow_up_singular", n_state=1, n_params=1, rhs=_blow_up_rhs, state_names=("y",),
    param_names=("c",), state_check=_unit_ball_check,
)  # fmt: skip


@pytest.fixture(scope="session")
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session", autouse=True)
def orbit_cache(tmp_path_factory):
    """Orbit searches are cached on disk: keep the tests' cache out of the user's home."""
    import os

    os.environ["FOMC_CACHE_DIR"] = str(tmp_path_factory.mktemp("fomc-cache"))
    yield


def perturbed_duffing_loops(batch, seed, *, x0_spread, theta_spread, tone, **extra):
    """``(plant, period, delay_steps, orbit, inputs)`` for ``batch`` perturbed FO Duffing closed
    loops at dt ~ 0.01: x(0) and theta perturbed uniformly, one disturbance tone each (``tone`` =
    (amplitude, base frequency, frequency step)), the nominal UPO as target and reference;
    ``inputs`` are run_loop's keyword arguments (``extra`` added)."""
    from fomc.model.controllers.base import Context
    from fomc.model.disturbance import Disturbance
    from fomc.model.loop import adjusted_step
    from fomc.model.plants import get_plant
    from fomc.orbits import find_orbits

    plant = get_plant("duffing")
    period = plant.forcing_period()
    dt, delay_steps = adjusted_step(period, 0.01)
    orbit = find_orbits(
        plant, alpha=plant.alpha, period=period, theta=plant.theta, constants=plant.constants,
        harmonics=16, rule="shadowed", dt=0.01,
    ).target  # fmt: skip
    context = Context(
        orbit=orbit, alpha=plant.alpha, nominal_theta=plant.theta, constants=plant.constants
    )
    rng = np.random.default_rng(seed)
    amplitude, frequency, step = tone
    inputs = dict(
        initial_states=plant.initial_state + rng.uniform(-x0_spread, x0_spread, (batch, plant.n)),
        theta=plant.theta * (1 + rng.uniform(-theta_spread, theta_spread, (batch, plant.m))),
        disturbances=[Disturbance(tones=((amplitude, frequency + step * b, 0.3 * b),))
                      for b in range(batch)],
        alpha=plant.alpha, dt=dt, period=period, context=context, **extra,
    )  # fmt: skip
    return plant, period, delay_steps, orbit, inputs


def same_bits(a, b) -> bool:
    """Whether two float arrays are bitwise identical: same shape and the same 64-bit pattern in
    every entry (so NaN equals NaN, and 0.0 differs from -0.0, unlike ``np.array_equal``)."""
    a, b = np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))
