"""An engine tick -> standard ROS messages (JointState, PointStamped, String, MarkerArray).

Texts and names come from the dialect (``crawler_ros.dialect``); this module only fills
messages.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from .. import dialect
from ..model import CrawlerParams, Regime, Slip, StasisDomain, friction_forces
from ..sim import TickResult


def stamp_of(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = dialect.split_ns(ns)
    return Time(sec=sec, nanosec=nanosec)


def regime_text(regime: Regime) -> str:
    """``state/regime`` of a regime (the dialect's text)."""
    return dialect.regime_text(regime.code, [f.name for f in regime.faces], regime.unique)


class StateMessages:
    """Reusable messages for the simulator's state topics (filled in place every tick)."""

    def __init__(self, segments: int, frame_id: str) -> None:
        self.legs = JointState()
        self.legs.header.frame_id = frame_id
        self.legs.name = dialect.leg_names(segments)
        self.segments = JointState()
        self.segments.header.frame_id = frame_id
        self.segments.name = dialect.segment_names(segments)
        self.centroid = PointStamped()
        self.centroid.header.frame_id = frame_id
        self.regime = String()

    def fill(self, tick: TickResult) -> Time:
        """Write one tick's state; returns its stamp."""
        stamp = stamp_of(tick.stamp_ns)
        legs = self.legs
        legs.header.stamp = stamp
        legs.position = tick.legs
        legs.velocity = tick.velocity
        legs.effort = list(friction_forces(tick.tension))
        seg = self.segments
        seg.header.stamp = stamp
        seg.position = tick.eps
        seg.velocity = list(tick.rate)
        seg.effort = tick.tension
        self.centroid.header.stamp = stamp
        self.centroid.point.x = sum(tick.legs) / len(tick.legs)
        self.regime.data = regime_text(tick.regime)
        return stamp


_SLIP_COLOURS = {
    Slip.STILL: ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0),
    Slip.FORWARD: ColorRGBA(r=0.1, g=0.4, b=1.0, a=1.0),
    Slip.BACKWARD: ColorRGBA(r=1.0, g=0.2, b=0.1, a=1.0),
}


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
        """A full MarkerArray for one tick's state."""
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
        legs.colors = [_SLIP_COLOURS[s] for s in tick.regime.slip]
        label = self._marker(2, Marker.TEXT_VIEW_FACING, stamp)
        label.pose.position.x = centroid
        label.pose.position.z = 0.5
        label.scale.z = 0.2
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = regime_text(tick.regime)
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
