"""A live run into the browser viewer (``crawler_ros.view``): the crawler's state topics,
subscribed on a node, logged through ``view.entities`` as they arrive (the ROS side of
``crawler-ros demo --view``; the viewer itself has no ROS import).

``LiveViewer`` owns the viewer (``server.ViewerServer``) and its recording stream;
``attach(node)`` subscribes to ``state/legs``, ``state/segments``, ``state/regime``,
``state/events`` and ``state/model`` in the node's namespace. A message that does not follow
the dialect is counted and dropped: a peer cannot stop the viewer. A regime text has no
stamp: it takes that of the last ``state/legs`` message (the simulator publishes both in
one tick), as the bag reader does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from .. import dialect, timebase
from ..model import CrawlerParams
from ..view.entities import RecordingLogger, blueprint
from ..view.server import ViewerServer, quiet_sdk
from . import qos

#: The widest state a viewer takes (legs); a larger message is dropped, not allocated.
MAX_WIDTH = 10_000


class LiveViewer:
    """A viewer on 127.0.0.1 (``url``) fed by the state topics of one crawler."""

    def __init__(self, port: int = 0, params: CrawlerParams | None = None,
                 recording_id: str = "live") -> None:
        quiet_sdk()
        from ..view.recording import new_stream

        self.server = ViewerServer(port)
        try:
            self.rec = new_stream(recording_id)
            self.rec.connect_grpc(self.server.grpc_url, default_blueprint=blueprint(params))
        except BaseException:
            self.server.close()
            raise
        self.log = RecordingLogger(self.rec)
        self.params = params
        if params is not None:
            self.log.model(params)
        self.last_legs_ns: int | None = None
        self.dropped = 0
        self.received = 0

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return self.server.url

    def attach(self, node: Node) -> None:
        """Subscribe ``node`` to the crawler's state topics (deep and reliable, as the
        recorder: the viewer shows every tick of an in-process run)."""
        node.create_subscription(JointState, dialect.LEGS, self._guard(self.on_legs), qos.STATE)
        node.create_subscription(JointState, dialect.SEGMENTS, self._guard(self.on_segments),
                                 qos.STATE)
        node.create_subscription(String, dialect.REGIME, self._guard(self.on_regime), qos.STATE)
        node.create_subscription(String, dialect.EVENTS, self._guard(self.on_event), qos.STATE)
        node.create_subscription(String, dialect.MODEL, self._guard(self.on_model), qos.LATCHED)

    def _guard(self, handle: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handle`` for a message of a peer (a ROS message: untyped here), a bad one
        counted and dropped."""
        def on_message(msg: Any) -> None:
            self.received += 1
            try:
                handle(msg)
            except (ValueError, TypeError):  # DialectError and ModelError are ValueErrors
                self.dropped += 1
        return on_message

    @staticmethod
    def _row(msg: JointState) -> tuple[int, list[float], list[float]]:
        pos, eff = list(msg.position), list(msg.effort)
        if not 0 < len(pos) <= MAX_WIDTH or len(eff) != len(pos) \
                or not all(math.isfinite(x) for x in pos):
            raise ValueError("not a crawler state")
        return timebase.stamp_ns(msg.header.stamp), pos, eff

    def on_legs(self, msg: JointState) -> None:
        """``state/legs``: positions of the N+1 legs."""
        stamp, pos, _f = self._row(msg)
        self.last_legs_ns = stamp
        self.log.legs([stamp], [pos])

    def on_segments(self, msg: JointState) -> None:
        """``state/segments``: eps and tension of the N segments."""
        stamp, eps, tension = self._row(msg)
        self.log.segments([stamp], [eps], [tension])

    def on_regime(self, msg: String) -> None:
        """``state/regime``: the slip of each leg, at the stamp of its tick."""
        code = dialect.parse_regime(msg.data).code
        if self.last_legs_ns is not None and len(code) <= MAX_WIDTH:
            self.log.regime([self.last_legs_ns], [code])

    def on_event(self, msg: String) -> None:
        """``state/events``: a slip event or a reset."""
        self.log.events([dialect.parse_event(msg.data)])

    def on_model(self, msg: String) -> None:
        """``state/model``: the crawler's parameters (K, names); a new N relays the layout."""
        params = CrawlerParams.from_mapping(
            dialect.model_params(dialect.parse_model(msg.data)), dialect.MODEL)
        if params != self.params:
            self.log.model(params)
            if self.params is None or params.segments != self.params.segments:
                self.rec.send_blueprint(blueprint(params))
            self.params = params

    def close(self) -> None:
        """Flush what was logged, then end the viewer."""
        try:
            self.rec.flush()
            self.rec.disconnect()
        finally:
            self.server.close()

