"""run_periodic / run_periodic_many against MODEL.md's closed forms and the oracle."""

from __future__ import annotations

import pytest
from oracle import OracleCrawler

from crawler_ros.model import CrawlerParams, ModelError, Step
from crawler_ros.model.periodic import run_periodic, run_periodic_many
from crawler_ros.model.strategies import gait_steps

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
    """MODEL.md: the forward gait below threshold halves its displacement each period."""
    params = CrawlerParams([1.234] * 2, [1.255] * 2, 1.0, 1.173)
    period = gait_steps("forward", 1.236, 1.0)
    short = run_periodic(params, period, 5)
    assert not short.periodic and short.periods_to_periodic is None and short.periods_run == 5
    # MODEL.md: 0.21, 6.5e-3, 3.2e-3, 1.6e-3, then about 8e-4 in period 5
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
