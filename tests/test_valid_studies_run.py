"""Validated means runnable: generated valid studies, shrunk to one trajectory and a short
horizon, run through :func:`fomc.study.run.run_study` and give their table, raising nothing.

The studies range over the controllers and their settings up to the validation bounds (gains of
1e6, initial states and disturbances at the engine's state bound 1e6, tones up to the Nyquist
frequency, phases of +-2 pi), the uncertainty's distributions, the metrics, the memory kinds, the
chunking and a two-cell sweep. The plant is the Duffing oscillator at alpha = 0.98 with 16
harmonics and dt = 0.01, so that the orbit search runs once (then cached) and the examples spend
their time on the runs; each new controller x memory kind compiles its kernels once per process.
Measured (15 examples, shared 2-core machine): 99 s cold (empty Taichi kernel cache and orbit
cache: the orbit search and every kernel compiled), 10-12 s warm.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fomc.grid import adjusted_step
from fomc.study.config import MAX_STATE, study_from_mapping
from fomc.study.run import TABLE, run_study

TWO_PI = 2 * math.pi
# subnormal numbers are refused (Taichi flushes them to 0): not valid studies
numbers = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=False)


def _bounded(low: float, high: float):
    """Floats in [low, high], the bounds themselves often (where overflow would start)."""
    inside = st.floats(low, high, allow_nan=False, allow_subnormal=False)
    return st.one_of(st.sampled_from([low, high]), inside)


def _distribution(low: float, high: float):
    fixed = _bounded(low, high)
    uniform = st.tuples(_bounded(low, high), _bounded(low, high)).map(
        lambda pair: {"distribution": "uniform", "low": min(pair), "high": max(pair)}
    )
    normal = st.tuples(_bounded(low, high), _bounded(0.0, high - low)).map(
        lambda pair: {"distribution": "normal", "mean": pair[0], "std": pair[1]}
    )
    return st.one_of(fixed, uniform, normal)


def _gains(n: int):
    return st.lists(_bounded(0.0, 1e6), min_size=n, max_size=n)


_controllers = {
    "adaptive": st.fixed_dictionaries(
        {"kind": st.just("adaptive")},
        optional={
            "mu": _bounded(1e-3, 1e6),
            "M": _bounded(0.0, 1e6),
            "gamma": _gains(4),
            "gamma_k": _bounded(0.0, 1e6),
            "k_hat0": _bounded(0.0, 1e6),
            "switching": st.sampled_from(["sgn", "sat", "tanh"]),
            "delta": _bounded(1e-6, 1e6),
            "remark3": st.booleans(),
            "memory_factor": _bounded(0.0, 1.0),
            "u_max": _bounded(1e-3, 1e12),
        },
    ),
    "pyragas": st.fixed_dictionaries(
        {"kind": st.just("pyragas")},
        optional={"gains": _gains(2), "divide_by_g": st.booleans(), "u_max": _bounded(1e-3, 1e3)},
    ),
    "linear": st.fixed_dictionaries(
        {"kind": st.just("linear")},
        optional={
            "gains": st.one_of(st.just("auto"), _gains(2)),
            "bandwidth": _bounded(1e-3, 1e2),
            "divide_by_g": st.booleans(),
        },
    ),
    "none": st.just({"kind": "none"}),
}


@st.composite
def valid_studies(draw):
    names = draw(st.lists(st.sampled_from(sorted(_controllers)), min_size=1, max_size=2,
                          unique=True))  # fmt: skip
    t_end = draw(st.sampled_from([2.0, 2.5, 3.0]))  # periods
    control_on = draw(st.sampled_from([0.0, 0.5]))
    steady = draw(st.sampled_from([0.02, 0.25, t_end - control_on - 1.0]))
    dt = 0.01
    study = {
        "study": {"name": "valid", "seed": draw(st.integers(0, 2**63 - 1)), "trajectories": 1},
        "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16},
        "time": {"dt": dt, "t_end": f"{t_end}T", "control_on": f"{control_on}T"},
        "uncertainty": {
            "theta": {
                "distribution": draw(st.sampled_from(["none", "uniform", "normal"])),
                "relative": draw(_bounded(0.0, 1.0)),
            },  # fmt: skip
            "initial_state": draw(
                st.one_of(
                    st.just({"value": [0.15, 0.1]}),
                    st.tuples(_bounded(-MAX_STATE, MAX_STATE), _bounded(-MAX_STATE, MAX_STATE)).map(
                        lambda p: {
                            "distribution": "uniform",
                            "low": [min(p)] * 2,
                            "high": [max(p)] * 2,
                        }
                    ),
                    st.just({"distribution": "normal", "mean": [0.0, 0.0], "std": [1.0, 1.0]}),
                )
            ),  # fmt: skip
            "disturbance": {
                "components": draw(st.integers(0, 3)),
                "bias": draw(_distribution(-MAX_STATE, MAX_STATE)),
                "amplitude": draw(_distribution(0.0, MAX_STATE)),
                # up to Nyquist for the step used (T / round(T / dt), a hair off dt)
                "frequency": draw(_distribution(0.0, math.pi / adjusted_step(TWO_PI, dt)[0])),
                "phase": draw(_distribution(-TWO_PI, TWO_PI)),
            },
        },
        "controllers": {name: draw(_controllers[name]) for name in names},
        "metrics": {
            "tolerance": draw(_bounded(1e-6, MAX_STATE)),
            "steady_window": f"{steady}T",
            "reference": draw(st.sampled_from(["nominal", "nominal", "own"])),
        },
        "engine": {
            "memory": draw(
                st.sampled_from(
                    [
                        {"kind": "compressed", "tolerance": 1e-10},
                        {"kind": "compressed", "tolerance": 1e-3},
                        "full",
                    ]
                )
            ),
            "chunk": draw(st.integers(1, 4)),
            "samples": draw(st.integers(0, 1)),
            "sample_every": draw(st.integers(1, 10_000)),
        },  # fmt: skip
    }
    if draw(st.booleans()):
        path, values = draw(st.sampled_from([
            ("uncertainty.disturbance.components", [0, 1]),
            ("metrics.tolerance", [1e-3, 10.0]),
            ("time.t_end", [f"{t_end}T", f"{t_end + 0.5}T"]),
        ]))  # fmt: skip
        study["sweep"] = {path: values}
    return study


@settings(max_examples=15, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
@given(valid_studies())
def test_every_generated_valid_study_runs_and_gives_its_table(data):
    study = study_from_mapping(data)  # generated within the bounds: must validate
    with tempfile.TemporaryDirectory() as folder:
        summary = run_study(study, Path(folder) / "store")
        table = pd.read_parquet(Path(folder) / "store" / TABLE)
    controllers = len(data["controllers"])
    assert len(table) == summary.rows == len(study.cells) * controllers * study.trajectories
    assert set(table["controller"]) == set(data["controllers"])
