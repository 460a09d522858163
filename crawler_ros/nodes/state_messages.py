"""An engine tick -> standard ROS messages (JointState, PointStamped, String, MarkerArray,
TFMessage).

Texts and names come from the dialect (``crawler_ros.dialect``), the robot model from
``crawler_ros.robot``; this module only fills messages. ``tf2_msgs`` is one of the standard
interface packages PyPI does not have: without it there is no /tf (the node says so).
"""

from __future__ import annotations

from functools import lru_cache

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from .. import dialect, robot, timebase
from ..model import CrawlerParams, Regime, Slip, StasisDomain, friction_forces
from ..sim import SimConfig, TickResult
from . import qos

try:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # not built yet (crawler-ros build-interfaces): no /tf
    TFMessage = None


def stamp_of(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = timebase.split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


@lru_cache(maxsize=1024)  # a run visits few regimes; the text is built per published tick
def regime_text(regime: Regime) -> str:
    """``state/regime`` of a regime (the dialect's text)."""
    return dialect.regime_text(regime.code, [f.name for f in regime.faces], regime.unique)


class StateMessages:
    """Reusable messages for the simulator's state topics (filled in place every tick)."""

    def __init__(self, segments: int, frame_id: str, prefix: str = "") -> None:
        # one stamp shared by the three headers, set in place: no Time made per tick
        self.stamp = Time()
        self.legs = JointState()
        self.legs.header.frame_id = frame_id
        self.legs.header.stamp = self.stamp
        self.legs.name = dialect.leg_names(segments)
        self.segments = JointState()
        self.segments.header.frame_id = frame_id
        self.segments.header.stamp = self.stamp
        self.segments.name = dialect.segment_names(segments)
        self.centroid = PointStamped()
        self.centroid.header.frame_id = frame_id
        self.centroid.header.stamp = self.stamp
        self.regime = String()
        self.tf = None
        if TFMessage is not None:  # one transform per leg, filled in place
            self.tf = TFMessage(transforms=[TransformStamped(child_frame_id=child)
                                            for child in dialect.leg_frames(segments, prefix)])
            for t in self.tf.transforms:
                t.header.frame_id = frame_id
                t.header.stamp = self.stamp
                t.transform.rotation.w = 1.0

    def fill(self, tick: TickResult) -> Time:
        """Write one tick's state; returns its stamp (shared, overwritten by the next fill:
        publish what uses it before then)."""
        stamp = self.stamp
        stamp.sec, stamp.nanosec = timebase.split_ns(tick.stamp_ns)
        legs = self.legs
        legs.position = tick.legs
        legs.velocity = tick.velocity
        legs.effort = friction_forces(tick.tension)
        seg = self.segments
        seg.position = tick.eps
        seg.velocity = tick.rate
        seg.effort = tick.tension
        self.centroid.point.x = sum(tick.legs) / len(tick.legs)
        self.regime.data = regime_text(tick.regime)
        if self.tf is not None:
            for t, x in zip(self.tf.transforms, tick.legs):
                t.transform.translation.x = x
        return stamp


_SLIP_COLOURS = {slip: ColorRGBA(r=r, g=g, b=b, a=a) for slip in Slip
                 for r, g, b, a in [dialect.SLIP_RGBA[slip.char]]}


class MarkerBuilder:
    """The body (segments, legs coloured by slip) and, for N = 2, the stasis polygon.

    The polygon is drawn in the plane z = 0 beside the body (y = -1.5), centred under the
    crawler's centroid so that a view following the crawler keeps it in sight, in units of
    the largest friction bound, with the current tension as a sphere; the text above the
    body is the regime.
    """

    POLYGON_OFFSET_Y = -1.5

    def __init__(self, params: CrawlerParams, frame_id: str, namespace: str = "crawler") -> None:
        self.frame_id = frame_id
        self.ns = namespace
        self.polygon: list[tuple[float, ...]] = []
        if params.segments == 2:
            self.polygon = StasisDomain(params).vertices()
        self.scale = 1.0 / params.force_scale

    def _marker(self, mid: int, kind: int, stamp: Time) -> Marker:
        m = Marker()
        m.header.frame_id = self.frame_id
        m.header.stamp = stamp
        m.ns = self.ns
        m.id = mid
        m.type = kind
        m.action = Marker.ADD
        m.pose.orientation.w = 1.0
        return m

    def build(self, tick: TickResult, stamp: Time) -> MarkerArray:
        """A full MarkerArray for one tick's state (a published one: it has its regime)."""
        regime = tick.regime
        assert regime is not None, "markers are built for a published state"
        out = MarkerArray()
        points = [Point(x=x) for x in tick.legs]
        centroid = sum(tick.legs) / len(tick.legs)
        body = self._marker(0, Marker.LINE_STRIP, stamp)
        body.scale.x = 0.04
        body.color = ColorRGBA(r=0.2, g=0.7, b=0.3, a=1.0)
        body.points = points
        legs = self._marker(1, Marker.SPHERE_LIST, stamp)
        legs.scale.x = legs.scale.y = legs.scale.z = 0.15
        legs.points = points
        legs.colors = [_SLIP_COLOURS[s] for s in regime.slip]
        label = self._marker(2, Marker.TEXT_VIEW_FACING, stamp)
        label.pose.position.x = centroid
        label.pose.position.z = 0.5
        label.scale.z = 0.2
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = regime_text(regime)
        out.markers = [body, legs, label]
        if self.polygon:
            s, y0 = self.scale, self.POLYGON_OFFSET_Y
            poly = self._marker(3, Marker.LINE_STRIP, stamp)
            poly.pose.position.x = centroid  # the polygon follows the crawler
            poly.scale.x = 0.02
            poly.color = ColorRGBA(r=0.9, g=0.3, b=0.3, a=1.0)
            poly.points = [Point(x=v[0] * s, y=y0 + v[1] * s) for v in
                           [*self.polygon, self.polygon[0]]]
            dot = self._marker(4, Marker.SPHERE, stamp)
            dot.scale.x = dot.scale.y = dot.scale.z = 0.08
            dot.color = ColorRGBA(r=1.0, g=0.9, b=0.1, a=1.0)
            dot.pose.position.x = centroid + tick.tension[0] * s
            dot.pose.position.y = y0 + tick.tension[1] * s
            out.markers += [poly, dot]
        return out


class StatePublisher:
    """The simulator's outputs on a node: every state topic, markers, events, /clock and
    the latched model; ``publish(tick)`` sends what one engine call produced."""

    def __init__(self, node: Node, clock: bool) -> None:
        self.legs = node.create_publisher(JointState, dialect.LEGS, qos.STATE)
        self.segments = node.create_publisher(JointState, dialect.SEGMENTS, qos.STATE)
        self.centroid = node.create_publisher(PointStamped, dialect.CENTROID, qos.STATE)
        self.regime = node.create_publisher(String, dialect.REGIME, qos.STATE)
        self.events = node.create_publisher(String, dialect.EVENTS, qos.STATE)
        self.markers = node.create_publisher(MarkerArray, dialect.MARKERS, qos.EVENTUAL)
        self.model = node.create_publisher(String, dialect.MODEL, qos.LATCHED)
        self.clock = node.create_publisher(Clock, "/clock", qos.CLOCK) if clock else None
        self._clock_msg = Clock()  # reused: /clock goes out every tick in sim and lockstep
        self.rejected = node.create_publisher(String, "~/rejected", qos.REJECTIONS)
        self.joint_states = node.create_publisher(JointState, dialect.JOINT_STATES, qos.STATE)
        self.calls = node.create_publisher(String, dialect.CALLS, qos.STATE)
        self.pieces = node.create_publisher(String, dialect.PIECES, qos.STATE)
        self.description = node.create_publisher(String, dialect.ROBOT_DESCRIPTION,
                                                 qos.LATCHED)
        self.tf = node.create_publisher(TFMessage, dialect.TF, qos.TF) \
            if TFMessage is not None else None
        self.prefix = dialect.frame_prefix(node.get_namespace())
        self.urdf = ""
        self.diagnostics = node.create_publisher(DiagnosticArray, "/diagnostics", qos.EVENTUAL)
        self.node = node
        # per topic: a shutdown can interrupt a tick between two of its publishes
        self.count = {"legs": 0, "segments": 0, "centroid": 0, "regime": 0}

    def configure(self, cfg: SimConfig) -> None:
        """New parameters: messages for them, and ``state/model`` (latched) says them."""
        self.messages = StateMessages(cfg.segments, cfg.frame_id, self.prefix)
        self.marker_builder = MarkerBuilder(cfg.params, cfg.frame_id)
        control = None
        if cfg.ros2_control:
            control = (self.node.resolve_topic_name(dialect.JOINT_COMMANDS),
                       self.node.resolve_topic_name(dialect.JOINT_STATES))
        text = robot.urdf(cfg.params, cfg.frame_id, self.prefix, cfg.max_eps_rate, control)
        if text != self.urdf:  # robot_state_publisher's way: latched, again on a change
            self.urdf = text
            self.description.publish(String(data=text))
        p = cfg.params
        self.model.publish(String(data=dialect.model_text({
            "stiffness": p.stiffness, "rest_length": p.rest_length,
            "friction_forward": p.friction_forward, "friction_backward": p.friction_backward,
            "initial_eps": cfg.initial_eps, "initial_legs": cfg.initial_legs,
            "clock_mode": cfg.clock_mode, "rate": cfg.rate})))

    def publish(self, tick: TickResult) -> None:
        """Everything one tick produced."""
        if tick.publish_state:
            m = self.messages
            stamp = m.fill(tick)
            count = self.count
            self.legs.publish(m.legs)
            count["legs"] += 1
            self.segments.publish(m.segments)
            count["segments"] += 1
            self.centroid.publish(m.centroid)
            count["centroid"] += 1
            self.regime.publish(m.regime)
            count["regime"] += 1
            self.joint_states.publish(m.segments)
            if self.tf is not None:
                self.tf.publish(m.tf)
            if tick.pieces is not None:
                self.pieces.publish(String(data=dialect.pieces_text(
                    tick.stamp_ns, tick.epoch, tick.pieces)))
            if tick.publish_markers:
                self.markers.publish(self.marker_builder.build(tick, stamp))
        for e in tick.events:
            self.events.publish(String(data=dialect.event_text(e.stamp_ns, e.leg, e.before,
                                                                e.after)))
        if tick.reset:
            self.events.publish(String(data=dialect.reset_text(
                tick.stamp_ns, tick.reset_scope or "state", tick.epoch)))
        if tick.clock_ns is not None and self.clock is not None:
            t = self._clock_msg.clock
            t.sec, t.nanosec = timebase.split_ns(tick.clock_ns)
            self.clock.publish(self._clock_msg)

    def call(self, stamp_ns: int, name: str, request: dict[str, object],
             result: dict[str, object]) -> None:
        """``state/calls``: a service call or action goal that changed the run."""
        self.calls.publish(String(data=dialect.call_text(stamp_ns, name, request, result)))

    def reject(self, reason: str) -> None:
        """``~/rejected``: why a command was refused."""
        self.rejected.publish(String(data=reason))

    def status(self, warn: bool, message: str, values: dict[str, str]) -> None:
        """``/diagnostics``: the simulator's status, the regime last published and the state
        messages published per topic (what a recorder's ``received`` counts are compared
        with)."""
        values["regime"] = self.messages.regime.data
        values.update((f"published {name}", str(n)) for name, n in self.count.items())
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN if warn else DiagnosticStatus.OK,
            name=f"{self.node.get_name()}: simulator", hardware_id="crawler", message=message,
            values=[KeyValue(key=k, value=v) for k, v in values.items()])])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.diagnostics.publish(msg)
