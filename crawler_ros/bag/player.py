"""A bag's player without ROS: where it is in the bag, when the next message is due, and the
controls rosbag2 users know (pause, resume, seek, rate, play next, burst). No I/O, no
threads.

The timeline is anchored: at wall time ``wall0`` the player stood at bag time ``anchor_ns``;
while playing, bag time runs at ``rate`` times wall time from there, and a message is due
when bag time reaches its log time. Every control re-anchors, so a pause, a new rate or a
seek never makes the player jump or race to catch up. A seek, and the start of each loop,
moves the *read position*: the reader (``crawler_replay``'s thread) starts reading again at
``read_from_ns`` whenever ``generation`` changed since it last asked.

The player's state goes out as ``Progress`` (JSON on ``crawler_replay``'s ``~/progress``),
which is also what a viewer in front of the replay reads (``Progress.parse`` treats it as the
hostile input it is).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TypeVar

from .. import timebase

PLAYING, PAUSED, ENDED = "playing", "paused", "ended"
STATES = (PLAYING, PAUSED, ENDED)
_T = TypeVar("_T")
#: Playback rates accepted (as the ``rate`` parameter).
MIN_RATE, MAX_RATE = 1e-6, 1e6
#: Longest progress message parsed (a bag name and a dozen numbers).
MAX_PROGRESS = 4096
#: Largest time accepted in a progress message or a seek (int64 nanoseconds).
MAX_NS = 2**63 - 1
#: A burst of "every message" (rosbag2's num_messages 0): more than any bag holds.
ALL_MESSAGES = 2**63 - 1


class PlayerError(ValueError):
    """A control that cannot be applied (one line, the reason)."""


@dataclass(frozen=True)
class Progress:
    """Where a replay is: what ``~/progress`` says (times in bag nanoseconds)."""

    bag: str
    state: str
    time_ns: int
    start_ns: int
    end_ns: int
    rate: float
    played: int
    generation: int
    loop: bool

    def to_json(self) -> str:
        """The message text (one JSON object)."""
        return json.dumps(asdict(self), separators=(",", ":"))

    @property
    def fraction(self) -> float:
        """How far into the bag, 0..1."""
        span = self.end_ns - self.start_ns
        return 1.0 if span <= 0 else min(1.0, max(0.0, (self.time_ns - self.start_ns) / span))

    @classmethod
    def parse(cls, text: str) -> Progress:
        """A progress message, checked (any peer can publish on the topic); PlayerError."""
        if len(text) > MAX_PROGRESS:
            raise PlayerError(f"progress longer than {MAX_PROGRESS} characters")
        try:
            data = json.loads(text, parse_constant=lambda c: None)
        except (ValueError, RecursionError):
            raise PlayerError("progress is not JSON") from None
        if not isinstance(data, dict):
            raise PlayerError("progress is not a JSON object")

        def field(name: str, kind: type[_T] | tuple[type[_T], ...]) -> _T:
            value = data.get(name)
            if not isinstance(value, kind) or isinstance(value, bool) and kind is not bool:
                raise PlayerError(f"progress: field {name!r} missing or of another type")
            return value

        times = {k: field(k, int) for k in ("time_ns", "start_ns", "end_ns", "played",
                                              "generation")}
        if any(not 0 <= v <= MAX_NS for v in times.values()):
            raise PlayerError("progress: a time or count out of range")
        state = field("state", str)
        if state not in STATES:
            raise PlayerError("progress: unknown state")
        rate = float(field("rate", (int, float)))
        if not MIN_RATE <= rate <= MAX_RATE:
            raise PlayerError("progress: rate out of range")
        if times["start_ns"] > times["end_ns"]:
            raise PlayerError("progress: start after end")
        return cls(bag=field("bag", str)[:200], state=state, rate=rate,
                   loop=field("loop", bool), **times)


def check_rate(rate: object) -> float:
    """A playback rate, checked: finite, MIN_RATE..MAX_RATE; PlayerError otherwise."""
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate):
        raise PlayerError(f"rate must be a finite number, got {str(rate)[:40]}")
    if not MIN_RATE <= rate <= MAX_RATE:
        raise PlayerError(f"rate must be in {MIN_RATE:g}..{MAX_RATE:g}, got {rate:g}")
    return float(rate)


class Player:
    """The player of one bag spanning ``start_ns``..``end_ns`` (log times)."""

    def __init__(self, start_ns: int, end_ns: int, rate: float = 1.0, loop: bool = False,
                 start_offset_ns: int = 0, paused: bool = False, bag: str = "",
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        if end_ns < start_ns:
            raise PlayerError("the bag ends before it starts")
        self.start_ns, self.end_ns = int(start_ns), int(end_ns)
        self.rate = check_rate(rate)
        self.loop = bool(loop)
        self.bag = bag
        self._now = monotonic
        #: where each pass (the first, every loop) starts
        self.first_ns = min(self.end_ns, self.start_ns + max(0, int(start_offset_ns)))
        self.state = PAUSED if paused else PLAYING
        self.anchor_ns = self.first_ns
        self.wall0 = self._now()
        self.read_from_ns = self.first_ns
        self.generation = 0
        self.played = 0
        self.last_ns: int | None = None  # log time of the last message published
        self._steps = 0  # messages play_next / burst still let out while paused

    # -- time ------------------------------------------------------------------------------

    def start(self) -> None:
        """The timeline starts now (the player stands where it stood)."""
        self.wall0 = self._now()

    def bag_time_ns(self) -> int:
        """The bag time the player stands at now."""
        if self.state != PLAYING:
            return self.anchor_ns
        run = (self._now() - self.wall0) * self.rate
        return min(self.end_ns, self.anchor_ns + timebase.to_ns(max(0.0, run)))

    def due_in(self, log_time_ns: int) -> float:
        """Wall seconds until a message at ``log_time_ns`` is due (<= 0: now; inf while
        paused or ended, unless a step was granted)."""
        if self._steps:
            return 0.0
        if self.state != PLAYING:
            return math.inf
        ahead = timebase.seconds(log_time_ns - self.anchor_ns) / self.rate
        return ahead - (self._now() - self.wall0)

    def published(self, log_time_ns: int) -> None:
        """The reader published the message at ``log_time_ns`` (it was due)."""
        self.played += 1
        self.last_ns = log_time_ns
        if self._steps:  # play_next / burst: the player stays paused there
            self._steps -= 1
            self.anchor_ns = max(self.anchor_ns, log_time_ns)

    # -- controls (each re-anchors) --------------------------------------------------------

    def _reanchor(self) -> None:
        self.anchor_ns = self.bag_time_ns()
        self.wall0 = self._now()

    def pause(self) -> bool:
        """Pause; False if not playing."""
        if self.state != PLAYING:
            return False
        self._reanchor()
        self.state = PAUSED
        return True

    def resume(self) -> bool:
        """Play on from where the player stands; False if it was not paused."""
        if self.state != PAUSED:
            return False
        self.wall0 = self._now()
        self.state = PLAYING
        self._steps = 0
        return True

    def toggle(self) -> str:
        """Pause if playing, play if paused; the new state."""
        if not self.pause():
            self.resume()
        return self.state

    def set_rate(self, rate: object) -> float:
        """A new rate from now on (PlayerError if not acceptable)."""
        checked = check_rate(rate)
        self._reanchor()
        self.rate = checked
        return checked

    def contains(self, time_ns: int) -> bool:
        """``time_ns`` lies in the bag (first to last log time, both included)."""
        return self.start_ns <= time_ns <= self.end_ns

    def seek(self, time_ns: int) -> int:
        """Stand at bag time ``time_ns`` (clamped into the bag); the next message played is
        the first at or after it. An ended player is paused there. The time stood at."""
        if isinstance(time_ns, bool) or not isinstance(time_ns, int):
            raise PlayerError(f"seek: not a time in nanoseconds: {str(time_ns)[:40]}")
        target = min(self.end_ns, max(self.start_ns, time_ns))
        self.anchor_ns = self.read_from_ns = target
        self.wall0 = self._now()
        self.generation += 1
        self._steps = 0
        if self.state == ENDED:
            self.state = PAUSED
        return target

    def play_next(self, count: int = 1) -> bool:
        """Publish the next ``count`` messages now while paused (ALL_MESSAGES: to the end of
        the pass), staying paused; False if not paused (rosbag2's rule) or ``count`` < 1."""
        if self.state != PAUSED or isinstance(count, bool) or not isinstance(count, int) \
                or count < 1:
            return False
        self._steps = min(count, ALL_MESSAGES)
        return True

    def cancel_steps(self) -> None:
        """Let out no more of what play_next granted (the messages not yet published)."""
        self._steps = 0

    # -- the end of a pass -----------------------------------------------------------------

    def at_end(self) -> bool:
        """The reader has no more messages: loop (True: read again from the first position)
        or end (False)."""
        self._steps = 0
        if self.loop:
            self.anchor_ns = self.read_from_ns = self.first_ns
            self.wall0 = self._now()
            self.generation += 1
            return True
        self.anchor_ns = self.end_ns
        self.state = ENDED
        return False

    @property
    def stepping(self) -> bool:
        """A play_next (or burst) has messages still to publish."""
        return self._steps > 0

    @property
    def paused(self) -> bool:
        """Paused (rosbag2's is_paused): not playing, and not at the end."""
        return self.state == PAUSED

    def progress(self) -> Progress:
        """The state as ``~/progress`` says it."""
        return Progress(bag=self.bag, state=self.state, time_ns=self.bag_time_ns(),
                        start_ns=self.start_ns, end_ns=self.end_ns, rate=self.rate,
                        played=self.played, generation=self.generation, loop=self.loop)
