"""Runs read back from bags: states, model, offline re-simulation. No ROS import.

One time base everywhere: the simulation's. Legs and segments carry it in their header
stamps, events in their own stamps; a ``state/regime`` text has no stamp, so each takes the
stamp of the ``state/legs`` message of the same tick (the simulator publishes both in one
tick: the legs message received closest to it). A time reset (ResetSimulation TIME) starts
the stamps again at 0: each row has an epoch, the time resets before it, and (epoch, stamp)
names a tick. Every state text is read with the topic dialect (``crawler_ros.dialect``); a
message that does not follow it is a one-line ``DialectError``. A bag is anyone's: a crawler
topic of another type than the simulator publishes (a String on ``state/legs``), or a message
without the fields of its type (a forged schema), is one line too, never the AttributeError
of a missing field.
"""

from __future__ import annotations

import bisect
import math
import re
from collections import defaultdict, deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

from . import dialect, timebase
from .bag import BagError, BagReader
from .model import Crawler, CrawlerParams, ModelError, Scenario, friction_forces, params_from_dict
from .model.params import DEFAULTS
from .tables import SIM

Row = tuple[int, list[float], list[float], list[float]]

_KINDS = {dialect.LEGS: "legs", dialect.SEGMENTS: "segments", dialect.REGIME: "regime",
          dialect.EVENTS: "events", dialect.MODEL: "model", dialect.CALLS: "calls",
          dialect.PIECES: "pieces"}
_STATE = re.compile(r"^(.*)/(state/(?:legs|segments|regime|events|model))$")
#: Most constant-rate pieces kept from a recording (a bound before anything is kept).
MAX_PIECES = 1_000_000
#: The type of each crawler topic read here: the one the simulator publishes (its table).
TYPES = {i.name: i.type_name for i in SIM.interfaces if i.name in _KINDS}
_TYPED = re.compile(r"^(.*)/(" + "|".join(re.escape(t) for t in TYPES) + r")$")


@dataclass
class Run:
    """What a recording says about one crawler (topics under ``prefix``).

    Every time is a simulation stamp in nanoseconds.
    """

    legs: list[Row] = field(default_factory=list)
    segments: list[Row] = field(default_factory=list)
    regime: list[tuple[int, str]] = field(default_factory=list)  # (stamp, code)
    resets: list[int] = field(default_factory=list)  # stamps of resets
    #: (epoch, stamp) -> scope ("state", "time", "all") of each reset
    reset_keys: dict[tuple[int, int], str] = field(default_factory=dict)
    #: (epoch, stamp) -> the exact pieces of a tick whose rate changed inside it
    pieces: dict[tuple[int, int], list[tuple[list[float], float]]] = field(default_factory=dict)
    calls: list[dialect.CallRecord] = field(default_factory=list)
    events: list[dialect.EventRecord] = field(default_factory=list)  # slips and resets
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


def wrong_types(reader: BagReader) -> list[str]:
    """The crawler topics of the bag (any namespace) whose type is not the one the simulator
    publishes, each as ``"topic is TYPE, not EXPECTED"`` (bounded, printable)."""
    return [f"{_shown(topic)} is {_shown(found or 'of no type')}, not {expected}"
            for topic, found, expected in _mistyped(reader, reader.topics())]


def _mistyped(reader: BagReader, topics: Iterable[str]) -> list[tuple[str, str, str]]:
    """(topic, its type, the expected type) of the crawler topics among ``topics`` whose
    type is not the simulator's."""
    infos = reader.topics()
    out = []
    for topic in sorted(topics):
        m = _TYPED.match(topic)
        if m and infos[topic].type != TYPES[m.group(2)]:
            out.append((topic, infos[topic].type, TYPES[m.group(2)]))
    return out


def _shown(text: str, limit: int = 200) -> str:
    """A name from a bag: control characters as '?', cut (it may be anything)."""
    shown = "".join(c if c.isprintable() else "?" for c in text[:limit])
    return shown + (f"... ({len(text) - limit} more characters)" if len(text) > limit else "")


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


def _row(msg: SimpleNamespace, width: int | None, topic: str) -> Row:
    try:
        pos = _floats(msg.position)
        vel = _floats(msg.velocity)
        eff = _floats(msg.effort)
        stamp = msg.header.stamp
        sec, nanosec = stamp.sec, stamp.nanosec
    except (AttributeError, TypeError) as e:
        raise dialect.DialectError(f"{_shown(topic)}: a message without the fields of "
                                   f"{TYPES[dialect.LEGS]} ({_why(e)})") from None
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nanosec)) or \
            not 0 <= nanosec < timebase.NS:
        raise dialect.DialectError(f"{_shown(topic)}: a header stamp that is not a time")
    if not pos or len(vel) != len(pos) or len(eff) != len(pos) or \
            (width is not None and len(pos) != width):
        raise dialect.DialectError(
            f"{_shown(topic)}: a message with {len(pos)} positions, {len(vel)} velocities and "
            f"{len(eff)} efforts (expected {width or 'the same number'} of each)")
    return timebase.stamp_ns(stamp), pos, vel, eff


def _floats(values: Iterable[object]) -> list[float]:
    """The numbers of a float64[] field; TypeError if they are not numbers (a forged
    schema, or no sequence at all)."""
    items = list(values)
    out = [v for v in items if isinstance(v, float)]
    if len(out) == len(items):
        return out
    return [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else
            _not_a_number(v) for v in items]


def _not_a_number(value: object) -> float:
    raise TypeError(f"{type(value).__name__} where a float64 belongs")


def _text(msg: SimpleNamespace, topic: str) -> str:
    """The ``data`` of a std_msgs/String message; DialectError if it has none."""
    data = getattr(msg, "data", None)
    if not isinstance(data, str):
        raise dialect.DialectError(f"{_shown(topic)}: a message without the text field of "
                                   f"{TYPES[dialect.REGIME]}")
    return data


def _why(e: BaseException) -> str:
    return f"{type(e).__name__}: {_shown(str(e).splitlines()[0] if str(e) else '', 100)}"


def load_run(path: str | Path, prefix: str | None = None) -> Run:
    """Decode the crawler topics of a bag (``prefix``: a namespace like ``/robot1``; by
    default the bag's only crawler). BagError / DialectError (ValueErrors) if unusable."""
    reader = BagReader(path)
    ns = find_namespace(reader, prefix)
    names = {f"{ns}/{t}": k for t, k in _KINDS.items()}
    present = [t for t in names if t in reader.topics()]
    wrong = _mistyped(reader, present)
    if wrong:
        topic, found, expected = wrong[0]
        raise BagError(f"{reader.path}: {_shown(topic)} is {_shown(found or 'of no type')}, "
                       f"not {expected}: the topic has the wrong type (a recording of "
                       "another program?)")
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
            code = dialect.parse_regime(_text(msg, bm.topic)).code
            regime_log.append((bm.log_time_ns, code))
        elif kind == "events":
            event = dialect.parse_event(_text(msg, bm.topic))
            run.events.append(event)
            if event.reset:
                run.resets.append(event.stamp_ns)
                run.reset_keys[(event.epoch, event.stamp_ns)] = event.scope
        elif kind == "pieces":
            stamp, epoch, pieces = dialect.parse_pieces(_text(msg, bm.topic))
            if len(run.pieces) >= MAX_PIECES:
                raise dialect.DialectError(f"{bm.topic}: more than {MAX_PIECES} messages")
            run.pieces[(epoch, stamp)] = pieces
        elif kind == "calls":
            run.calls.append(dialect.parse_call(_text(msg, bm.topic)))
        elif kind == "model" and run.model is None:
            run.model = dialect.parse_model(_text(msg, bm.topic))
    if run.model is not None:
        n = run.params.segments  # a junk model is refused here, in one line
        if "segments" in width and width["segments"] != n:
            raise dialect.DialectError(f"{ns}/{dialect.SEGMENTS}: {width['segments']} "
                                       f"segments, {ns}/{dialect.MODEL} says {n}")
    if "segments" in width and "legs" in width and width["legs"] != width["segments"] + 1:
        raise dialect.DialectError(f"{ns}/{dialect.LEGS}: {width['legs']} legs for "
                                   f"{width['segments']} segments (expected one more)")
    legs_width = width.get("legs")
    bad = next((c for _t, c in regime_log if legs_width and len(c) != legs_width), None)
    if bad is not None:
        raise dialect.DialectError(f"{ns}/{dialect.REGIME}: code {bad[:40]!r} has "
                                   f"{len(bad)} legs, state/legs has {legs_width}")
    run.regime = _stamp_regimes(regime_log, legs_log)
    return run


def load_calls(reader: BagReader, limit: int = 10_000) -> list[tuple[str, dialect.CallRecord]]:
    """The service calls and action goals recorded on every ``<ns>/state/calls``, in recorded
    order, as (namespace, record); at most ``limit``. DialectError on a malformed one."""
    infos = reader.topics()  # one of another type is left out (wrong_types says so)
    topics = [t for t in infos if t.endswith("/" + dialect.CALLS)
              and infos[t].type == TYPES[dialect.CALLS]]
    out: list[tuple[str, dialect.CallRecord]] = []
    for bm, msg in reader.decoded(topics):
        if len(out) >= limit:
            break
        ns = bm.topic[: -len(dialect.CALLS) - 1]
        out.append((ns, dialect.parse_call(_text(msg, bm.topic))))
    return out


def call_summary(record: dialect.CallRecord) -> str:
    """One line for a call: its time, the interface, the request and what came of it."""
    req = ", ".join(f"{k}={v}" for k, v in record.request.items() if k != "goal")
    res = record.result
    status = res.get("status", "")
    text = f"t={timebase.seconds(record.stamp_ns):.9g} s  {record.call}"
    if req:
        text += f" {req}"
    text += f" -> {status} {res.get('code', '')}"
    if res.get("message"):
        text += f" ({res['message']})"
    return text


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


def seeded(params: CrawlerParams, eps: list[float], legs: list[float],
           tension: list[float]) -> Crawler:
    """A crawler in a recorded state. The simulator's tension is its own state, evolved
    tick by tick; recomputed from legs and eps it can differ in the last bit, so the recorded
    one is taken as it is (it lies in K: it was published from a valid state)."""
    crawler = Crawler(params, eps, legs, record_events=False)
    if list(tension) != crawler.tension:
        # the solver's own setter (the one reconfigure uses); no public one takes a tension
        crawler._solver.set_tension(tension, crawler.domain.active(tension))  # noqa: SLF001
    return crawler


def epochs(rows: list[Row]) -> list[int]:
    """The time base of each row in recorded order: the stamps dropped before it (each time
    reset starts them again at 0)."""
    out, epoch, prev = [], 0, None
    for row in rows:
        if prev is not None and row[0] < prev:
            epoch += 1
        prev = row[0]
        out.append(epoch)
    return out


def resimulate(run: Run) -> Resim:
    """Replay the recorded applied rates and tick stamps through the solver; compare.

    Goes through ``state/segments`` in recorded order, each with its ``state/legs`` twin
    (same epoch and stamp, in order); a tick whose rate changed inside it is replayed from its
    exact pieces (``state/pieces``). Starts from the first pair, and again (from the recorded
    state) after every reset and where time did not advance. Raises ValueError if there is
    nothing to compare.
    """
    legs_q: dict[tuple[int, int], deque[list[float]]] = defaultdict(deque)
    for epoch, (s, pos, _v, _e) in zip(epochs(run.legs), run.legs):
        legs_q[(epoch, s)].append(pos)
    params = run.params
    crawler: Crawler | None = None
    prev = (0, 0)
    compared, dev_x, dev_t = 0, 0.0, 0.0
    events, dissipated = 0, 0.0
    for epoch, (stamp, eps, rate, tension) in zip(epochs(run.segments), run.segments):
        key = (epoch, stamp)
        if not legs_q.get(key):
            continue
        legs = legs_q[key].popleft()
        if len(eps) != params.segments or len(legs) != params.segments + 1:
            raise dialect.DialectError(
                f"the recorded states have {len(eps)} segments and {len(legs)} "
                f"legs; state/model says {params.segments} segments")
        if crawler is not None and run.reset_keys.get(key) == "time" and key[0] > prev[0]:
            prev = key  # time alone was reset: the same crawler goes on from 0
            dev_x = _worst(dev_x, crawler.legs, legs)
            compared += 1
            continue
        if crawler is None or key in run.reset_keys or key <= prev:
            if crawler is not None:
                events += crawler.event_count
                dissipated += crawler.dissipated
            crawler = seeded(params, eps, legs, tension)
            prev = key
            continue
        pieces = run.pieces.get(key)
        if pieces is not None and abs(sum(d for _r, d in pieces)
                                      - timebase.seconds(stamp - prev[1])) < 1e-9:
            for piece_rate, duration in pieces:
                crawler.advance(piece_rate, duration)
        else:
            crawler.advance(rate, timebase.seconds(stamp - prev[1]))
        prev = key
        dev_x = _worst(dev_x, crawler.legs, legs)
        dev_t = _worst(dev_t, crawler.tension, tension)
        compared += 1
    if not compared or crawler is None:
        raise ValueError("no consecutive state/segments and state/legs messages to compare")
    return Resim(compared, dev_x, dev_t, events + crawler.event_count,
                 dissipated + crawler.dissipated)
