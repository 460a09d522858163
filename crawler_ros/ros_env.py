"""Keeping ROS 2 on this machine: localhost-only discovery and a domain of one's own.

No ROS import: this sets up the environment before rclpy reads it.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

LOCK_DIR = Path(tempfile.gettempdir()) / "crawler_ros_domains"


class Domain:
    """A ROS_DOMAIN_ID in 10..99 that no other process holds (a lock file each)."""

    def __init__(self) -> None:
        LOCK_DIR.mkdir(exist_ok=True)
        start = os.getpid() % 90
        for i in range(90):  # bounded
            domain = 10 + (start + i) % 90
            f: IO[str] = open(LOCK_DIR / f"{domain}.lock", "w")  # noqa: SIM115 - held open
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            self.id, self._file = domain, f
            return
        raise RuntimeError("no free ROS_DOMAIN_ID in 10..99")

    def close(self) -> None:
        """Release the domain."""
        fcntl.flock(self._file, fcntl.LOCK_UN)
        self._file.close()


def localhost_only() -> None:
    """Default this process to localhost-only DDS discovery (explicit settings win)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
