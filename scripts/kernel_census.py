"""The bare adaptive closed loop (fomc bench's) with the compressed memory compiled for K' modes:
its rate on one thread and, where LLVM's ``llc`` is on the PATH, how much of its arithmetic the
compiler left scalar.

    python scripts/kernel_census.py [--modes 24 28 32 36] [--group G] [--steps N] [--batch B]

For each K' the compiled number of modes is forced to K' (tolerance 1e-6: K = 16 modes, the rest
padding modes, whose decays and amplitudes are 0 but whose arithmetic costs the same), the kernel
is launched twice untimed and then three times, timed in process CPU time (the best is printed,
in trajectory-steps per core-second). Taichi writes the kernel's optimised LLVM IR
(``print_kernel_llvm_ir_optimized``) into a temporary folder; ``llc -O3 -mcpu=native`` turns it
into machine code, in which the script counts the scalar (``v...sd``) and packed (``v...pd``)
multiplies, adds and subtracts, and the spills and reloads llc marks. Taichi's JIT has an LLVM of
its own (15 in Taichi 1.7), ``llc`` may be another version: the counts describe the IR, close to
the code that runs. Last, a digest of the batch's final states (two versions of fomc that give
the same digest gave the same bits). ``--group`` overrides
:data:`fomc.engine.memory.compressed.MODE_GROUP`.

To compare two versions of fomc side by side, run it from each checkout at once, one core each
(``FOMC_THREADS`` is set to 1 here; ``taskset -c 0`` and ``-c 1``; ``PYTHONPATH`` naming the
checkout). README, "Speed", quotes it.
"""

import argparse
import glob
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

os.environ["FOMC_THREADS"] = "1"
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")

import fomc.engine.memory.compressed as compressed  # noqa: E402
import fomc.engine.pece as pece  # noqa: E402
from fomc.apps.bench import _setup  # noqa: E402
from fomc.engine.runtime import ensure_runtime, flush_kernel_cache  # noqa: E402

MEMORY = {"kind": "compressed", "tolerance": 1e-6}
_SCALAR = re.compile(r"\sv(mul|add|sub)sd\s")
_PACKED = re.compile(r"\sv(mul|add|sub)pd\s")


def census(ir_path: str) -> str:
    """Scalar and packed arithmetic, spills and reloads in llc's machine code for the IR."""
    llc = shutil.which("llc")
    if llc is None:
        return "llc not on the PATH: no instruction census"
    assembly = ir_path[:-3] + ".s"
    done = subprocess.run([llc, "-O3", "-mcpu=native", ir_path, "-o", assembly],
                          capture_output=True, text=True)  # fmt: skip
    if done.returncode != 0:
        return f"llc failed: {done.stderr.strip().splitlines()[-1:]}"
    text = Path(assembly).read_text()
    return (f"{len(_SCALAR.findall(text))} scalar and {len(_PACKED.findall(text))} packed "
            f"multiplies/adds/subtracts, {text.count('Spill')} spills, "
            f"{text.count('Reload')} reloads")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[24, 28, 32, 36],
                        help="compiled numbers of modes K' (multiples of 4, >= 16)")  # fmt: skip
    parser.add_argument("--group", type=int, default=None, help="modes per group (MODE_GROUP)")
    parser.add_argument("--steps", type=int, default=24000, help="steps per run (default 24000)")
    parser.add_argument("--batch", type=int, default=128, help="trajectories (default 128)")
    args = parser.parse_args()
    block = compressed.MODE_BLOCK
    for modes in args.modes:
        if modes < 16 or modes % block:
            parser.error(f"--modes {modes}: a multiple of {block}, >= 16")
    if args.group is not None and (args.group < block or args.group % block):
        parser.error(f"--group {args.group}: a multiple of {block}, >= {block}")
    for name in ("steps", "batch"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} {getattr(args, name)}: an integer >= 1")
    if args.group is not None:
        compressed.MODE_GROUP = args.group
    original = compressed.compiled_modes
    folder = tempfile.mkdtemp(prefix="fomc-census-")
    os.chdir(folder)  # Taichi writes the IR files into the working directory
    ensure_runtime("cpu")
    # the IR is written when a kernel compiles: no disk cache, so that every kernel does, and no
    # restart after a compile (which keeps kernels on disk, and would drop these settings)
    flush_kernel_cache(print_kernel_llvm_ir_optimized=True, offline_cache=False)
    pece.keep_compiled_kernels = lambda: None
    setup = _setup("cpu")
    group = getattr(compressed, "MODE_GROUP", None)
    print(f"bare adaptive loop, N = {args.steps}, B = {args.batch}, one thread; "
          f"MODE_GROUP = {group}")  # fmt: skip
    try:
        for modes in args.modes:
            compressed.compiled_modes = lambda k, modes=modes: max(modes, original(k))
            for old in glob.glob("*.ll"):  # so that the folder holds this kernel's IR only
                os.remove(old)
            setup.run(2, args.steps, MEMORY)
            setup.run(2, args.steps, MEMORY)
            written = sorted(glob.glob("*.ll"), key=os.path.getsize)
            best = 0.0
            for _ in range(3):
                start = time.process_time()
                run = setup.run(args.batch, args.steps, MEMORY)
                best = max(best, args.batch * args.steps / (time.process_time() - start))
            found = census(written[-1]) if written else "no IR written (kernel reused)"
            digest = hashlib.sha1(run.final_state.tobytes()).hexdigest()[:12]
            print(f"  K' = {modes}: {best:.3g} trajectory-steps per core-second; {found}; "
                  f"final states {digest}", flush=True)  # fmt: skip
    finally:
        os.chdir("/")
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
