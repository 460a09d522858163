"""Compute one chunk of a sweep: its points through the solver's batched periodic entry point.

A chunk is a pure function of (Sweep, chunk number): the same bytes come out whichever
process or machine runs it, which is what makes local and Dask results bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..control import calibrated_for
from ..model import Crawler, CrawlerParams, ModelError, Step
from ..model.periodic import COLUMNS, Column, run_periodic, run_periodic_batch
from .spec import PointGroup, Sweep, consecutive

#: Computed here from two of the periodic run's columns.
COST = Column("float", "dissipated / |displacement| (inf where it does not move, NaN for no "
                       "dissipation either)")
#: The result columns, after the varied parameters: the periodic run's (``periodic.COLUMNS``),
#: the cost of transport after the stroke.
RESULT_COLUMNS: dict[str, Column] = {}
for _name, _column in COLUMNS.items():
    RESULT_COLUMNS[_name] = _column
    if _name == "stroke_per_period":
        RESULT_COLUMNS["cost_of_transport"] = COST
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
    gait = calibrated_for(name, params, steps)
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


def compute_chunk(sweep: Sweep, chunk: int) -> dict[str, Any]:
    """Columns (point, varied parameters, results) of chunk ``chunk``, in point order.

    The points are built as numpy columns per group of N, gait and closed loop
    (``Sweep.groups``), and each open-loop group runs in one call of the solver's batch
    (``run_periodic_batch``); the result columns are numpy arrays, ready for Arrow (where
    a column holds its "none", ``periods_to_periodic`` and ``contraction`` when not
    periodic, ``store.to_table`` makes it null).
    """
    indices = sweep.chunk_range(chunk)
    codes = sweep.axis_codes(indices)
    values = sweep.value_columns(indices, codes)
    count = len(indices)
    groups = sweep.groups(values, count, codes)
    if len(groups) == 1 and not groups[0].closed_loop:  # the whole chunk: its columns as they are
        out = _open_loop(groups[0], sweep.periods)
    else:
        out = _empty(count)
        for group in groups:
            if group.closed_loop:
                _closed_loop(group, sweep.periods, out)
                continue
            solved, rows = _open_loop(group, sweep.periods), consecutive(group.rows)
            for name in out:
                out[name][rows] = solved[name]
    d, diss = out["displacement_per_period"], out["dissipated_per_period"]
    with np.errstate(divide="ignore", invalid="ignore"):
        out["cost_of_transport"] = np.where(d != 0.0, diss / np.abs(d),
                                            np.where(diss > 0.0, math.inf, math.nan))
    columns: dict[str, Any] = {"point": np.arange(indices.start, indices.stop, dtype=np.int64)}
    columns.update(values)
    for name in RESULT_COLUMNS:  # (a column's "none" goes to Arrow as null: store.to_table)
        columns[name] = out[name]
    return columns


_DTYPES = {"float": np.float64, "int": np.int64, "bool": np.bool_}


def _empty(count: int) -> dict[str, np.ndarray]:
    """The periodic columns of points that do not run (a closed loop that cannot move here)."""
    return {n: np.full(count, c.missing, dtype=_DTYPES[c.kind]) for n, c in COLUMNS.items()}


def _open_loop(group: PointGroup, periods: int) -> dict[str, np.ndarray]:
    """The group's periodic columns, from one call of the solver's batch."""
    return run_periodic_batch(group.stiffness, group.rest_length, group.friction_forward,
                              group.friction_backward, group.durations, group.rates, periods)


def _closed_loop(group: PointGroup, periods: int, out: dict[str, np.ndarray]) -> None:
    """Each point's closed-loop period, from the state the controller reaches, one by one
    (the controller's own run dominates; points that cannot run keep ``_empty``'s values)."""
    for j, row in enumerate(group.rows):
        params = group.params(j)
        try:
            steps, eps0, legs0 = closed_loop_period(params, group.steps(j), group.gait)
        except ModelError:  # e.g. F- >= N F+: no leg can slide backward alone
            continue
        r = run_periodic(params, steps, periods, eps0=eps0, legs0=legs0)
        for name, c in COLUMNS.items():
            value = getattr(r, name)
            out[name][row] = c.null if value is None else value
