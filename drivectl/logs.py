"""Log lines on stderr, one event per line; journald's priority prefix under systemd."""

from __future__ import annotations

import logging
import os
import sys

_PRIORITY = {
    logging.DEBUG: 7,
    logging.INFO: 6,
    logging.WARNING: 4,
    logging.ERROR: 3,
    logging.CRITICAL: 2,
}


class _OneLine(logging.Formatter):
    def __init__(self, journald: bool) -> None:
        fmt = "%(message)s" if journald else "%(asctime)s %(levelname)s %(name)s: %(message)s"
        super().__init__(fmt)
        self._journald = journald

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record).replace("\n", " | ")
        if self._journald:
            return f"<{_PRIORITY.get(record.levelno, 6)}>{text}"
        return text


def setup_logging(level: int = logging.INFO) -> None:
    """stderr; with JOURNAL_STREAM set (systemd), "<6>message" lines that journald parses."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_OneLine(journald="JOURNAL_STREAM" in os.environ))
    root = logging.getLogger("drivectl")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False
