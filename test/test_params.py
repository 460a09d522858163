"""Validation of model inputs: every invalid input raises one clear ModelError."""

from __future__ import annotations

import math

import pytest

from crawler_ros.model import Crawler, CrawlerParams, ModelError, StasisDomain

GOOD = {"stiffness": [1.0, 1.0], "rest_length": [1.0, 1.0], "friction_forward": 1.0,
        "friction_backward": 1.5}

BAD = [
    ({"stiffness": []}, "stiffness", "at least one segment"),
    ({"stiffness": [1.0, math.nan]}, "stiffness[1]", "finite"),
    ({"stiffness": [1.0, math.inf]}, "stiffness[1]", "finite"),
    ({"stiffness": [1.0, 0.0]}, "stiffness[1]", "> 0"),
    ({"stiffness": [-1.0, 1.0]}, "stiffness[0]", "> 0"),
    ({"stiffness": "abc"}, "stiffness", "list of numbers"),
    ({"stiffness": [1.0, "x"]}, "stiffness[1]", "number"),
    ({"stiffness": [1.0, True]}, "stiffness[1]", "number"),
    ({"rest_length": [1.0]}, "rest_length", "expected 2 values"),
    ({"rest_length": [1.0, -2.0]}, "rest_length[1]", "> 0"),
    ({"friction_forward": 0.0}, "friction_forward", "> 0"),
    ({"friction_forward": -1.0}, "friction_forward", "> 0"),
    ({"friction_forward": math.nan}, "friction_forward", "finite"),
    ({"friction_backward": [1.0, 2.0]}, "friction_backward", "one per leg"),
    ({"friction_backward": [1.0, 2.0, 0.0]}, "friction_backward[2]", "> 0"),
    ({"friction_backward": None}, "friction_backward", "list of numbers"),
]


@pytest.mark.parametrize("change,field,reason", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_invalid_params(change: dict, field: str, reason: str) -> None:
    with pytest.raises(ModelError) as err:
        CrawlerParams(**{**GOOD, **change})
    assert err.value.field == field
    assert reason in str(err.value)


@pytest.mark.parametrize("fp,fm", [(1.0, 1.5), (1.0, 1.0), (1.0, 0.5), (2.0, 9.0)])
def test_any_positive_friction_is_valid(fp: float, fm: float) -> None:
    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], fp, fm))
    crawler.advance((1.0, -1.0), 3.0)
    assert crawler.domain.contains(crawler.tension, 1e-9)


def test_per_leg_friction() -> None:
    p = CrawlerParams([1.0, 2.0], [1.0, 1.0], [1.0, 0.5, 2.0], 3.0)
    assert p.friction_forward == (1.0, 0.5, 2.0)
    assert p.friction_backward == (3.0, 3.0, 3.0)


@pytest.mark.parametrize("eps,legs,field", [
    ([0.0], None, "initial.eps"),
    ([0.0, math.nan], None, "initial.eps[1]"),
    (None, [0.0, 1.0], "initial.legs"),
    (None, [0.0, 3.0, 4.0], "initial"),  # segment 1 stretched by 2: T_1 = 2 > F+ on leg 1
    ([2.0, 0.0], None, "initial"),  # rest length 3, length 1: T_1 = -2, beyond F- on leg 1
])
def test_invalid_initial_state(eps: list | None, legs: list | None, field: str) -> None:
    with pytest.raises(ModelError) as err:
        Crawler(CrawlerParams(**GOOD), eps, legs)
    assert err.value.field == field
    if field == "initial":
        assert "outside the stasis domain" in str(err.value)


def test_initial_state_on_the_boundary_is_admissible() -> None:
    crawler = Crawler(CrawlerParams(**GOOD), legs=[0.0, 2.0, 3.0])  # T = (1, 0): F_1 = -F+
    assert crawler.domain.active(crawler.tension)[0] == 1


def test_stasis_domain_triangle_and_hexagon() -> None:
    """F- > 2F+: the triangle (F+,-F+), (F+,2F+), (-2F+,-F+); F+ < F- < 2F+: a hexagon."""
    tri = StasisDomain(CrawlerParams([1, 1], [1, 1], 1.0, 2.5))
    got = [x for v in sorted(tri.vertices()) for x in v]
    assert got == pytest.approx([-2, -1, 1, -1, 1, 2])
    assert len(tri.facets()) == 3
    hexa = StasisDomain(CrawlerParams([1, 1], [1, 1], 1.0, 1.5))
    verts = hexa.vertices()
    assert len(verts) == 6 and len(hexa.facets()) == 6
    for v in verts:  # each vertex is on exactly two faces
        assert sum(b != 0 for b in hexa.active(v, 1e-9)) == 2
