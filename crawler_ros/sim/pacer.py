"""When the engine ticks: the run state, pacing on the monotonic clock, and the lock-step
handshake (ask with ``/clock``, wait for the controller's answer or a timeout). No ROS import.

The pacer decides and keeps time; it never touches the crawler (``stepper``) and never
formats a message beyond its own waiting notices.
"""

from __future__ import annotations

from enum import Enum

from ..timebase import seconds, to_ns
from .clock import Clock
from .config import SimConfig
from .notices import Notices

#: A lock-step tick that fell this many paces behind does not race to catch up.
CATCH_UP = 10


class RunState(Enum):
    """Where the engine is."""

    WAITING = "waiting for the start"  # lockstep: no controller yet / wall, sim: first poll
    RUNNING = "running"
    PAUSED = "paused"
    HOLDING = "holding: no controller"  # lockstep: the controller went away


class Action(Enum):
    """What ``Pacer.due`` says is to be done now."""

    NONE = 0
    START = 1  # publish the initial state (and /clock 0)
    TICK = 2
    LATE_TICK = 3  # lockstep: no answer within lockstep_timeout, tick with the last command
    ASK_AGAIN = 4  # lockstep: /clock again at the same time, for a controller that is back
    STEP = 5  # paused: one of the ticks a step request asked for


class Pacer:
    """The run state and the due times of one engine."""

    def __init__(self, config: SimConfig, clock: Clock, notices: Notices) -> None:
        self.config = config
        self.clock = clock
        self.notices = notices
        self.lockstep = config.clock_mode == "lockstep"
        self.state = RunState.PAUSED if config.start_paused else RunState.WAITING
        self.started = False  # the initial state went out
        now = clock.now_ns()
        self.last_tick_mono = now
        self.next_due = now
        self.controller = not self.lockstep
        self.answered = False  # lockstep: the controller answered the last /clock
        self.awaiting = False  # lockstep: a /clock went out and is not answered yet
        self.steps_left = 0  # paused: ticks a step request still asks for
        self.asked_mono = 0  # lockstep: when the last /clock went out
        self.lockstep_timeouts = 0
        self._last_timeout_note = 0

    def configure(self, config: SimConfig) -> None:
        """A new config: a new rate or pace takes effect from the last tick."""
        self.config = config
        self.next_due = self.last_tick_mono + config.pace_ns

    # -- deciding --------------------------------------------------------------------------

    def due(self, sim_ns: int) -> Action:
        """What is to be done at ``clock.now_ns()`` (``sim_ns``: for the timeout notice)."""
        if self.state is RunState.RUNNING and not self.lockstep:  # the hot path
            return Action.TICK if self.clock.now_ns() >= self.next_due else Action.NONE
        if self.state is RunState.WAITING:
            if not self.controller:
                self.say_waiting(sim_ns)
                return Action.NONE
            return Action.START
        if self.state is RunState.HOLDING:
            if not self.controller:
                return Action.NONE
            self.state = RunState.RUNNING
            self.notices.say("info", "a controller is back: lockstep goes on")
            return Action.ASK_AGAIN
        if self.state is RunState.PAUSED:
            return self._step_due(sim_ns) if self.steps_left else Action.NONE
        if self.state is not RunState.RUNNING:
            return Action.NONE
        now = self.clock.now_ns()
        if self.lockstep and not self.answered:
            if not self.controller:
                self.state = RunState.HOLDING
                self.say_waiting(sim_ns)
                return Action.NONE
            if now - self.asked_mono < to_ns(self.config.lockstep_timeout):
                return Action.NONE
            self.lockstep_timeouts += 1
            if self.lockstep_timeouts == 1 or now - self._last_timeout_note >= 1_000_000_000:
                self._last_timeout_note = now
                self.notices.say("warn", f"lockstep: no command within "
                                         f"{self.config.lockstep_timeout:g} s of clock "
                                         f"t={seconds(sim_ns):.9g}; going on with the last "
                                         "command")
            return Action.LATE_TICK
        return Action.TICK if now >= self.next_due else Action.NONE

    def _step_due(self, sim_ns: int) -> Action:
        """Paused with steps to make: at once, as fast as possible; in lockstep each step
        waits, as a running tick does, for the controller's answer to the last /clock (or
        lockstep_timeout); without a controller there is no one to wait for."""
        if not (self.lockstep and self.controller and self.awaiting):
            return Action.STEP
        if self.clock.now_ns() - self.asked_mono < to_ns(self.config.lockstep_timeout):
            return Action.NONE
        self.lockstep_timeouts += 1
        self.notices.say("warn", f"lockstep: no command within {self.config.lockstep_timeout:g}"
                                 f" s of clock t={seconds(sim_ns):.9g} while stepping; going on "
                                 "with the last command")
        return Action.STEP

    def wait_s(self) -> float:
        """Seconds until ``due`` has something to do (inf: only a call can change that)."""
        now = self.clock.now_ns()
        if self.state is RunState.PAUSED and self.steps_left:
            if not (self.lockstep and self.controller and self.awaiting):
                return 0.0
            return max(0.0, seconds(self.asked_mono + to_ns(self.config.lockstep_timeout)
                                    - now))
        if self.state in (RunState.PAUSED, RunState.HOLDING):
            return float("inf")
        if self.state is RunState.WAITING:
            return 0.0 if self.controller else float("inf")
        if self.lockstep and not self.answered:
            if not self.controller:
                return 0.0  # due() says so and holds
            return max(0.0, seconds(self.asked_mono + to_ns(self.config.lockstep_timeout)
                                    - now))
        return max(0.0, seconds(self.next_due - now))

    # -- what happened ---------------------------------------------------------------------

    def started_now(self) -> None:
        """The initial state went out: running from now on."""
        self.state = RunState.RUNNING
        self.started = True
        now = self.clock.now_ns()
        self.last_tick_mono = now
        self.next_due = now + self.config.pace_ns

    def ticked(self) -> int:
        """A tick was made: the next one is due a pace later. Returns the monotonic now."""
        now = self.clock.now_ns()
        pace = self.config.pace_ns
        self.last_tick_mono = now
        self.next_due = max(self.next_due, now - CATCH_UP * pace) + pace
        return now

    def asked(self) -> None:
        """Lockstep: /clock went out; the next tick waits for the controller's answer."""
        if self.lockstep:
            self.answered = False
            self.awaiting = True
            self.asked_mono = self.clock.now_ns()

    def answer(self) -> None:
        """Lockstep: the controller answered (any accepted command)."""
        if self.lockstep:
            self.answered = True
            self.awaiting = False
            self.notices.rearm("waiting")

    def set_controller(self, present: bool) -> None:
        """Lockstep: whether a controller is there; without one, time holds."""
        if present and not self.controller:
            self.notices.rearm("waiting")
        self.controller = present or not self.lockstep

    def pause(self, paused: bool) -> bool:
        """Pause or resume; True when a run that had started resumes now."""
        if paused:
            self.state = RunState.PAUSED
            return False
        if self.state is not RunState.PAUSED:
            return False
        if not self.started:
            self.state = RunState.WAITING
            return False
        self.state = RunState.RUNNING
        now = self.clock.now_ns()
        self.next_due = now + self.config.pace_ns
        if self.lockstep and not self.answered:
            self.asked_mono = now  # the timeout counts from the resume
        return True

    def say_waiting(self, sim_ns: int) -> None:
        """Lockstep without a controller: say once that time holds."""
        self.notices.once("waiting", "warn",
                          "lockstep: waiting for a controller on actuation/eps_rate (or "
                          "actuation/eps, actuation/joint_trajectory) and /clock; time holds "
                          f"at t={seconds(sim_ns):.9g}")
