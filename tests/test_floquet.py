"""Orbit stability by the growth of perturbations per period (fomc.analysis.floquet): at a = 1
the one-period map's multipliers are the Floquet multipliers, checked against scipy's solve_ivp
with the variational equations on orbits found here by Newton shooting (not by fomc's search);
the Pyragas and linear loops contract on the paper's UPO at a = 0.98; the adaptive loop does not."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fomc.analysis.floquet import orbit_stability
from fomc.model.plants import get_plant

DELTA, GAMMA, T = 0.15, 0.3, 2 * math.pi


def _variational(t, z):
    x, v = z[0], z[1]
    jacobian = np.array([[0.0, 1.0], [1 - 3 * x * x, -DELTA]])
    tangent = z[2:].reshape(2, 2)
    return np.concatenate([[v, x - x**3 - DELTA * v + GAMMA * math.cos(t)],
                           (jacobian @ tangent).ravel()])  # fmt: skip


def _period_map(x):
    z = solve_ivp(_variational, (0.0, T), np.concatenate([x, np.eye(2).ravel()]), rtol=1e-12,
                  atol=1e-13).y[:, -1]  # fmt: skip
    return z[:2], z[2:].reshape(2, 2)


def shooting(guess):
    """Newton on P(x) - x = 0 with the variational equations: the orbit's x*(0) and multipliers."""
    x = np.array(guess, dtype=np.float64)
    for _ in range(20):
        image, monodromy = _period_map(x)
        if np.max(np.abs(image - x)) < 1e-11:
            break
        x = x - np.linalg.solve(monodromy - np.eye(2), image - x)
    image, monodromy = _period_map(x)
    assert np.max(np.abs(image - x)) < 1e-10
    return x, np.linalg.eigvals(monodromy)


@pytest.fixture(scope="module")
def duffing():
    return get_plant("duffing")


# two saddle-type orbits (one flip, one not) and the stable period-1 orbit (complex multipliers)
@pytest.mark.parametrize(
    "guess, expected", [((0.1, 0.1), "expanding"), ((-1.2, 0.5), "expanding"),
                        ((-0.2, 0.0), "contracting")],
)  # fmt: skip
def test_multipliers_match_the_variational_equations_at_order_one(duffing, guess, expected):
    start, reference = shooting(guess)
    result = orbit_stability(duffing, initial_state=start, alpha=1.0, periods=12, directions=4)
    assert result.monodromy and result.classification == expected, result.reason
    ours = np.array(result.multipliers)
    reference = np.array(sorted(reference, key=abs, reverse=True))
    if np.iscomplexobj(reference) and np.any(np.abs(reference.imag) > 0):
        ours, reference = np.sort_complex(ours), np.sort_complex(reference)
    assert np.all(np.abs(ours - reference) <= 0.01 * np.abs(reference)), (ours, reference)
    # the product is exp(-delta T) (Liouville): a check on both sides
    assert abs(np.prod(reference) - math.exp(-DELTA * T)) < 1e-6
    if expected == "contracting":
        # the growth per period over many periods is the largest multiplier's modulus
        assert result.interval[0] <= abs(reference[0]) <= result.interval[1] < 1, result.reason


@pytest.fixture(scope="module")
def paper_orbit(duffing):
    from fomc.model.controllers.base import Context
    from fomc.orbits.search import find_orbits

    orbit = find_orbits(duffing, alpha=0.98).target
    context = Context(orbit=orbit, alpha=0.98, nominal_theta=duffing.theta,
                      constants=duffing.constants)  # fmt: skip
    return orbit, context


@pytest.mark.slow
@pytest.mark.parametrize("name, periods, skip, expected", [
    ("linear", 20, 5, "contracting"), ("pyragas", 40, 20, "contracting"),
    ("adaptive", 20, 5, "neutral"),
])  # fmt: skip
def test_closed_loops_on_the_paper_orbit(duffing, paper_orbit, name, periods, skip, expected):
    from fomc.model.controllers import controller_class

    orbit, context = paper_orbit
    result = orbit_stability(
        duffing, controller_class(name)(), initial_state=orbit(np.array([0.0]))[0, :2],
        alpha=0.98, periods=periods, skip=skip, context=context, orbit=orbit, directions=8,
        memory={"kind": "compressed", "tolerance": 1e-10},
    )  # fmt: skip
    assert result.classification == expected, result.reason
    assert not result.monodromy and result.status_counts == {"OK": 13}
    if name == "adaptive":
        # T-periodic, but not on the UPO, and a displacement neither grows nor decays
        assert result.base_periodicity < 1e-4 and result.base_distance > 0.1
        assert abs(result.growth - 1) < 0.01
    else:
        assert result.interval[1] < 0.99


def test_inputs_are_checked(duffing):
    from fomc.errors import FomcInputError

    with pytest.raises(FomcInputError, match="periods"):
        orbit_stability(duffing, initial_state=(0.0, 0.0), alpha=1.0, periods=2, skip=1)
    with pytest.raises(FomcInputError, match="initial_state"):
        orbit_stability(duffing, initial_state=(0.0,), alpha=1.0)
