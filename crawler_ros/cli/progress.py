"""A minimal progress bar for stderr, shown only when stderr is a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Redraws at most 10 times a second; silent unless ``stream`` is a TTY and work is long."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None,
                 min_total: int = 20000) -> None:
        self.stream = stream or sys.stderr
        self.total = total
        self.label = label
        self.enabled = total >= min_total and self.stream.isatty()
        self._last = 0.0

    def update(self, done: int) -> None:
        """Report ``done`` of ``total`` units."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.1:
            return
        self._last = now
        frac = done / self.total
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.label} [{bar:<30}] {100 * frac:5.1f}%")
        self.stream.flush()

    def close(self) -> None:
        """Erase the bar."""
        if self.enabled:
            self.stream.write("\r" + " " * (len(self.label) + 40) + "\r")
            self.stream.flush()
