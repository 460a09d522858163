"""Simulation control as ROS 2's ``simulation_interfaces`` define it: the states, their
transitions, the reset scopes, the features this simulator has, and the result codes. No ROS
import: the codes are the interfaces' constants, written here once (a test holds them to the
installed definitions), and the node only copies them into messages.

Where the definitions leave room, the reading chosen here is the services' own text (see the
parity table in docs/simulator.md): stepping while not paused is RESULT_OPERATION_FAILED
(StepSimulation.srv, SimulateSteps.action), and pausing a stopped simulation is
INCORRECT_TRANSITION (SetSimulationState.srv names it as the example).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

# simulation_interfaces/msg/Result
FEATURE_UNSUPPORTED, OK, NOT_FOUND, INCORRECT_STATE, OPERATION_FAILED = 0, 1, 2, 3, 4
# simulation_interfaces/srv/SetSimulationState (codes above 100 belong to one service)
ALREADY_IN_TARGET_STATE, STATE_TRANSITION_ERROR, INCORRECT_TRANSITION = 101, 102, 103
# simulation_interfaces/srv/ResetSimulation: a bit field, 0 and 255 meaning everything
SCOPE_DEFAULT, SCOPE_TIME, SCOPE_STATE, SCOPE_SPAWNED, SCOPE_ALL = 0, 1, 2, 4, 255


class SimState(IntEnum):
    """simulation_interfaces/msg/SimulationState."""

    STOPPED = 0  # paused and reset: nothing has happened since
    PLAYING = 1
    PAUSED = 2
    QUITTING = 3
    NO_WORLD = 4
    LOADING_WORLD = 5


class Feature(IntEnum):
    """The simulation_interfaces/msg/SimulatorFeatures constants this simulator can have."""

    SIMULATION_RESET = 20
    SIMULATION_RESET_TIME = 21
    SIMULATION_RESET_STATE = 22
    SIMULATION_STATE_GETTING = 24
    SIMULATION_STATE_SETTING = 25
    SIMULATION_STATE_PAUSE = 26
    STEP_SIMULATION_SINGLE = 31
    STEP_SIMULATION_MULTIPLE = 32
    STEP_SIMULATION_ACTION = 33


class Outcome(NamedTuple):
    """A service's answer: a result code and, unless it is OK, why."""

    code: int
    message: str = ""

    @property
    def ok(self) -> bool:
        """True for RESULT_OK."""
        return self.code == OK


#: Largest simulated time a stamp can carry: builtin_interfaces/Time has an int32 sec.
MAX_SIM_NS = (2**31 - 1) * 1_000_000_000


def features(clock_mode: str) -> list[int]:
    """What is implemented, and nothing else: resetting time only where the simulator owns
    its clock (sim, lockstep; in wall mode time is the system clock)."""
    out = [Feature.SIMULATION_RESET, Feature.SIMULATION_RESET_STATE,
           Feature.SIMULATION_STATE_GETTING, Feature.SIMULATION_STATE_SETTING,
           Feature.SIMULATION_STATE_PAUSE, Feature.STEP_SIMULATION_SINGLE,
           Feature.STEP_SIMULATION_MULTIPLE, Feature.STEP_SIMULATION_ACTION]
    if clock_mode != "wall":
        out.insert(1, Feature.SIMULATION_RESET_TIME)
    return [int(f) for f in out]


class Scope(NamedTuple):
    """What a reset resets."""

    time: bool
    state: bool

    @property
    def name(self) -> str:
        """``all``, ``time`` or ``state`` (the text of the reset event)."""
        return "all" if self.time and self.state else "time" if self.time else "state"


#: What the old front door ``~/reset`` resets: the crawler (time goes on).
STATE_ONLY = Scope(False, True)


def reset_scope(scope: int, clock_mode: str) -> Scope | Outcome:
    """The Scope of a ResetSimulation request, or the Outcome that refuses it.

    DEFAULT and ALL reset everything there is: in wall mode that is the state (time is the
    system clock). TIME alone in wall mode, SPAWNED (nothing is ever spawned here, so the
    feature is not listed) and unknown bits are FEATURE_UNSUPPORTED.
    """
    if scope in (SCOPE_DEFAULT, SCOPE_ALL):
        return Scope(clock_mode != "wall", True)
    unknown = scope & ~(SCOPE_TIME | SCOPE_STATE)
    if unknown:
        what = "SCOPE_SPAWNED (nothing is spawned here)" if unknown == SCOPE_SPAWNED else \
            f"scope bits {unknown:#x}"
        return Outcome(FEATURE_UNSUPPORTED, f"{what} not supported: TIME (1), STATE (2), "
                                            "DEFAULT (0) or ALL (255)")
    if scope & SCOPE_TIME and clock_mode == "wall":
        return Outcome(FEATURE_UNSUPPORTED, "SCOPE_TIME: clock_mode wall runs on the system "
                                            "clock, which cannot go back; use clock_mode sim "
                                            "or lockstep")
    return Scope(bool(scope & SCOPE_TIME), bool(scope & SCOPE_STATE))


class Transition(NamedTuple):
    """What SetSimulationState asks the engine to do, or the Outcome that refuses it."""

    pause: bool  # the engine ends paused (STOPPED, PAUSED, QUITTING) or playing
    reset: bool  # a full reset on the way (STOPPED)
    quit: bool  # the node ends (QUITTING)


def transition(current: SimState, target: int) -> Transition | Outcome:
    """The transition from ``current`` to ``target`` (a SimulationState value)."""
    try:
        wanted = SimState(target)
    except ValueError:
        return Outcome(FEATURE_UNSUPPORTED, f"unknown state {target}")
    if wanted in (SimState.NO_WORLD, SimState.LOADING_WORLD):
        return Outcome(FEATURE_UNSUPPORTED, f"STATE_{wanted.name}: there are no worlds to "
                                            "load or unload here")
    if wanted is current:
        return Outcome(ALREADY_IN_TARGET_STATE, f"already {wanted.name.lower()}")
    if wanted is SimState.QUITTING:
        return Transition(pause=True, reset=False, quit=True)
    if wanted is SimState.STOPPED:
        return Transition(pause=True, reset=True, quit=False)
    if wanted is SimState.PAUSED and current is SimState.STOPPED:
        return Outcome(INCORRECT_TRANSITION, "stopped -> paused is not a transition "
                                             "(SetSimulationState.srv); play, or step")
    return Transition(pause=wanted is SimState.PAUSED, reset=False, quit=False)


def check_steps(steps: int, stamp_ns: int, period_ns: int) -> Outcome | None:
    """None if ``steps`` ticks can be made from ``stamp_ns``; else why not."""
    if steps < 0:
        return Outcome(OPERATION_FAILED, f"steps must be >= 0, got {steps}")
    if stamp_ns + steps * period_ns > MAX_SIM_NS:
        return Outcome(OPERATION_FAILED, f"{steps} steps of {period_ns} ns would take the "
                                         "simulated time past what a stamp can carry "
                                         "(2^31 s)")
    return None
