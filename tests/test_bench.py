"""What ``fomc bench`` counts: the flops of the engine's own arithmetic per trajectory-step, and
the peak it measures them against (its figures come from a full run, not from here)."""

from pathlib import Path

import numpy as np
import pytest

from fomc.apps.bench import counted_flops, peak_gflops
from fomc.engine.memory.soe import compress_kernel


def test_compressed_memory_flops_follow_its_exact_steps_and_modes():
    kernel = compress_kernel(0.98, 24000, 1e-10)
    memory = kernel.describe() | {"kind": "compressed"}
    # per component: f_0 (4), the exact window (4 L), the modes (6 K), the PECE update (6)
    expected = 9 * (4 + 4 * kernel.exact_steps + 6 * kernel.modes + 6)
    assert counted_flops(memory, 9, 24000) == expected
    # independent of the horizon; one more mode costs 6 per component
    assert counted_flops(memory, 9, 10**6) == expected
    assert counted_flops(memory | {"modes": kernel.modes + 1}, 9, 24000) == expected + 54


def test_full_memory_flops_grow_with_the_horizon():
    # step n sums n + 1 values into two sums: 2 (N + 1) per component on average, + PECE's 6
    assert counted_flops({"kind": "full"}, 2, 1000) == 2 * (2 * 1001 + 6)
    assert counted_flops({"kind": "full"}, 2, 4000) > 3.9 * counted_flops({"kind": "full"}, 2, 1000)


@pytest.mark.filterwarnings("ignore::SyntaxWarning")
def test_the_peak_is_a_positive_rate():
    assert peak_gflops(1, repeats=1) > 0.1


def test_rates_become_gflops_and_a_share_of_the_peak():
    from fomc.apps.bench import _Report

    memory = {"kind": "compressed", "exact_steps": 4, "modes": 29}
    flops = counted_flops(memory, 9, 24000)
    figures = _Report(peak=100.0, n_state=9).figures(5e6, memory, 24000)
    assert figures == pytest.approx((flops, 5e6 * flops / 1e9, 5e6 * flops / 1e9))
    assert figures[1] > 0 and _Report(50.0, 9).figures(5e6, memory, 24000)[2] == 2 * figures[2]


def test_compile_times_are_first_launches_on_an_empty_cache_of_their_own(tmp_path, monkeypatch):
    """Each timed launch runs on a fresh, empty Taichi disk cache (so it compiles), and the
    process's own cache setting is back afterwards, with kernels that still run and agree."""
    import os

    from fomc.apps.bench import _compile_seconds
    from fomc.engine import solve
    from fomc.model.problems.relaxation import relaxation_problem

    variable = "TI_OFFLINE_CACHE_FILE_PATH"
    mine = tmp_path / "mine"
    monkeypatch.setenv(variable, str(mine))
    problem = relaxation_problem(2)

    def run():
        return solve(problem, [1.0, 0.5], [1.0], alpha=0.9, dt=0.1, t_end=1.0).final_state

    before = run()
    seen = []

    def launch():
        path = os.environ[variable]
        seen.append((path, sorted(p.name for p in Path(path).rglob("*.tic"))))
        run()

    seconds = _compile_seconds({"first": launch, "second": launch})
    assert set(seconds) == {"first", "second"} and all(s > 0 for s in seconds.values())
    (path, cached), (again, _) = seen
    assert path == again and Path(path) != mine and cached == []
    assert os.environ[variable] == str(mine) and not Path(path).exists()
    assert np.array_equal(run(), before)


def test_the_previous_taichi_setting_is_timed_and_fomcs_own_comes_back(tmp_path, monkeypatch):
    """Section 7's previous design: the launches run under the Taichi setting it names, and the
    runtime is back on fomc's own settings afterwards (opt_level 0, CFG passes off)."""
    import taichi as ti

    from fomc.apps.bench import PREVIOUS_TAICHI, _compile_seconds
    from fomc.engine import solve
    from fomc.model.problems.relaxation import relaxation_problem

    monkeypatch.setenv("TI_OFFLINE_CACHE_FILE_PATH", str(tmp_path / "mine"))
    problem = relaxation_problem(2)
    settings = []

    def launch():
        config = ti.lang.impl.current_cfg()
        settings.append((config.opt_level, config.cfg_optimization))
        solve(problem, [1.0, 0.5], [1.0], alpha=0.9, dt=0.1, t_end=1.0)

    assert PREVIOUS_TAICHI == {"opt_level": 1}
    seconds = _compile_seconds({"first": launch}, **PREVIOUS_TAICHI)
    assert seconds["first"] > 0 and settings == [(1, False)]
    assert ti.lang.impl.current_cfg().opt_level == 0
    _compile_seconds({"again": launch})
    assert settings == [(1, False), (0, False)]
