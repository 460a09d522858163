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

from collections.abc import Callable, Sequence
from typing import TypeVar

from ..model import ModelError
from ..timebase import NS
from .clock import Clock
from .config import SimConfig
from .drives import RateDrive, StepsDrive, target, trajectory
from .notices import Notices, cut
from .pacer import Action, Pacer, RunState
from .stepper import EventRow, Stepper, TickResult, take_events

__all__ = ["Engine", "EventRow", "RunState", "TickResult", "take_events"]

T = TypeVar("T")
R = TypeVar("R")
#: A trajectory point as the driver hands it over: (time from start in ns, positions,
#: velocities, accelerations).
TrajectoryPoint = tuple[int, Sequence[float], Sequence[float], Sequence[float]]


class Engine:
    """The simulator without ROS; see the module docstring. Its parts: ``stepper`` (one
    tick: the crawler and its drive), ``pacer`` (when to tick: run state, pacing, the
    lock-step handshake), ``notices`` (log lines and rejection counts)."""

    def __init__(self, config: SimConfig, clock: Clock) -> None:
        self.config = config
        self.clock = clock
        self.notices = Notices(clock)
        self.stepper = Stepper(config, self.notices)
        self.pacer = Pacer(config, clock, self.notices)
        self.lockstep = self.pacer.lockstep
        self.sim_ns = 0
        self._status_window = (clock.now_ns(), 0)
        self._say_degenerate()

    # the parts' state, read by drivers and tests
    crawler = property(lambda self: self.stepper.crawler)
    drive = property(lambda self: self.stepper.drive)
    ticks = property(lambda self: self.stepper.ticks)
    accepted = property(lambda self: self.stepper.accepted)
    rejected = property(lambda self: self.notices.rejected)
    last_rejection = property(lambda self: self.notices.last_rejection)
    state = property(lambda self: self.pacer.state)
    answered = property(lambda self: self.pacer.answered)
    lockstep_timeouts = property(lambda self: self.pacer.lockstep_timeouts)
    stamp_ns = property(lambda self: self.stepper.stamp_ns)

    # -- time -------------------------------------------------------------------------------

    def node_now_ns(self) -> int:
        """The node clock: epoch time in wall mode, simulated time otherwise."""
        return self.clock.stamp_ns() if self.config.clock_mode == "wall" else self.sim_ns

    def wait_s(self) -> float:
        """Seconds until ``poll`` has something to do (inf: only a call can change that)."""
        return self.pacer.wait_s()

    def poll(self) -> TickResult | None:
        """Do what is due now: start, tick, or the lock-step timeout; None if nothing is."""
        action = self.pacer.due(self.sim_ns)
        if action is Action.NONE:
            return None
        if action is Action.START:
            return self._start()
        if action is Action.ASK_AGAIN:
            return self._ask_again()
        return self._tick()

    def set_controller(self, present: bool) -> None:
        """Lockstep: whether a controller is there (a /clock subscriber and a command
        publisher); without one, time holds."""
        self.pacer.set_controller(present)

    # -- commands ---------------------------------------------------------------------------

    def command_rate(self, data: Sequence[float], arrival: int | None = None) -> None:
        """An ``actuation/eps_rate`` command (raises ModelError, counted as a rejection).

        ``arrival``: see ``Stepper.command`` (the latest arrival wins across topics)."""
        self._accept(RateDrive(self._checked(self.config.check_rate, data)), arrival)

    def command_target(self, data: Sequence[float], arrival: int | None = None) -> None:
        """An ``actuation/eps`` target, driven at ``eps_rate_limit``."""
        goal = self._checked(self.config.check_target, data)
        self._accept(self._checked(lambda g: target(
            self.crawler.eps, g, self.config.eps_rate_limit, self.stepper.stamp_ns), goal),
            arrival)

    def command_trajectory(self, names: Sequence[str], points: Sequence[TrajectoryPoint],
                           stamp_ns: int, arrival: int | None = None) -> None:
        """An ``actuation/joint_trajectory`` (see ``drives.trajectory``)."""
        cfg = self.config

        def build(_: object) -> StepsDrive:
            return trajectory(names, points, stamp_ns, self.stepper.stamp_ns, self.crawler.eps,
                              cfg.max_eps_rate)
        self._accept(self._checked(build, None), arrival)

    def reject(self, reason: str) -> None:
        """Count a rejected command; log it while rejections are few (a count in a flood)."""
        self.notices.reject(reason)

    def flush_rejections(self) -> None:
        """Log how many rejections went unlogged in the last window."""
        self.notices.flush_rejections()

    def check_size(self, what: str, size: int) -> None:
        """Refuse a serialised command larger than the config allows (before it is parsed)."""
        limit = self.config.command_bytes(what)
        if size > limit:
            self.refuse(f"{what} of {size} bytes is larger than the limit of {limit} bytes "
                        f"(N = {self.config.segments})")

    def refuse(self, reason: str) -> None:
        """Reject a command the driver could not even read: counted, then ModelError."""
        self.reject(reason)
        raise ModelError("command", cut(reason))

    def _checked(self, check: Callable[[T], R], data: T) -> R:
        try:
            return check(data)
        except ModelError as e:
            self.reject(str(e))
            raise ModelError(e.field, cut(e.reason)) from None

    def _accept(self, drive: RateDrive | StepsDrive, arrival: int | None) -> None:
        if self.stepper.command(drive, self.node_now_ns(), arrival):
            self.pacer.answer()

    # -- services ---------------------------------------------------------------------------

    def pause(self, paused: bool) -> TickResult | None:
        """Pause (time stops) or resume; in wall mode a resume books the paused wall time
        as one zero-rate tick (returned, to publish)."""
        if not self.pacer.pause(paused) or self.config.clock_mode != "wall":
            return None
        return self.stepper.hold(self.clock.stamp_ns(), self.clock.now_ns())

    def step(self) -> tuple[bool, str, TickResult | None]:
        """One tick of 1/rate while paused (also in wall mode)."""
        if self.pacer.state is not RunState.PAUSED:
            return False, "not paused: pause first (~/pause true)", None
        self.pacer.started = True  # the initial state goes out first, then the step
        return True, "one tick", self._tick(stepping=True)

    def reset(self) -> TickResult:
        """Back to the initial state (time goes on); rates zero."""
        return self.stepper.reset(self.clock.now_ns())

    # -- parameters -------------------------------------------------------------------------

    def validate(self, values: dict[str, object]) -> SimConfig:
        """A full new parameter set -> the config it makes (ConfigError / ModelError)."""
        cfg = SimConfig.from_values(values)
        self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs, dry_run=True)
        return cfg

    def apply(self, cfg: SimConfig) -> None:
        """Adopt a validated config; a new rate or pace takes effect from the last tick."""
        self.crawler.reconfigure(cfg.params, cfg.initial_eps, cfg.initial_legs)
        self.config = self.stepper.config = cfg
        self.pacer.configure(cfg)
        self._say_degenerate()

    # -- diagnostics ------------------------------------------------------------------------

    def status(self) -> tuple[bool, str, dict[str, str]]:
        """(warn, message, key values) for /diagnostics; the tick rate since the last call."""
        cfg, st, pacer = self.config, self.stepper, self.pacer
        now = self.clock.now_ns()
        since, ticks = self._status_window
        self._status_window = (now, st.ticks)
        self.flush_rejections()
        watchdog = ("disabled" if cfg.command_timeout == 0 else
                    "tripped: rates zero" if st.watchdog_tripped else "ok")
        unique = self.crawler.unique_now
        if st.watchdog_tripped:
            message = watchdog
        elif not unique:
            message = "leg motion not unique"
        elif pacer.state is RunState.WAITING and self.lockstep:
            message = "waiting for a controller"
        else:
            message = pacer.state.value
        values = {
            "clock_mode": cfg.clock_mode, "state": pacer.state.value, "ticks": str(st.ticks),
            "sim_time": f"{self.crawler.time:.9g}",
            "paused": str(pacer.state is RunState.PAUSED).lower(),
            "command": st.drive.kind,
            "commands_accepted": str(st.accepted), "commands_rejected": str(self.rejected),
            "commands_superseded": str(st.superseded),
            "last_rejection": self.last_rejection, "watchdog": watchdog,
            "events_total": str(st.events_total),
            "unique": "yes" if self.crawler.unique else "no",
            "nonunique_ticks": str(st.nonunique_ticks),
            "lockstep_timeouts": str(pacer.lockstep_timeouts),
            "tick_rate_hz": f"{(st.ticks - ticks) * NS / max(now - since, 1):.1f}",
        }
        warn = st.watchdog_tripped or not unique or pacer.state is RunState.HOLDING
        return warn, message, values

    def notice(self, level: str, text: str) -> None:
        """Queue a line for the driver's log."""
        self.notices.say(level, text)

    def take_notices(self) -> list[tuple[str, str]]:
        """The queued log lines, oldest first."""
        return self.notices.take()

    # -- inside -----------------------------------------------------------------------------

    def _say_degenerate(self) -> None:
        for a, b in self.config.params.degenerate_ratios():
            self.notice("warn", f"F-/F+ = {b}/{a}: with {a} leg(s) sliding forward and {b} "
                                "backward every leg can sit on a bound; the leg motion is then "
                                "not unique (least-squares rule, state/regime says 'nonunique')")

    def _start(self) -> TickResult:
        self.pacer.started_now()
        st = self.stepper
        st.stamp_ns = self.clock.stamp_ns() if self.config.clock_mode == "wall" else 0
        return self._ask(st.snapshot(st.stamp_ns, st.zero(), self.clock.now_ns(), force=True))

    def _ask(self, res: TickResult) -> TickResult:
        if self.config.clock_mode != "wall":
            res.clock_ns = self.sim_ns
        self.pacer.asked()
        return res

    def _ask_again(self) -> TickResult:
        """Lockstep: /clock again at the same time, for a controller that was not there."""
        st = self.stepper
        res = st.snapshot(st.stamp_ns, self.crawler.eps_rate, self.clock.now_ns(), force=False)
        res.publish_state = False
        return self._ask(res)

    def _tick(self, stepping: bool = False) -> TickResult:
        cfg, st = self.config, self.stepper
        if cfg.clock_mode == "wall" and not stepping:
            end = max(self.clock.stamp_ns(), st.stamp_ns)
        else:
            end = st.stamp_ns + cfg.period_ns
        if cfg.clock_mode != "wall":
            self.sim_ns = end
        return self._ask(st.tick(end, self.pacer.ticked(), stepping))
