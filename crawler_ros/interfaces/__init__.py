"""Standard ROS 2 interface packages that PyPI does not have, for the pip path.

A ROS install has ``simulation_interfaces``, ``control_msgs``, ``tf2_msgs`` and
``rosbag2_interfaces`` from its distribution (package.xml depends on them). On the pip path
``crawler-ros build-interfaces`` builds the part of them crawler_ros uses from definitions
written here (``definitions/``: the upstream names and fields, so the upstream type hashes)
with the rosidl generators of the ROS wheels, and installs them into the active virtual
environment (``build``).

No ROS import here: ``missing()`` only looks for the packages.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable

#: The packages build-interfaces makes, in build order (none depends on another).
PACKAGES: tuple[str, ...] = ("simulation_interfaces", "control_msgs", "tf2_msgs",
                             "rosbag2_interfaces")

#: What a user runs to get them on the pip path (shown by whoever finds them missing).
ENABLE = "crawler-ros build-interfaces"


def missing(packages: Iterable[str] = PACKAGES) -> list[str]:
    """The packages of ``packages`` (default: all of ``PACKAGES``) that Python cannot find
    (nothing is imported)."""
    return [p for p in packages if importlib.util.find_spec(p) is None]
