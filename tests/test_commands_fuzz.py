"""Hostile arguments to ``fomc simulate``, ``upo``, ``chaos``, ``example`` and ``bench``: each is
refused with exit status 2 and one ``fomc: error:`` line naming the option, before the engine
starts (no Taichi runtime, so no kernel compiles), writing nothing, within seconds.

In process through :func:`fomc.cli.main`; a few through ``python -m fomc`` to see that no
traceback reaches the terminal."""

import os
import subprocess
import sys
import time

import pytest

from fomc import cli
from fomc.engine import runtime

HUGE = "9" * 400  # a 400-digit number: float() makes it inf, int() a bigint beyond every bound

SIMULATE = [
    (["--t-end", "1e308"], "--t-end"),
    (["--t-end", "inf"], "--t-end"),
    (["--t-end", "nan"], "--t-end"),
    (["--t-end", "-0"], "--t-end"),
    (["--t-end", "0.001"], "--t-end"),  # smaller than dt
    (["--t-end", "1e6"], "--t-end"),  # 2e8 steps: more than a study may run
    (["--t-end", "6000"], "--t-end"),  # 1.2e6 steps with full memory (simulate's default)
    (["--t-end", "abc"], "--t-end"),
    (["--t-end", HUGE], "--t-end"),
    (["--dt", "0"], "--dt"),
    (["--dt", "-0"], "--dt"),
    (["--dt", "1e-300"], "--dt"),
    (["--dt", "1e308"], "--dt"),
    (["--dt", "nan"], "--dt"),
    (["--alpha", "0"], "--alpha"),
    (["--alpha", "0.001"], "--alpha"),
    (["--alpha", "1.5"], "--alpha"),
    (["--alpha", "nan"], "--alpha"),
    (["--alpha", "x"], "--alpha"),
    (["--period", "-1"], "--period"),
    (["--period", "1"], "--period"),  # not a whole number of forcing periods
    (["--period", "inf"], "--period"),
    (["--harmonics", "0"], "--harmonics"),
    (["--harmonics", "1000000000000"], "--harmonics"),
    (["--harmonics", "1.5"], "--harmonics"),
    (["--tolerance", "0"], "--tolerance"),
    (["--tolerance", "inf"], "--tolerance"),
    (["--tolerance", "-1"], "--tolerance"),
    (["--save-every", "0"], "--save-every"),
    (["--save-every", "-5"], "--save-every"),
    (["--save-every", "1", "--t-end", "40000", "--memory", "compressed:1e-10"],
     "--save-every"),  # 1.6e7 time-series rows
    (["--rule", "biggest"], "--rule"),
    (["--rule", "index:abc"], "--rule"),
    (["--memory", "compressed:abc"], "--memory"),
    (["--memory", "weird"], "--memory"),
    (["--memory", "compressed:1"], "--memory"),
    (["--system", "nope"], "--system"),
    (["--scenario", "nope"], "--scenario"),
    (["--controllers", "nope"], "--controllers"),
    (["--controllers", ","], "--controllers"),
    (["--controllers", "linear,linear"], "--controllers"),
    (["--set", "adaptive.mu"], "--set"),
    (["--set", "nope=1"], "--set"),
    (["--set", "a.b.c=1"], "--set"),
    (["--set", "=1"], "--set"),
    (["--set", "zzz.mu=1"], "--set zzz"),
    (["--set", "adaptive.zz=1"], "--set adaptive.zz"),
    (["--set", "adaptive.mu=1e400"], "--set adaptive.mu"),
    (["--set", f"adaptive.mu={HUGE}"], "--set adaptive.mu"),
    (["--set", "adaptive.mu=abc"], "--set adaptive.mu"),
    (["--set", "adaptive.t_on=abc"], "--set adaptive.t_on"),  # was a traceback in switch_on_time
    (["--set", "adaptive.t_on=1e300"], "--set adaptive.t_on"),  # after the horizon
    (["--set", "adaptive.t_on=-1"], "--set adaptive.t_on"),
    (["--set", "adaptive.mu={'a': [1]}"], "--set adaptive.mu"),
    (["--set", "adaptive.mu=1", "--set", "adaptive.mu=2"], "--set adaptive.mu"),
    (["--set", "constants.w=1e9"], "--set constants.w"),
    (["--set", "constants.w=0"], "--set constants.w"),
    (["--set", "constants.w=nan"], "--set constants.w"),
    (["--set", "constants.nope=1"], "--set constants.nope"),
    (["--set", "theta.theta1=1e300"], "--set theta"),
    (["--trajectory", "3"], "--trajectory"),
    (["--from", "/no/such/store", "--trajectory", "0", "--controller", "linear"], "/no/such/store"),
    (["--from", "/no/such/store", "--trajectory", "-1", "--controller", "linear"], "--trajectory"),
    (["--from", "/no/such/store", "--cell", "-5", "--trajectory", "0", "--controller", "a"],
     "--cell"),
    (["--from", "/no/such/store", "--trajectory", "0"], "--from"),
    (["--from", "/no/such/store", "--trajectory", "0", "--controller", "a", "--set", "a.b=1"],
     "--set"),
    (["--bogus"], "--bogus"),
]
UPO = [
    (["--alpha", "2"], "--alpha"),
    (["--period", "0"], "--period"),
    (["--period", "1e308"], "--period"),
    (["--harmonics", "2"], "--harmonics"),
    (["--rule", "index:-1"], "--rule"),
    (["--set", "adaptive.mu=1"], "--set"),
    (["--set", "constants.w=-1"], "--set constants.w"),
    (["--system", "nope"], "--system"),
]
CHAOS = [
    (["--t-end", "6000"], "--t-end"),  # the open loop keeps full memory
    (["--pairs", "0"], "--pairs"),
    (["--pairs", "1000000000000"], "--pairs"),
    (["--sweep", "w:0:3:5"], "--sweep"),
    (["--sweep", "w:1:2:100000"], "--sweep COUNT"),
    (["--sweep", "w:1:2:abc"], "--sweep COUNT"),
    (["--sweep", "w:1:2"], "--sweep"),
    (["--sweep", "w:nan:2:3"], "--sweep START"),
    (["--sweep", "alpha:0.001:1:5"], "--sweep"),
    (["--sweep", "theta1:1e300:1e301:3"], "--sweep"),
    (["--sweep", "nope:1:2:3"], "--sweep"),
    (["--x0", "1,nan"], "--x0"),
    (["--x0", "1"], "--x0"),
    (["--x0", "1e308,0"], "--x0"),
    (["--t-end", "1e308"], "--t-end"),
    (["--t-end", "10"], "--t"),  # shorter than the transient
    (["--transient", "-1"], "--transient"),
    (["--transient", "1e308"], "--transient"),
    (["--dt", "0"], "--dt"),
    (["--dt", "100"], "--dt"),  # longer than the forcing period
    (["--set", "w=1e400"], "--set w"),
    (["--set", "w=0"], "--set w"),
    (["--set", "nope=1"], "--set"),
    (["--set", "w"], "--set"),
    (["--alpha", "0"], "--alpha"),
    (["--scenario", "nope"], "--scenario"),
    (["--no-test"], "--no-test"),
    (["--sweep", "w:1:2:3", "--sweep-t-end", "1e308"], "--sweep-t-end"),
    (["--sweep", "w:1:2:3", "--sweep-transient", "-5"], "--sweep-transient"),
]
EXAMPLE = [
    (["--t-end", "6000"], "--t-end"),  # full memory
    (["--batch", "0"], "--batch"),
    (["--batch", "-1"], "--batch"),
    (["--batch", "1000000000000"], "--batch"),
    (["--batch", "1.5"], "--batch"),
    (["--batch", "abc"], "--batch"),
    (["--batch", "100000"], "--batch"),  # 2e8 rows kept
    (["--t-end", "0"], "--t-end"),
    (["--t-end", "1e308"], "--t-end"),
    (["--t-end", "nan"], "--t-end"),
    (["--t-end", "0.001"], "--t-end"),  # smaller than dt
    (["--alpha", "0"], "--alpha"),
    (["--alpha", "2"], "--alpha"),
    (["--dt", "0"], "--dt"),
    (["--dt", "-0"], "--dt"),
    (["--dt", "10"], "--dt"),
    (["--dt", "inf"], "--dt"),
    (["--seed", "-1"], "--seed"),
    (["--seed", HUGE], "--seed"),
]
BENCH = [
    (["--tolerance", "nan"], "--tolerance"),
    (["--tolerance", "0"], "--tolerance"),
    (["--tolerance", "1"], "--tolerance"),
    (["--tolerance", "abc"], "--tolerance"),
]
CASES = (
    [("simulate", a, o) for a, o in SIMULATE]
    + [("upo", a, o) for a, o in UPO]
    + [("chaos", ["--system", "duffing", *a], o) for a, o in CHAOS]
    + [("example", a, o) for a, o in EXAMPLE]
    + [("bench", a, o) for a, o in BENCH]
)


@pytest.fixture
def no_engine(monkeypatch):
    """Fail the test if the command starts the Taichi runtime (and so could compile kernels)."""

    def refuse(*args, **kwargs):
        raise AssertionError("the engine was started for a refused argument")

    # modules that bind the name at import: imported now, so that they keep the real function
    # (one first imported under the patch would keep the refusal for the rest of the session)
    import fomc.engine.pece  # noqa: F401
    import fomc.engine.reference  # noqa: F401

    monkeypatch.setattr(runtime, "ensure_runtime", refuse)


def _refused(argv, capsys):
    started = time.perf_counter()
    status = cli.main(argv)
    seconds = time.perf_counter() - started
    captured = capsys.readouterr()
    return status, captured.err.splitlines(), captured.out, seconds


@pytest.mark.parametrize(
    ("command", "argv", "option"), CASES, ids=[f"{c} {' '.join(a)}"[:60] for c, a, _ in CASES]
)
def test_hostile_argument_is_one_line_naming_the_option(
    command, argv, option, tmp_path, capsys, no_engine
):
    out = tmp_path / "out"
    given = [command, *argv] + ([] if command == "bench" else ["--out", str(out)])
    status, lines, printed, seconds = _refused(given, capsys)
    assert status == 2, (lines, printed)
    assert len(lines) == 1 and lines[0].startswith("fomc: error: "), lines
    assert option in lines[0], lines[0]
    assert len(lines[0]) < 400, lines[0]
    assert not out.exists()  # nothing written
    assert seconds < 5.0  # measured: ~0.01 s each in process


@pytest.mark.parametrize("command", ["simulate", "upo", "chaos", "example"])
def test_out_at_a_file_below_a_file_or_at_the_users_folder_is_refused(
    command, tmp_path, capsys, no_engine
):
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    extra = ["--system", "duffing"] if command == "chaos" else []
    for out, problem in ((a_file, "a file, not a folder"), (a_file / "sub", "which is a file"),
                         (tmp_path, "holds files and no fomc-output.json")):  # fmt: skip
        status, lines, _, _ = _refused([command, *extra, "--out", str(out)], capsys)
        assert status == 2 and len(lines) == 1 and problem in lines[0], lines
    assert a_file.read_text() == "mine" and [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="permissions do not bind root (or Windows)")  # fmt: skip
def test_read_only_out_is_refused(tmp_path, capsys, no_engine):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        status, lines, _, _ = _refused(["example", "--out", str(folder / "x")], capsys)
    finally:
        folder.chmod(0o700)
    assert status == 2 and "permission denied" in lines[0]


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--t-end", "1e308"],
        ["simulate", "--set", "adaptive.mu=" + HUGE],
        ["chaos", "--system", "duffing", "--sweep", "w:1:2:100000"],
        ["example", "--batch", "1000000000000"],
        ["upo", "--harmonics", "abc"],
        ["nope"],
    ],
)
def test_no_traceback_through_python_m_fomc(argv, tmp_path):
    started = time.perf_counter()
    ran = subprocess.run([sys.executable, "-m", "fomc", *argv], capture_output=True, text=True,
                         cwd=tmp_path, timeout=60)  # fmt: skip
    assert ran.returncode == 2, ran.stderr
    assert "Traceback" not in ran.stderr and ran.stderr.startswith("fomc: error: ")
    assert len(ran.stderr.strip().splitlines()) == 1, ran.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written, not even runs/
    assert time.perf_counter() - started < 20.0  # measured: ~0.4 s each (start-up)
