"""Runs read back from bags: states, model, offline re-simulation. No ROS import."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from .bag import BagReader
from .model import Crawler, CrawlerParams, params_from_dict
from .model.scenario import DEFAULT_CRAWLER


def _stamp(msg: object) -> int:
    s = msg.header.stamp  # type: ignore[attr-defined]
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


@dataclass
class Run:
    """What a recording says about one crawler (topics under ``prefix``)."""

    legs: list[tuple[int, list[float], list[float], list[float]]] = field(default_factory=list)
    segments: list[tuple[int, list[float], list[float], list[float]]] = field(
        default_factory=list)
    regime: list[tuple[int, str]] = field(default_factory=list)  # (log time, code)
    resets: list[int] = field(default_factory=list)  # stamps (ns) of resets
    model: dict[str, object] | None = None

    @property
    def params(self) -> CrawlerParams:
        """The crawler parameters recorded on state/model (the paper's defaults if absent)."""
        if self.model is None:
            return params_from_dict(DEFAULT_CRAWLER)
        # state/model also carries the initial state and clock settings: take the four keys
        return params_from_dict({k: v for k, v in self.model.items() if k in DEFAULT_CRAWLER},
                                "state/model")


def load_run(path: str | Path, prefix: str = "") -> Run:
    """Decode the crawler topics of a bag (``prefix`` is a namespace like ``/robot1``)."""
    reader = BagReader(path)
    names = {f"{prefix}/state/{t}": t for t in ("legs", "segments", "regime", "events",
                                                 "model")}
    present = [t for t in names if t in reader.topics()]
    run = Run()
    for bm, msg in reader.decoded(present):
        kind = names[bm.topic]
        if kind in ("legs", "segments"):
            row = (_stamp(msg), list(msg.position), list(msg.velocity),  # type: ignore
                   list(msg.effort))  # type: ignore[attr-defined]
            (run.legs if kind == "legs" else run.segments).append(row)
        elif kind == "regime":
            run.regime.append((bm.log_time_ns, msg.data.split()[0]))  # type: ignore
        elif kind == "events":
            data = json.loads(msg.data)  # type: ignore[attr-defined]
            if data.get("reset"):
                run.resets.append(round(float(data["stamp"]) * 1e9))
        elif kind == "model" and run.model is None:
            run.model = json.loads(msg.data)  # type: ignore[attr-defined]
    return run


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
        crawler.advance(rate, (stamp - prev) * 1e-9)
        prev = stamp
        dev_x = max(dev_x, max(abs(a - b) for a, b in zip(crawler.legs, legs_at[stamp])))
        dev_t = max(dev_t, max(abs(a - b) for a, b in zip(crawler.tension, tension)))
        compared += 1
    if not compared or crawler is None:
        raise ValueError("no consecutive state/segments and state/legs messages to compare")
    return Resim(compared, dev_x, dev_t, events + crawler.event_count,
                 dissipated + crawler.dissipated)
