"""run_periodic / run_periodic_many / run_periodic_batch: the exact limit cycle against
docs/model.md's closed forms, the oracle's iteration, the single-crawler path and the
previous iteration (``exact=False``)."""

from __future__ import annotations

import math
from array import array

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from model_strategies import PROFILE
from oracle import OracleCrawler

from crawler_ros.model import (
    CrawlerParams,
    ModelError,
    Step,
    closed_forms,
    gait_schedule,
    parse_schedule,
)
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
from crawler_ros.model.strategies import gait_phases, gait_steps

HEXAGON = [(1.0, 1.0, 1.0, 1.5), (2.5, 0.7, 1.0, 1.2), (0.8, 1.3, 0.5, 0.9)]
#: docs/model.md's slow settler: the forward gait just below its threshold, halving
SETTLER = (CrawlerParams([1.234] * 2, [1.255] * 2, 1.0, 1.173), ("forward", 1.236))


def still(displacement: float, params: CrawlerParams) -> bool:
    """No motion, as the exact orbit reports it: |d| <= 1e-14 of the body."""
    return abs(displacement) <= 1e-14 * sum(params.rest_length)


@pytest.mark.parametrize("k,length,fp,fm", HEXAGON)
@pytest.mark.parametrize("gait", ["backward", "forward"])
@pytest.mark.parametrize("excess", [-0.4, 0.5, 3.0])
def test_backward_and_forward_closed_forms(gait: str, k: float, length: float, fp: float,
                                           fm: float, excess: float) -> None:
    threshold = closed_forms.threshold(gait, 2, k, fp, fm)
    assert threshold is not None
    amp = threshold.amplitude * (1.0 + excess)
    if gait == "backward":
        amp = max(amp, (fp + fm) / k * 1.05)  # the paper's own lower bound for the strategy
    params = CrawlerParams([k, k], [length, length], fp, fm)
    r = run_periodic(params, gait_steps(gait, amp, 0.7), 50)
    want = closed_forms.displacement(gait, amp, 2, k, length, fp, fm)
    assert want is not None
    assert r.periodic and r.periods_to_periodic is not None and r.periods_to_periodic <= 4
    if want == 0.0:
        assert still(r.displacement_per_period, params)
    else:
        assert r.displacement_per_period == pytest.approx(want, abs=1e-12 * max(1.0, abs(want)))
        # above the threshold the state repeats after finitely many periods: A is nilpotent
        assert r.orbit_exact and r.contraction == 0.0
        assert r.periods_run == r.periods_to_periodic + 1  # one period played on the orbit
        assert r.events_per_period > 0 and r.dissipated_per_period > 0.0
    assert r.stroke_per_period == pytest.approx(4 * amp, rel=1e-15)  # 4 segment strokes
    assert r.unique


@pytest.mark.parametrize("ratio", [1.3, 2.5])
@pytest.mark.parametrize("k,length,fp", [(1.0, 1.0, 1.0), (3.0, 0.6, 0.8)])
@pytest.mark.parametrize("excess", [-0.5, 0.3, 2.0])
def test_sawtooth_one_segment(ratio: float, k: float, length: float, fp: float,
                              excess: float) -> None:
    """N = 1: L max(0, d - 2F+/k) per cycle."""
    d = 2 * fp / k * (1.0 + excess)
    params = CrawlerParams([k], [length], fp, ratio * fp)
    r = run_periodic(params, gait_steps("sawtooth", d, 1.0, 1), 20)
    want = closed_forms.displacement("sawtooth", d, 1, k, length, fp, ratio * fp)
    assert want is not None and r.periodic
    if want == 0.0:
        assert still(r.displacement_per_period, params)
    else:
        assert r.displacement_per_period == pytest.approx(want, abs=1e-12 * max(1.0, want))


def test_sawtooth_two_segments_triangle() -> None:
    """F- > 2F+: forward by L_1 max(0, d - 3F+/k_1) per cycle."""
    k1, l1, fp = 2.0, 1.5, 1.0
    d = 3 * fp / k1 * 2.0
    r = run_periodic(CrawlerParams([k1, 1.0], [l1, 1.0], fp, 2.6 * fp),
                     gait_steps("sawtooth", d, 1.0), 20)
    want = closed_forms.displacement("sawtooth", d, 2, k1, l1, fp, 2.6 * fp)
    assert want is not None
    assert r.displacement_per_period == pytest.approx(want, abs=1e-12)


def test_the_slow_settler_is_solved_in_a_few_periods() -> None:
    """docs/model.md: the forward gait below threshold halves its displacement each period.
    The orbit is solved once the period's type repeats: its displacement is zero to 1e-14
    (the iteration stopped at a leftover near 1e-12), its 4 events are the orbit's own (the
    iteration counted 6: two slips of vanishing size), its contraction is 1/2."""
    params, (gait, amp) = SETTLER
    period = gait_steps(gait, amp, 1.0)
    r = run_periodic(params, period, 200)
    assert r.orbit_exact and r.periodic and r.periods_to_periodic <= 3 and r.periods_run <= 6
    assert still(r.displacement_per_period, params)
    assert r.events_per_period == 4
    assert r.contraction == pytest.approx(0.5, rel=1e-12)
    old = run_periodic(params, period, 200, exact=False)  # the iteration, as before
    assert old.periodic and 20 < old.periods_to_periodic < 60 and not old.orbit_exact
    assert 1e-14 < abs(old.displacement_per_period) < 1e-11 and old.events_per_period == 6
    assert old.contraction is None
    assert r.dissipated_per_period == pytest.approx(old.dissipated_per_period, rel=1e-11)
    short = run_periodic(params, period, 5, exact=False)
    assert not short.periodic and short.periods_to_periodic is None and short.periods_run == 5
    # docs/model.md: 0.21, 6.5e-3, 3.2e-3, 1.6e-3, then about 8e-4 in period 5
    assert 7e-4 < short.displacement_per_period < 9e-4


def test_the_orbit_is_what_the_oracle_plays_once_settled() -> None:
    """Played by the oracle from rest, the periods after periods_to_periodic + 1 are the
    orbit's: the same displacement, events and dissipation, the shape repeating."""
    params = CrawlerParams([1.0, 1.3], [1.0, 0.8], 1.0, 1.4)
    period = gait_steps("both_ways", 5.0, 1.0)
    r = run_periodic(params, period, 50)
    assert r.periodic and r.orbit_exact and r.periods_to_periodic is not None
    o = OracleCrawler(params)
    o.run(period * (r.periods_to_periodic + 1))
    legs0, ev0, dis0 = list(o.legs), o.event_count, o.dissipated
    o.run(period)
    shape = [b - a for a, b in zip(o.legs, o.legs[1:])]
    assert shape == pytest.approx([b - a for a, b in zip(legs0, legs0[1:])], abs=1e-12)
    assert r.displacement_per_period == pytest.approx(
        sum(b - a for a, b in zip(legs0, o.legs)) / 3, abs=1e-12)
    assert r.events_per_period == o.event_count - ev0
    assert r.dissipated_per_period == pytest.approx(o.dissipated - dis0, abs=1e-12)


def test_many_and_initial_state_and_bad_input() -> None:
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    period = gait_steps("backward", 8.0, 1.0)
    many = run_periodic_many([(two, period), (two, gait_steps("forward", 8.0, 1.0))], 10)
    assert [m.displacement_per_period for m in many] == pytest.approx(
        [closed_forms.displacement(g, 8.0) for g in ("backward", "forward")], abs=1e-12)
    shifted = run_periodic(two, period, 10, legs0=[5.0, 6.0, 7.0])
    assert shifted.displacement_per_period == pytest.approx(many[0].displacement_per_period,
                                                            abs=1e-12)
    two_degenerate = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 2.0)
    assert not run_periodic(two_degenerate, gait_steps("sawtooth", 6.0, 1.0), 5).unique
    with pytest.raises(ModelError, match="max_periods"):
        run_periodic(two, period, 0)
    with pytest.raises(ModelError, match="max_periods"):
        run_periodic(two, period)  # a list of steps says nothing of how many periods
    with pytest.raises(ModelError, match="period"):
        run_periodic(two, [], 3)
    with pytest.raises(ModelError, match=r"period\[0\].eps_rate"):
        run_periodic(two, [Step(1.0, (1.0,))], 3)
    with pytest.raises(ModelError, match="outside the stasis domain"):
        run_periodic(two, period, 3, legs0=[0.0, 5.0, 6.0])


# -- the batch -------------------------------------------------------------------------------


def reference_periodic(params: CrawlerParams, period: list[Step], max_periods: int,
                       eps0: list[float] | None = None, legs0: list[float] | None = None,
                       exact: bool = True) -> tuple[object, ...]:
    """The single-point path as it was before the batch: the stasis domain, the initial
    tension and its faces in Python, then ``Solver.periodic``; the stroke summed here."""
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
    out = solver.periodic(durations, rates, max_periods, 1e-12, exact)
    out["stroke_per_period"] = sum(abs(r) * s.duration for s in period for r in s.eps_rate)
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


@pytest.mark.parametrize("exact", [True, False])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_batch_equals_the_single_crawler_path_exactly(n: int, exact: bool) -> None:
    """Bit for bit: the batch's set-up (springs, tension, faces, stroke on numpy columns)
    against Python's own for one crawler, then Solver.periodic; for the exact orbits and
    for the iteration alone."""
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
            eps0=eps0, legs0=legs0, exact=exact)
        want = [reference_periodic(p, q, 40, e if e is not None else zero,
                                   g if g is not None else list(p.reference_positions), exact)
                for p, q, e, g in sel]
        assert batch_rows(cols) == want
        results = [run_periodic(p, q, 40, e, g, exact=exact) for p, q, e, g in sel]
        assert [row_of(r.__dict__ | {"periods_to_periodic": -1 if r.periods_to_periodic is None
                                      else r.periods_to_periodic, "contraction": math.nan
                                      if r.contraction is None else r.contraction})
                for r in results] == want
    # the default start (zeros, reference positions) and one period shared by every point
    params = [p for p, *_ in points]
    period = gait_steps("lean", 4.5, 0.8, n)
    cols = run_periodic_batch(np.array([p.stiffness for p in params]),
                              np.array([p.rest_length for p in params]),
                              np.array([p.friction_forward for p in params]),
                              np.array([p.friction_backward for p in params]),
                              np.array([s.duration for s in period]),
                              np.array([s.eps_rate for s in period]), 30, exact=exact)
    assert batch_rows(cols) == [reference_periodic(p, period, 30, exact=exact) for p in params]
    if exact:
        assert run_periodic_many([(p, period) for p in params], 30) == [
            _result_of(cols, j) for j in range(len(params))]


def test_batch_against_the_closed_forms_in_one_call() -> None:
    """Every (hexagon regime, gait, amplitude) point in one batch: docs/model.md's laws."""
    rows = []
    for k, length, fp, fm in HEXAGON:
        for gait in ("backward", "forward"):
            for amp in (0.3, 1.3, 2.5, 4.5, 7.0, 11.0):
                if gait == "backward" and amp < (fp + fm) / k:
                    continue  # below the strategy's own range
                rows.append((k, length, fp, fm, gait, amp,
                             closed_forms.displacement(gait, amp, 2, k, length, fp, fm)))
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
    still = want == 0.0  # points below threshold: no motion, to 1e-14 of the body
    assert still.sum() >= 5
    body = np.array([2 * r[1] for r in rows])
    assert (np.abs(cols["displacement_per_period"][still]) <= 1e-14 * body[still]).all()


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


# -- the exact limit cycle against the oracle's iteration -------------------------------------


def settlers(equal: bool, count: int) -> list[tuple[CrawlerParams, list[Step]]]:
    """Random geometric settlers: N = 2 hexagon crawlers (equal or unequal segments) whose
    gait (forward, both ways) settles geometrically (0.05 < contraction < 0.95) and takes the
    iteration 10 periods or more. Found by the batch, checked against the oracle after."""
    rng = np.random.default_rng(2027 if equal else 2028)
    m = 3000
    k, length = rng.uniform(0.5, 2.0, (m, 2)), rng.uniform(0.5, 2.0, (m, 2))
    if equal:
        k[:, 1], length[:, 1] = k[:, 0], length[:, 0]
    fm = np.repeat(rng.uniform(1.05, 1.95, (m, 1)), 3, axis=1)
    gait = np.where(rng.random(m) < 0.5, "forward", "both_ways")
    rates = rng.uniform(0.2, 3.0, (m, 1, 1)) * np.array([gait_phases(g) for g in gait])
    ex = run_periodic_batch(k, length, np.ones((m, 3)), fm, np.ones((m, 3)), rates, 100)
    it = run_periodic_batch(k, length, np.ones((m, 3)), fm, np.ones((m, 3)), rates, 100,
                            exact=False)
    found = np.flatnonzero(ex["orbit_exact"] & (ex["contraction"] > 0.05)
                           & (ex["contraction"] < 0.95) & (it["periods_run"] >= 10))
    assert len(found) >= count
    return [(CrawlerParams(k[i].tolist(), length[i].tolist(), 1.0, float(fm[i, 0])),
             [Step(1.0, tuple(row)) for row in rates[i].tolist()]) for i in found[:count]]


@pytest.mark.parametrize("equal", [True, False])
def test_contraction_is_the_oracles_ratio_of_successive_displacements(equal: bool) -> None:
    """Over many periods of the oracle, |d_p - d*| shrinks by the contraction each period
    (d* the orbit's displacement); measured while the gap is far above round-off (1e-7 to
    1e-2 of the body), where the ratio is good to about 1e-8."""
    contractions = []
    for params, period in settlers(equal, 6):
        r = run_periodic(params, period, 100)
        o = OracleCrawler(params, record_events=False)
        gaps = []
        for _ in range(80):
            before = sum(o.legs)
            o.run(period)
            gaps.append(abs((sum(o.legs) - before) / 3 - r.displacement_per_period))
        body = sum(params.rest_length)
        ratios = [b / a for a, b in zip(gaps, gaps[1:]) if 1e-7 * body < b and a < 1e-2 * body]
        assert len(ratios) >= 3
        assert r.contraction == pytest.approx(float(np.median(ratios)), rel=1e-6)
        contractions.append(r.contraction)
    if equal:  # equal stiffnesses halve (docs/model.md); unequal ones need not
        assert contractions == pytest.approx([0.5] * len(contractions), rel=1e-12)
    else:
        assert max(abs(c - 0.5) for c in contractions) > 0.05


@pytest.mark.parametrize("equal", [True, False])
def test_the_orbit_is_the_limit_of_the_oracles_iteration(equal: bool) -> None:
    """Played by the oracle until the contraction has shrunk the gap below 1e-13, a period
    moves, dissipates and (once the slips of round-off length are left out) slips as the
    orbit's does; and the solver's state, left on the orbit, is the oracle's limit."""
    for params, period in settlers(equal, 3):
        r = run_periodic(params, period, 100)
        assert r.contraction is not None
        periods = min(400, int(math.log(1e-13) / math.log(r.contraction)) + 10)
        o = OracleCrawler(params, record_events=False)
        o.run(period * periods)
        before, dissipated = sum(o.legs), o.dissipated
        stretches: list[tuple[float, tuple[float, ...]]] = []
        o.run(period, on_segment=lambda t0, c, kept=stretches: kept.append((c.time - t0,
                                                                           c.velocity)))
        assert (sum(o.legs) - before) / 3 == pytest.approx(r.displacement_per_period,
                                                            abs=1e-12)
        assert o.dissipated - dissipated == pytest.approx(r.dissipated_per_period, rel=1e-11)
        kept = [tuple(np.sign(v)) for t, v in stretches if t > 1e-12]
        events = sum(sum(a != b for a, b in zip(x, y)) for x, y in zip([kept[-1], *kept], kept))
        assert events == r.events_per_period
        solver = orbit_solver(params, period)
        assert solver.tension == pytest.approx(o.tension, abs=1e-11 * params.force_scale)


def orbit_solver(params: CrawlerParams, period: list[Step], eps0: list[float] | None = None,
                 legs0: list[float] | None = None) -> object:
    """A compiled solver left on the orbit by ``Solver.periodic`` (the end of its play from
    z*), from the given start."""
    domain = StasisDomain(params)
    eps = tuple(eps0) if eps0 is not None else (0.0,) * params.segments
    legs = tuple(legs0) if legs0 is not None else params.reference_positions
    tension = params.tension(legs, eps)
    solver = new_solver(params)
    solver.record = False
    solver.reset(eps, legs, tension, domain.active(tension))
    out = solver.periodic(array("d", [s.duration for s in period]),
                          array("d", [x for s in period for x in s.eps_rate]), 100)
    assert out["orbit_exact"]
    return solver


#: Crawlers whose orbit from rest is solved exactly, and whether it is the only one: both
#: ways moving (contraction 0) and the N = 3 lean gait (1/3) have one periodic state; the
#: slow settler (1/2) and a settler of unequal segments (0.67) settle onto the edge of a
#: family of non-moving orbits (the map on the family's side has a neutral direction), so
#: other starts may reach another member, with the same displacement, events, dissipation.
ISOLATED = [
    (SETTLER[0], gait_steps(*SETTLER[1], 1.0), False),
    (CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5), gait_steps("both_ways", 2.0, 1.0), True),
    (CrawlerParams([1.1] * 3, [1.66] * 3, 1.0, 1.5), gait_steps("lean", 1.175, 1.0, 3), True),
    (CrawlerParams([1.0855, 0.6102], [1.0927, 1.2642], 1.0, 1.4846),
     gait_steps("forward", 1.6345, 1.0), False),
]


@st.composite
def starts_inside(draw: st.DrawFn, params: CrawlerParams) -> tuple[list[float], list[float]]:
    """A random start in K: friction forces drawn within their bounds (the last one, the
    rest's sum, kept inside too), legs anywhere, eps making that tension."""
    n = params.segments
    fp, fm = params.friction_forward, params.friction_backward
    forces = [draw(st.floats(-fp[j], fm[j])) for j in range(n)]
    assume(-fp[n] <= -sum(forces) <= fm[n])
    tension, t = [], 0.0
    for f in forces:  # F_j = T_{j-1} - T_j
        t -= f
        tension.append(t)
    legs = [draw(st.floats(-3.0, 3.0))]
    for length in params.rest_length:
        legs.append(legs[-1] + length * draw(st.floats(0.5, 1.5)))
    eps = [((legs[i + 1] - legs[i]) - length - tension[i] / a) / length
           for i, (a, length) in enumerate(zip(params.spring, params.rest_length))]
    return eps, legs


@PROFILE
@given(st.data())
def test_from_any_start_inside_k_the_orbit_is_the_same(data: st.DataObject) -> None:
    """The orbit is a property of the gait, not of the start: from random states inside K,
    an orbit found exactly has the same displacement, dissipation and events, is the same
    state where the orbit is the only one, and, played one more period by the oracle, comes
    back to itself. (Its contraction is that of the piece the start approached it through:
    for the settlers' edge orbits, 1/2 from one side and 0 from the other. Some starts reach
    a piece where 1 is an eigenvalue: flagged, found by the iteration.)"""
    params, period, only = data.draw(st.sampled_from(ISOLATED))
    eps, legs = data.draw(starts_inside(params))
    want = run_periodic(params, period, 100)
    got = run_periodic(params, period, 100, eps0=eps, legs0=legs)
    assert want.orbit_exact and got.periodic
    if not got.orbit_exact:
        assert got.contraction == pytest.approx(1.0)
        return
    body, force = sum(params.rest_length), params.force_scale
    assert got.displacement_per_period == pytest.approx(want.displacement_per_period,
                                                        abs=1e-13 * body)
    assert got.dissipated_per_period == pytest.approx(want.dissipated_per_period,
                                                      rel=1e-12, abs=1e-13 * force * body)
    assert got.events_per_period == want.events_per_period
    assert got.contraction is not None and 0.0 <= got.contraction < 1.0
    solver = orbit_solver(params, period, eps, legs)
    if only:
        assert solver.tension == pytest.approx(orbit_solver(params, period).tension,
                                               abs=1e-12 * force)
    o = OracleCrawler(params, eps=solver.eps, legs=solver.legs, record_events=False)
    start = list(o.tension)
    o.run(period)
    assert o.tension == pytest.approx(start, abs=1e-12 * force)


def test_a_schedule_s_repeated_body_is_its_period() -> None:
    """run_periodic takes what gait_schedule returns (its repeat count as max_periods), and
    a schedule with steps before its repeat plays them first."""
    params, (gait, amp) = SETTLER
    r = run_periodic(params, gait_schedule(gait, amp, 1.0, 50))
    assert r == run_periodic(params, gait_steps(gait, amp, 1.0), 50)
    assert not run_periodic(params, gait_schedule(gait, amp, 1.0, 2)).periodic  # 2 periods
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    schedule = parse_schedule([{"duration": 2.0, "eps_rate": [0.5, -0.25]},
                               {"repeat": 20, "steps": [
                                   {"duration": 1.0, "eps_rate": [0.0, -8.0]},
                                   {"repeat": 1, "steps": [{"duration": 1.0,
                                                            "eps_rate": [8.0, 0.0]}]},
                                   {"duration": 1.0, "eps_rate": [-8.0, 8.0]}]}], 2)
    prefixed = run_periodic(two, schedule)
    assert prefixed.periodic and prefixed.orbit_exact
    assert prefixed.displacement_per_period == pytest.approx(
        closed_forms.displacement("backward", 8.0), abs=1e-12)
    with pytest.raises(ModelError, match="no repeat"):
        run_periodic(two, parse_schedule([{"duration": 1.0, "eps_rate": [1.0, 0.0]}], 2))
    with pytest.raises(ModelError, match="3 segments"):
        run_periodic(two, gait_schedule("lean", 2.0, 1.0, 5, 3))


def test_families_of_orbits_and_no_repeat_are_flagged() -> None:
    """Where 1 is an eigenvalue of A (here: an amplitude too small for any leg to slide, and
    the two-segment sawtooth in the hexagon, whose passive segment keeps any tension) the
    orbit is not isolated: found by the iteration, orbit_exact false, contraction 1. A run
    too short to see a repeating piece is not periodic, with no contraction."""
    two = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    tiny = run_periodic(two, gait_steps("forward", 0.1, 1.0), 10)
    assert tiny.periodic and not tiny.orbit_exact and tiny.contraction == 1.0
    assert tiny.displacement_per_period == 0.0 and tiny.events_per_period == 0
    saw = run_periodic(two, gait_steps("sawtooth", 4.0, 1.0), 10)
    assert saw.periodic and not saw.orbit_exact and saw.contraction == pytest.approx(1.0)
    params, (gait, amp) = SETTLER
    none = run_periodic(params, gait_steps(gait, amp, 1.0), 1)
    assert not none.periodic and not none.orbit_exact and none.contraction is None
    assert none.periods_to_periodic is None and none.periods_run == 1


def test_the_result_columns_have_one_home() -> None:
    """PeriodicResult's fields, the batch's columns and the kernel's names are COLUMNS."""
    assert tuple(PeriodicResult.__dataclass_fields__) == tuple(COLUMNS)
    cols = run_periodic_batch([[1.0]], [[1.0]], [[1.0, 1.0]], [[1.5, 1.5]], [1.0], [[1.0]], 3)
    assert tuple(cols) == tuple(COLUMNS)
    assert {c: str(cols[c].dtype) for c in COLUMNS} == {
        c: {"float": "float64", "int": "int64", "bool": "bool"}[k.kind]
        for c, k in COLUMNS.items()}


def test_batch_rows_given_once_are_every_points() -> None:
    """A column of one row (or a period without a point axis) is every point's: the results
    are bit for bit those of the same rows repeated; a row count other than M or 1 is
    refused, naming the column."""
    rng = np.random.default_rng(7)
    m = 40
    k, length, fp = np.array([[1.0, 1.3]]), np.array([[1.0, 0.8]]), np.array([[1.0, 1.1, 0.9]])
    fm = 1.05 + 2 * rng.random((m, 1)) * np.ones((1, 3))
    tau = np.array([1.0])
    eta = 0.5 + 6 * rng.random(m)
    directions = np.array(gait_phases("both_ways", 2), dtype=np.float64)
    rates = eta[:, None, None] * directions[None]
    once = run_periodic_batch(k, length, fp, fm, tau[:, None] * np.ones((1, 3)), rates, 60)
    every = run_periodic_batch(np.repeat(k, m, 0), np.repeat(length, m, 0),
                               np.repeat(fp, m, 0), fm, np.ones((m, 3)), rates, 60)
    for name in COLUMNS:
        assert np.array_equal(once[name], every[name], equal_nan=True), name
    assert len(once["periodic"]) == m and once["periodic"].all()
    with pytest.raises(ModelError, match=r"friction_backward: expected shape \(3, 3\) or "
                                         r"\(1, 3\) \(the same for every point\), got \(40, 3\)"):
        run_periodic_batch(np.ones((3, 2)), length, fp, fm, np.ones(3), directions, 60)
    with pytest.raises(ModelError, match=r"rates: expected shape \(40, 3, 2\) or \(1, 3, 2\)"):
        run_periodic_batch(k, length, fp, fm, np.ones(3), rates[:5], 60)


def test_a_piece_after_a_family_s_is_solved_exactly() -> None:
    """Found by the property test above: from this start the first piece's A has 1 as an
    eigenvalue (a family), the next piece is isolated (contraction 1/3). The next piece's
    fixed point is solved, not left to 25 periods of iteration that end 1e-12 short."""
    params, period, _only = ISOLATED[2]
    got = run_periodic(params, period, 100, eps0=[0.909090909090909, 0.625, -0.17045454545454555],
                       legs0=[0.0, 1.66, 3.32, 4.9799999999999995])
    want = run_periodic(params, period, 100)
    assert got.orbit_exact and got.contraction == pytest.approx(1 / 3, rel=1e-12)
    assert still(got.displacement_per_period, params) and still(want.displacement_per_period,
                                                                params)
    assert got.events_per_period == want.events_per_period == 8
    assert got.periods_run <= 6
