"""What the engine has to say: lines for the driver's log, queued, and rejected commands,
counted and summarised when they come in floods. No ROS import."""

from __future__ import annotations

from ..oneline import cut
from .clock import Clock

#: Rejections reported one by one per second before they are summarised.
LOG_BURST = 20


class Notices:
    """The engine's log lines (``(level, text)``, oldest first) and its rejection counts."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.lines: list[tuple[str, str]] = []
        self.rejected = 0
        self.last_rejection = ""
        self._burst = (0, 0, 0)  # window start, rejections in the window, suppressed
        self._said: set[str] = set()

    def say(self, level: str, text: str) -> None:
        """Queue a line (``level``: "info" or "warn")."""
        self.lines.append((level, text))

    def once(self, key: str, level: str, text: str) -> None:
        """Say ``text`` unless ``key`` was said since it was last ``rearm``-ed."""
        if key not in self._said:
            self._said.add(key)
            self.say(level, text)

    def rearm(self, key: str) -> None:
        """Let ``once(key, ...)`` speak again."""
        self._said.discard(key)

    def take(self) -> list[tuple[str, str]]:
        """The queued lines, oldest first; the queue is emptied."""
        out, self.lines = self.lines, []
        return out

    def reject(self, reason: str) -> None:
        """Count a rejected command; log it while rejections are few (a count in a flood)."""
        reason = cut(reason)
        self.rejected += 1
        self.last_rejection = reason
        now = self.clock.now_ns()
        start, count, suppressed = self._burst
        if now - start >= 1_000_000_000:
            self.flush_rejections()
            start, count, suppressed = now, 0, self._burst[2]
        count += 1
        if count <= LOG_BURST:
            self.say("warn", f"rejected command: {reason}")
        else:
            suppressed += 1
        self._burst = (start, count, suppressed)

    def flush_rejections(self) -> None:
        """Log how many rejections went unlogged in the last window."""
        start, count, suppressed = self._burst
        if suppressed:
            self.say("warn", f"rejected {suppressed} more commands in the last second "
                             f"(last: {self.last_rejection})")
            self._burst = (start, count, 0)
