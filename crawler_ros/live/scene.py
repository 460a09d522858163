"""The 3D scene of the live view (``foxglove.SceneUpdate``) from the crawler's state.

No ROS import: the bridge hands in plain numbers (leg positions, tensions, the regime code,
the model) and logs what comes out. The body and the legs (coloured by their slip) are drawn
in the state's frame; for N = 2 the stasis domain K (in units of the largest friction
bound) and the current tension T sit below the body in the frame ``crawler``, which the
transform published with every scene keeps at the centroid: the view follows the crawler.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from foxglove.messages import (
    Color,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from ..dialect import SLIP_RGBA
from ..model import CrawlerParams, StasisDomain
from ..timebase import split_ns
from .channels import FOLLOW_FRAME

#: Leg colours by slip (the ``state/regime`` alphabet), as RGBA: the markers' colours.
BODY_RGBA = (0.2, 0.7, 0.3, 1.0)
POLYGON_RGBA = (0.9, 0.3, 0.3, 1.0)
TENSION_RGBA = (1.0, 0.9, 0.1, 1.0)
TEXT_RGBA = (1.0, 1.0, 1.0, 1.0)
#: Where the stasis polygon sits, below the body (y), and the sizes drawn.
POLYGON_OFFSET_Y = -1.5
LEG_SIZE, BODY_WIDTH, TENSION_SIZE = 0.15, 0.04, 0.08

BODY_ID, STASIS_ID = "crawler/body", "crawler/stasis"


def _color(rgba: tuple[float, float, float, float]) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


def _stamp(ns: int) -> Timestamp:
    return Timestamp(*split_ns(ns))


def _at(x: float, y: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0))


@dataclass(frozen=True)
class CrawlerView:
    """One state as the scene draws it (checked by ``SceneBuilder.view``)."""

    stamp_ns: int
    frame_id: str
    legs: tuple[float, ...]
    code: str
    tension: tuple[float, ...]
    regime: str

    @property
    def centroid(self) -> float:
        """Mean leg position."""
        return sum(self.legs) / len(self.legs)


class SceneBuilder:
    """Scenes for one model (``set_model`` when the simulator's parameters change)."""

    def __init__(self, params: CrawlerParams | None = None) -> None:
        self.polygon: list[tuple[float, ...]] = []
        self.scale = 1.0
        self.set_model(params)

    def set_model(self, params: CrawlerParams | None) -> None:
        """The model whose stasis domain is drawn (N = 2 only; None: no polygon)."""
        self.polygon = StasisDomain(params).vertices() if params and params.segments == 2 \
            else []
        self.scale = 1.0 / params.force_scale if params else 1.0

    @staticmethod
    def view(stamp_ns: int, frame_id: str, legs: Sequence[float], regime: str,
             tension: Sequence[float]) -> CrawlerView | None:
        """The state to draw, or None if it is not a consistent one (N+1 legs, N tensions;
        a regime code of another length is drawn grey)."""
        legs, tension = tuple(legs), tuple(tension)
        if len(legs) < 2:
            return None
        if len(tension) != len(legs) - 1:
            tension = ()
        code = regime.split(" ", 1)[0] if regime else ""
        if len(code) != len(legs):
            code = "0" * len(legs)
        return CrawlerView(stamp_ns, frame_id or "world", legs, code, tension, regime)

    def scene(self, v: CrawlerView) -> SceneUpdate:
        """The body, legs and regime text; the stasis polygon and T for N = 2."""
        stamp = _stamp(v.stamp_ns)
        points = [Point3(x=x) for x in v.legs]
        body = SceneEntity(
            timestamp=stamp, frame_id=v.frame_id, id=BODY_ID,
            lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=_at(0.0),
                                 thickness=BODY_WIDTH, points=points,
                                 color=_color(BODY_RGBA))],
            spheres=[SpherePrimitive(pose=_at(x), size=Vector3(x=LEG_SIZE, y=LEG_SIZE,
                                                                z=LEG_SIZE),
                                     color=_color(SLIP_RGBA.get(c, SLIP_RGBA["0"])))
                     for x, c in zip(v.legs, v.code)],
            texts=[TextPrimitive(pose=_at(v.centroid, 0.0, 0.5), billboard=True,
                                 font_size=0.2, color=_color(TEXT_RGBA), text=v.regime)])
        entities = [body]
        if self.polygon and len(v.tension) == 2:
            s, y0 = self.scale, POLYGON_OFFSET_Y
            entities.append(SceneEntity(
                timestamp=stamp, frame_id=FOLLOW_FRAME, id=STASIS_ID, frame_locked=True,
                lines=[LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=_at(0.0),
                                     thickness=BODY_WIDTH / 2,
                                     points=[Point3(x=p[0] * s, y=y0 + p[1] * s)
                                             for p in self.polygon],
                                     color=_color(POLYGON_RGBA))],
                spheres=[SpherePrimitive(
                    pose=_at(v.tension[0] * s, y0 + v.tension[1] * s),
                    size=Vector3(x=TENSION_SIZE, y=TENSION_SIZE, z=TENSION_SIZE),
                    color=_color(TENSION_RGBA))]))
        return SceneUpdate(entities=entities)

    @staticmethod
    def follow(v: CrawlerView) -> FrameTransforms:
        """The frame ``crawler`` at the centroid, in the state's frame."""
        return FrameTransforms(transforms=[FrameTransform(
            timestamp=_stamp(v.stamp_ns), parent_frame_id=v.frame_id,
            child_frame_id=FOLLOW_FRAME, translation=Vector3(x=v.centroid),
            rotation=Quaternion(w=1.0))])
