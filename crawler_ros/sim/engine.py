"""The simulation engine: clock modes, pacing, the lock-step handshake, watchdog,
pause / step / reset, commands and parameter changes, as a plain class. No ROS import.

A driver (the ROS node, or a test) calls ``poll()`` whenever it likes: the engine does what
is due at ``clock.now_ns()`` (start, a tick, a lock-step timeout) and returns a
``TickResult`` to publish, or None; ``wait_s()`` says how long until something is due, so
the driver can wait in bounded, interruptible slices. Commands, services and parameter
changes are method calls. The engine is not thread-safe: the driver serialises calls.

Clock modes: ``wall`` ticks on the wall clock (stamps are epoch time, each tick spans the
wall time since the last); ``sim`` steps simulated time by exactly 1/rate, paced at
``real_time_factor``; ``lockstep`` is sim plus a handshake: after each tick the engine asks
for ``/clock`` to be published and waits for the controller's answer (any command), then
ticks with it. Without a controller (the driver says so with ``set_controller``) lock-step
time holds, and the engine says so once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

from ..model import Crawler, ModelError, Regime
from ..timebase import NS, seconds, to_ns
from .clock import Clock
from .config import SimConfig
from .drives import RateDrive, StepsDrive, target, trajectory

#: Rejections reported one by one per second before they are summarised.
LOG_BURST = 20
#: A lock-step tick that fell this many paces behind does not race to catch up.
CATCH_UP = 10

Drive = RateDrive | StepsDrive


class RunState(Enum):
    """Where the engine is."""

    WAITING = "waiting for the start"  # lockstep: no controller yet / wall, sim: first poll
    RUNNING = "running"
    PAUSED = "paused"
    HOLDING = "holding: no controller"  # lockstep: the controller went away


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


def take_events(crawler: Crawler, base_ns: int, t0: float) -> list[EventRow]:
    """The crawler's recorded events as rows stamped on the node clock, and clear them.

    The one place that reads ``crawler.events`` (rows with time, leg, before, after).
    """
    events = crawler.events
    if not events:
        return []
    rows = [EventRow(base_ns + to_ns(e.time - t0), int(e.leg), e.before.char,
                     e.after.char) for e in events]
    events.clear()
    return rows


class Engine:
    """The simulator without ROS; see the module docstring."""

    def __init__(self, config: SimConfig, clock: Clock) -> None:
        self.config = config
        self.clock = clock
        self.crawler = Crawler(config.params, config.initial_eps, config.initial_legs)
        self._events = self.crawler.events  # a live view: per tick, only its length is read
        self.lockstep = config.clock_mode == "lockstep"
        self.state = RunState.PAUSED if config.start_paused else RunState.WAITING
        self.started = False  # the initial state went out
        self.drive: Drive = RateDrive(self._zero())
        self.stamp_ns = 0  # the node-clock time of the last tick
        self.sim_ns = 0
        self.last_tick_mono = clock.now_ns()
        self.next_due = self.last_tick_mono
        self.last_command_ns: int | None = None
        self.watchdog_tripped = False
        self.controller = not self.lockstep
        self.answered = False  # lockstep: the controller answered the last /clock
        self.asked_mono = 0  # lockstep: when the last /clock went out
        self.said_waiting = False
        self.last_marker_mono: int | None = None
        self.ticks = 0
        self.events_total = 0
        self.nonunique_ticks = 0
        self.lockstep_timeouts = 0
        self.accepted = 0
        self.rejected = 0
        self.last_rejection = ""
        self._burst = (0, 0, 0)  # rejections: window start, in window, suppressed
        self.notices: list[tuple[str, str]] = []  # (level, text) for the driver's log
        self._status_window = (clock.now_ns(), 0)
        self._say_degenerate()

    # -- time -------------------------------------------------------------------------------

    def node_now_ns(self) -> int:
        """The node clock: epoch time in wall mode, simulated time otherwise."""
        return self.clock.stamp_ns() if self.config.clock_mode == "wall" else self.sim_ns

    def wait_s(self) -> float:
        """Seconds until ``poll`` has something to do (inf: only a call can change that)."""
        now = self.clock.now_ns()
        if self.state in (RunState.PAUSED, RunState.HOLDING):
            return float("inf")
        if self.state is RunState.WAITING:
            return 0.0 if self.controller else float("inf")
        if self.lockstep and not self.answered:
            if not self.controller:
                return 0.0  # poll says so and holds
            return max(0.0, seconds(self.asked_mono + to_ns(self.config.lockstep_timeout) - now))
        return max(0.0, seconds(self.next_due - now))

    def poll(self) -> TickResult | None:
        """Do what is due now: start, tick, or the lock-step timeout; None if nothing is."""
        if self.state is RunState.RUNNING and not self.lockstep:  # the hot path
            return self._tick() if self.clock.now_ns() >= self.next_due else None
        if self.state is RunState.WAITING:
            if not self.controller:
                self._say_waiting()
                return None
            return self._start()
        if self.state is RunState.HOLDING:
            if not self.controller:
                return None
            self.state = RunState.RUNNING
            self.notice("info", "a controller is back: lockstep goes on")
            return self._ask_again()
        if self.state is not RunState.RUNNING:
            return None
        now = self.clock.now_ns()
        if self.lockstep and not self.answered:
            if not self.controller:
                self.state = RunState.HOLDING
                self._say_waiting()
                return None
            if now - self.asked_mono < to_ns(self.config.lockstep_timeout):
                return None
            self.lockstep_timeouts += 1
            if self.lockstep_timeouts == 1 or now - self._last_timeout_note >= NS:
                self._last_timeout_note = now
                self.notice("warn", f"lockstep: no command within "
                                    f"{self.config.lockstep_timeout:g} s of clock "
                                    f"t={seconds(self.sim_ns):.9g}; going on with the last "
                                    "command")
            return self._tick()
        if now < self.next_due:
            return None
        return self._tick()

    _last_timeout_note = 0

    def set_controller(self, present: bool) -> None:
        """Lockstep: whether a controller is there (a /clock subscriber and a command
        publisher); without one, time holds."""
        if present and not self.controller:
            self.said_waiting = False
        self.controller = present or not self.lockstep

    # -- commands ---------------------------------------------------------------------------

    def command_rate(self, data: Sequence[float]) -> None:
        """An ``actuation/eps_rate`` command (raises ModelError, counted as a rejection)."""
        self._accept(RateDrive(self._checked(self.config.check_rate, data)))

    def command_target(self, data: Sequence[float]) -> None:
        """An ``actuation/eps`` target, driven at ``eps_rate_limit``."""
        goal = self._checked(self.config.check_target, data)
        self._accept(self._checked(lambda g: target(
            self.crawler.eps, g, self.config.eps_rate_limit, self.stamp_ns), goal))

    def command_trajectory(self, names: Sequence[str], points: Sequence[tuple[
            int, Sequence[float], Sequence[float], Sequence[float]]], stamp_ns: int) -> None:
        """An ``actuation/joint_trajectory`` (see ``drives.trajectory``)."""
        cfg = self.config

        def build(_: object) -> StepsDrive:
            return trajectory(names, points, stamp_ns, self.stamp_ns, self.crawler.eps,
                              cfg.max_eps_rate)
        self._accept(self._checked(build, None))

    def reject(self, reason: str) -> None:
        """Count a rejected command; log it while rejections are few (a count in a flood)."""
        self.rejected += 1
        self.last_rejection = reason
        now = self.clock.now_ns()
        start, count, suppressed = self._burst
        if now - start >= NS:
            self.flush_rejections()
            start, count, suppressed = now, 0, self._burst[2]
        count += 1
        if count <= LOG_BURST:
            self.notice("warn", f"rejected command: {reason}")
        else:
            suppressed += 1
        self._burst = (start, count, suppressed)

    def flush_rejections(self) -> None:
        """Log how many rejections went unlogged in the last window."""
        start, count, suppressed = self._burst
        if suppressed:
            self.notice("warn", f"rejected {suppressed} more commands in the last second "
                                f"(last: {self.last_rejection})")
            self._burst = (start, count, 0)

    def check_size(self, what: str, size: int) -> None:
        """Refuse a serialised command larger than the config allows (before it is parsed)."""
        limit = self.config.command_bytes(what)
        if size > limit:
            self.refuse(f"{what} of {size} bytes is larger than the limit of {limit} bytes "
                        f"(N = {self.config.segments})")

    def refuse(self, reason: str) -> None:
        """Reject a command the driver could not even read: counted, then ModelError."""
        self.reject(reason)
        raise ModelError("command", reason)

    def _checked(self, check, data):  # type: ignore[no-untyped-def]
        try:
            return check(data)
        except ModelError as e:
            self.reject(str(e))
            raise

    def _accept(self, drive: Drive) -> None:
        self.accepted += 1
        self.drive = drive
        self.last_command_ns = self.node_now_ns()
        if self.watchdog_tripped:
            self.watchdog_tripped = False
            self.notice("info", "commands are back; watchdog re-armed")
        if self.lockstep:
            self.answered = True
            self.said_waiting = False

    # -- services ---------------------------------------------------------------------------

    def pause(self, paused: bool) -> TickResult | None:
        """Pause (time stops) or resume; in wall mode a resume books the paused wall time
        as one zero-rate tick (returned, to publish)."""
        if paused:
            self.state = RunState.PAUSED
            return None
        if self.state is not RunState.PAUSED:
            return None
        if not self.started:
            self.state = RunState.WAITING
            return None
        self.state = RunState.RUNNING
        now = self.clock.now_ns()
        self.next_due = now + self.config.pace_ns
        if self.lockstep and not self.answered:
            self.asked_mono = now  # the timeout counts from the resume
        if self.config.clock_mode != "wall":
            return None
        now = self.clock.stamp_ns()
        if now <= self.stamp_ns:
            return None
        start = self.stamp_ns
        self.crawler.advance(self._zero(), seconds(now - start))
        self.stamp_ns = now
        return self._result(now, [0.0] * self.config.params.legs, self._zero(), force=True)

    def step(self) -> tuple[bool, str, TickResult | None]:
        """One tick of 1/rate while paused (also in wall mode)."""
        if self.state is not RunState.PAUSED:
            return False, "not paused: pause first (~/pause true)", None
        if not self.started:
            self.started = True  # the initial state goes out first, then the step
        return True, "one tick", self._tick(stepping=True)

    def reset(self) -> TickResult:
        """Back to the initial state (time goes on); rates zero."""
        self.crawler.reset()
        self.drive = RateDrive(self._zero())
        res = self._result(self.stamp_ns, [0.0] * self.config.params.legs, self._zero(),
                           force=True)
        res.reset = True
        return res

    # -- parameters -------------------------------------------------------------------------

    def validate(self, values: dict[str, object]) -> SimConfig:
        """A full new parameter set -> the config it makes (ConfigError / ModelError)."""
        cfg = SimConfig.from_values(values)
        self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs, dry_run=True)
        return cfg

    def apply(self, cfg: SimConfig) -> None:
        """Adopt a validated config; a new rate or pace takes effect from the last tick."""
        self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs)
        self.config = cfg
        self.next_due = self.last_tick_mono + cfg.pace_ns
        self._say_degenerate()

    # -- diagnostics ------------------------------------------------------------------------

    def status(self) -> tuple[bool, str, dict[str, str]]:
        """(warn, message, key values) for /diagnostics; the tick rate since the last call."""
        cfg = self.config
        now = self.clock.now_ns()
        since, ticks = self._status_window
        self._status_window = (now, self.ticks)
        self.flush_rejections()
        watchdog = ("disabled" if cfg.command_timeout == 0 else
                    "tripped: rates zero" if self.watchdog_tripped else "ok")
        unique = self.crawler.unique_now
        if self.watchdog_tripped:
            message = watchdog
        elif not unique:
            message = "leg motion not unique"
        elif self.state is RunState.WAITING and self.lockstep:
            message = "waiting for a controller"
        else:
            message = self.state.value
        values = {
            "clock_mode": cfg.clock_mode, "state": self.state.value, "ticks": str(self.ticks),
            "sim_time": f"{self.crawler.time:.9g}",
            "paused": str(self.state is RunState.PAUSED).lower(),
            "command": self.drive.kind,
            "commands_accepted": str(self.accepted), "commands_rejected": str(self.rejected),
            "last_rejection": self.last_rejection, "watchdog": watchdog,
            "events_total": str(self.events_total),
            "unique": "yes" if self.crawler.unique else "no",
            "nonunique_ticks": str(self.nonunique_ticks),
            "lockstep_timeouts": str(self.lockstep_timeouts),
            "tick_rate_hz": f"{(self.ticks - ticks) * NS / max(now - since, 1):.1f}",
        }
        warn = self.watchdog_tripped or not unique or self.state is RunState.HOLDING
        return warn, message, values

    def notice(self, level: str, text: str) -> None:
        """Queue a line for the driver's log."""
        self.notices.append((level, text))

    def take_notices(self) -> list[tuple[str, str]]:
        """The queued log lines, oldest first."""
        out, self.notices = self.notices, []
        return out

    # -- inside -----------------------------------------------------------------------------

    def _zero(self) -> tuple[float, ...]:
        return (0.0,) * self.config.params.segments

    def _say_degenerate(self) -> None:
        for a, b in self.config.params.degenerate_ratios():
            self.notice("warn", f"F-/F+ = {b}/{a}: with {a} leg(s) sliding forward and {b} "
                                "backward every leg can sit on a bound; the leg motion is then "
                                "not unique (least-squares rule, state/regime says 'nonunique')")

    def _say_waiting(self) -> None:
        if not self.said_waiting:
            self.said_waiting = True
            self.notice("warn", "lockstep: waiting for a controller on actuation/eps_rate "
                                "(or actuation/eps, actuation/joint_trajectory) and /clock; "
                                f"time holds at t={seconds(self.sim_ns):.9g}")

    def _start(self) -> TickResult:
        self.state = RunState.RUNNING
        self.started = True
        now = self.clock.now_ns()
        self.last_tick_mono = now
        self.next_due = now + self.config.pace_ns
        self.stamp_ns = self.clock.stamp_ns() if self.config.clock_mode == "wall" else 0
        res = self._result(self.stamp_ns, [0.0] * self.config.params.legs, self._zero(),
                           force=True)
        return self._ask(res)

    def _ask(self, res: TickResult) -> TickResult:
        if self.config.clock_mode != "wall":
            res.clock_ns = self.sim_ns
        if self.lockstep:
            self.answered = False
            self.asked_mono = self.clock.now_ns()
        return res

    def _ask_again(self) -> TickResult:
        """Lockstep: /clock again at the same time, for a controller that was not there."""
        res = self._result(self.stamp_ns, [0.0] * self.config.params.legs,
                           self.crawler.eps_rate, force=False)
        res.publish_state = False
        return self._ask(res)

    def _applied(self, now_ns: int) -> Drive:
        """The drive of this tick: rates drop to zero when the watchdog trips."""
        cfg = self.config
        drive = self.drive
        if cfg.command_timeout > 0.0 and isinstance(drive, RateDrive) and any(drive.rate):
            last = self.last_command_ns
            if last is None or now_ns - last > to_ns(cfg.command_timeout):
                if not self.watchdog_tripped:
                    self.watchdog_tripped = True
                    self.notice("warn", f"no valid command for {cfg.command_timeout:g} s: "
                                        "rates set to zero, rest lengths held")
                drive = self.drive = RateDrive(self._zero())
        return drive

    def _tick(self, stepping: bool = False) -> TickResult:
        # the hot path of every mode: each read here is paid per tick (see bench/node.py)
        cfg = self.config
        start = self.stamp_ns
        wall = cfg.clock_mode == "wall"
        if wall and not stepping:
            end = max(self.clock.stamp_ns(), start)
        else:
            end = start + cfg.period_ns
        if not wall:
            self.sim_ns = end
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
            for piece_rate, duration in pieces:
                crawler.advance(piece_rate, duration)
            if len(pieces) == 1:
                rate = pieces[0][0]
            elif dt > 0:  # the mean rate over the tick
                rate = tuple((b - a) / dt for a, b in zip(eps0, crawler.eps))
            else:
                rate = self._zero()
        self.ticks += 1
        if not crawler.unique_now:
            self.nonunique_ticks += 1
        self.stamp_ns = end
        now = self.clock.now_ns()
        pace = cfg.pace_ns
        self.last_tick_mono = now
        self.next_due = max(self.next_due, now - CATCH_UP * pace) + pace
        if stepping or self.ticks % cfg.publish_every == 0:
            legs = crawler.legs
            velocity = ([(b - a) / dt for a, b in zip(before, legs)] if dt > 0
                        else [0.0] * len(before))
            res = self._state(end, legs, velocity, rate, now)
        else:  # nothing of the state goes out: no copies
            res = TickResult(end, [], [], rate, [], [], None, publish_state=False)
        if self._events:
            res.events = take_events(crawler, start, t0)
            self.events_total += len(res.events)
        return self._ask(res)

    def _result(self, stamp: int, velocity: list[float], rate: tuple[float, ...],
                force: bool) -> TickResult:
        publish = force or self.ticks % self.config.publish_every == 0
        return self._state(stamp, self.crawler.legs, velocity, rate,
                           self.clock.now_ns() if publish else None)

    def _state(self, stamp: int, legs: list[float], velocity: list[float],
               rate: tuple[float, ...], now: int | None) -> TickResult:
        """The crawler's state at ``stamp`` (``legs``: a fresh list of its legs); ``now``:
        the monotonic time, for the marker throttle, or None if the state is not published."""
        c = self.crawler
        markers = False
        if now is not None:
            last = self.last_marker_mono
            if last is None or now - last >= self.config.marker_ns:
                self.last_marker_mono = now
                markers = True
        # the crawler's lists are fresh copies already: no copies of copies
        return TickResult(stamp, legs, c.eps, rate, c.tension, velocity, c.regime,
                          publish_state=now is not None, publish_markers=markers)
