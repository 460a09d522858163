"""Runs read back from bags: states, model, offline re-simulation. No ROS import.

One time base everywhere: the simulation's. Legs and segments carry it in their header
stamps, events in their own stamps; a ``state/regime`` text has no stamp, so each takes the
stamp of the ``state/legs`` message of the same tick (the simulator publishes both in one
tick: the legs message received closest to it). Every state text is read with the topic
dialect (``crawler_ros.dialect``); a message that does not follow it is a one-line
``DialectError``.
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from . import dialect, timebase
from .bag import BagError, BagReader
from .model import Crawler, CrawlerParams, ModelError, Scenario, friction_forces, params_from_dict
from .model.params import DEFAULTS

Row = tuple[int, list[float], list[float], list[float]]

_KINDS = {dialect.LEGS: "legs", dialect.SEGMENTS: "segments", dialect.REGIME: "regime",
          dialect.EVENTS: "events", dialect.MODEL: "model"}
_STATE = re.compile(r"^(.*)/(state/(?:legs|segments|regime|events|model))$")


@dataclass
class Run:
    """What a recording says about one crawler (topics under ``prefix``).

    Every time is a simulation stamp in nanoseconds.
    """

    legs: list[Row] = field(default_factory=list)
    segments: list[Row] = field(default_factory=list)
    regime: list[tuple[int, str]] = field(default_factory=list)  # (stamp, code)
    resets: list[int] = field(default_factory=list)  # stamps of resets
    model: dict[str, object] | None = None
    namespace: str = ""

    @property
    def params(self) -> CrawlerParams:
        """The crawler parameters recorded on state/model (the paper's defaults if absent)."""
        if self.model is None:
            return params_from_dict(DEFAULTS)
        return params_from_dict(dialect.model_params(self.model), dialect.MODEL)

    @property
    def start_ns(self) -> int:
        """The first stamp of the run (time zero of plots)."""
        stamps = [r[0] for r in self.legs[:1] + self.segments[:1]] + [s for s, _ in
                                                                       self.regime[:1]]
        return min(stamps, default=0)


def crawlers(reader: BagReader) -> list[str]:
    """The namespaces of the crawlers whose state topics the bag holds ('' = the root)."""
    found = {m.group(1) for t in reader.topics() if (m := _STATE.match(t))}
    return sorted(found)


def find_namespace(reader: BagReader, namespace: str | None = None) -> str:
    """The crawler to read: ``namespace`` if given, else the only one in the bag.

    BagError if there is none, if there are several (listed: pick one with --namespace),
    or if ``namespace`` holds no crawler.
    """
    found = crawlers(reader)
    if namespace is not None and namespace != "":
        ns = "/" + namespace.strip("/")
        if ns not in found:
            listed = ", ".join(f or "/" for f in found) or "none"
            raise BagError(f"{reader.path}: no crawler under {ns} (crawlers in the bag: "
                           f"{listed})")
        return ns
    if not found:
        raise BagError(f"{reader.path}: no crawler state topics (state/legs, ...) in the bag")
    if len(found) > 1:
        raise BagError(f"{reader.path}: {len(found)} crawlers in the bag "
                       f"({', '.join(f or '/' for f in found)}): choose one with --namespace")
    return found[0]


def _row(msg: object, width: int | None, topic: str) -> Row:
    pos = list(msg.position)  # type: ignore[attr-defined]
    vel = list(msg.velocity)  # type: ignore[attr-defined]
    eff = list(msg.effort)  # type: ignore[attr-defined]
    if not pos or len(vel) != len(pos) or len(eff) != len(pos) or \
            (width is not None and len(pos) != width):
        raise dialect.DialectError(
            f"{topic}: a message with {len(pos)} positions, {len(vel)} velocities and "
            f"{len(eff)} efforts (expected {width or 'the same number'} of each)")
    return timebase.stamp_ns(msg.header.stamp), pos, vel, eff  # type: ignore[attr-defined]


def load_run(path: str | Path, prefix: str | None = None) -> Run:
    """Decode the crawler topics of a bag (``prefix``: a namespace like ``/robot1``; by
    default the bag's only crawler). BagError / DialectError (ValueErrors) if unusable."""
    reader = BagReader(path)
    ns = find_namespace(reader, prefix)
    names = {f"{ns}/{t}": k for t, k in _KINDS.items()}
    present = [t for t in names if t in reader.topics()]
    run = Run(namespace=ns)
    regime_log: list[tuple[int, str]] = []
    legs_log: list[tuple[int, int]] = []  # (log time, stamp)
    width: dict[str, int] = {}
    for bm, msg in reader.decoded(present):
        kind = names[bm.topic]
        if kind in ("legs", "segments"):
            row = _row(msg, width.get(kind), bm.topic)
            width.setdefault(kind, len(row[1]))
            if kind == "legs":
                run.legs.append(row)
                legs_log.append((bm.log_time_ns, row[0]))
            else:
                run.segments.append(row)
        elif kind == "regime":
            code = dialect.parse_regime(msg.data).code  # type: ignore[attr-defined]
            regime_log.append((bm.log_time_ns, code))
        elif kind == "events":
            event = dialect.parse_event(msg.data)  # type: ignore[attr-defined]
            if event.reset:
                run.resets.append(event.stamp_ns)
        elif kind == "model" and run.model is None:
            run.model = dialect.parse_model(msg.data)  # type: ignore[attr-defined]
    if run.model is not None:
        run.params  # noqa: B018 - a junk model is refused here, in one line
    legs_width = width.get("legs")
    bad = next((c for _t, c in regime_log if legs_width and len(c) != legs_width), None)
    if bad is not None:
        raise dialect.DialectError(f"{ns}/{dialect.REGIME}: code {bad[:40]!r} has "
                                   f"{len(bad)} legs, state/legs has {legs_width}")
    run.regime = _stamp_regimes(regime_log, legs_log)
    return run


#: Stretches of constant motion a schedule may have to be plotted (the plot's vertices).
MAX_PLOT_STRETCHES = 2_000_000


def run_of_scenario(scenario: Scenario, limit: int = MAX_PLOT_STRETCHES) -> Run:
    """A schedule file's run as a ``Run``, from the solver: one row at the start and after
    every stretch of constant motion (the motion is linear in between, so these vertices are
    the whole exact trajectory). ModelError if it has more than ``limit`` stretches."""
    crawler = scenario.crawler(record_events=False)
    run = Run(model={**scenario.params.as_dict()})
    count = 0

    def add(_t0: float, c: Crawler) -> None:
        nonlocal count
        count += 1
        if count > limit:
            raise ModelError("schedule", f"more than {limit:,} stretches of constant motion "
                                         "to plot; plot a shorter schedule")
        stamp = timebase.to_ns(c.time)
        tension = c.tension
        run.legs.append((stamp, c.legs, list(c.velocity), list(friction_forces(tension))))
        run.segments.append((stamp, c.eps, list(c.eps_rate), tension))
        run.regime.append((stamp, c.regime.code))

    add(0.0, crawler)
    count = 0
    run.regime[0] = (0, "0" * scenario.params.legs)  # nothing slid before the start
    crawler.run(scenario.schedule, on_segment=add)
    return run


def _stamp_regimes(regimes: list[tuple[int, str]], legs: list[tuple[int, int]]
                   ) -> list[tuple[int, str]]:
    """Each regime text with the stamp of the legs message received closest to it."""
    if not legs:
        return []
    legs = sorted(legs)
    times = [t for t, _ in legs]
    out = []
    for t, code in regimes:
        i = bisect.bisect_left(times, t)
        best = min((j for j in (i - 1, i) if 0 <= j < len(times)),
                   key=lambda j: abs(times[j] - t))
        out.append((legs[best][1], code))
    out.sort(key=lambda r: r[0])
    return out


def _worst(so_far: float, a: list[float], b: list[float]) -> float:
    """The largest |a_i - b_i| and ``so_far``; NaN counts as infinite (never hidden)."""
    for x, y in zip(a, b):
        d = abs(x - y)
        if not d <= so_far:
            so_far = d if d == d else math.inf
    return so_far


@dataclass(frozen=True)
class Resim:
    """The result of re-simulating a recording."""

    compared: int
    max_leg_deviation: float
    max_tension_deviation: float
    events: int  # slip events of the re-simulated run
    dissipated: float  # energy dissipated by friction, re-simulated


def resimulate(run: Run) -> Resim:
    """Replay the recorded applied rates and tick stamps through the solver; compare.

    Starts from the first ``state/segments`` message that has a ``state/legs`` twin (same
    stamp), and re-starts after every reset. Raises ValueError if there is nothing to compare.
    """
    legs_at = {s: pos for s, pos, _v, _e in run.legs}
    params = run.params
    crawler: Crawler | None = None
    prev = 0
    compared, dev_x, dev_t = 0, 0.0, 0.0
    events, dissipated = 0, 0.0
    resets = sorted(run.resets)
    for stamp, eps, rate, tension in sorted(run.segments, key=lambda r: r[0]):
        if stamp not in legs_at:
            continue
        if len(eps) != params.segments or len(legs_at[stamp]) != params.segments + 1:
            raise dialect.DialectError(
                f"the recorded states have {len(eps)} segments and {len(legs_at[stamp])} "
                f"legs; state/model says {params.segments} segments")
        if resets and stamp >= resets[0]:
            while resets and stamp >= resets[0]:
                resets.pop(0)
            crawler = None
        if crawler is None or stamp <= prev:
            if crawler is not None:
                events += crawler.event_count
                dissipated += crawler.dissipated
            crawler = Crawler(params, eps, legs_at[stamp], record_events=False)
            prev = stamp
            continue
        crawler.advance(rate, timebase.seconds(stamp - prev))
        prev = stamp
        dev_x = _worst(dev_x, crawler.legs, legs_at[stamp])
        dev_t = _worst(dev_t, crawler.tension, tension)
        compared += 1
    if not compared or crawler is None:
        raise ValueError("no consecutive state/segments and state/legs messages to compare")
    return Resim(compared, dev_x, dev_t, events + crawler.event_count,
                 dissipated + crawler.dissipated)
