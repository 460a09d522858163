"""Offered QoS profiles in rosbag2's YAML form (metadata.yaml and the channel metadata).

Written in the Jazzy form (metadata version 9: policy names in lower case); read in every
form rosbag2 has written: names or Humble-style integers for the policies, durations as
``{sec, nsec}``, the list as YAML text (versions <= 8) or as a YAML list (version 9).
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml

from .. import documents
from ..documents import DocumentError, Policy
from ..timebase import NS, split_ns

INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE

#: rmw's enum values, as Humble and older bags store them (rmw/types.h)
_POLICIES: dict[str, dict[int, str]] = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                    4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
                   4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 2: "manual_by_node",
                   3: "manual_by_topic", 4: "unknown", 5: "best_available"},
}
MAX_PROFILES = 1000  # publishers of one topic a bag may list
#: A channel's ``offered_qos_profiles`` text, as a document.
OFFERED_QOS = Policy("offered_qos_profiles", 1 << 20, 100_000, 16)


class QosError(ValueError):
    """Offered QoS text that is not in any rosbag2 form (one line)."""


@dataclass(frozen=True)
class QosProfile:
    """One publisher's QoS, as rosbag2 stores it (policy names in lower case)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def as_dict(self) -> dict[str, object]:
        """The rosbag2 (metadata version 9) dictionary."""
        def duration(ns: int) -> dict[str, int]:
            sec, nsec = split_ns(ns)
            return {"sec": sec, "nsec": nsec}

        return {
            "history": self.history, "depth": self.depth, "reliability": self.reliability,
            "durability": self.durability, "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns), "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }


def dump_offered_qos(profiles: list[QosProfile]) -> str:
    """The YAML text of a list of profiles (what the channel's metadata holds)."""
    if not profiles:
        return "[]"
    return yaml.safe_dump([p.as_dict() for p in profiles], default_flow_style=False,
                          sort_keys=False)


def parse_offered_qos(value: object) -> list[QosProfile]:
    """Profiles from a channel's ``offered_qos_profiles`` text or metadata.yaml's list.

    Reads every rosbag2 form (see the module docstring); missing fields take rosbag2's
    defaults. QosError says what is wrong in one line.
    """
    if value is None or value == "":
        return []
    if isinstance(value, str):
        try:
            value = documents.parse_yaml(value, OFFERED_QOS)
        except DocumentError as e:
            raise QosError(str(e)[:300]) from None
        if value is None:
            return []
    if not isinstance(value, list) or len(value) > MAX_PROFILES:
        raise QosError(f"offered_qos_profiles: expected a list of at most {MAX_PROFILES} "
                       "profiles")
    return [_profile(q) for q in value]


def _count(x: object) -> int | None:
    """A non-negative integer from the document (a bool is none), else None."""
    return x if isinstance(x, int) and not isinstance(x, bool) and x >= 0 else None


def _profile(q: object) -> QosProfile:
    if not isinstance(q, dict):
        raise QosError("offered_qos_profiles: a profile is not a mapping")
    d = QosProfile()

    def policy(name: str, default: str) -> str:
        v = q.get(name, default)
        if isinstance(v, bool):
            raise QosError(f"offered_qos_profiles: {name} {v!r}")
        if isinstance(v, int):
            if v not in _POLICIES[name]:
                raise QosError(f"offered_qos_profiles: {name} {v} is not a policy")
            return _POLICIES[name][v]
        if isinstance(v, str) and v.lower() in _POLICIES[name].values():
            return v.lower()
        raise QosError(f"offered_qos_profiles: {name} {str(v)[:40]!r} is not a policy")

    def duration(name: str) -> int:
        v = q.get(name)
        if v is None:
            return INFINITE_NS
        if isinstance(v, dict):
            sec, nsec = _count(v.get("sec", 0)), _count(v.get("nsec", 0))
            if sec is not None and nsec is not None:
                return min(sec * NS + nsec, INFINITE_NS)
        raise QosError(f"offered_qos_profiles: {name} is not a {{sec, nsec}} duration")

    depth = q.get("depth", d.depth)
    if isinstance(depth, bool) or not isinstance(depth, int) or not 0 <= depth < 1 << 31:
        raise QosError(f"offered_qos_profiles: depth {str(depth)[:40]!r}")
    avoid = q.get("avoid_ros_namespace_conventions", False)
    return QosProfile(
        history=policy("history", d.history), depth=depth,
        reliability=policy("reliability", d.reliability),
        durability=policy("durability", d.durability), deadline_ns=duration("deadline"),
        lifespan_ns=duration("lifespan"), liveliness=policy("liveliness", d.liveliness),
        liveliness_lease_duration_ns=duration("liveliness_lease_duration"),
        avoid_ros_namespace_conventions=bool(avoid))
