"""The harmonic-balance UPO: residual on an independent grid, instability, the delayed-feedback
cross-check, and Pyragas on the exact model converging to it with u -> 0. Also the Gyro regressor
identity behind the singularity-free form."""

import math

import numpy as np
import pytest
from conftest import same_bits

from fomc.model.controllers.pyragas import Pyragas
from fomc.model.loop import run_loop
from fomc.model.plants import drift, evaluate_plant, get_plant
from fomc.orbits import find_orbits
from fomc.orbits.harmonic_balance import basis


@pytest.fixture(scope="module")
def duffing_search():
    return find_orbits(get_plant("duffing"))


def test_orbits_found_and_target_unstable(duffing_search):
    search = duffing_search
    assert len(search.orbits) >= 2
    assert search.target_index is not None
    target = search.orbits[search.target_index]
    assert target.unstable and target.last_period_distance > 10 * target.first_period_distance
    assert all(found.orbit.residual < 1e-10 for found in search.orbits)


def test_residual_on_an_independent_grid(duffing_search):
    # D^{2a} x1 - (F^T theta) on 1000 points that are not the collocation grid, from the series
    plant = get_plant("duffing")
    orbit = duffing_search.target
    t = np.sort(np.random.default_rng(5).uniform(0, orbit.period, 1000))
    h = orbit.harmonics
    x1 = basis(t, orbit.period, h) @ orbit.coefficients[0]
    x2 = basis(t, orbit.period, h, orbit.alpha) @ orbit.coefficients[0]
    np.testing.assert_allclose(x2, orbit(t)[:, 1], atol=1e-12)
    d2 = basis(t, orbit.period, h, 2 * orbit.alpha) @ orbit.coefficients[0]
    residual = d2 - drift(plant, t, np.column_stack([x1, x2]))
    assert np.max(np.abs(residual)) < 1e-8
    # and the series has converged: the top harmonics are negligible
    top = np.abs(orbit.coefficients[:, h - 2 : h + 1]).max()
    assert top < 1e-10


def test_cross_check_against_delayed_feedback(duffing_search):
    target = duffing_search.orbits[duffing_search.target_index]
    assert target.confirmed and target.cross_check_distance < 0.05


def test_pyragas_on_the_exact_model_converges_to_the_upo(duffing_search):
    plant = get_plant("duffing")
    orbit = duffing_search.target
    gains = duffing_search.orbits[duffing_search.target_index].cross_check_gains
    dt = duffing_search.dt
    delay = round(orbit.period / dt)
    solution = run_loop(
        plant,
        Pyragas(t_on=0.0, gains=gains),
        initial_states=orbit(np.array(0.0))[None],
        alpha=orbit.alpha,
        dt=dt,
        t_end=30 * orbit.period,
    )
    distance = np.linalg.norm(solution.y[0, :, :2] - orbit(solution.t), axis=1)
    per_period = distance[: 30 * delay].reshape(30, delay).max(axis=1)
    u_per_period = np.abs(solution.aux[0, : 30 * delay, 0]).reshape(30, delay).max(axis=1)
    assert per_period[-1] < 0.03 and u_per_period[-1] < 0.03
    # converging: the distance and |u| keep shrinking (the Caputo memory of the start fades)
    assert per_period[-1] < 0.7 * per_period[10] and u_per_period[-1] < 0.7 * u_per_period[10]


def test_gyro_regressor_identity():
    plant = get_plant("gyro")
    x1 = np.concatenate([np.linspace(-3.1, -0.01, 200), np.linspace(0.01, 3.1, 200)])
    states = np.column_stack([x1, np.zeros_like(x1)])
    _, big_f, _ = evaluate_plant(plant, np.zeros_like(x1), states)
    textbook = -((1 - np.cos(x1)) ** 2) / np.sin(x1) ** 3
    np.testing.assert_allclose(big_f[:, 0], textbook, rtol=1e-9)
    _, at_zero, _ = evaluate_plant(plant, np.zeros(1), np.zeros((1, 2)))
    assert at_zero[0, 0] == 0.0  # no 0/0 at the origin


def test_gyro_singularity_has_its_own_status():
    from fomc.engine.status import Status
    from fomc.model.controllers.none import OpenLoop

    plant = get_plant("gyro")
    # a push towards x1 = pi: the regressor term -psi1^2 tan(x1/2)... repels from 0 only weakly
    solution = run_loop(
        plant,
        OpenLoop(),
        initial_states=np.array([[3.0, 5.0], [0.15, 0.1]]),
        alpha=0.97,
        dt=0.001,
        t_end=2.0,
        period=1.0,
    )
    assert solution.status[0] == Status.SINGULAR
    assert np.abs(solution.final_state[0, 0]) < math.pi


def test_cache_roundtrip(duffing_search):
    again = find_orbits(get_plant("duffing"))
    assert again.from_cache
    assert again.target_index == duffing_search.target_index
    assert same_bits(again.target.coefficients, duffing_search.target.coefficients)


def test_batched_harmonic_balance_equals_one_at_a_time():
    """solve_harmonic_balance_batch gives each scenario what solve_harmonic_balance gives it."""
    from fomc.orbits.harmonic_balance import solve_harmonic_balance, solve_harmonic_balance_batch

    plant = get_plant("duffing")
    period = plant.forcing_period()
    search = find_orbits(
        plant, alpha=0.98, period=period, theta=plant.theta, constants=plant.constants,
        harmonics=16, dt=0.01,
    )  # fmt: skip
    start = search.target.coefficients[0]
    rng = np.random.default_rng(3)
    thetas = plant.theta * (1 + rng.uniform(-0.3, 0.3, (12, plant.m)))
    batch = solve_harmonic_balance_batch(
        plant, start, period=period, alpha=0.98, thetas=thetas, constants=plant.constants
    )
    found = 0
    for theta, orbit in zip(thetas, batch, strict=True):
        alone = solve_harmonic_balance(
            plant, start, period=period, alpha=0.98, theta=theta, constants=plant.constants
        )
        assert (alone is None) == (orbit is None)
        if orbit is not None:
            found += 1
            np.testing.assert_allclose(orbit.coefficients, alone.coefficients, atol=1e-12)
            assert orbit.residual <= 1e-11 * max(1.0, orbit.amplitude())
    assert found >= 8


def test_batched_harmonic_balance_does_not_depend_on_the_batch():
    """A scenario's orbit is bitwise the same in batches of 1, 3, 7 or all 24 (a study's table
    must not depend on its chunk size); +-30 % perturbations make some rows fail, which changes
    which rows are still iterating together."""
    from fomc.orbits.harmonic_balance import solve_harmonic_balance_batch

    plant = get_plant("duffing")
    period = plant.forcing_period()
    search = find_orbits(
        plant, alpha=0.98, period=period, theta=plant.theta, constants=plant.constants,
        harmonics=16, dt=0.01,
    )  # fmt: skip
    rng = np.random.default_rng(5)
    thetas = plant.theta * (1 + rng.uniform(-0.3, 0.3, (24, plant.m)))

    def solve(rows):
        return solve_harmonic_balance_batch(
            plant, search.target.coefficients[0], period=period, alpha=0.98, thetas=rows,
            constants=plant.constants,
        )  # fmt: skip

    whole = solve(thetas)
    assert 0 < sum(orbit is None for orbit in whole) < len(whole) // 2
    for size in (1, 3, 7):
        chunks = [thetas[start : start + size] for start in range(0, 24, size)]
        parts = [orbit for chunk in chunks for orbit in solve(chunk)]
        for b, (together, alone) in enumerate(zip(whole, parts, strict=True)):
            assert (together is None) == (alone is None), (size, b)
            if together is not None:
                assert same_bits(together.coefficients, alone.coefficients), (size, b)
                assert together.iterations == alone.iterations


_ORBITS_UNDER_THREADS = """
import sys
import numpy as np
from fomc.orbits.harmonic_balance import solve_harmonic_balance_batch
from fomc.model.plants import get_plant
plant = get_plant("duffing")
start, thetas = np.load(sys.argv[1]), np.load(sys.argv[2])
orbits = solve_harmonic_balance_batch(
    plant, start, period=plant.forcing_period(), alpha=0.98, thetas=thetas,
    constants=plant.constants,
)
np.save(sys.argv[3], np.stack([orbit.coefficients for orbit in orbits]))
"""


def test_batched_harmonic_balance_does_not_depend_on_blas_threads(tmp_path):
    """32 harmonics (a 65 x 256 x 65 Jacobian product, large enough for OpenBLAS to thread):
    the same bits with 1 BLAS thread (what a Dask worker gets) as with 2 and 4."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    plant = get_plant("duffing")
    search = find_orbits(
        plant, alpha=0.98, period=plant.forcing_period(), theta=plant.theta,
        constants=plant.constants, harmonics=32, dt=0.01,
    )  # fmt: skip
    np.save(tmp_path / "start.npy", search.target.coefficients[0])
    thetas = plant.theta * (1 + np.random.default_rng(8).uniform(-0.1, 0.1, (6, plant.m)))
    np.save(tmp_path / "thetas.npy", thetas)
    (tmp_path / "orbits.py").write_text(_ORBITS_UNDER_THREADS)
    root = str(Path(__file__).resolve().parents[1])
    results = {}
    for threads in (1, 2, 4):
        env = {**os.environ, "PYTHONPATH": root, "OPENBLAS_NUM_THREADS": str(threads),
               "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}  # fmt: skip
        out = tmp_path / f"threads{threads}.npy"
        subprocess.run(
            [sys.executable, str(tmp_path / "orbits.py"), str(tmp_path / "start.npy"),
             str(tmp_path / "thetas.npy"), str(out)],
            env=env, check=True, capture_output=True, timeout=300,
        )  # fmt: skip
        results[threads] = np.load(out)
    assert results[1].shape == (6, plant.n, 65)
    for threads in (2, 4):
        assert same_bits(results[threads], results[1]), threads
