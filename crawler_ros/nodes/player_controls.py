"""The player controls of ``crawler_replay``, for the replay that serves them and the clients
that call them (``crawler_foxglove``): one rule on both sides.

With ``rosbag2_interfaces`` installed (a ROS install has it; on the pip path
``crawler-ros build-interfaces`` builds it), the controls are rosbag2's player services with
rosbag2's own types, under the names rosbag2's player serves under its node (``~/pause``,
``~/resume``, ``~/toggle_paused``, ``~/is_paused``, ``~/play_next``, ``~/burst``, ``~/seek``,
``~/set_rate``, ``~/get_rate``). Without it, only what a viewer's playback bar needs is
served, with the standard types there are: ``~/pause`` and ``~/resume`` as std_srvs/Trigger,
``~/seek`` (builtin_interfaces/Time) and ``~/set_rate`` (std_msgs/Float64) as topics; one
line says so, and how to get rosbag2's.
"""

from __future__ import annotations

from types import ModuleType

from .. import interfaces

PACKAGE = "rosbag2_interfaces"

#: rosbag2's player services: the name under the player's node -> the type in PACKAGE.srv.
SERVICES = {"pause": "Pause", "resume": "Resume", "toggle_paused": "TogglePaused",
            "is_paused": "IsPaused", "play_next": "PlayNext", "burst": "Burst", "seek": "Seek",
            "set_rate": "SetRate", "get_rate": "GetRate"}

#: Without PACKAGE: the services (std_srvs/Trigger) and topics served instead.
FALLBACK_SERVICES = ("pause", "resume")
FALLBACK_TOPICS = ("seek", "set_rate")

ENABLE = (f"run `{interfaces.ENABLE}` (pip path; then AMENT_PREFIX_PATH=$VIRTUAL_ENV), or "
          "install ros-jazzy-rosbag2-interfaces")

#: The one line said where PACKAGE is missing.
FALLBACK_LINE = (f"{PACKAGE} not installed: the player controls are ~/pause and ~/resume "
                 "(std_srvs/Trigger) and the topics ~/seek (builtin_interfaces/Time) and "
                 "~/set_rate (std_msgs/Float64), without toggle_paused, is_paused, play_next, "
                 f"burst and get_rate; to serve rosbag2's player services, {ENABLE}")


def rosbag2_services() -> ModuleType | None:
    """``rosbag2_interfaces.srv``, or None when it is not installed (or does not import)."""
    if interfaces.missing([PACKAGE]):
        return None
    try:
        from rosbag2_interfaces import srv
    except ImportError:
        return None
    module: ModuleType = srv  # a ROS package: no type information
    return module
