"""The crawler's topic dialect, written and read here only. No ROS import.

What travels on the state topics beyond standard fields: the JSON of ``state/model`` and
``state/events``, the text of ``state/regime``, the leg and segment names, and stamps as
integer nanoseconds. The simulator writes with these functions; bag tools, the analysis and
the bridges read with them. Readers treat every text as hostile: sizes are bounded before
parsing, JSON is strict (no NaN / Infinity), and a malformed text raises ``DialectError``
with one line saying what is wrong.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from .model.params import PARAMETERS
from .oneline import cut, line
from .timebase import MAX_NS, seconds, to_ns

#: Topic names, relative to the crawler's namespace.
LEGS, SEGMENTS, CENTROID = "state/legs", "state/segments", "state/centroid"
REGIME, EVENTS, MODEL = "state/regime", "state/events", "state/model"
MARKERS, EPS_RATE = "markers", "actuation/eps_rate"
EPS_TARGET, JOINT_TRAJECTORY = "actuation/eps", "actuation/joint_trajectory"
#: topic_based_ros2_control's contract (sensor_msgs/JointState both ways, joints segment_i)
JOINT_COMMANDS, JOINT_STATES = "joint_commands", "joint_states"
#: The robot for RViz / Foxglove (latched URDF, as robot_state_publisher serves it) and its
#: transforms (one per leg).
ROBOT_DESCRIPTION, TF = "robot_description", "/tf"
#: What changed a run besides the commands (service calls, action goals) and the exact
#: constant-rate pieces of ticks whose rate changed inside them: for info and resim.
CALLS, PIECES = "state/calls", "state/pieces"
#: The simulator's services and actions (node-private, snake case as Gazebo's).
GET_SIMULATOR_FEATURES, GET_SIMULATION_STATE = ("~/get_simulator_features",
                                                "~/get_simulation_state")
SET_SIMULATION_STATE, RESET_SIMULATION = "~/set_simulation_state", "~/reset_simulation"
STEP_SIMULATION, SIMULATE_STEPS = "~/step_simulation", "~/simulate_steps"
FOLLOW_JOINT_TRAJECTORY = "~/follow_joint_trajectory"
RESET, PAUSE, STEP = "~/reset", "~/pause", "~/step"

#: Longest ``state/*`` text a reader accepts (a model of 10k segments fits easily).
MAX_TEXT = 1 << 20
#: Largest leg number an event may name (the parameter arrays hold at most 10k values).
MAX_LEGS = 10_001



class DialectError(ValueError):
    """A state message that does not follow the dialect (one bounded line)."""

    def __init__(self, message: str = "") -> None:
        super().__init__(line(message))


def leg_names(segments: int) -> list[str]:
    """``leg_1 .. leg_{N+1}``."""
    return [f"leg_{j + 1}" for j in range(segments + 1)]


def segment_names(segments: int) -> list[str]:
    """``segment_1 .. segment_N`` (also the joint names of trajectory commands)."""
    return [f"segment_{i + 1}" for i in range(segments)]


def frame_prefix(namespace: str) -> str:
    """The prefix of a crawler's frame names: '' in the root namespace, ``robot1/`` in
    /robot1 (frames are global on /tf, as robot_state_publisher's frame_prefix makes them)."""
    ns = namespace.strip("/")
    return f"{ns}/" if ns else ""


def leg_frames(segments: int, prefix: str = "") -> list[str]:
    """The frame of each leg on /tf (and its link in robot_description)."""
    return [prefix + name for name in leg_names(segments)]


# -- state/model -----------------------------------------------------------------------------

def model_text(model: Mapping[str, object]) -> str:
    """``state/model``: strict JSON of the parameters (and initial state, clock settings)."""
    return json.dumps(dict(model), allow_nan=False)


def parse_model(text: str) -> dict[str, object]:
    """The mapping of a ``state/model`` text; DialectError if it is not one."""
    data = _json(text, MODEL)
    if not isinstance(data, dict):
        raise DialectError(f"{MODEL}: expected a JSON object, got {type(data).__name__}")
    return data


def model_params(model: Mapping[str, object]) -> dict[str, object]:
    """The crawler parameters of a ``state/model`` mapping (input to ``params_from_dict``)."""
    return {k: model[k] for k in PARAMETERS if k in model}


# -- state/events ----------------------------------------------------------------------------

@dataclass(frozen=True)
class EventRecord:
    """One ``state/events`` message: a slip event (``leg`` 1-based) or a reset."""

    stamp_ns: int
    leg: int = 0
    before: str = ""
    after: str = ""
    reset: bool = False
    scope: str = ""  # a reset's: "state" (the crawler), "time" (the clock to 0) or "all"
    epoch: int = 0  # a reset's time base: time resets so far, this one included


def event_text(stamp_ns_: int, leg: int, before: str, after: str) -> str:
    """A slip event of leg ``leg`` (0-based) at its exact time."""
    return json.dumps({"stamp": seconds(stamp_ns_), "stamp_ns": stamp_ns_, "leg": leg + 1,
                       "from": before, "to": after})


RESET_SCOPES = ("state", "time", "all")


def reset_text(stamp_ns_: int, scope: str = "state", epoch: int = 0) -> str:
    """The event a reset publishes (``stamp_ns``: the time after it, 0 when it reset time;
    ``epoch``: the time base, see ``pieces_text``)."""
    return json.dumps({"reset": True, "scope": scope, "epoch": epoch,
                       "stamp": seconds(stamp_ns_), "stamp_ns": stamp_ns_})


def parse_event(text: str) -> EventRecord:
    """An event text -> EventRecord (older texts without ``stamp_ns`` are read too)."""
    data = _json(text, EVENTS)
    if not isinstance(data, dict):
        raise DialectError(f"{EVENTS}: expected a JSON object")
    ns = data.get("stamp_ns")
    if not (isinstance(ns, int) and not isinstance(ns, bool)):
        stamp = data.get("stamp")
        if isinstance(stamp, bool) or not isinstance(stamp, (int, float)) \
                or not math.isfinite(stamp) or abs(stamp) > 1e10:
            raise DialectError(f"{EVENTS}: no valid stamp")
        ns = to_ns(stamp)
    if not 0 <= ns <= MAX_NS:  # a time of int64 nanoseconds, as every stamp
        raise DialectError(f"{EVENTS}: stamp_ns {cut(str(ns), 40)} is not a time")
    if data.get("reset") is True:
        scope, epoch = data.get("scope", "state"), data.get("epoch", 0)
        if scope not in RESET_SCOPES or isinstance(epoch, bool) or not isinstance(epoch, int):
            raise DialectError(f"{EVENTS}: a reset has a scope (one of "
                               f"{', '.join(RESET_SCOPES)}) and an integer epoch")
        return EventRecord(ns, reset=True, scope=scope, epoch=epoch)
    leg, before, after = data.get("leg"), data.get("from"), data.get("to")
    if isinstance(leg, bool) or not isinstance(leg, int) or leg < 1 \
            or leg > MAX_LEGS or before not in SLIP_CHARS or after not in SLIP_CHARS:
        raise DialectError(f"{EVENTS}: expected leg (>= 1), from and to (one of +-0)")
    return EventRecord(ns, leg, before, after)


# -- state/calls and state/pieces ------------------------------------------------------------

@dataclass(frozen=True)
class CallRecord:
    """One ``state/calls`` message: a service call or an action goal that changed the run
    (or was refused), with the node time it took effect at."""

    stamp_ns: int
    call: str  # the interface, e.g. "reset_simulation", "follow_joint_trajectory"
    request: dict[str, object]
    result: dict[str, object]


def call_text(stamp_ns_: int, call: str, request: Mapping[str, object],
              result: Mapping[str, object]) -> str:
    """A ``state/calls`` text (strict JSON; ``result`` has the code and its text)."""
    return json.dumps({"stamp_ns": stamp_ns_, "stamp": seconds(stamp_ns_), "call": call,
                       "request": dict(request), "result": dict(result)}, allow_nan=False)


def parse_call(text: str) -> CallRecord:
    """A ``state/calls`` text -> CallRecord; DialectError if it is not one."""
    data = _json(text, CALLS)
    if not isinstance(data, dict):
        raise DialectError(f"{CALLS}: expected a JSON object")
    ns, call = data.get("stamp_ns"), data.get("call")
    req, res = data.get("request", {}), data.get("result", {})
    if isinstance(ns, bool) or not isinstance(ns, int) or not isinstance(call, str) \
            or not isinstance(req, dict) or not isinstance(res, dict):
        raise DialectError(f"{CALLS}: expected stamp_ns, call, request and result")
    if not 0 <= ns <= MAX_NS:  # a time of int64 nanoseconds, as every stamp
        raise DialectError(f"{CALLS}: stamp_ns {cut(str(ns), 40)} is not a time")
    return CallRecord(ns, call[:200], req, res)


def pieces_text(stamp_ns_: int, epoch: int, pieces: Sequence[tuple[Sequence[float], float]]
                ) -> str:
    """``state/pieces``: the constant-rate pieces (rates, seconds) of the tick that ended at
    ``stamp_ns`` in time base ``epoch`` (time resets so far). Floats round-trip exactly."""
    return json.dumps({"stamp_ns": stamp_ns_, "epoch": epoch,
                       "pieces": [[list(r), d] for r, d in pieces]}, allow_nan=False)


def parse_pieces(text: str, width: int | None = None
                 ) -> tuple[int, int, list[tuple[list[float], float]]]:
    """A ``state/pieces`` text -> (stamp_ns, epoch, pieces); DialectError if malformed."""
    data = _json(text, PIECES)
    if not isinstance(data, dict):
        raise DialectError(f"{PIECES}: expected a JSON object")
    ns, epoch, raw = data.get("stamp_ns"), data.get("epoch", 0), data.get("pieces")
    if isinstance(ns, bool) or not isinstance(ns, int) or isinstance(epoch, bool) \
            or not isinstance(epoch, int) or not isinstance(raw, list) or not raw:
        raise DialectError(f"{PIECES}: expected stamp_ns, epoch and a list of pieces")
    if not (0 <= ns <= MAX_NS and 0 <= epoch <= MAX_NS):
        raise DialectError(f"{PIECES}: stamp_ns and epoch are int64 counts")
    out = []
    for piece in raw:
        if not (isinstance(piece, list) and len(piece) == 2 and isinstance(piece[0], list)):
            raise DialectError(f"{PIECES}: a piece is [rates, seconds]")
        rates, dur = piece
        numbers = [*rates, dur]
        if not all(_finite(x) for x in numbers) or dur < 0 or \
                (width is not None and len(rates) != width):
            raise DialectError(f"{PIECES}: a piece needs {width or 'N'} finite rates and a "
                               "duration >= 0")
        out.append(([float(r) for r in rates], float(dur)))
    return ns, epoch, out


# -- state/regime ----------------------------------------------------------------------------

SLIP_CHARS = ("+", "-", "0")
#: The colour of a leg by its slip (RGBA), in the markers and the live scene alike.
SLIP_RGBA = {"+": (0.1, 0.4, 1.0, 1.0), "-": (1.0, 0.2, 0.1, 1.0), "0": (0.6, 0.6, 0.6, 1.0)}


def regime_text(code: str, faces: Sequence[str] = (), unique: bool = True) -> str:
    """``state/regime``: one character per leg, then ``faces=...`` and ``nonunique``.

    Examples: ``000`` (stasis, inside K), ``0+0 faces=leg_2+``, ``-++ faces=leg_1-,leg_2+,leg_3+
    nonunique``.
    """
    text = code
    if faces:
        text += " faces=" + ",".join(faces)
    if not unique:
        text += " nonunique"
    return text


@dataclass(frozen=True)
class RegimeRecord:
    """A parsed ``state/regime`` text."""

    code: str
    faces: tuple[str, ...] = ()
    unique: bool = True


def parse_regime(text: str) -> RegimeRecord:
    """A regime text -> RegimeRecord; DialectError if the code is not one of ``+-0``."""
    if not isinstance(text, str) or len(text) > MAX_TEXT:
        raise DialectError(f"{REGIME}: not a text of at most {MAX_TEXT} characters")
    parts = text.split()
    if not parts or any(c not in SLIP_CHARS for c in parts[0]):
        raise DialectError(f"{REGIME}: expected one of +-0 per leg, got {text[:40]!r}")
    faces: tuple[str, ...] = ()
    for p in parts[1:]:
        if p.startswith("faces="):
            faces = tuple(f for f in p[len("faces="):].split(",") if f)
    return RegimeRecord(parts[0], faces, "nonunique" not in parts[1:])


def _finite(x: object) -> bool:
    """A finite JSON number (an integer of 400 digits is not: no float holds it)."""
    if isinstance(x, bool):
        return False
    if isinstance(x, int):
        return abs(x) <= MAX_NS
    return isinstance(x, float) and math.isfinite(x)


def _json(text: object, topic: str) -> object:
    if not isinstance(text, str) or len(text) > MAX_TEXT:
        raise DialectError(f"{topic}: not a text of at most {MAX_TEXT} characters")

    def no_constant(name: str) -> object:
        raise DialectError(f"{topic}: {name} is not allowed")

    try:
        return json.loads(text, parse_constant=no_constant)
    except (ValueError, RecursionError) as e:
        if isinstance(e, DialectError):
            raise
        raise DialectError(f"{topic}: not valid JSON ({str(e).splitlines()[0][:80]})") from None
