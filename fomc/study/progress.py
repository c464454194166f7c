"""Progress of a study on stderr: a bar with trajectories per second and ETA on a terminal, one
plain line per chunk elsewhere (CI logs, pipes)."""

import sys
import time
from typing import TextIO


class Progress:
    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.terminal = self.stream.isatty()
        self.width = width
        self.total = self.done = self.already = 0
        self.started = time.perf_counter()

    def start(self, total_trajectories: int, already: int = 0) -> None:
        self.total, self.done, self.already = total_trajectories, already, already
        self.started = time.perf_counter()
        if already:
            self._write(f"resuming: {already} of {total_trajectories} trajectories already done")

    def advance(self, trajectories: int) -> None:
        self.done += trajectories
        elapsed = time.perf_counter() - self.started
        rate = (self.done - self.already) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("nan")
        share = self.done / self.total if self.total else 1.0
        text = (f"{self.done}/{self.total} scenarios, {rate:.0f} scenarios/s (every controller), "
                f"ETA {left:.0f} s")  # fmt: skip
        if self.terminal:
            filled = int(round(share * self.width))
            bar = "#" * filled + "-" * (self.width - filled)
            self.stream.write(f"\r[{bar}] {100 * share:5.1f}% {text}   ")
            self.stream.flush()
        else:
            self._write(f"{100 * share:5.1f}% {text}")

    def finish(self) -> None:
        if self.terminal:
            self.stream.write("\n")
            self.stream.flush()

    def _write(self, line: str) -> None:
        print(line, file=self.stream, flush=True)
