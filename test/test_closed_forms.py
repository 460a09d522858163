"""The solver against the paper's closed forms, as corrected in MODEL.md (to 1e-12): a long
run of the crawler, and the exact limit cycle (``run_periodic``), which gives the points that
do not move as zero to round-off (1e-14 of the body)."""

from __future__ import annotations

import pytest

from crawler_ros.model import Crawler, CrawlerParams, closed_forms, gait_schedule, run_periodic

SETTLE = 4  # periods before the motion is periodic (one suffices in the paper; margin here)


def per_period(params: CrawlerParams, gait: str, amplitude: float,
               want: float | None = None) -> list[float]:
    """Displacement of every leg over one period, once the motion is periodic; with
    ``want``, the exact limit cycle's displacement is checked against it too."""
    crawler = Crawler(params)
    crawler.run(gait_schedule(gait, amplitude, 0.7, SETTLE, params.segments))
    before = list(crawler.legs)
    crawler.run(gait_schedule(gait, amplitude, 0.7, 1, params.segments))
    if want is not None:
        orbit = run_periodic(params, gait_schedule(gait, amplitude, 0.7, 60, params.segments))
        assert orbit.periodic
        if want == 0.0:
            assert abs(orbit.displacement_per_period) <= 1e-14 * sum(params.rest_length)
        else:
            assert orbit.displacement_per_period == pytest.approx(want, abs=1e-12 * abs(want))
    return [b - a for a, b in zip(before, crawler.legs)]


HEXAGON = [  # (k, L, F+, F-) with F+ < F- < 2F+
    (1.0, 1.0, 1.0, 1.5),
    (2.5, 0.7, 1.0, 1.2),
    (0.8, 1.3, 0.5, 0.9),
]


@pytest.mark.parametrize("k,length,fp,fm", HEXAGON)
@pytest.mark.parametrize("gait", ["backward", "forward"])
@pytest.mark.parametrize("excess", [-0.4, 0.5, 3.0])  # amplitude relative to the threshold
def test_backward_forward(gait: str, k: float, length: float, fp: float, fm: float,
                          excess: float) -> None:
    threshold = closed_forms.threshold(gait, 2, k, fp, fm)
    assert threshold is not None
    amp = threshold.amplitude * (1.0 + excess)
    if gait == "backward" and amp < (fp + fm) / k:
        amp = (fp + fm) / k * 1.05  # the paper's own lower bound for the strategy
    want = closed_forms.displacement(gait, amp, 2, k, length, fp, fm)
    assert want is not None
    d = per_period(CrawlerParams([k, k], [length, length], fp, fm), gait, amp, want)
    assert d == pytest.approx([want] * 3, abs=1e-12 * max(1.0, abs(want)))


@pytest.mark.parametrize("k,length,fp,fm", HEXAGON)
@pytest.mark.parametrize("gait", ["both_ways", "both_ways_reverse"])
@pytest.mark.parametrize("factor", [1.0, 1.7, 4.0])
def test_both_ways(gait: str, k: float, length: float, fp: float, fm: float,
                   factor: float) -> None:
    amp = factor * 3 * fm / k
    want = closed_forms.displacement(gait, amp, 2, k, length, fp, fm)
    assert want is not None
    d = per_period(CrawlerParams([k, k], [length, length], fp, fm), gait, amp, want)
    assert d == pytest.approx([want] * 3, abs=1e-12)


@pytest.mark.parametrize("gait", ["both_ways", "both_ways_reverse"])
def test_both_ways_smaller_below_threshold(gait: str) -> None:
    k, length, fp, fm = 1.0, 1.0, 1.0, 1.5
    d = per_period(CrawlerParams([k, k], [length, length], fp, fm), gait, 0.8 * 3 * fm / k)
    assert 0.0 <= d[0] < length * (2 * fm - fp) / k


def test_twin_strategies_difference() -> None:
    """Delta+ u - Delta- u = (9/2) L (F- - F+) / k, comparing magnitudes above thresholds."""
    k, length, fp, fm = 2.0, 0.5, 1.0, 1.6
    amp = 10.0
    params = CrawlerParams([k, k], [length, length], fp, fm)
    dp = per_period(params, "forward", amp)[0]
    dm = per_period(params, "backward", amp)[0]
    assert dp - abs(dm) == pytest.approx(closed_forms.twin_difference(k, length, fp, fm),
                                         abs=1e-12)


SAWTOOTH_2 = [  # (k1, k2, L1, L2, F+): unequal segments; only segment 1 is actuated
    (1.0, 1.0, 1.0, 1.0, 1.0),
    (2.0, 1.0, 1.5, 1.0, 1.0),
    (0.7, 3.0, 0.4, 2.0, 0.3),
]


@pytest.mark.parametrize("k1,k2,l1,l2,fp", SAWTOOTH_2)
@pytest.mark.parametrize("excess", [-0.3, 0.2, 2.0])
def test_sawtooth_two_segments_triangle(k1: float, k2: float, l1: float, l2: float, fp: float,
                                        excess: float) -> None:
    """F- > 2F+: forward by L_1 max(0, d - 3F+/k_1) per cycle."""
    d = 3 * fp / k1 * (1.0 + excess)
    want = closed_forms.displacement("sawtooth", d, 2, k1, l1, fp, 2.6 * fp)
    assert want is not None
    out = per_period(CrawlerParams([k1, k2], [l1, l2], fp, 2.6 * fp), "sawtooth", d, want)
    assert out == pytest.approx([want] * 3, abs=1e-12 * max(1.0, want))


@pytest.mark.parametrize("k1,k2,l1,l2,fp", SAWTOOTH_2)
@pytest.mark.parametrize("d", [0.5, 4.0, 20.0])
def test_sawtooth_two_segments_hexagon(k1: float, k2: float, l1: float, l2: float, fp: float,
                                       d: float) -> None:
    """F+ < F- < 2F+: zero net displacement after the first cycle."""
    assert closed_forms.displacement("sawtooth", d, 2, k1, l1, fp, 1.5 * fp) == 0.0
    out = per_period(CrawlerParams([k1, k2], [l1, l2], fp, 1.5 * fp), "sawtooth", d, 0.0)
    assert out == pytest.approx([0.0] * 3, abs=1e-12)


@pytest.mark.parametrize("ratio", [1.3, 1.9, 2.5, 4.0])
@pytest.mark.parametrize("k,length,fp", [(1.0, 1.0, 1.0), (3.0, 0.6, 0.8)])
@pytest.mark.parametrize("excess", [-0.5, 0.3, 2.0])
def test_sawtooth_one_segment(ratio: float, k: float, length: float, fp: float,
                              excess: float) -> None:
    """N = 1: L max(0, d - 2F+/k) per cycle, in both regimes."""
    d = 2 * fp / k * (1.0 + excess)
    want = closed_forms.displacement("sawtooth", d, 1, k, length, fp, ratio * fp)
    assert want is not None
    out = per_period(CrawlerParams([k], [length], fp, ratio * fp), "sawtooth", d, want)
    assert out == pytest.approx([want] * 2, abs=1e-12 * max(1.0, want))


@pytest.mark.parametrize("gait", ["backward", "forward", "both_ways", "both_ways_reverse"])
def test_no_backward_net_motion_in_triangle_regime(gait: str) -> None:
    """F- > 2F+: legs move only forward, whatever the gait."""
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 2.5))
    slid_back = []
    crawler.run(gait_schedule(gait, 9.0, 1.0, 5),
                on_segment=lambda _t, c: slid_back.append(min(c.velocity) < 0.0))
    assert not any(slid_back)
