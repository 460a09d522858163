"""Hypothesis strategies for crawlers and histories, shared by the model's property tests."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from crawler_ros.model import CrawlerParams, Step

positive = st.floats(0.2, 5.0, allow_nan=False)
# CRAWLER_HYPOTHESIS_EXAMPLES=3000 for a long local sweep
PROFILE = settings(max_examples=int(os.environ.get("CRAWLER_HYPOTHESIS_EXAMPLES", "150")),
                   deadline=None,
                   suppress_health_check=[HealthCheck.too_slow])


@st.composite
def crawlers(draw: st.DrawFn, max_segments: int = 4) -> CrawlerParams:
    n = draw(st.integers(1, max_segments))
    k = draw(st.lists(positive, min_size=n, max_size=n))
    length = draw(st.lists(positive, min_size=n, max_size=n))
    per_leg = draw(st.booleans())
    size = n + 1 if per_leg else 1
    fp = draw(st.lists(st.floats(0.1, 2.0), min_size=size, max_size=size))
    ratio = draw(st.lists(st.floats(0.3, 4.0), min_size=size, max_size=size))
    return CrawlerParams(k, length, fp, [f * r for f, r in zip(fp, ratio)])


@st.composite
def histories(draw: st.DrawFn, n: int, max_steps: int = 10) -> list[Step]:
    steps = draw(st.lists(
        st.tuples(st.floats(0.0, 2.0), st.lists(st.floats(-4.0, 4.0), min_size=n, max_size=n)),
        min_size=1, max_size=max_steps))
    return [Step(d, tuple(r)) for d, r in steps]


@st.composite
def runs(draw: st.DrawFn) -> tuple[CrawlerParams, list[Step]]:
    params = draw(crawlers())
    return params, draw(histories(params.segments))
