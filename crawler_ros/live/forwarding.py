"""What the bridge keeps of the topics it forwards. No ROS import.

Forwarding itself is one copy: the bytes a ROS subscription hands over go to the Foxglove
channel as they are (``channels`` says which topics, under which names). ``Latest`` keeps
the last message of the topics the bridge needs again: the state the scene is drawn from,
and every latched topic, which a client subscribing later gets at once (a latched topic
changes rarely: without that the newcomer waits for the next change, which never comes
while the simulator is paused).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable


class Latest:
    """The last message of each kept topic, and which of them are latched."""

    def __init__(self, kept: Iterable[str] = ()) -> None:
        self.kept = set(kept)
        self.latched: set[str] = set()
        self._data: dict[str, bytes] = {}
        self._lock = threading.Lock()

    def keep(self, topic: str, latched: bool = False) -> None:
        """Keep ``topic``'s last message (and send it to newcomers if ``latched``)."""
        self.kept.add(topic)
        if latched:
            self.latched.add(topic)

    def offer(self, topic: str, data: bytes) -> bool:
        """A message received on ``topic``; True if it is kept."""
        if topic not in self.kept:
            return False
        with self._lock:
            self._data[topic] = data
        return True

    def get(self, topic: str) -> bytes:
        """The last message of ``topic`` (empty if none yet)."""
        with self._lock:
            return self._data.get(topic, b"")

    def for_newcomer(self, topic: str) -> bytes | None:
        """What a client subscribing to ``topic`` gets at once: a latched topic's last
        message, or None."""
        if topic not in self.latched:
            return None
        return self.get(topic) or None
