"""A minimal progress bar for stderr, shown only when stderr is a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    """``1h02m``, ``3m07s`` or ``12s``."""
    s = int(seconds + 0.5)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """Redraws at most 10 times a second with an ETA; silent unless ``stream`` is a TTY and
    the work is long."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None,
                 min_total: int = 20000) -> None:
        self.stream = stream or sys.stderr
        self.total = max(total, 1)
        self.label = label
        self.enabled = total >= min_total and self.stream.isatty()
        self._start = time.monotonic()
        self._last = 0.0

    def line(self, done: int, now: float | None = None) -> str:
        """The bar's text for ``done`` of ``total`` units (ETA from the rate so far)."""
        now = time.monotonic() if now is None else now
        frac = min(1.0, done / self.total)
        elapsed = now - self._start
        eta = "--" if done <= 0 else _clock(elapsed * (self.total - done) / done)
        bar = "#" * int(30 * frac)
        return f"{self.label} [{bar:<30}] {100 * frac:5.1f}%  ETA {eta:>6}"

    def update(self, done: int) -> None:
        """Report ``done`` of ``total`` units."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1:
            return
        self._last = now
        self.stream.write("\r" + self.line(done, now))
        self.stream.flush()

    def close(self) -> None:
        """Erase the bar."""
        if self.enabled:
            self.stream.write("\r" + " " * (len(self.label) + 52) + "\r")
            self.stream.flush()
