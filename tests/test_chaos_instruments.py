"""``fomc chaos``'s spread instruments on the command line: the 0-1 test over independent
trajectories and the windowed Lyapunov estimate land in verdict.json and instruments.png; their
options are checked before any kernel runs."""

import json

import pytest

from fomc import cli
from fomc.engine import runtime


def test_instruments_are_written(tmp_path, capsys):
    out = tmp_path / "chaos"
    argv = ["chaos", "--system", "duffing", "--alpha", "1", "--t-end", "250", "--transient", "75",
            "--trajectories", "6", "--window", "30", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "0-1 test over 6 trajectories: chaotic" in printed
    assert "Lyapunov exponent, windows from the states at t = 75 s: lambda = " in printed
    document = json.loads((out / "verdict.json").read_text())
    spread, windows = document["zero_one_spread"], document["lyapunov_windows"]
    assert spread["verdict"] == "chaotic" and len(spread["k_values"]) == 6
    assert windows["used"] + windows["saturated"] + windows["stopped"] == 6
    assert windows["interval"][0] < windows["exponent"] < windows["interval"][1]
    assert windows["exponent"] > 0.05 and windows["seed_time"] == 75.0
    assert (out / "instruments.png").stat().st_size > 1000
    # without them: the former outputs only
    assert cli.main([*argv[:-2], "--no-instruments", "--out", str(tmp_path / "plain")]) == 0
    assert "zero_one_spread" not in json.loads((tmp_path / "plain" / "verdict.json").read_text())
    assert not (tmp_path / "plain" / "instruments.png").exists()


def test_a_series_too_short_for_the_0_1_test_is_undecided():
    from fomc.analysis.chaos import zero_one_spread
    from fomc.model.plants import get_plant

    # 75 s after the transient hold 47 samples a quarter oscillation apart: the finer series is
    # oversampled and its K (near 0 here, for a chaotic system) is not a verdict
    result = zero_one_spread(get_plant("duffing"), alpha=1.0, t_end=150.0, transient=75.0,
                             trajectories=6)  # fmt: skip
    assert result.verdict == "undecided" and "oversampled" in result.reason, result.reason


@pytest.mark.parametrize("argv, option", [
    (["--trajectories", "1"], "--trajectories"), (["--trajectories", "100000"], "--trajectories"),
    (["--window", "1"], "--window"), (["--window", "nan"], "--window"),
    (["--window", "1e9"], "--window"),
])  # fmt: skip
def test_hostile_instrument_options_are_one_line(argv, option, tmp_path, capsys, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the engine was started for a refused argument")

    import fomc.engine.pece  # noqa: F401  (bound before the patch)

    monkeypatch.setattr(runtime, "ensure_runtime", refuse)
    out = tmp_path / "out"
    assert cli.main(["chaos", "--system", "duffing", *argv, "--out", str(out)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("fomc: error: ") and option in lines[0], lines
    assert not out.exists()
