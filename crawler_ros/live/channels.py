"""Which topics the bridge forwards, under which names, with which schema. No ROS import.

Channels carry the ROS 2 messages themselves (``cdr`` encoding, ``ros2msg`` schema, the bytes
as received): nothing is converted, so values are bit-exact, the bridge costs one copy per
message, and the channel names, schemas and message paths are those of a recorded bag, so
one Foxglove layout serves a live run and a bag alike.
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass

from .. import dialect
from ..parameters import ConfigError

#: A ROS namespace: empty (the bridge's own), or ``/``-separated names.
_NAMESPACE = re.compile(r"^/?([A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*)?/?$")
_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

#: The 3D scene and the frame that follows the crawler, relative to the crawler's namespace.
SCENE_TOPIC = "live/scene"
TRANSFORMS_TOPIC = "live/transforms"
FOLLOW_FRAME = "crawler"


@dataclass(frozen=True)
class Forwarded:
    """A ROS topic the bridge serves: its name (relative = in the crawler's namespace), its
    message type, and whether it is latched (read with a transient-local subscription)."""

    name: str
    type_name: str
    latched: bool = False
    description: str = ""


#: Every topic of a running crawler (or a replay) the bridge forwards.
FORWARDED = (
    Forwarded(dialect.LEGS, "sensor_msgs/msg/JointState", description="leg positions, "
              "velocities, friction forces"),
    Forwarded(dialect.SEGMENTS, "sensor_msgs/msg/JointState", description="eps, rates, "
              "tensions"),
    Forwarded(dialect.CENTROID, "geometry_msgs/msg/PointStamped", description="mean leg "
              "position"),
    Forwarded(dialect.REGIME, "std_msgs/msg/String", description="slip code per leg"),
    Forwarded(dialect.EVENTS, "std_msgs/msg/String", description="slip events (JSON)"),
    Forwarded(dialect.MODEL, "std_msgs/msg/String", latched=True,
              description="the simulator's parameters (JSON)"),
    Forwarded(dialect.EPS_RATE, "std_msgs/msg/Float64MultiArray", description="rate commands"),
    Forwarded(dialect.EPS_TARGET, "std_msgs/msg/Float64MultiArray",
              description="target commands"),
    Forwarded(dialect.JOINT_TRAJECTORY, "trajectory_msgs/msg/JointTrajectory",
              description="trajectory commands"),
    Forwarded("gait/phase", "std_msgs/msg/String", description="the gait's phase"),
    Forwarded("{sim}/rejected", "std_msgs/msg/String", description="rejected commands"),
    Forwarded("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
              description="1 Hz status"),
)


def namespace(value: str, own: str = "/") -> str:
    """The crawler's namespace, absolute and without a trailing ``/`` (``/`` for the root);
    empty = ``own`` (the bridge's). ConfigError if it is not a ROS namespace."""
    text = value or own
    if len(text) > 255 or not _NAMESPACE.match(text):
        raise ConfigError("namespace", f"not a ROS namespace: {text[:60]!r}")
    return "/" + text.strip("/")


def node_name(value: str, param: str = "sim_node") -> str:
    """A node's base name (the simulator's, the replay's), checked; ConfigError naming
    ``param`` if it is not one."""
    if not _NODE_NAME.match(value) or len(value) > 255:
        raise ConfigError(param, f"not a ROS node name: {value[:60]!r}")
    return value


def resolve(ns: str, name: str) -> str:
    """``name`` (relative or absolute) as an absolute topic name in namespace ``ns``."""
    if name.startswith("/"):
        return name
    return f"{ns.rstrip('/')}/{name}"


def forwarded_topics(ns: str, sim: str) -> list[tuple[str, Forwarded]]:
    """(absolute ROS topic name, what it is) of every forwarded topic."""
    return [(resolve(ns, f.name.format(sim=sim)), f) for f in FORWARDED]


def is_loopback(host: str) -> bool:
    """True if a server bound to ``host`` is reachable from this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
