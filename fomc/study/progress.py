"""Progress of a study: one plain line per chunk to the ``fomc.study.progress`` logger (INFO;
the command line shows it on stderr: CI logs, pipes), or, asked for on a terminal, a bar with
trajectories per second and ETA drawn on it."""

import logging
import sys
import time
from typing import TextIO

_log = logging.getLogger(__name__)


class Progress:
    """``start``, ``advance`` and ``finish`` of :func:`fomc.study.run.run_study`'s protocol.

    ``bar``: draw a bar on ``stream`` (default stderr) instead of logging a line per chunk;
    None draws it where ``stream`` is a terminal. Other lines (a resumed run's start) are
    logged either way."""

    def __init__(self, stream: TextIO | None = None, width: int = 30,
                 bar: bool | None = None) -> None:  # fmt: skip
        self.stream = stream or sys.stderr
        self.terminal = _is_terminal(self.stream) if bar is None else bar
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
        _log.info(line)


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or stream-like object
        return False
