"""The crawler's state as Rerun entities, and the blueprint that lays them out. No ROS import.

One home for the mapping: a recorded bag logs whole columns through it, a live run one
message at a time (batches of one); both give the same entities on the timeline
``sim_time`` (the simulation's stamps, as durations in nanoseconds):

- ``legs/leg_j``: leg j's position, one row per ``state/legs`` message;
- ``segments/eps/segment_i``, ``segments/tension/segment_i``: eps_i and T_i per
  ``state/segments`` message;
- ``regime/leg_j``: the slip of leg j (``+``, ``-``, ``0``) as state changes, for the state
  timeline; ``events``: each slip event at its exact time, and resets;
- ``crawler/body``, ``crawler/legs``: the body and its legs in 3D, the legs coloured by
  their slip (``dialect.SLIP_RGBA``);
- for N = 2, ``stasis/K``: the stasis polygon K, and ``stasis/tension``: the tension T
  moving in it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from ..dialect import SLIP_CHARS, SLIP_RGBA, EventRecord, leg_names, segment_names
from ..model import CrawlerParams, StasisDomain

TIMELINE = "sim_time"
LEGS, EPS, TENSION = "legs", "segments/eps", "segments/tension"
REGIME, EVENTS = "regime", "events"
SCENE, STASIS = "crawler", "stasis"
BODY, LEG_POINTS = f"{SCENE}/body", f"{SCENE}/legs"
POLYGON, TENSION_POINT = f"{STASIS}/K", f"{STASIS}/tension"

#: What each slip character means, in the state timeline and the event log.
SLIP_WORDS = {"+": "sliding forward", "-": "sliding backward", "0": "still"}
BODY_RGBA = (0.2, 0.7, 0.3, 1.0)  # the live Foxglove scene's colours
POLYGON_RGBA = (0.9, 0.3, 0.3, 1.0)
TENSION_RGBA = (1.0, 0.85, 0.1, 1.0)
LEG_RADIUS, BODY_RADIUS = 0.12, 0.03
#: Series colours, leg j / segment i by turns (matplotlib's default cycle, as in the plots).
PALETTE = ((31, 119, 180, 255), (255, 127, 14, 255), (44, 160, 44, 255), (214, 39, 40, 255),
           (148, 103, 189, 255), (140, 86, 75, 255), (227, 119, 194, 255),
           (127, 127, 127, 255), (188, 189, 34, 255), (23, 190, 207, 255))


def rgba8(rgba: Sequence[float]) -> tuple[int, int, int, int]:
    """An RGBA colour of 0..1 floats as the 0..255 integers Rerun stores."""
    r, g, b, a = (round(max(0.0, min(1.0, c)) * 255) for c in rgba)
    return r, g, b, a


_SLIP8 = {c: rgba8(SLIP_RGBA[c]) for c in SLIP_CHARS}


def leg_entity(j: int) -> str:
    """``legs/leg_{j+1}`` for the 0-based leg ``j``."""
    return f"{LEGS}/{leg_names(j + 1)[j]}"


def _times(stamps: Sequence[int]) -> list[rr.TimeColumn]:
    ns = np.asarray(stamps, dtype=np.int64).astype("timedelta64[ns]")
    return [rr.TimeColumn(TIMELINE, duration=ns)]


def _matrix(rows: Sequence[Sequence[float]], width: int) -> npt.NDArray[np.float64]:
    m = np.asarray(rows, dtype=np.float64)
    if m.ndim != 2 or m.shape[1] != width:
        raise ValueError(f"expected rows of {width} values")
    return m


class RecordingLogger:
    """Logs the crawler's state records into one Rerun recording (any sink: a file, a
    viewer). Keeps the last slip of each leg so that only changes become state changes."""

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.last_code = ""
        self._styled: int | None = None  # N of the names and colours logged

    # -- static: what does not change over the run ------------------------------------------

    def model(self, params: CrawlerParams) -> None:
        """Names, colours and, for N = 2, the stasis polygon K of the crawler's model."""
        n = params.segments
        self._styles(n)
        if n == 2:
            verts = StasisDomain(params).vertices()
            loop = [*verts, verts[0]]
            self.rec.log(POLYGON, rr.LineStrips2D([loop], colors=[rgba8(POLYGON_RGBA)],
                                                  radii=[0.01 * params.force_scale],
                                                  labels=["K"]), static=True)
            scale = params.force_scale
            self.rec.log(TENSION_POINT, rr.Points2D.from_fields(
                radii=[0.04 * scale], colors=[rgba8(TENSION_RGBA)]), static=True)

    def _styles(self, n: int) -> None:
        if self._styled == n:
            return
        self._styled = n
        rec = self.rec
        for j, name in enumerate(leg_names(n)):
            rec.log(leg_entity(j), rr.SeriesLines(names=[name.replace("_", " ")],
                                                  colors=[PALETTE[j % len(PALETTE)]]),
                    static=True)
            rec.log(f"{REGIME}/{name}", rr.StateConfiguration(
                values=list(SLIP_CHARS), labels=[SLIP_WORDS[c] for c in SLIP_CHARS],
                colors=[_SLIP8[c] for c in SLIP_CHARS]), static=True)
        for i, name in enumerate(segment_names(n)):
            colour = [PALETTE[i % len(PALETTE)]]
            rec.log(f"{EPS}/{name}", rr.SeriesLines(names=[f"eps {i + 1}"], colors=colour),
                    static=True)
            rec.log(f"{TENSION}/{name}", rr.SeriesLines(names=[f"T {i + 1}"], colors=colour),
                    static=True)
        rec.log(LEG_POINTS, rr.Points3D.from_fields(
            radii=[LEG_RADIUS], labels=[s.replace("_", " ") for s in leg_names(n)],
            show_labels=False), static=True)
        rec.log(BODY, rr.LineStrips3D.from_fields(radii=[BODY_RADIUS],
                                                  colors=[rgba8(BODY_RGBA)]), static=True)

    # -- over time ---------------------------------------------------------------------------

    def legs(self, stamps: Sequence[int], positions: Sequence[Sequence[float]]) -> None:
        """``state/legs`` messages: one row per message on every leg's series, and the body."""
        if not stamps:
            return
        width = len(positions[0])
        x = _matrix(positions, width)
        self._styles(width - 1)
        times = _times(stamps)
        rec = self.rec
        for j in range(width):
            rec.send_columns(leg_entity(j), times, rr.Scalars.columns(scalars=x[:, j]))
        points = np.zeros((len(stamps), width, 3))
        points[:, :, 0] = x
        rec.send_columns(LEG_POINTS, times, rr.Points3D.columns(
            positions=points.reshape(-1, 3)).partition([width] * len(stamps)))
        rec.send_columns(BODY, times, rr.LineStrips3D.columns(
            strips=list(points)).partition([1] * len(stamps)))

    def segments(self, stamps: Sequence[int], eps: Sequence[Sequence[float]],
                  tension: Sequence[Sequence[float]]) -> None:
        """``state/segments`` messages: eps and T per segment; T in K for N = 2."""
        if not stamps:
            return
        width = len(eps[0])
        e, t = _matrix(eps, width), _matrix(tension, width)
        times = _times(stamps)
        rec = self.rec
        for i, name in enumerate(segment_names(width)):
            rec.send_columns(f"{EPS}/{name}", times, rr.Scalars.columns(scalars=e[:, i]))
            rec.send_columns(f"{TENSION}/{name}", times, rr.Scalars.columns(scalars=t[:, i]))
        if width == 2:
            rec.send_columns(TENSION_POINT, times, rr.Points2D.columns(positions=t))

    def regime(self, stamps: Sequence[int], codes: Sequence[str]) -> None:
        """``state/regime`` codes (stamped with their tick): each leg's changes of slip, and
        the legs' colours in 3D when the code changes."""
        changed_at: list[int] = []
        changed: list[str] = []
        per_leg: dict[int, tuple[list[int], list[str]]] = {}
        last = self.last_code
        for stamp, code in zip(stamps, codes):
            if code == last:
                continue
            for j, c in enumerate(code):
                if j >= len(last) or last[j] != c:
                    at, states = per_leg.setdefault(j, ([], []))
                    at.append(stamp)
                    states.append(c)
            changed_at.append(stamp)
            changed.append(code)
            last = code
        self.last_code = last
        rec = self.rec
        for j, (at, states) in sorted(per_leg.items()):
            rec.send_columns(f"{REGIME}/{leg_names(j + 1)[j]}", _times(at),
                             rr.StateChange.columns(state=states))
        if changed:
            colours = [_SLIP8.get(c, _SLIP8["0"]) for code in changed for c in code]
            rec.send_columns(LEG_POINTS, _times(changed_at), rr.Points3D.columns(
                colors=colours).partition([len(code) for code in changed]))

    def events(self, events: Sequence[EventRecord]) -> None:
        """``state/events``: slip events at their exact times, and resets."""
        if not events:
            return
        texts, levels, colours = [], [], []
        for e in events:
            if e.reset:
                texts.append("reset")
                levels.append("WARN")
                colours.append((255, 255, 255, 255))
                continue
            texts.append(f"leg {e.leg}: {SLIP_WORDS[e.before]} -> {SLIP_WORDS[e.after]}")
            levels.append("INFO")
            colours.append(_SLIP8[e.after])
        self.rec.send_columns(EVENTS, _times([e.stamp_ns for e in events]), rr.TextLog.columns(
            text=texts, level=levels, color=colours))


def blueprint(params: CrawlerParams | None) -> rrb.Blueprint:
    """The first screen: legs, eps and tension against time and the regime timeline on the
    left; the crawler in 3D, K with T (N = 2) and the slip events on the right; the time
    panel on ``sim_time`` (its slider seeks, plays, pauses and sets the speed)."""
    right: list[rrb.View] = [rrb.Spatial3DView(
        origin=SCENE, name="crawler (legs coloured by slip)",
        eye_controls=rrb.EyeControls3D(position=(0.0, -6.0, 2.5), look_target=(1.0, 0.0, 0.0),
                                       eye_up=(0.0, 0.0, 1.0), tracking_entity=LEG_POINTS))]
    if params is not None and params.segments == 2:
        xs, ys = zip(*StasisDomain(params).vertices())
        pad = 0.15 * params.force_scale
        right.append(rrb.Spatial2DView(
            origin=STASIS, name="tension T in the stasis domain K",
            visual_bounds=rrb.VisualBounds2D(x_range=(min(xs) - pad, max(xs) + pad),
                                             y_range=(min(ys) - pad, max(ys) + pad))))
    right.append(rrb.TextLogView(origin=EVENTS, name="slip events"))
    left = rrb.Vertical(
        rrb.TimeSeriesView(origin=LEGS, name="leg positions"),
        rrb.Horizontal(rrb.TimeSeriesView(origin=EPS, name="eps (actuated rest lengths)"),
                       rrb.TimeSeriesView(origin=TENSION, name="tension")),
        rrb.StateTimelineView(origin=REGIME, name="regime: slip of each leg"),
        row_shares=[3, 2, 1.5])
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*right), column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE))
