"""run_periodic / run_periodic_many / run_periodic_batch against docs/model.md's closed forms,
the oracle and the single-crawler path."""

from __future__ import annotations

import math
from array import array

import numpy as np
import pytest
from oracle import OracleCrawler

from crawler_ros.model import CrawlerParams, ModelError, Step
from crawler_ros.model.evolution import new_solver
from crawler_ros.model.periodic import (
    COLUMNS,
    DOMAIN_TOL,
    PeriodicResult,
    result_of,
    run_periodic,
    run_periodic_batch,
    run_periodic_many,
)
from crawler_ros.model.polytope import StasisDomain
from crawler_ros.model.schedule import stroke
from crawler_ros.model.strategies import gait_steps

EXACT = False  # the iteration, as before the exact orbits

HEXAGON = [(1.0, 1.0, 1.0, 1.5), (2.5, 0.7, 1.0, 1.2), (0.8, 1.3, 0.5, 0.9)]


def backward(amp: float, k: float, length: float, fp: float, fm: float) -> float:
    return -length * max(0.0, amp - (4 * fm - 2 * fp) / k)


def forward(amp: float, k: float, length: float, fp: float, fm: float) -> float:
    return length * max(0.0, amp - (5 * fp - fm) / (2 * k))


@pytest.mark.parametrize("k,length,fp,fm", HEXAGON)
@pytest.mark.parametrize("gait,law,threshold", [
    ("backward", backward, lambda k, fp, fm: (4 * fm - 2 * fp) / k),
    ("forward", forward, lambda k, fp, fm: (5 * fp - fm) / (2 * k))])
@pytest.mark.parametrize("excess", [0.5, 3.0])
def test_backward_and_forward_closed_forms(gait: str, law, threshold, k: float, length: float,
                                           fp: float, fm: float, excess: float) -> None:
    amp = threshold(k, fp, fm) * (1.0 + excess)
    if gait == "backward":
        amp = max(amp, (fp + fm) / k * 1.05)  # the paper's own lower bound for the strategy
    r = run_periodic(CrawlerParams([k, k], [length, length], fp, fm),
                     gait_steps(gait, amp, 0.7), 50)
    want = law(amp, k, length, fp, fm)
    assert r.periodic and r.periods_to_periodic is not None and r.periods_to_periodic <= 4
    assert r.displacement_per_period == pytest.approx(want, abs=1e-12 * max(1.0, abs(want)))
    assert r.stroke_per_period == pytest.approx(4 * amp, rel=1e-15)  # 4 segment strokes
    assert r.unique and r.events_per_period > 0 and r.dissipated_per_period > 0.0
    assert r.periods_run == r.periods_to_periodic


@pytest.mark.parametrize("ratio", [1.3, 2.5])
@pytest.mark.parametrize("k,length,fp", [(1.0, 1.0, 1.0), (3.0, 0.6, 0.8)])
@pytest.mark.parametrize("excess", [-0.5, 0.3, 2.0])
def test_sawtooth_one_segment(ratio: float, k: float, length: float, fp: float,
                              excess: float) -> None:
    """N = 1: L max(0, d - 2F+/k) per cycle."""
    d = 2 * fp / k * (1.0 + excess)
    r = run_periodic(CrawlerParams([k], [length], fp, ratio * fp),
                     gait_steps("sawtooth", d, 1.0, 1), 20)
    want = length * max(0.0, d - 2 * fp / k)
    assert r.periodic
    assert r.displacement_per_period == pytest.approx(want, abs=1e-12 * max(1.0, want))


def test_sawtooth_two_segments_triangle() -> None:
    """F- > 2F+: forward by L_1 max(0, d - 3F+/k_1) per cycle."""
    k1, l1, fp = 2.0, 1.5, 1.0
    d = 3 * fp / k1 * 2.0
    r = run_periodic(CrawlerParams([k1, 1.0], [l1, 1.0], fp, 2.6 * fp),
                     gait_steps("sawtooth", d, 1.0), 20)
    assert r.displacement_per_period == pytest.approx(l1 * (d - 3 * fp / k1), abs=1e-12)


def test_geometric_settling_is_reported_with_its_period_count() -> None:
    """docs/model.md: the forward gait below threshold halves its displacement each period."""
    params = CrawlerParams([1.234] * 2, [1.255] * 2, 1.0, 1.173)
    period = gait_steps("forward", 1.236, 1.0)
    short = run_periodic(params, period, 5)
    assert not short.periodic and short.periods_to_periodic is None and short.periods_run == 5
    # docs/model.md: 0.21, 6.5e-3, 3.2e-3, 1.6e-3, then about 8e-4 in period 5
    assert 7e-4 < short.displacement_per_period < 9e-4
    r = run_periodic(params, period, 200)
    assert r.periodic and 20 < r.periods_to_periodic < 60
    assert abs(r.displacement_per_period) < 1e-11


def test_periodicity_as_seen_by_the_oracle() -> None:
    """After periods_to_periodic periods the oracle's state repeats; one period before, not."""
    params = CrawlerParams([1.0, 1.3], [1.0, 0.8], 1.0, 1.4)
    period = gait_steps("both_ways", 5.0, 1.0)
    r = run_periodic(params, period, 50)
    assert r.periodic
    o = OracleCrawler(params)
    states = []
    for _ in range(r.periods_to_periodic):
        states.append((list(o.legs), list(o.eps), list(o.tension), o.event_count,
                       o.dissipated))
        o.run(period)
    legs0, eps0, t0, ev0, dis0 = states[-1]
    shape = [b - a for a, b in zip(o.legs, o.legs[1:])]
    assert shape == pytest.approx([b - a for a, b in zip(legs0, legs0[1:])], abs=1e-12)
    assert o.eps == pytest.approx(eps0, abs=1e-12)
    assert r.displacement_per_period == pytest.approx(
        sum(b - a for a, b in zip(legs0, o.legs)) / 3, abs=1e-12)
    assert r.events_per_period == o.event_count - ev0
    assert r.dissipated_per_period == pytest.approx(o.dissipated - dis0, abs=1e-12)


def test_many_and_initial_state_and_bad_input() -> None:
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    period = gait_steps("backward", 8.0, 1.0)
    many = run_periodic_many([(two, period), (two, gait_steps("forward", 8.0, 1.0))], 10)
    assert [m.displacement_per_period for m in many] == pytest.approx(
        [backward(8.0, 1, 1, 1, 1.5), forward(8.0, 1, 1, 1, 1.5)], abs=1e-12)
    shifted = run_periodic(two, period, 10, legs0=[5.0, 6.0, 7.0])
    assert shifted.displacement_per_period == pytest.approx(many[0].displacement_per_period,
                                                            abs=1e-12)
    two_degenerate = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 2.0)
    assert not run_periodic(two_degenerate, gait_steps("sawtooth", 6.0, 1.0), 5).unique
    with pytest.raises(ModelError, match="max_periods"):
        run_periodic(two, period, 0)
    with pytest.raises(ModelError, match="period"):
        run_periodic(two, [], 3)
    with pytest.raises(ModelError, match=r"period\[0\].eps_rate"):
        run_periodic(two, [Step(1.0, (1.0,))], 3)
    with pytest.raises(ModelError, match="outside the stasis domain"):
        run_periodic(two, period, 3, legs0=[0.0, 5.0, 6.0])


# -- the batch -------------------------------------------------------------------------------


def reference_periodic(params: CrawlerParams, period: list[Step], max_periods: int,
                       eps0: list[float] | None = None,
                       legs0: list[float] | None = None) -> tuple[object, ...]:
    """The single-point path as it was before the batch: the stasis domain, the initial
    tension and its faces in Python, then ``Solver.periodic``; the stroke from
    ``schedule.stroke``."""
    domain = StasisDomain(params)
    eps = tuple(eps0) if eps0 is not None else (0.0,) * params.segments
    legs = tuple(legs0) if legs0 is not None else params.reference_positions
    tension = params.tension(legs, eps)
    domain.check(tension, "initial")
    solver = new_solver(params)
    solver.record = False
    solver.reset(eps, legs, tension, domain.active(tension))
    durations = array("d", [s.duration for s in period])
    rates = array("d", [r for s in period for r in s.eps_rate])
    out = solver.periodic(durations, rates, max_periods, 1e-12, EXACT)
    out["stroke_per_period"] = sum(stroke(period, params.segments))
    assert out["unique"] == solver.unique
    return row_of(out)


def row_of(values: dict[str, object]) -> tuple[object, ...]:
    """One result row, floats as hex (bit for bit, NaN included), in COLUMNS order."""
    return tuple(float(values[c]).hex() if COLUMNS[c].kind == "float" else
                 int(values[c]) if COLUMNS[c].kind == "int" else bool(values[c])
                 for c in COLUMNS)


def batch_rows(cols: dict[str, np.ndarray]) -> list[tuple[object, ...]]:
    return [row_of({c: cols[c][i] for c in COLUMNS}) for i in range(len(cols["periodic"]))]


def _result_of(cols: dict[str, np.ndarray], j: int) -> PeriodicResult:
    return result_of({c: cols[c][j] for c in COLUMNS})


def random_points(rng: np.random.Generator, count: int, n: int) -> list[tuple[object, ...]]:
    """Per-segment and per-leg parameters, a gait of this N, sometimes a shifted start."""
    gaits = ["sawtooth", "lean"] + (["backward", "forward", "both_ways"] if n == 2 else [])
    out = []
    for _ in range(count):
        k = rng.uniform(0.3, 3.0, n)
        length = rng.uniform(0.3, 2.0, n)
        fp = rng.uniform(0.5, 1.5, n + 1)
        fm = fp * rng.uniform(1.01, 3.5, n + 1)
        if rng.random() < 0.5:  # uniform friction: the paper's regimes and degenerate ratios
            fp[:] = fp[0]
            fm[:] = fm[0] if rng.random() < 0.8 else n * fp[0]  # F-/F+ = N/1: degenerate
        params = CrawlerParams(k.tolist(), length.tolist(), fp.tolist(), fm.tolist())
        gait = gaits[int(rng.integers(len(gaits)))]
        period = gait_steps(gait, float(rng.uniform(0.2, 10.0)), float(rng.uniform(0.3, 2.0)), n)
        eps0 = legs0 = None
        if rng.random() < 0.3:  # a start inside K, translated
            eps0 = (rng.uniform(-0.3, 0.3, n) * min(fp.min(), fm.min()) / k).tolist()
            legs0 = (np.concatenate([[0.0], np.cumsum(length)]) + rng.uniform(-5, 5)).tolist()
        out.append((params, period, eps0, legs0))
    return out


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_batch_equals_the_single_crawler_path_exactly(n: int) -> None:
    """Bit for bit: the batch's C set-up (model, tension, faces, stroke) against Python's."""
    rng = np.random.default_rng(100 + n)
    points = random_points(rng, 60, n)
    by_length: dict[int, list[int]] = {}
    for i, (_, period, _, _) in enumerate(points):
        by_length.setdefault(len(period), []).append(i)
    for rows in by_length.values():
        sel = [points[i] for i in rows]
        zero = [0.0] * n
        eps0 = np.array([e if e is not None else zero for _, _, e, _ in sel])
        legs0 = np.array([g if g is not None else list(p.reference_positions)
                          for p, _, _, g in sel])
        cols = run_periodic_batch(
            np.array([p.stiffness for p, *_ in sel]), np.array([p.rest_length for p, *_ in sel]),
            np.array([p.friction_forward for p, *_ in sel]),
            np.array([p.friction_backward for p, *_ in sel]),
            np.array([[s.duration for s in q] for _, q, _, _ in sel]),
            np.array([[s.eps_rate for s in q] for _, q, _, _ in sel]), 40,
            eps0=eps0, legs0=legs0)
        want = [reference_periodic(p, q, 40, e if e is not None else zero,
                                   g if g is not None else list(p.reference_positions))
                for p, q, e, g in sel]
        assert batch_rows(cols) == want
        assert [run_periodic(p, q, 40, e, g) for p, q, e, g in sel] == [
            _result_of(cols, j) for j in range(len(sel))]
    # the default start (zeros, reference positions) and one period shared by every point
    params = [p for p, *_ in points]
    period = gait_steps("lean", 4.5, 0.8, n)
    cols = run_periodic_batch(np.array([p.stiffness for p in params]),
                              np.array([p.rest_length for p in params]),
                              np.array([p.friction_forward for p in params]),
                              np.array([p.friction_backward for p in params]),
                              np.array([s.duration for s in period]),
                              np.array([s.eps_rate for s in period]), 30)
    assert batch_rows(cols) == [reference_periodic(p, period, 30) for p in params]
    assert run_periodic_many([(p, period) for p in params], 30) == [
        run_periodic(p, period, 30) for p in params]


def test_batch_against_the_closed_forms_in_one_call() -> None:
    """Every (hexagon regime, gait, amplitude) point in one batch: docs/model.md's laws."""
    rows = []
    for k, length, fp, fm in HEXAGON:
        for gait, law in (("backward", backward), ("forward", forward)):
            for amp in (0.3, 1.3, 2.5, 4.5, 7.0, 11.0):
                if gait == "backward" and amp < (fp + fm) / k:
                    continue  # below the strategy's own range
                rows.append((k, length, fp, fm, gait, amp, law(amp, k, length, fp, fm)))
    period = {g: np.array([s.eps_rate for s in gait_steps(g, 1.0, 1.0)]) for g in
              ("backward", "forward")}
    cols = run_periodic_batch(
        [[r[0]] * 2 for r in rows], [[r[1]] * 2 for r in rows], [[r[2]] * 3 for r in rows],
        [[r[3]] * 3 for r in rows], np.ones((len(rows), 3)),
        np.array([period[r[4]] * r[5] for r in rows]), 50)
    want = np.array([r[6] for r in rows])
    assert (np.abs(cols["displacement_per_period"] - want)
            <= 1e-12 * np.maximum(1.0, np.abs(want))).all()
    assert cols["periodic"].all() and (cols["periods_to_periodic"] <= 4).all()
    assert (cols["stroke_per_period"] == 4 * np.array([r[5] for r in rows])).all()
    assert (want == 0.0).sum() >= 5  # points below threshold: zero motion


HOSTILE = [("stiffness", 0, math.nan), ("stiffness", 1, math.inf), ("stiffness", 0, 0.0),
           ("rest_length", 1, -1.0), ("stiffness", 0, 1e151), ("rest_length", 0, 1e151),
           ("stiffness", 0, 1e-151), ("rest_length", 1, 1e-151), ("friction_forward", 2, 1e-151),
           ("friction_backward", 0, 2e150), ("friction_backward", 1, -math.inf)]


@pytest.mark.parametrize("field,index,value", HOSTILE)
def test_batch_refuses_what_crawler_params_refuses(field: str, index: int,
                                                   value: float) -> None:
    good = {"stiffness": [1.0, 2.0], "rest_length": [1.0, 0.5],
            "friction_forward": [1.0] * 3, "friction_backward": [1.5] * 3}
    bad = {k: list(v) for k, v in good.items()}
    bad[field][index] = value
    with pytest.raises(ModelError) as want:
        CrawlerParams(**bad)
    columns = {k: np.array([good[k], bad[k], good[k]]) for k in good}
    with pytest.raises(ModelError) as got:
        run_periodic_batch(**columns, durations=[1.0], rates=[[1.0, -1.0]], max_periods=3)
    assert str(got.value) == f"points[1].{want.value}"


def test_batch_accepts_what_crawler_params_accepts_at_the_limits() -> None:
    rows = [([1e150, 1.0], [1.0, 1.0], [1e-150] * 3, [1e150] * 3),
            ([1e-150, 1.0], [1.0, 1.0], [1.0] * 3, [1.0] * 3)]
    for row in rows:
        CrawlerParams(*row)  # accepted
    cols = run_periodic_batch(*(np.array([r[c] for r in rows]) for c in range(4)),
                              [1.0], [[0.0, 0.0]], 2)
    assert cols["periods_run"].tolist() == [1, 1]  # nothing moves: periodic at once


def test_batch_bad_columns_and_starts() -> None:
    k, length, f = np.ones((2, 2)), np.ones((2, 2)), np.ones((2, 3))
    d, r = [1.0, 1.0], [[1.0, 0.0], [-1.0, 0.0]]
    with pytest.raises(ModelError, match="max_periods"):
        run_periodic_batch(k, length, f, f, d, r, 0)
    with pytest.raises(ModelError, match="rest_length: expected shape"):
        run_periodic_batch(k, np.ones((2, 3)), f, f, d, r, 3)
    with pytest.raises(ModelError, match="friction_forward: expected a 2-d array of numbers"):
        run_periodic_batch(k, length, np.ones((2, 3), dtype=bool), f, d, r, 3)
    with pytest.raises(ModelError, match="stiffness: expected a 2-d array of numbers"):
        run_periodic_batch([["1", "2"]], length, f, f, d, r, 3)
    with pytest.raises(ModelError, match="durations: must be finite and >= 0"):
        run_periodic_batch(k, length, f, f, [1.0, -1.0], r, 3)
    with pytest.raises(ModelError, match="rates: must be finite"):
        run_periodic_batch(k, length, f, f, d, [[1.0, math.nan], [0.0, 0.0]], 3)
    with pytest.raises(ModelError, match="rates: expected shape"):
        run_periodic_batch(k, length, f, f, d, [[1.0], [0.0]], 3)
    with pytest.raises(ModelError, match="the period is empty"):
        run_periodic_batch(k, length, f, f, [], np.zeros((0, 2)), 3)
    with pytest.raises(ModelError, match="legs0: expected shape"):
        run_periodic_batch(k, length, f, f, d, r, 3, legs0=np.zeros((2, 2)))
    with pytest.raises(ModelError, match=r"points\[1\].initial: tension .* outside the stasis "
                                         r"domain: friction force on leg 2"):
        run_periodic_batch(k, length, f, f, d, r, 3,
                           legs0=[[0.0, 1.0, 2.0], [0.0, 1.0, 5.0]])
    empty = run_periodic_batch(np.ones((0, 2)), np.ones((0, 2)), np.ones((0, 3)),
                               np.ones((0, 3)), d, r, 3)
    assert all(len(c) == 0 for c in empty.values())


def test_domain_tolerance_is_the_stasis_domain_s() -> None:
    params = CrawlerParams([1.0, 2.0], [1.0, 1.0], [0.7, 1.3, 0.9], 2.2)
    assert StasisDomain(params).tol == DOMAIN_TOL * params.force_scale


def test_runs_that_would_leave_float64_are_refused() -> None:
    """The limits of schedules (rates times stiffness, strokes times length, duration, each
    at most 1e150) hold for max_periods periods; a run near them but inside still runs."""
    k, f = np.ones((2, 2)), np.ones((2, 3))
    with pytest.raises(ModelError, match=r"points\[0\].period.eps_rate\[1\]: .* above 1e150"):
        run_periodic_batch(k, k, f, f, [1.0], [[0.0, 2e150]], 3)
    with pytest.raises(ModelError, match=r"points\[1\].period: segment 1 strokes .* above"):
        run_periodic_batch(k, k, f, f, [[1.0], [1e140]], [[[0.0, 0.0]], [[1e10, 0.0]]], 3)
    with pytest.raises(ModelError, match=r"^period: lasts .* above 1e150"):
        run_periodic(CrawlerParams([1.0], [1.0], 1.0, 1.5), [Step(5e149, (0.0,))], 3)
    inside = run_periodic_batch(k, k, f, f, [1.0], [[1e149, 0.0]], 3)
    assert inside["periods_run"].tolist() == [3, 3]
