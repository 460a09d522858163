"""One tick of the simulation: the crawler, what drives its eps (a rate, a target, a
trajectory), the watchdog, and the state a tick produces for the driver to publish.
No ROS import.

The stepper keeps simulated time in integer nanoseconds (``stamp_ns``, the node-clock time of
the last tick) and hands the solver seconds converted by ``timebase.seconds``, as a
re-simulation of the recording does, so that both agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..model import Crawler, Regime
from ..timebase import seconds, to_ns
from .config import SimConfig
from .drives import RateDrive, StepsDrive
from .notices import Notices

if TYPE_CHECKING:
    from .goals import Feedback

Drive = RateDrive | StepsDrive


@dataclass(frozen=True)
class EventRow:
    """A slip event of one tick: leg (0-based) changed ``before`` -> ``after`` at stamp."""

    stamp_ns: int
    leg: int
    before: str
    after: str


@dataclass(slots=True)
class TickResult:
    """What one call produced, for the driver to publish."""

    stamp_ns: int
    legs: list[float]
    eps: list[float]
    rate: tuple[float, ...]
    tension: list[float]
    velocity: list[float]
    regime: Regime | None  # None when the state is not published
    events: list[EventRow] = field(default_factory=list)
    publish_state: bool = True
    publish_markers: bool = False
    clock_ns: int | None = None  # publish /clock at this time
    reset: bool = False
    reset_scope: str = ""  # what a reset reset: "state", "time" or "all"
    #: the tick's constant-rate pieces when there were several (a target reached, a knot):
    #: (rate, seconds) each, as the solver took them; published for an exact re-simulation
    pieces: list[tuple[tuple[float, ...], float]] | None = None
    epoch: int = 0  # time resets so far (stamps start again at 0 after each)
    stepped: tuple[str, int, int] | None = None  # a step request: (owner, done, total)
    feedback: tuple[str, Feedback] | None = None  # of a FollowJointTrajectory goal, by id


def take_events(crawler: Crawler, base_ns: int, t0: float) -> list[EventRow]:
    """The crawler's recorded events as rows stamped on the node clock, and clear them.

    The one place that reads ``crawler.events`` (rows with time, leg, before, after).
    """
    events = crawler.events
    if not events:
        return []
    rows = [EventRow(base_ns + to_ns(e.time - t0), int(e.leg), e.before.char, e.after.char)
            for e in events]
    events.clear()
    return rows


class Stepper:
    """The crawler and its drive; ``tick`` advances it to a new stamp."""

    def __init__(self, config: SimConfig, notices: Notices) -> None:
        self.config = config
        self.notices = notices
        self.crawler = Crawler(config.params, config.initial_eps, config.initial_legs)
        self._events = self.crawler.events  # a live view: per tick, only its length is read
        self.drive: Drive = RateDrive(self.zero())
        self.source = ""  # the topic (or interface) whose command is in force
        self.stamp_ns = 0  # the node-clock time of the last tick
        self.epoch = 0  # time resets so far
        self.last_command_ns: int | None = None
        self.last_arrival: int | None = None  # arrival stamp of the command in force
        self.watchdog_tripped = False
        self.last_marker_mono: int | None = None
        self.ticks = 0
        self.events_total = 0
        self.nonunique_ticks = 0
        self.accepted = 0
        self.superseded = 0

    def zero(self) -> tuple[float, ...]:
        """Zero rates for this crawler."""
        return (0.0,) * self.config.params.segments

    # -- commands ---------------------------------------------------------------------------

    def command(self, drive: Drive, now_ns: int, arrival: int | None, source: str = "") -> bool:
        """Take ``drive`` unless a command that arrived later is already in force.

        ``arrival``: when the command reached this process (the middleware's reception
        stamp), or None when the driver delivers commands in arrival order. Commands on
        different topics are ordered by it: the latest arrival wins, whatever order the
        callbacks run in. Returns False for a superseded command (counted, not applied).
        """
        if arrival is not None:
            if self.last_arrival is not None and arrival < self.last_arrival:
                self.superseded += 1
                return False
            self.last_arrival = arrival
        self.accepted += 1
        self.drive = drive
        self.source = source
        self.last_command_ns = now_ns
        if self.watchdog_tripped:
            self.watchdog_tripped = False
            self.notices.say("info", "commands are back; watchdog re-armed")
        return True

    def _applied(self, now_ns: int) -> Drive:
        """The drive of this tick: rates drop to zero when the watchdog trips."""
        cfg = self.config
        drive = self.drive
        if cfg.command_timeout > 0.0 and isinstance(drive, RateDrive) and any(drive.rate):
            last = self.last_command_ns
            if last is None or now_ns - last > to_ns(cfg.command_timeout):
                if not self.watchdog_tripped:
                    self.watchdog_tripped = True
                    self.notices.say("warn", f"no valid command for {cfg.command_timeout:g} "
                                             "s: rates set to zero, rest lengths held")
                drive = self.drive = RateDrive(self.zero())
        return drive

    # -- ticks ------------------------------------------------------------------------------

    def tick(self, end: int, mono_now: int, stepping: bool = False) -> TickResult:
        """Advance from ``stamp_ns`` to ``end`` under the drive; the state if it is published
        (every ``publish_every``-th tick, or when ``stepping``)."""
        # the hot path of every mode: each read here is paid per tick (see bench/node.py)
        cfg = self.config
        start = self.stamp_ns
        crawler = self.crawler
        drive = self.drive
        if cfg.command_timeout > 0.0 and type(drive) is RateDrive and any(drive.rate):
            drive = self._applied(end)
        before = crawler.legs  # a fresh list
        t0 = crawler.time
        # ns -> s as the recorded run is re-simulated (analysis.resimulate): bit-identical
        dt = seconds(end - start)
        if type(drive) is RateDrive:  # the common case, without the general machinery
            rate = drive.rate
            crawler.advance(rate, dt)
        else:
            eps0 = list(crawler.eps)
            pieces = drive.pieces(start, end, eps0)
            if len(pieces) <= 1:  # the tick's own dt, as resim takes it from the stamps
                rate = pieces[0][0] if pieces else self.zero()
                crawler.advance(rate, dt)
                pieces = []
            else:
                for piece_rate, duration in pieces:
                    crawler.advance(piece_rate, duration)
                # the mean rate over the tick (state/pieces has the exact ones)
                rate = tuple((b - a) / dt for a, b in zip(eps0, crawler.eps)) if dt > 0 \
                    else self.zero()
        self.ticks += 1
        if not crawler.unique_now:
            self.nonunique_ticks += 1
        self.stamp_ns = end
        if stepping or self.ticks % cfg.publish_every == 0:
            legs = crawler.legs
            velocity = ([(b - a) / dt for a, b in zip(before, legs)] if dt > 0
                        else [0.0] * len(before))
            res = self.state(end, legs, velocity, rate, mono_now)
        else:  # nothing of the state goes out: no copies
            res = TickResult(end, [], [], rate, [], [], None, publish_state=False)
        if type(drive) is not RateDrive and pieces and res.publish_state:
            res.pieces = pieces
            res.epoch = self.epoch
        if self._events:
            res.events = take_events(crawler, start, t0)
            self.events_total += len(res.events)
        return res

    def hold(self, end: int, mono_now: int) -> TickResult | None:
        """Zero rates from ``stamp_ns`` to ``end`` (wall mode: the paused wall time, booked
        as one tick at a resume); None if no time passed."""
        if end <= self.stamp_ns:
            return None
        self.crawler.advance(self.zero(), seconds(end - self.stamp_ns))
        self.stamp_ns = end
        return self.snapshot(end, self.zero(), mono_now, force=True)

    def reset(self, mono_now: int, state: bool = True) -> TickResult:
        """Rates zero and, with ``state``, back to the initial state (eps and legs exactly);
        the time is the caller's business. The state at this stamp, to publish."""
        if state:
            self.crawler.reset()
        self.drive = RateDrive(self.zero())
        self.source = "reset"
        res = self.snapshot(self.stamp_ns, self.zero(), mono_now, force=True)
        res.reset = True
        return res

    def snapshot(self, stamp: int, rate: tuple[float, ...], mono_now: int,
                 force: bool) -> TickResult:
        """The state at ``stamp`` with the legs at rest (the start, a reset, a hold)."""
        publish = force or self.ticks % self.config.publish_every == 0
        return self.state(stamp, self.crawler.legs, [0.0] * self.config.params.legs, rate,
                          mono_now if publish else None)

    def state(self, stamp: int, legs: list[float], velocity: list[float],
              rate: tuple[float, ...], mono_now: int | None) -> TickResult:
        """The crawler's state at ``stamp`` (``legs``: a fresh list of its legs); ``mono_now``:
        the monotonic time, for the marker throttle, or None if the state is not published."""
        c = self.crawler
        markers = False
        if mono_now is not None:
            last = self.last_marker_mono
            if last is None or mono_now - last >= self.config.marker_ns:
                self.last_marker_mono = mono_now
                markers = True
        # the crawler's lists are fresh copies already: no copies of copies
        return TickResult(stamp, legs, c.eps, rate, c.tension, velocity, c.regime,
                          publish_state=mono_now is not None, publish_markers=markers)
