"""Offered QoS profiles in rosbag2's YAML form (metadata.yaml and the channel metadata)."""

from __future__ import annotations

from dataclasses import dataclass

import yaml

INFINITE_NS = 9_223_372_036_854_775_807  # RMW_DURATION_INFINITE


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
            sec, nsec = divmod(ns, 1_000_000_000)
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
