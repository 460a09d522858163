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

from .. import dialect
from ..model import ModelError
from ..oneline import cut
from ..timebase import NS, seconds
from . import control
from .clock import Clock
from .config import SimConfig
from .control import Outcome, Scope, SimState
from .drives import RateDrive, StepsDrive, target, trajectory
from .goals import INVALID_GOAL, SUCCESSFUL, GoalError, GoalRequest, TrajectoryGoal
from .notices import Notices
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
        self.stopped = config.start_paused  # paused and reset: nothing happened since
        self.quitting = False
        self.goal: TrajectoryGoal | None = None  # the FollowJointTrajectory goal in force
        self.goal_outcomes: dict[str, Outcome] = {}  # finished goals, until their owner reads
        self.stepping: tuple[str, int, int] | None = None  # (owner, done, total)
        self.step_outcomes: dict[str, Outcome] = {}  # finished step requests, likewise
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
        if action is Action.STEP:
            return self._step_tick()
        return self._tick()

    def set_controller(self, present: bool) -> None:
        """Lockstep: whether a controller is there (a /clock subscriber and a command
        publisher); without one, time holds."""
        self.pacer.set_controller(present)

    # -- commands ---------------------------------------------------------------------------

    def command_rate(self, data: Sequence[float], arrival: int | None = None) -> None:
        """An ``actuation/eps_rate`` command (raises ModelError, counted as a rejection).

        ``arrival``: see ``Stepper.command`` (the latest arrival wins across topics)."""
        self._accept(RateDrive(self._checked(self.config.check_rate, data)), arrival,
                     dialect.EPS_RATE)

    def command_target(self, data: Sequence[float], arrival: int | None = None) -> None:
        """An ``actuation/eps`` target, driven at ``eps_rate_limit``."""
        goal = self._checked(self.config.check_target, data)
        self._accept(self._checked(lambda g: target(
            self.crawler.eps, g, self.config.eps_rate_limit, self.stepper.stamp_ns), goal),
            arrival, dialect.EPS_TARGET)

    def command_trajectory(self, names: Sequence[str], points: Sequence[TrajectoryPoint],
                           stamp_ns: int, arrival: int | None = None) -> None:
        """An ``actuation/joint_trajectory`` (see ``drives.trajectory``)."""
        cfg = self.config

        def build(_: object) -> StepsDrive:
            return trajectory(names, points, stamp_ns, self.stepper.stamp_ns, self.crawler.eps,
                              cfg.max_eps_rate)
        self._accept(self._checked(build, None), arrival, dialect.JOINT_TRAJECTORY)

    def command_joints(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], efforts: Sequence[float],
                       arrival: int | None = None) -> None:
        """A ``joint_commands`` JointState (topic_based_ros2_control's contract): positions
        are eps targets approached at eps_rate_limit; without positions, velocities are
        rates (held, watchdog); see ``SimConfig.check_joint_command``."""
        cfg = self.config

        def build(_: object) -> RateDrive | StepsDrive:
            goal, rate = cfg.check_joint_command(names, positions, velocities, efforts,
                                                 self.crawler.eps)
            if goal is not None:
                return target(self.crawler.eps, goal, cfg.eps_rate_limit,
                              self.stepper.stamp_ns)
            return RateDrive(rate)
        self._accept(self._checked(build, None), arrival, dialect.JOINT_COMMANDS)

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

    def _accept(self, drive: RateDrive | StepsDrive, arrival: int | None, source: str,
                answer: bool = True) -> bool:
        """Put ``drive`` in force (unless a later arrival is); a topic command is also the
        lock-step controller's answer (``answer``), a goal, a cancel or a hold are not."""
        if not self.stepper.command(drive, self.node_now_ns(), arrival, source):
            return False
        if answer:
            self.pacer.answer()
        if self.goal is not None and source != dialect.FOLLOW_JOINT_TRAJECTORY:
            self.goal.taken_over(source, self.stepper.stamp_ns)
        return True

    # -- FollowJointTrajectory --------------------------------------------------------------

    def follow_trajectory(self, goal_id: str, request: GoalRequest,
                          arrival: int | None = None) -> Outcome | None:
        """A FollowJointTrajectory goal: None once it drives eps (it preempts the goal in
        force, which ends INVALID_GOAL as the controller's does), or the Outcome that ends it
        at once (the controller's error codes). ``arrival`` orders it among the commands."""
        st = self.stepper
        try:
            goal = TrajectoryGoal.accept(goal_id, request, self.crawler.eps, st.stamp_ns,
                                         self.config.max_eps_rate)
        except GoalError as e:
            self.notices.say("warn", f"FollowJointTrajectory goal refused: {cut(e.text)}")
            return Outcome(e.code, cut(e.text))
        if self.goal is not None:
            self._end_goal(Outcome(INVALID_GOAL, f"preempted by goal {goal_id} at "
                                                 f"t={seconds(st.stamp_ns):.9g} s"))
        if not self._accept(goal.drive, arrival, dialect.FOLLOW_JOINT_TRAJECTORY, False):
            return Outcome(INVALID_GOAL, "a command that arrived later is already in force")
        self.goal = goal
        return None

    def cancel_goal(self, goal_id: str, arrival: int | None = None) -> bool:
        """Cancel the goal ``goal_id`` if it is in force: eps holds where it is (zero rates,
        as the controller holds position). False if it is not in force."""
        if self.goal is None or self.goal.goal_id != goal_id:
            return False
        stamp = self.stepper.stamp_ns
        self._end_goal(Outcome(SUCCESSFUL, f"canceled at t={seconds(stamp):.9g} s: eps held"))
        self._accept(RateDrive(self.stepper.zero()), arrival, "cancel", False)
        return True

    def _end_goal(self, outcome: Outcome) -> None:
        if self.goal is not None:
            self.goal_outcomes[self.goal.goal_id] = outcome
            self.goal = None

    # -- stepping ---------------------------------------------------------------------------

    def begin_steps(self, steps: int, owner: str) -> Outcome:
        """Ask for ``steps`` ticks while paused (StepSimulation, SimulateSteps, ~/step): OK
        once they are under way (``step_outcomes[owner]`` says when they are done, at once
        for 0), else why not (not paused: RESULT_OPERATION_FAILED, as the definitions say)."""
        if self.pacer.state is not RunState.PAUSED or self.quitting:
            return Outcome(control.OPERATION_FAILED, "not paused: pause first "
                                                     "(SetSimulationState PAUSED, ~/pause true)")
        if self.stepping is not None:
            owner_, done, total = self.stepping
            return Outcome(control.INCORRECT_STATE, f"already stepping: {total - done} of "
                                                    f"{total} steps of another request left")
        bad = control.check_steps(steps, self.stepper.stamp_ns, self.config.period_ns)
        if bad is not None:
            return bad
        if steps == 0:
            self.step_outcomes[owner] = Outcome(control.OK, "0 steps: nothing to do")
            return Outcome(control.OK)
        self.stepping = (owner, 0, steps)
        self.pacer.steps_left = steps
        return Outcome(control.OK)

    def cancel_steps(self, owner: str, why: str = "canceled") -> int:
        """End the step request of ``owner`` at this tick boundary; the steps made."""
        if self.stepping is None or self.stepping[0] != owner:
            return 0
        _owner, done, total = self.stepping
        self._end_steps(Outcome(control.OK if why == "canceled" else control.OPERATION_FAILED,
                                f"{why} after {done} of {total} steps"))
        return done

    def _end_steps(self, outcome: Outcome) -> None:
        if self.stepping is not None:
            self.step_outcomes[self.stepping[0]] = outcome
            self.stepping = None
            self.pacer.steps_left = 0

    def _step_tick(self) -> TickResult:
        self.pacer.started = True  # a run that never started begins with these steps
        res = self._tick(stepping=True)
        if self.stepping is not None:
            owner, done, total = self.stepping
            done += 1
            res.stepped = (owner, done, total)
            self.stepping = (owner, done, total)
            self.pacer.steps_left = total - done
            if done == total:
                self._end_steps(Outcome(control.OK, f"{total} steps"))
        return res

    # -- services ---------------------------------------------------------------------------

    def pause(self, paused: bool) -> TickResult | None:
        """Pause (time stops) or resume; in wall mode a resume books the paused wall time
        as one zero-rate tick (returned, to publish). A resume ends a step request."""
        if not paused:
            self.stopped = False
            if self.stepping:
                self.cancel_steps(self.stepping[0], "interrupted: playing")
        if not self.pacer.pause(paused) or self.config.clock_mode != "wall":
            return None
        return self.stepper.hold(self.clock.stamp_ns(), self.clock.now_ns())

    def step(self) -> tuple[bool, str, TickResult | None]:
        """One tick of 1/rate while paused (also in wall mode), now if it is due (in lockstep
        it may wait for the controller's answer: then ``poll`` makes it)."""
        outcome = self.begin_steps(1, "step")
        if not outcome.ok:
            return False, outcome.message, None
        tick = self.poll()
        self.step_outcomes.pop("step", None)
        return True, "one tick", tick

    def sim_state(self) -> SimState:
        """The simulation_interfaces state: PLAYING while running (or waiting for its start,
        or holding without a lock-step controller), PAUSED, STOPPED (paused and reset)."""
        if self.quitting:
            return SimState.QUITTING
        if self.pacer.state is RunState.PAUSED:
            return SimState.STOPPED if self.stopped else SimState.PAUSED
        return SimState.PLAYING

    def set_state(self, target: int) -> tuple[Outcome, list[TickResult]]:
        """SetSimulationState: the outcome and what to publish. QUITTING pauses and sets
        ``quitting``: the driver ends the node (cleanly: nothing more is simulated)."""
        move = control.transition(self.sim_state(), target)
        if isinstance(move, Outcome):
            return move, []
        out: list[TickResult] = []
        if move.quit:
            self.pause(True)
            self.quitting = True
            self._end_goal(Outcome(INVALID_GOAL, "the simulator is quitting"))
            if self.stepping:
                self.cancel_steps(self.stepping[0], "interrupted: quitting")
            return Outcome(control.OK), out
        if move.pause:
            self.pause(True)
        else:
            tick = self.pause(False)
            if tick is not None:
                out.append(tick)
        if move.reset:
            if self.stepping:
                self.cancel_steps(self.stepping[0], "interrupted: stopped")
            out.append(self.reset(Scope(self.config.clock_mode != "wall", True)))
            self.stopped = True
        return Outcome(control.OK), out

    def reset(self, scope: Scope = control.STATE_ONLY) -> TickResult:
        """Reset ``scope``: the state (eps and legs back to their initial values exactly),
        time (sim and lockstep: back to 0, /clock 0 goes out; the next lock-step tick waits
        for the answer to it), or both. Rates go to zero and a goal in force ends; a step
        request goes on from the reset state. The state after it, to publish."""
        st = self.stepper
        self._end_goal(Outcome(INVALID_GOAL, f"the simulation was reset ({scope.name})"))
        timed = scope.time and self.config.clock_mode != "wall"
        if timed:
            if st.stamp_ns > 0:
                st.epoch += 1
            self.sim_ns = st.stamp_ns = 0
            st.last_command_ns = None
        res = st.reset(self.clock.now_ns(), state=scope.state)
        res.reset_scope = scope.name
        res.epoch = st.epoch
        if self.pacer.state is RunState.PAUSED and scope.state and \
                (timed or self.config.clock_mode == "wall"):
            self.stopped = True
        return self._ask(res) if timed else res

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
        self.stopped = False
        res = st.tick(end, self.pacer.ticked(), stepping)
        if self.goal is not None:
            self._check_goal(res)
        return self._ask(res)

    def _check_goal(self, res: TickResult) -> None:
        goal, st = self.goal, self.stepper
        assert goal is not None
        feedback, outcome = goal.check(res.stamp_ns, st.crawler.eps, st.drive.rate_at(
            res.stamp_ns))
        res.feedback = (goal.goal_id, feedback)
        if outcome is None:
            return
        self._end_goal(outcome)
        if outcome.code != SUCCESSFUL and st.source == dialect.FOLLOW_JOINT_TRAJECTORY:
            self._accept(RateDrive(st.zero()), None, "hold", False)  # as the controller does
