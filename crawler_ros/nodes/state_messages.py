"""Solver state -> standard ROS messages (JointState, PointStamped, String, MarkerArray)."""

from __future__ import annotations

import json

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PointStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from ..model import Crawler, Event, Slip, StasisDomain, friction_forces


def stamp_of(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def regime_text(crawler: Crawler) -> str:
    """``state/regime``: the per-leg code, then ``faces=...`` and ``nonunique`` when they apply.

    Examples: ``000`` (stasis, inside K), ``0+0 faces=leg_2+``, ``-++ faces=leg_1-,leg_2+,leg_3+
    nonunique``. The first token is always one character per leg.
    """
    regime = crawler.regime
    text = regime.code
    faces = regime.faces
    if faces:
        text += " faces=" + ",".join(f.name for f in faces)
    if not regime.unique:
        text += " nonunique"
    return text


def event_text(event: Event, stamp_s: float) -> str:
    """``state/events``: one JSON object per slip event, with its exact time."""
    return json.dumps({"stamp": stamp_s, "leg": event.leg + 1, "from": event.before.char,
                       "to": event.after.char})


class StateMessages:
    """Reusable messages for the simulator's state topics (filled in place every tick)."""

    def __init__(self, segments: int, frame_id: str) -> None:
        self.legs = JointState()
        self.legs.header.frame_id = frame_id
        self.legs.name = [f"leg_{j + 1}" for j in range(segments + 1)]
        self.segments = JointState()
        self.segments.header.frame_id = frame_id
        self.segments.name = [f"segment_{i + 1}" for i in range(segments)]
        self.centroid = PointStamped()
        self.centroid.header.frame_id = frame_id
        self.regime = String()

    def fill(self, crawler: Crawler, stamp: Time, leg_velocity: list[float],
             applied_rate: tuple[float, ...]) -> None:
        """Write the crawler's state; ``leg_velocity`` is the mean over the last tick."""
        legs = self.legs
        legs.header.stamp = stamp
        legs.position = list(crawler.legs)
        legs.velocity = leg_velocity
        legs.effort = list(friction_forces(crawler.tension))
        seg = self.segments
        seg.header.stamp = stamp
        seg.position = list(crawler.eps)
        seg.velocity = list(applied_rate)
        seg.effort = list(crawler.tension)
        self.centroid.header.stamp = stamp
        self.centroid.point.x = sum(crawler.legs) / len(crawler.legs)
        self.regime.data = regime_text(crawler)


_SLIP_COLOURS = {
    Slip.STILL: ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0),
    Slip.FORWARD: ColorRGBA(r=0.1, g=0.4, b=1.0, a=1.0),
    Slip.BACKWARD: ColorRGBA(r=1.0, g=0.2, b=0.1, a=1.0),
}


class MarkerBuilder:
    """The body (segments, legs coloured by slip) and, for N = 2, the stasis polygon.

    The polygon is drawn in the plane z = 0 below the body (y = -1.5), in units of the largest
    friction bound, with the current tension as a sphere; the text above the body is the regime.
    """

    POLYGON_OFFSET_Y = -1.5

    def __init__(self, crawler: Crawler, frame_id: str, namespace: str = "crawler") -> None:
        self.frame_id = frame_id
        self.ns = namespace
        self.polygon: list[tuple[float, ...]] = []
        if crawler.params.segments == 2:
            self.polygon = StasisDomain(crawler.params).vertices()
        self.scale = 1.0 / crawler.params.force_scale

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

    def build(self, crawler: Crawler, stamp: Time) -> MarkerArray:
        """A full MarkerArray for the current state."""
        out = MarkerArray()
        points = [Point(x=x) for x in crawler.legs]
        body = self._marker(0, Marker.LINE_STRIP, stamp)
        body.scale.x = 0.04
        body.color = ColorRGBA(r=0.2, g=0.7, b=0.3, a=1.0)
        body.points = points
        legs = self._marker(1, Marker.SPHERE_LIST, stamp)
        legs.scale.x = legs.scale.y = legs.scale.z = 0.15
        legs.points = points
        legs.colors = [_SLIP_COLOURS[s] for s in crawler.slip]
        label = self._marker(2, Marker.TEXT_VIEW_FACING, stamp)
        label.pose.position.x = sum(crawler.legs) / len(crawler.legs)
        label.pose.position.z = 0.5
        label.scale.z = 0.2
        label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        label.text = regime_text(crawler)
        out.markers = [body, legs, label]
        if self.polygon:
            s, y0 = self.scale, self.POLYGON_OFFSET_Y
            poly = self._marker(3, Marker.LINE_STRIP, stamp)
            poly.scale.x = 0.02
            poly.color = ColorRGBA(r=0.9, g=0.3, b=0.3, a=1.0)
            poly.points = [Point(x=v[0] * s, y=y0 + v[1] * s) for v in
                           [*self.polygon, self.polygon[0]]]
            dot = self._marker(4, Marker.SPHERE, stamp)
            dot.scale.x = dot.scale.y = dot.scale.z = 0.08
            dot.color = ColorRGBA(r=1.0, g=0.9, b=0.1, a=1.0)
            dot.pose.position.x = crawler.tension[0] * s
            dot.pose.position.y = y0 + crawler.tension[1] * s
            out.markers += [poly, dot]
        return out
