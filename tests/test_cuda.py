"""The CUDA path: run where a CUDA GPU is, a clear refusal where none is.

The CPU path is the one CI tests; on a machine without a GPU the first test is skipped with the
reason, and the second checks that asking for CUDA fails as a user error (exit 2, one line naming
``arch``, no traceback) rather than falling back silently or crashing.
"""

import subprocess
import sys

import pytest

from fomc.engine.runtime import cuda_unavailable

REASON = cuda_unavailable()


def _fomc(*arguments: str) -> subprocess.CompletedProcess:
    # a process of its own: Taichi runs one backend per process, and the tests' is the CPU
    return subprocess.run(
        [sys.executable, "-m", "fomc", *arguments], capture_output=True, text=True, timeout=600
    )


@pytest.mark.skipif(REASON is not None, reason=f"CUDA path skipped: {REASON}")
def test_bench_runs_on_cuda():
    result = _fomc("bench", "--quick", "--arch", "cuda")
    assert result.returncode == 0, result.stderr
    assert "arch = cuda" in result.stdout
    assert "full vs compressed" in result.stdout


@pytest.mark.skipif(REASON is None, reason="a CUDA GPU is present: the refusal cannot be tested")
def test_cuda_without_a_gpu_is_a_clear_user_error():
    result = _fomc("simulate", "--arch", "cuda")
    assert result.returncode == 2
    assert result.stderr.startswith("fomc: error: arch: got 'cuda'; allowed: an available backend")
    assert REASON in result.stderr
    assert "Traceback" not in result.stderr
