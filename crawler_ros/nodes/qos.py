"""Every QoS of the nodes: named profiles for each kind of topic, so that publishers and
subscribers agree by construction, and the translations between rclpy's QoS and the bag's.

``to_bag`` stores a publisher's QoS in rosbag2's form (``crawler_ros.bag.qos.QosProfile``),
``from_bag`` makes the player's publisher from the stored ones, ``for_recording`` the
recorder's subscription from the publishers it finds. No node writes a QoS literal.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSPolicyEnum,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)

from ..bag.qos import INFINITE_NS, QosProfile

#: Commands are "latest wins": a shallow queue, so a flood never builds a backlog of stale
#: commands in front of a fresh one (the lock-step handshake sends one command per tick).
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: State topics: every tick matters to a recorder, so a deep reliable queue: 5 s at 1 kHz
#: (1 s was not enough: a recorder starved for longer on a loaded machine lost 2 of 19,028)
STATE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
#: Occasional outputs whose readers keep up easily: markers, /diagnostics, rejections.
EVENTUAL = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Rejections come in floods when a peer misbehaves: room for a second's worth of them.
REJECTIONS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Published once and kept for late joiners (state/model).
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock in the sim modes: reliable, so that no tick of the lock-step handshake is lost.
CLOCK = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: /tf, as tf2's TransformBroadcaster offers it (reliable, volatile, 100 deep).
TF = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Action feedback: one message per tick, so as deep as the state topics (rclpy's default
#: of 10 drops feedback when steps come faster than a client reads them).
FEEDBACK = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

_NAMES: dict[str, dict[QoSPolicyEnum, str]] = {
    "history": {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all"},
    "reliability": {ReliabilityPolicy.RELIABLE: "reliable",
                    ReliabilityPolicy.BEST_EFFORT: "best_effort"},
    "durability": {DurabilityPolicy.VOLATILE: "volatile",
                   DurabilityPolicy.TRANSIENT_LOCAL: "transient_local"},
    "liveliness": {LivelinessPolicy.AUTOMATIC: "automatic",
                   LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic"},
}


def to_bag(q: QoSProfile) -> QosProfile:
    """rclpy's QoS of a publisher, as the bag stores it."""
    return QosProfile(
        history=_NAMES["history"].get(q.history, "unknown"), depth=q.depth,
        reliability=_NAMES["reliability"].get(q.reliability, "unknown"),
        durability=_NAMES["durability"].get(q.durability, "unknown"),
        deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
        liveliness=_NAMES["liveliness"].get(q.liveliness, "unknown"),
        liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)


def from_bag(profiles: list[QosProfile], min_depth: int = 100) -> QoSProfile:
    """A publisher QoS that serves subscribers of every recorded publisher: reliable and
    transient local only if all of them were; at least ``min_depth`` deep."""
    profiles = profiles or [QosProfile()]
    reliable = all(p.reliability == "reliable" for p in profiles)
    latched = all(p.durability == "transient_local" for p in profiles)
    depth = max(min_depth, *(min(max(p.depth, 1), 10_000) for p in profiles))
    q = QoSProfile(depth=depth,
                   reliability=ReliabilityPolicy.RELIABLE if reliable
                   else ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                   else DurabilityPolicy.VOLATILE)
    deadline = min(p.deadline_ns for p in profiles)
    if 0 < deadline < INFINITE_NS:
        q.deadline = Duration(nanoseconds=deadline)
    return q


#: /parameter_events, as rclpy's parameter services publish it.
PARAMETER_EVENTS = qos_profile_parameter_events

#: A viewer's subscriptions (the Foxglove bridge): it takes what arrives and never holds a
#: publisher back; a reliable publisher serves it too.
VIEW = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)


def for_recording(offered: list[QoSProfile], depth: int = 10_000) -> QoSProfile:
    """A recorder's subscription that matches every publisher of a topic, like rosbag2's:
    reliable only if all of them are, transient local likewise; deep, so that compression
    and GC pauses at 10k msg/s are ridden out."""
    reliable = bool(offered) and all(q.reliability == ReliabilityPolicy.RELIABLE
                                     for q in offered)
    latched = bool(offered) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)
