"""scripts/compile_profile.py, which fomc.engine.runtime and the README quote: it prints the
profiler's lines of one compile, under the opt_level asked for."""

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "compile_profile.py"


def test_it_prints_the_compile_and_names_the_setting():
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--steps", "50"], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert "opt_level = 0" in lines[0]
    compile_line = next(line for line in lines if "compile_kernel" in line)
    assert float(compile_line.split()[0]) > 0
    # at opt_level 0 Taichi's whole-kernel CSE does not run at all
    assert not any("whole_kernel_cse" in line for line in lines)
