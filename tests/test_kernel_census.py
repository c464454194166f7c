"""scripts/kernel_census.py, which the README quotes: one line per kernel with its rate, its
census (or why there is none) and a digest of its final states; K' that no kernel is compiled
for are refused. (Whether padding modes leave the bits is the compiler's choice, CPU by CPU:
the README reports what the census printed on the development machine, not a test.)"""

import re
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "kernel_census.py"


def _census(*arguments):
    return subprocess.run([sys.executable, str(SCRIPT), *arguments],
                          capture_output=True, text=True, timeout=600)  # fmt: skip


def test_each_kernel_gets_its_line():
    run = _census("--modes", "16", "36", "--steps", "60", "--batch", "2")
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stdout.splitlines() if line.startswith("  K' = ")]
    assert [line.split(":")[0] for line in lines] == ["  K' = 16", "  K' = 36"]
    rates = [float(re.search(r": ([0-9.e+]+) trajectory-steps", line).group(1)) for line in lines]
    assert all(rate > 0 for rate in rates)
    assert all(re.fullmatch(r"[0-9a-f]{12}", line.rsplit(" ", 1)[1]) for line in lines), lines
    # a census per kernel, or the reason there is none (no llc on this machine)
    assert all("scalar and" in line or "llc" in line for line in lines), lines


def test_modes_that_are_no_kernel_are_refused():
    run = _census("--modes", "18")
    assert run.returncode == 2 and "multiple of 4" in run.stderr


def test_groups_and_sizes_that_are_no_kernel_are_refused():
    for field, value in (("--group", "0"), ("--group", "6"), ("--steps", "0"), ("--batch", "-3")):
        run = _census(field, value)
        assert run.returncode == 2 and field in run.stderr and "Traceback" not in run.stderr
