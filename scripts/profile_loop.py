"""The bare adaptive closed loop of `fomc bench` (compressed memory, 1e-10, N = 24000, B = 512),
launched a few times after its compile, for a sampling profiler to look at:

    perf record -g -o /tmp/loop.data python scripts/profile_loop.py
    perf report -i /tmp/loop.data --no-children --sort dso     # JIT code against libm (sin, cos)

(The JIT code has no symbols: `perf report --sort sym` lists its hot addresses, and
`gdb -p PID -batch -ex "x/120i ADDRESS"` on a running copy shows the instructions there.)
"""

import sys

from fomc.apps import bench
from fomc.engine.runtime import ensure_runtime

MEMORY = {"kind": "compressed", "tolerance": 1e-10}


def main(repeats: int = 3) -> None:
    ensure_runtime("cpu")
    setup = bench._setup("cpu")
    setup.run(2, 50, MEMORY)  # compile (and keep) first, so that the profile is the kernel's
    for _ in range(repeats):
        rate = 512 * 24000 / setup.run(512, 24000, MEMORY).wall_seconds
        print(f"{rate:.3g} trajectory-steps/s", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
