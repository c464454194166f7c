"""The command line's view of fomc's messages: the library logs its progress and messages to the
``fomc`` logger hierarchy (``fomc.study.run``, ``fomc.study.progress``, ``fomc.apps.simulate``,
...) and prints nothing; a command shows them on stderr, each message as one plain line (its
text alone, as the commands printed them before they were logged), unless ``--quiet``."""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager


class _Stderr(logging.Handler):
    """Each record's message, one line on the ``sys.stderr`` of the moment (a test's captured
    stream included)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(self.format(record), file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001 (logging's own rule: a failed message never raises)
            self.handleError(record)


@contextmanager
def shown_on_stderr(quiet: bool = False) -> Iterator[None]:
    """fomc's INFO messages (WARNING and above with ``quiet``) on stderr while the block runs;
    the ``fomc`` logger as it was afterwards."""
    logger = logging.getLogger("fomc")
    handler = _Stderr(logging.WARNING if quiet else logging.INFO)
    handler.setFormatter(logging.Formatter("%(message)s"))
    level = logger.level
    logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
