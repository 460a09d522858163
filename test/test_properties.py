"""Property tests over random crawlers and histories (hypothesis)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_strategies import PROFILE, histories, runs

from crawler_ros.model import Crawler, CrawlerParams, Step, friction_forces


def scale(params: CrawlerParams) -> float:
    return params.force_scale


@PROFILE
@given(runs())
def test_tension_stays_in_stasis_domain_and_friction_law(run: tuple) -> None:
    params, steps = run
    crawler = Crawler(params)
    tol = 1e-9 * scale(params)
    checked = []

    def check(_t0: float, c: Crawler) -> None:
        assert c.domain.violation(c.tension) <= tol
        for j, (f, v) in enumerate(zip(friction_forces(c.tension), c.velocity)):
            if v > 0.0:  # sliding forward: friction is -F+
                assert f == pytest.approx(-params.friction_forward[j], abs=tol)
            elif v < 0.0:  # sliding backward: friction is F-
                assert f == pytest.approx(params.friction_backward[j], abs=tol)
        checked.append(1)

    crawler.run(steps, on_segment=check)
    assert crawler.domain.violation(crawler.tension) <= tol
    # every step of positive duration holds at least one stretch of constant motion
    assert len(checked) >= sum(s.duration > 0.0 for s in steps)


@PROFILE
@given(runs())
def test_energy_balance(run: tuple) -> None:
    params, steps = run
    crawler = Crawler(params)
    crawler.run(steps)
    e = crawler.energy
    assert e.dissipated >= 0.0
    magnitude = 1.0 + abs(e.work) + e.dissipated + e.stored + e.initial
    assert abs(e.imbalance) <= 1e-10 * magnitude


@PROFILE
@given(runs(), st.floats(0.05, 20.0))
def test_rate_independence(run: tuple, speed: float) -> None:
    """Only the path of eps matters: every rate times ``speed``, every duration over it."""
    params, steps = run
    a, b = Crawler(params), Crawler(params)
    a.run(steps)
    b.run([Step(s.duration / speed, tuple(r * speed for r in s.eps_rate)) for s in steps])
    span = 1.0 + max(abs(x) for x in a.legs)
    assert b.legs == pytest.approx(a.legs, abs=1e-10 * span)
    assert b.tension == pytest.approx(a.tension, abs=1e-10 * scale(params))
    assert b.time * speed == pytest.approx(a.time, rel=1e-12, abs=1e-12)


@PROFILE
@given(runs(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4))
def test_splitting_invariance(run: tuple, cuts: list[float]) -> None:
    """Splitting an interval into sub-intervals changes nothing (to 1e-12)."""
    params, steps = run
    a, b = Crawler(params), Crawler(params)
    a.run(steps)
    split = []
    for s in steps:
        marks = sorted({0.0, *cuts, 1.0})
        split += [Step(s.duration * (q - p), s.eps_rate) for p, q in zip(marks, marks[1:])]
    b.run(split)
    span = 1.0 + max(abs(x) for x in a.legs)
    assert b.legs == pytest.approx(a.legs, abs=1e-12 * span)
    assert b.tension == pytest.approx(a.tension, abs=1e-12 * scale(params))
    assert b.eps == pytest.approx(a.eps, abs=1e-12 * (1.0 + max(map(abs, a.eps))))


@PROFILE
@given(st.one_of(st.sampled_from([1.0, 2.0, 3.0, 4.0]), st.floats(1.0, 6.0)),
       histories(3, max_steps=12))
def test_three_segments_slide_backward_only_below_3_fplus(ratio: float,
                                                          steps: list[Step]) -> None:
    """N = 3, uniform friction: a leg slides backward only if F- < 3 F+.

    At F- = 3 F+ exactly the motion is not unique and backward sliding is one admissible
    choice; it must then be flagged.
    """
    crawler = Crawler(CrawlerParams([1.0, 1.5, 0.8], [1.0, 0.5, 1.2], 1.0, ratio))
    backward = []
    crawler.run(steps, on_segment=lambda _t, c: backward.append(
        (min(c.velocity) < 0.0, c.regime.unique)))
    assert backward or all(s.duration == 0.0 for s in steps)
    # the solver treats ratios within 1e-12 of a degenerate one as degenerate (round-off)
    at_3, at_1 = (math.isclose(ratio, r, rel_tol=1e-12) for r in (3.0, 1.0))
    if ratio > 3.0 and not at_3:
        assert not any(b for b, _ in backward)
    if at_3:
        assert all(not unique for b, unique in backward if b)
    elif not at_1:  # F-/F+ = b/a with a + b = 4 only at 1/3, 1 and 3: unique elsewhere
        assert all(unique for _, unique in backward)


@pytest.mark.parametrize("ratio,backward", [(2.5, True), (2.95, True), (3.05, False),
                                            (3.5, False)])
def test_three_segments_lean_on_three_legs(ratio: float, backward: bool) -> None:
    """Lengthening segment 1 pushes leg 1 back once the other three legs resist 3 F+."""
    crawler = Crawler(CrawlerParams([1.0] * 3, [1.0] * 3, 1.0, ratio))
    crawler.advance((1.0, 0.0, 0.0), 10.0)
    assert (crawler.legs[0] < 0.0) is backward
    assert crawler.unique
    # legs 2..4 slide forward by the same amount once the compression has reached leg 4
    assert min(crawler.legs[1:]) > 1.0


def test_degenerate_ratio_flags_non_uniqueness() -> None:
    """F- = 2F+, N = 2: all three legs can sit on a bound; the motion there is not unique."""
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 2.0)
    assert params.degenerate_ratios() == [(1, 2)]
    crawler = Crawler(params)
    seen = []
    crawler.run([Step(5.0, (1.0, 0.0)), Step(10.0, (-1.0, 0.0))] * 3,
                on_segment=lambda _t, c: seen.append(c.regime.unique))
    assert not crawler.unique and not all(seen)
    e = crawler.energy
    assert abs(e.imbalance) <= 1e-10 * (1.0 + e.work)
    assert crawler.domain.violation(crawler.tension) <= 1e-9


def test_degenerate_rule_is_least_squares() -> None:
    """At the degenerate vertex, the chosen leg velocities have the least sum of squares."""
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 2.0)
    crawler = Crawler(params)
    chosen = None

    def grab(_t: float, c: Crawler) -> None:
        nonlocal chosen
        if not c.regime.unique:
            chosen = c.velocity

    crawler.advance((1.0, 0.0), 5.0, on_segment=grab)  # into the degenerate vertex
    assert chosen is not None
    # admissible family udot + c: the signs must match each leg's face; sum of squares minimal
    best = min((sum((v + c) ** 2 for v in chosen), c) for c in
               [i * 1e-3 for i in range(-3000, 3001)]
               if all(s * (v + c) >= -1e-12 for s, v in zip(crawler.active, chosen)))
    assert abs(best[1]) <= 1e-3
    assert math.isfinite(sum(chosen))


def test_coincident_contacts_at_a_degenerate_vertex_are_found_together() -> None:
    """Found by hypothesis: F-/F+ = 1/2, two contacts 1e-12 apart at a vertex where every leg
    is on a bound. Both speeds must see the same (non-unique, least-squares) motion."""
    params = CrawlerParams([2.0, 1.0], [1.0, 0.2], 1.0, 0.5)
    steps = [Step(1.0, (0.0, -1.0)), Step(1e-12, (0.0, 1.0)), Step(1.0, (-1.0, 0.0))]
    a, b = Crawler(params), Crawler(params)
    a.run(steps)
    speed = 0.0546875
    b.run([Step(s.duration / speed, tuple(r * speed for r in s.eps_rate)) for s in steps])
    assert b.legs == pytest.approx(a.legs, abs=1e-10)
    assert not a.unique and not b.unique


def test_a_tiny_rate_on_a_stiff_segment_does_not_leak_out_of_k() -> None:
    """Found by hypothesis: leg velocities below the velocity tolerance were zeroed, and on a
    segment 48 times stiffer than the softest the force-rate error that left (5e-10 over
    2 s) pushed the tension out of K. The tolerance now scales with the stiffest segment."""
    params = CrawlerParams([1.0, 1.0, 4.0, 2.0], [1.0, 3.0, 0.25, 1.0], 0.5, 0.5)
    crawler = Crawler(params)
    crawler.run([Step(2.0, (0.0, 0.0, -6.788107174705759e-11, 3.0))])
    assert crawler.domain.violation(crawler.tension) <= 1e-12 * scale(params)
