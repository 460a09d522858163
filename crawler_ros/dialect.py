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
from .timebase import seconds, to_ns

#: Topic names, relative to the crawler's namespace.
LEGS, SEGMENTS, CENTROID = "state/legs", "state/segments", "state/centroid"
REGIME, EVENTS, MODEL = "state/regime", "state/events", "state/model"
MARKERS, EPS_RATE = "markers", "actuation/eps_rate"
EPS_TARGET, JOINT_TRAJECTORY = "actuation/eps", "actuation/joint_trajectory"

#: Longest ``state/*`` text a reader accepts (a model of 10k segments fits easily).
MAX_TEXT = 1 << 20



class DialectError(ValueError):
    """A state message that does not follow the dialect (one line)."""


def leg_names(segments: int) -> list[str]:
    """``leg_1 .. leg_{N+1}``."""
    return [f"leg_{j + 1}" for j in range(segments + 1)]


def segment_names(segments: int) -> list[str]:
    """``segment_1 .. segment_N`` (also the joint names of trajectory commands)."""
    return [f"segment_{i + 1}" for i in range(segments)]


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


def event_text(stamp_ns_: int, leg: int, before: str, after: str) -> str:
    """A slip event of leg ``leg`` (0-based) at its exact time."""
    return json.dumps({"stamp": seconds(stamp_ns_), "stamp_ns": stamp_ns_, "leg": leg + 1,
                       "from": before, "to": after})


def reset_text(stamp_ns_: int) -> str:
    """The event a reset publishes."""
    return json.dumps({"reset": True, "stamp": seconds(stamp_ns_), "stamp_ns": stamp_ns_})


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
    if data.get("reset") is True:
        return EventRecord(ns, reset=True)
    leg, before, after = data.get("leg"), data.get("from"), data.get("to")
    if isinstance(leg, bool) or not isinstance(leg, int) or leg < 1 \
            or before not in SLIP_CHARS or after not in SLIP_CHARS:
        raise DialectError(f"{EVENTS}: expected leg (>= 1), from and to (one of +-0)")
    return EventRecord(ns, leg, before, after)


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
