"""Where a `fomc` command's wall time goes: each engine launch, the orbit search and the report,
stamped in seconds since the process started, printed to stderr as the command runs.

    HOME=$(mktemp -d) python scripts/cold_start_timeline.py run studies/quickstart.toml \
        --out "$(mktemp -d)/qs" --quiet

(an empty HOME: no Taichi, orbit or matplotlib cache, as on a fresh machine). It wraps
fomc.engine.pece.solve, fomc.orbits.find_orbits and fomc.api.write_report where the command
calls them, then runs the command line; nothing else changes.
"""

import sys
import time

START = time.perf_counter()


def mark(what: str) -> None:
    print(f"[{time.perf_counter() - START:6.2f} s] {what}", file=sys.stderr, flush=True)


def _timed(module, name: str, describe) -> None:
    original = getattr(module, name)

    def wrapper(*args, **kwargs):
        mark(f"{describe(args)} starts")
        result = original(*args, **kwargs)
        mark(f"{describe(args)} ends" + (f" ({result.wall_seconds:.2f} s in the kernel, "
                                         f"compiled: {result.counters['wall_includes_compile']})"
                                         if name == "solve" else ""))
        return result

    setattr(module, name, wrapper)
    return wrapper


def main(argv: list[str]) -> int:
    import fomc.api
    import fomc.cli.study
    import fomc.engine.pece
    import fomc.model.loop
    import fomc.orbits
    import fomc.orbits.search

    mark("imports done")
    solve = _timed(fomc.engine.pece, "solve", lambda args: f"solve {args[0].name}")
    fomc.model.loop.solve = solve  # where the closed loops call it
    search = _timed(fomc.orbits.search, "find_orbits", lambda args: "orbit search")
    fomc.orbits.find_orbits = search  # the study runner imports it from the package at its call
    report = _timed(fomc.api, "write_report", lambda args: "report")
    if hasattr(fomc.cli.study, "write_report"):
        fomc.cli.study.write_report = report
    from fomc.cli import main as fomc_main

    status = fomc_main(argv)
    mark("command returned")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
