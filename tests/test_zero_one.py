"""The 0-1 test over independent trajectories and its three verdicts (chaotic, regular,
undecided), on a periodic, a chaotic and a borderline (intermittent) case, plus the batched
engine run on the Duffing oscillator."""

import numpy as np
import pytest

from fomc.analysis import chaos
from fomc.errors import FomcInputError


def _logistic(r, x, n, burn=500):
    out = np.empty(burn + n)
    for i in range(burn + n):
        x = r * x * (1 - x)
        out[i] = x
    return out[burn:]


def _ks(series):
    return [chaos.zero_one_test(s).k for s in series]


def test_periodic_series_are_regular():
    n = np.arange(600)
    ks = _ks(np.sin(0.37 * n + phase) + 0.5 * np.cos(1.31 * n) for phase in np.linspace(0, 3, 12))
    result = chaos.zero_one_verdict(ks)
    assert result.verdict == "regular", result.reason
    assert result.k_range[1] < 0.5 and "regular" in result.reason


def test_chaotic_series_are_chaotic():
    ks = _ks(_logistic(4.0, 0.1 + 0.013 * j, 600) for j in range(12))
    result = chaos.zero_one_verdict(ks)
    assert result.verdict == "chaotic", result.reason
    assert result.k_range[0] >= 0.5 and result.trajectories == 12


def test_intermittent_series_are_undecided_and_say_why():
    # the logistic map at the edge of its period-3 window (r = 3.8284, intermittent), 400 points:
    # laminar phases make some series look regular and others chaotic
    ks = _ks(_logistic(3.8284, 0.1 + 0.01 * j, 400) for j in range(16))
    result = chaos.zero_one_verdict(ks)
    assert result.verdict == "undecided", result.reason
    low, high = result.k_range
    assert low < 0.5 <= high
    assert "straddles the threshold 0.5" in result.reason
    assert f"[{low:.2f}, {high:.2f}]" in result.reason
    # the same series, longer, are chaotic: the verdict answers the data it is given
    longer = chaos.zero_one_verdict(_ks(_logistic(3.8284, 0.1 + 0.01 * j, 1000) for j in range(12)))
    assert longer.verdict == "chaotic", longer.reason


def test_too_few_trajectories_is_undecided():
    result = chaos.zero_one_verdict([0.9, 0.95], stopped=3)
    assert result.verdict == "undecided" and "3 stopped" in result.reason
    with pytest.raises(FomcInputError, match="coverage"):
        chaos.zero_one_verdict([0.9] * 6, coverage=1.5)


@pytest.mark.slow
def test_batched_run_on_the_duffing(tmp_path):
    from fomc.model.plants import get_plant

    duffing = get_plant("duffing")
    # a = 1: chaotic (lambda ~ 0.19 1/s); strongly damped: a period-1 orbit
    chaotic = chaos.zero_one_spread(duffing, alpha=1.0, trajectories=8, t_end=500.0,
                                    transient=200.0)  # fmt: skip
    assert chaotic.verdict == "chaotic", chaotic.reason
    assert chaotic.trajectories == 8 and chaotic.starts.shape == (8, 2)
    regular = chaos.zero_one_spread(duffing, alpha=1.0, theta={"theta3": 0.5}, trajectories=6,
                                    t_end=360.0, transient=150.0)  # fmt: skip
    assert regular.verdict == "regular", regular.reason
    assert "starts" not in regular.to_dict()
