"""scripts/modes_microbench.py, which the README quotes: its layouts of the compressed memory's
mode recursion compute the same numbers (to LLVM's reassociation under fast-math), so that its
rates compare like with like."""

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "modes_microbench.py"


def test_the_layouts_compute_the_same_recursion():
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--modes", "5", "--states", "3", "--steps", "400"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert sum("steps per core-second" in line for line in lines) == 5
    difference = float(lines[-1].rsplit(" ", 1)[1])
    assert difference <= 1e-12
