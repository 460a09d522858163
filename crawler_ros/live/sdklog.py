"""The Foxglove SDK's own log lines, bounded. No ROS import.

The SDK logs through Python's ``logging`` (loggers ``foxglove.*``, ``tungstenite.*``), and
some of its lines quote what a client sent ("Invalid message ... unknown variant `xxxx...`"):
a hostile client could fill the log. Here each line is cut to ``width`` characters and put
on one line, and at most ``per_second`` lines a second are written; the number dropped is
said with the next line that passes.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import TextIO

#: The SDK's loggers, and the gate's (``websockets`` and its own).
SDK_LOGGERS = ("foxglove", "tungstenite", "websockets", "crawler_ros.live.gate")


class BoundedLines(logging.Filter):
    """Cut every record to one line of ``width`` characters; pass ``per_second`` a second."""

    def __init__(self, per_second: int = 20, width: int = 240) -> None:
        super().__init__()
        self.per_second, self.width = per_second, width
        self.window = 0.0
        self.passed = 0
        self.dropped = 0

    def filter(self, record: logging.LogRecord) -> bool:
        now = time.monotonic()
        if now - self.window >= 1.0:
            self.window, self.passed = now, 0
        if self.passed >= self.per_second:
            self.dropped += 1
            return False
        self.passed += 1
        text = " ".join(record.getMessage().split())
        if record.exc_info and record.exc_info[1] is not None:  # one line, never a traceback
            e = record.exc_info[1]
            text = f"{text}: {type(e).__name__}: {' '.join(str(e).split())}"
        record.exc_info, record.exc_text, record.stack_info = None, None, None
        if len(text) > self.width:
            text = f"{text[:self.width]}... ({len(text)} characters)"
        if self.dropped:
            text = f"({self.dropped} lines dropped) {text}"
            self.dropped = 0
        record.msg, record.args = text, None
        return True


class _Handler(logging.StreamHandler[TextIO]):
    """stderr through a BoundedLines filter (``bounded``, by which it is found again)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)
        self.bounded = BoundedLines()
        self.addFilter(self.bounded)


def install(node_name: str = "crawler_foxglove") -> logging.Handler:
    """Route the SDK's warnings and errors to stderr, bounded (once per process)."""
    for name in SDK_LOGGERS:
        for h in logging.getLogger(name).handlers:
            if isinstance(getattr(h, "bounded", None), BoundedLines):
                return h
    handler = _Handler()
    handler.setFormatter(logging.Formatter(f"[%(levelname)s] [{node_name}.sdk]: %(message)s"))
    handler.setLevel(logging.WARNING)
    for name in SDK_LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        logger.propagate = False  # not again through the root's last-resort handler
    return handler
