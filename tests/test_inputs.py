"""Bad input gets a clear error naming the argument and the allowed range."""

import numpy as np
import pytest

from fomc.engine import solve
from fomc.errors import FomcInputError
from fomc.model.problems import get_problem

DUFFING = get_problem("duffing_open_loop")
GOOD = dict(alpha=0.9, dt=0.01, t_end=1.0)


def _solve(initial=(0.1, 0.1), params=DUFFING.default_params, **changes):
    return solve(DUFFING, initial, params, **{**GOOD, **changes})


@pytest.mark.parametrize(
    "changes, field, allowed",
    [
        (dict(alpha=0.0), "alpha", "0 < alpha <= 1"),
        (dict(alpha=-0.3), "alpha", "0 < alpha <= 1"),
        (dict(alpha=1.2), "alpha", "0 < alpha <= 1"),
        (dict(alpha=float("nan")), "alpha", "finite"),
        (dict(dt=0.0), "dt", "dt > 0"),
        (dict(dt=-0.01), "dt", "dt > 0"),
        (dict(t_end=0.001), "t_end", "t_end >= dt"),
        (dict(corrector_iterations=0), "corrector_iterations", ">= 1"),
        (dict(save_every=0), "save_every", ">= 1"),
        (dict(state_bound=-1.0), "state_bound", "> 0"),
        (dict(memory="short"), "memory.kind", "'full' or 'compressed'"),
        (dict(memory={"kind": "compressed", "tolerance": 0.1}), "memory.tolerance", "<= 0.001"),
        (dict(memory={"kind": "compressed", "tolerance": 1e-16}), "memory.tolerance", "1e-13 <="),
        (dict(memory={"kind": "compressed", "tolerance": "tight"}), "memory.tolerance", "1e-13"),
        (dict(memory={"kind": "compressed", "modes": 8}), "memory.modes", "['tolerance']"),
        (dict(memory={"kind": "full", "tolerance": 1e-8}), "memory.tolerance", "for kind 'full'"),
        (dict(arch="tpu"), "arch", "cpu or cuda"),
    ],
)
def test_bad_settings_name_the_argument_and_the_range(changes, field, allowed):
    with pytest.raises(FomcInputError) as raised:
        _solve(**changes)
    assert raised.value.field == field
    assert allowed in str(raised.value)
    assert str(raised.value).startswith(f"{field}: got ")


@pytest.mark.parametrize(
    "initial, params, field, allowed",
    [
        ((0.1, float("nan")), DUFFING.default_params, "initial_state", "finite"),
        ((0.1, float("inf")), DUFFING.default_params, "initial_state", "finite"),
        ((0.1, 0.2, 0.3), DUFFING.default_params, "initial_state", "(B, 2)"),
        (np.zeros((3, 2, 1)), DUFFING.default_params, "initial_state", "(B, 2)"),
        ((0.1, 0.1), (1.0, 2.0), "params", "(B, 7)"),
        (np.zeros((3, 2)), np.zeros((2, 7)), "params", "1 or 3 rows"),
    ],
)
def test_bad_arrays_name_the_argument_and_the_shape(initial, params, field, allowed):
    with pytest.raises(FomcInputError) as raised:
        _solve(initial=initial, params=params)
    assert raised.value.field == field
    assert allowed in str(raised.value)


def test_unknown_problem_lists_the_known_ones():
    with pytest.raises(FomcInputError, match="duffing_open_loop"):
        get_problem("lorenz")
