"""Compute one chunk of a sweep: its points through the solver's batched periodic entry point.

A chunk is a pure function of (Sweep, chunk number): the same bytes come out whichever
process or machine runs it, which is what makes local and Dask results bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control.calibrated import CalibratedGait
from ..model import Crawler, CrawlerParams, ModelError, Step
from .spec import CLOSED_LOOP_GAITS, Point, Sweep

#: The result columns, after the varied parameters, with their Arrow type.
RESULT_COLUMNS = {
    "displacement_per_period": "float",
    "periodic": "bool",
    "periods_to_periodic": "int",  # null when not periodic within ``periods``
    "events_per_period": "int",
    "dissipated_per_period": "float",
    "stroke_per_period": "float",
    "cost_of_transport": "float",  # dissipated / |displacement|: inf where it does not move
    "unique": "bool",
    "periods_run": "int",
}
#: Closed loop: at most this many controller ticks to record its steady period.
MAX_CLOSED_LOOP_TICKS = 100_000


def _solver() -> Any:
    """The batched periodic entry point of the model (``run_periodic_many``)."""
    try:
        from ..model import periodic
    except ImportError:
        return None
    return periodic


def closed_loop_period(params: CrawlerParams, steps: Sequence[Step], name: str,
                       ) -> tuple[list[Step], tuple[float, ...], tuple[float, ...]]:
    """The calibrated controller's steady period and the state it starts from.

    The controller (``CalibratedGait``, with the open-loop gait's stroke and top rate, as
    ``crawler_gait`` builds it) is run in closed loop on the exact solver, one tick per
    command; its first period steers from the rest state, every later one starts at the
    same tension and commands the same rates (the gait is calibrated to a periodic shape),
    so period 2's ticks, replayed from the state at its start, are the closed-loop motion.
    Ticks last one phase duration: the motion is rate independent and the controller
    meets its targets exactly within a tick, so the tick length does not change the path.
    """
    stroke = sum(sum(abs(r) for r in s.eps_rate) * s.duration for s in steps)
    max_rate = max(max(abs(r) for r in s.eps_rate) for s in steps)
    gait = CalibratedGait(params, stroke, max_rate, CLOSED_LOOP_GAITS[name])
    dt = steps[0].duration
    crawler = Crawler(params, record_events=False)
    period: list[Step] = []
    start: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    for _ in range(MAX_CLOSED_LOOP_TICKS):
        which = gait.period
        if which == 2:
            assert start is not None
            return period, start[0], start[1]
        if which == 1 and start is None:
            start = (tuple(crawler.eps), tuple(crawler.legs))
        rate = gait.rate(crawler.tension, dt)
        if which == 1:
            period.append(Step(dt, rate))
        crawler.advance(rate, dt)
    raise ModelError("closed_loop", f"no steady period within {MAX_CLOSED_LOOP_TICKS} ticks")


def compute_chunk(sweep: Sweep, chunk: int) -> dict[str, list[Any]]:
    """Columns (point, varied parameters, results) of chunk ``chunk``, in point order."""
    indices = sweep.chunk_range(chunk)
    values = sweep.values(indices)
    points = [sweep.point(i, v) for i, v in zip(indices, values)]
    results = solve_points(points, sweep.periods)
    columns: dict[str, list[Any]] = {"point": list(indices)}
    for name in sweep.names:
        columns[name] = [v[name] for v in values]
    for name in RESULT_COLUMNS:
        columns[name] = [r[name] for r in results]
    return columns


def solve_points(points: Sequence[Point], periods: int) -> list[dict[str, Any]]:
    """The result columns of every point (closed-loop points that cannot run get NaNs)."""
    items: list[tuple[CrawlerParams, Sequence[Step]]] = []
    starts: list[tuple[tuple[float, ...] | None, tuple[float, ...] | None]] = []
    where: list[int | None] = []
    for p in points:
        if p.closed_loop:
            try:
                steps, eps0, legs0 = closed_loop_period(p.params, p.steps, p.gait)
            except ModelError:  # e.g. F- >= N F+: no leg can slide backward alone
                where.append(None)
                continue
            items.append((p.params, steps))
            starts.append((eps0, legs0))
        else:
            items.append((p.params, p.steps))
            starts.append((None, None))
        where.append(len(items) - 1)
    solved = _run_periodic(items, starts, periods)
    return [_row(solved[w]) if w is not None else _infeasible() for w in where]


def _run_periodic(items: Sequence[tuple[CrawlerParams, Sequence[Step]]],
                  starts: Sequence[tuple[tuple[float, ...] | None, tuple[float, ...] | None]],
                  periods: int) -> list[Any]:
    periodic = _solver()
    if periodic is None:
        return [_interim_periodic(p, s, periods, e, g) for (p, s), (e, g) in zip(items, starts)]
    if all(e is None for e, _ in starts):
        return periodic.run_periodic_many(items, periods)
    return [periodic.run_periodic(p, s, periods, eps0=e, legs0=g)
            for (p, s), (e, g) in zip(items, starts)]


def _row(r: Any) -> dict[str, Any]:
    d = float(r.displacement_per_period)
    diss = float(r.dissipated_per_period)
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = float(np.float64(diss) / np.float64(abs(d)))
    return {
        "displacement_per_period": d,
        "periodic": bool(r.periodic),
        "periods_to_periodic": int(r.periods_to_periodic) if r.periodic else None,
        "events_per_period": int(r.events_per_period),
        "dissipated_per_period": diss,
        "stroke_per_period": float(r.stroke_per_period),
        "cost_of_transport": cot,
        "unique": bool(r.unique),
        "periods_run": int(r.periods_run),
    }


def _infeasible() -> dict[str, Any]:
    nan = math.nan
    return {"displacement_per_period": nan, "periodic": False, "periods_to_periodic": None,
            "events_per_period": 0, "dissipated_per_period": nan, "stroke_per_period": nan,
            "cost_of_transport": nan, "unique": True, "periods_run": 0}


class _Interim:
    """The fields of the model's PeriodicResult that the sweep reads."""

    __slots__ = tuple(RESULT_COLUMNS) + ("periods_to_periodic",)


def _interim_periodic(params: CrawlerParams, steps: Sequence[Step], max_periods: int,
                      eps0: Sequence[float] | None, legs0: Sequence[float] | None) -> Any:
    """INTERIM per-point loop, until ``crawler_ros.model.periodic`` lands; remove it then.

    Plays period after period; the motion is periodic once the state that drives the
    solver (eps, tension, active faces, slip) after a period equals, exactly, the state
    after the one before (legs then only translate).
    """
    crawler = Crawler(params, eps0, legs0, record_events=False)
    stroke = sum(sum(abs(r) for r in s.eps_rate) * s.duration for s in steps)
    r = _Interim()
    r.periodic, r.periods_to_periodic = False, 0

    def key() -> tuple[object, ...]:
        return (tuple(crawler.eps), tuple(crawler.tension), crawler.active, crawler.slip)

    before = key()
    for done in range(1, max_periods + 1):
        legs, events, diss = list(crawler.legs), crawler.event_count, crawler.dissipated
        crawler.run(steps)
        now = key()
        r.displacement_per_period = sum(b - a for a, b in zip(legs, crawler.legs)) / len(legs)
        r.events_per_period = crawler.event_count - events
        r.dissipated_per_period = crawler.dissipated - diss
        r.periods_run = done
        if now == before:
            r.periodic, r.periods_to_periodic = True, done - 1
            break
        before = now
    r.stroke_per_period = stroke
    r.unique = crawler.unique
    return r
