"""Compute one chunk of a sweep: its points through the solver's batched periodic entry point.

A chunk is a pure function of (Sweep, chunk number): the same bytes come out whichever
process or machine runs it, which is what makes local and Dask results bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..control import CalibratedGait, PhaseTable
from ..model import Crawler, CrawlerParams, ModelError, Step
from ..model.periodic import PeriodicResult, run_periodic, run_periodic_many
from .spec import CLOSED_LOOP_GAITS, Point, Sweep

#: The result columns, after the varied parameters, with their Arrow type.
RESULT_COLUMNS = {
    "displacement_per_period": "float",
    "periodic": "bool",
    "periods_to_periodic": "int",  # first p: state after p == after p - 1; null if never
    "events_per_period": "int",
    "dissipated_per_period": "float",
    "stroke_per_period": "float",
    "cost_of_transport": "float",  # dissipated / |displacement|: inf where it does not move
    "unique": "bool",
    "periods_run": "int",
}
#: Closed loop: at most this many controller ticks to record its steady period.
MAX_CLOSED_LOOP_TICKS = 100_000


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
    stroke = PhaseTable(steps).stroke_per_period()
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
    cache: dict[object, object] = {}
    points = [sweep.point(i, v, cache) for i, v in zip(indices, values)]
    results = solve_points(points, sweep.periods)
    columns: dict[str, list[Any]] = {"point": list(indices)}
    for name in sweep.names:
        columns[name] = [v[name] for v in values]
    for name in RESULT_COLUMNS:
        columns[name] = [getattr(r, name) for r in results]
    return columns


def solve_points(points: Sequence[Point], periods: int) -> list[_Row]:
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
    return [_Row(solved[w] if w is not None else None) for w in where]


def _run_periodic(items: Sequence[tuple[CrawlerParams, Sequence[Step]]],
                  starts: Sequence[tuple[tuple[float, ...] | None, tuple[float, ...] | None]],
                  periods: int) -> list[PeriodicResult]:
    """The model's batched entry point for points from rest; closed-loop points start later."""
    rest = [i for i, (e, _) in enumerate(starts) if e is None]
    out: list[PeriodicResult | None] = [None] * len(items)
    for i, r in zip(rest, run_periodic_many([items[i] for i in rest], periods)):
        out[i] = r
    for i, ((params, steps), (eps0, legs0)) in enumerate(zip(items, starts)):
        if eps0 is not None:
            out[i] = run_periodic(params, steps, periods, eps0=eps0, legs0=legs0)
    return out  # type: ignore[return-value]


class _Row:
    """The result columns of one point (the model's PeriodicResult, plus cost of transport)."""

    __slots__ = tuple(RESULT_COLUMNS)

    def __init__(self, r: PeriodicResult | None) -> None:
        if r is None:  # a closed loop that cannot run here
            nan = math.nan
            self.displacement_per_period = self.dissipated_per_period = nan
            self.stroke_per_period = self.cost_of_transport = nan
            self.periodic, self.periods_to_periodic, self.unique = False, None, True
            self.events_per_period = self.periods_run = 0
            return
        d, diss = r.displacement_per_period, r.dissipated_per_period
        self.displacement_per_period = d
        self.periodic = r.periodic
        self.periods_to_periodic = r.periods_to_periodic
        self.events_per_period = r.events_per_period
        self.dissipated_per_period = diss
        self.stroke_per_period = r.stroke_per_period
        self.cost_of_transport = (diss / abs(d) if d else
                                  math.inf if diss > 0 else math.nan)
        self.unique = r.unique
        self.periods_run = r.periods_run
