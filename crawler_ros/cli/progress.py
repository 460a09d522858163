"""The progress line of long commands (simulate, sweep, repair): done, rate, ETA.

On a terminal it is one line redrawn in place at most 10 times a second and erased at the
end; when asked for (``--progress``) where stderr is not a terminal (a batch job's log), a
plain line every ``LOG_SECONDS``. By default (``--progress`` not given) it shows only on a
terminal and only for long work; ``--no-progress`` never shows it.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import TextIO

#: Seconds between lines when the stream is not a terminal.
LOG_SECONDS = 30.0
#: Seconds between redraws on a terminal.
TTY_SECONDS = 0.1


def _clock(seconds: float) -> str:
    """``1h02m``, ``3m07s`` or ``12s``."""
    s = int(seconds + 0.5)
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


def _count(x: float) -> str:
    """``950``, ``12.3k``, ``4.56M``: a count or rate in at most 5 characters."""
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if x >= scale:
            v = x / scale
            return f"{v:.3g}{suffix}" if v < 100 else f"{v:.0f}{suffix}"
    return f"{x:.0f}"


def add_option(parser: argparse.ArgumentParser) -> None:
    """``--progress`` / ``--no-progress`` (default: on a terminal, for long work)."""
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="show a progress line on stderr (done, rate, ETA); by default "
                             "only when stderr is a terminal; without a terminal a line "
                             f"every {LOG_SECONDS:g} s")


class Progress:
    """Reports ``done`` of ``total`` units with the rate and an ETA.

    ``enabled``: None shows it when ``stream`` is a terminal and ``total >= min_total``;
    True always; False never. ``start``: units already done before (a resumed sweep), left
    out of the rate.
    """

    def __init__(self, total: int, label: str, stream: TextIO | None = None,
                 min_total: int = 20000, unit: str = "", enabled: bool | None = None,
                 start: int = 0) -> None:
        self.stream = stream or sys.stderr
        self.total = max(total, 1)
        self.label = label
        self.unit = unit
        self.tty = self.stream.isatty()
        self.enabled = (total >= min_total and self.tty) if enabled is None else enabled
        self.first = start
        self._start = time.monotonic()
        self._last = -1e9
        self._width = 0
        self._done = start

    def line(self, done: int, now: float | None = None) -> str:
        """The text for ``done`` of ``total`` units (rate and ETA from this run so far)."""
        now = time.monotonic() if now is None else now
        frac = min(1.0, done / self.total)
        elapsed = now - self._start
        ran = done - self.first
        rate = ran / elapsed if elapsed > 0 and ran > 0 else 0.0
        eta = "--" if rate <= 0 else _clock((self.total - done) / rate)
        bar = "#" * int(30 * frac)
        unit = f" {self.unit}" if self.unit else ""
        counts = f"  {_count(done)}/{_count(self.total)}{unit}" + (
            f"  {_count(rate)}/s" if rate > 0 else "")
        return f"{self.label} [{bar:<30}] {100 * frac:5.1f}%{counts}  ETA {eta:>6}"

    def update(self, done: int) -> None:
        """Report ``done`` of ``total`` units."""
        self._done = done
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < (TTY_SECONDS if self.tty else LOG_SECONDS):
            return
        self._last = now
        self._draw(self.line(done, now))

    def _draw(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r" + text.ljust(self._width))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """Erase the line (a terminal), or write the last one (a log)."""
        if not self.enabled:
            return
        if self.tty:
            if self._width:
                self.stream.write("\r" + " " * self._width + "\r")
        else:
            self.stream.write(self.line(self._done) + "\n")
        self.stream.flush()
