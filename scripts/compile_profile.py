"""Where a kernel's compile time goes: Taichi's scoped profiler over one first launch.

    python scripts/compile_profile.py [--opt-level 0|1] [--steps N]

Compiles the bare adaptive loop of ``fomc bench`` (compressed memory, tolerance 1e-10, N steps:
the memory's modes, and so the kernel, depend on N) on an empty disk cache, with fomc's Taichi
settings or with ``opt_level`` 1 (Taichi's whole-kernel CSE on, as before December 2026), and
prints the profiler's lines for the whole compile, Taichi's own simplification and its
whole-kernel CSE. fomc.engine.runtime's docstring quotes it (why fomc runs at opt_level 0).
"""

import argparse
import os
import re
import sys
import tempfile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--opt-level", type=int, choices=(0, 1), default=0)
    parser.add_argument("--steps", type=int, default=24000)
    args = parser.parse_args()
    os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = tempfile.mkdtemp()
    import taichi as ti

    from fomc.apps import bench
    from fomc.engine.runtime import ensure_runtime, flush_kernel_cache

    ensure_runtime("cpu")
    if args.opt_level != 0:
        flush_kernel_cache(opt_level=args.opt_level)
    setup = bench._setup("cpu")
    setup.run(2, args.steps, {"kind": "compressed", "tolerance": 1e-10})
    # the profiler prints from C++, to the process's file descriptor 1: catch it there
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+") as caught:
        os.dup2(caught.fileno(), 1)
        try:
            ti.profiler.print_scoped_profiler_info()
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        caught.seek(0)
        plain = re.sub(r"\x1b\[[0-9;]*m", "", caught.read())
    print(f"bare adaptive loop, compressed memory, N = {args.steps}, opt_level = {args.opt_level}")
    for line in plain.splitlines():  # a timed line: seconds, or ms and us for a fast compile
        if re.search(r"\b(compile_kernel|compile_to_offloads|lower_ast|full_simplify|"
                     r"whole_kernel_cse|optimize_module)\b", line) and re.search(
                         r"\d+\.\d+ +(s|ms|us) ", line):  # fmt: skip
            print(" ", re.sub(r"\s+", " ", line.strip()))


if __name__ == "__main__":
    main()
