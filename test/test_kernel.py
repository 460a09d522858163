"""The compiled kernel against the Python reference solver it mirrors.

The kernel repeats the Python solver operation for operation, so the two must agree on every
discrete decision (events, faces, uniqueness) and, to round-off, on every number; in
practice they agree bit for bit. Random histories go through both, including crawlers built
to sit on vertices and degenerate ratios, where ties and position snaps decide.
"""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_strategies import PROFILE, histories, runs

from crawler_ros.model import GAITS, Crawler, CrawlerParams, ModelError, Step, kernel
from crawler_ros.model.strategies import gait_steps


def test_the_kernel_was_built() -> None:
    """The test environment must have the compiled kernel, or every other test here lies."""
    assert kernel.available(), "crawler_ros.model._kernel missing: was the package built?"
    assert Crawler(CrawlerParams([1.0], [1.0], 1.0, 2.0)).compiled or \
        os.environ.get(kernel.PURE_PYTHON_ENV)


def assert_same(a: Crawler, b: Crawler) -> None:
    """Everything observable agrees: discrete state exactly, numbers to 1e-12."""
    span = 1.0 + max(map(abs, a.legs)) + max(map(abs, a.eps))
    force = a.params.force_scale
    assert b.legs == pytest.approx(a.legs, rel=0, abs=1e-12 * span)
    assert b.eps == pytest.approx(a.eps, rel=0, abs=1e-12 * span)
    assert b.tension == pytest.approx(a.tension, rel=0, abs=1e-12 * force)
    assert b.velocity == pytest.approx(a.velocity, rel=0, abs=1e-12 * (1.0 + max(
        map(abs, a.velocity))))
    assert b.time == pytest.approx(a.time, rel=1e-12, abs=1e-12)
    energy = 1.0 + abs(a.work) + a.dissipated
    assert b.work == pytest.approx(a.work, rel=0, abs=1e-12 * energy)
    assert b.dissipated == pytest.approx(a.dissipated, rel=0, abs=1e-12 * energy)
    assert (b.active, b.slip, b.unique, b.unique_now) == (a.active, a.slip, a.unique,
                                                          a.unique_now)
    assert b.eps_rate == a.eps_rate
    assert b.event_count == a.event_count == len(a.events)
    assert [(e.leg, e.before, e.after) for e in b.events] == \
        [(e.leg, e.before, e.after) for e in a.events]
    assert [e.time for e in b.events] == pytest.approx([e.time for e in a.events], abs=1e-12)


def both(params: CrawlerParams, steps: list[Step]) -> tuple[Crawler, Crawler]:
    a, b = Crawler(params, compiled=False), Crawler(params, compiled=True)
    a.run(steps)
    b.run(steps)
    return a, b


@PROFILE
@given(runs())
def test_random_histories_agree(run: tuple) -> None:
    assert_same(*both(*run))


@st.composite
def vertex_runs(draw: st.DrawFn) -> tuple[CrawlerParams, list[Step]]:
    """Round numbers everywhere, so that contacts coincide and degenerate vertices are hit."""
    n = draw(st.integers(1, 4))
    k = draw(st.lists(st.sampled_from([0.5, 1.0, 2.0]), min_size=n, max_size=n))
    length = draw(st.lists(st.sampled_from([0.5, 1.0, 2.0]), min_size=n, max_size=n))
    ratio = draw(st.sampled_from([0.5, 1.0, 1.5, 2.0, 3.0, 4.0]))
    steps = draw(st.lists(st.tuples(
        st.sampled_from([0.0, 0.25, 0.5, 1.0, 2.0, 5.0]),
        st.lists(st.sampled_from([-2.0, -1.0, 0.0, 1.0, 2.0]), min_size=n, max_size=n)),
        min_size=1, max_size=12))
    return CrawlerParams(k, length, 1.0, ratio), [Step(d, tuple(r)) for d, r in steps]


@PROFILE
@given(vertex_runs())
def test_vertex_and_degenerate_histories_agree(run: tuple) -> None:
    assert_same(*both(*run))


@pytest.mark.parametrize("gait", [*GAITS, "lean"])
@pytest.mark.parametrize("ratio", [1.5, 2.0, 2.5])
def test_gaits_agree(gait: str, ratio: float) -> None:
    """The paper's strategies, including F- = 2F+ (motion not unique) for N = 2."""
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, ratio)
    a, b = both(params, gait_steps(gait, 6.0, 1.0) * 20)
    assert_same(a, b)
    assert a.event_count > 0
    if ratio != 2.0:
        assert a.unique


@given(histories(2, max_steps=8))
@PROFILE
def test_advance_per_step_equals_one_batch(steps: list[Step]) -> None:
    """The node's path (one compiled call per tick) and the batch path agree."""
    params = CrawlerParams([1.0, 2.0], [1.0, 0.5], 1.0, 1.7)
    a, b = Crawler(params, compiled=True), Crawler(params, compiled=True)
    a.run(steps)
    for s in steps:
        b.advance(s.eps_rate, s.duration)
    assert_same(a, b)


@pytest.mark.parametrize("compiled", [False, True])
def test_a_bad_step_stops_the_run_after_the_steps_before_it(compiled: bool) -> None:
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    crawler = Crawler(params, compiled=compiled)
    with pytest.raises(ModelError, match="eps_rate"):
        crawler.run([Step(2.0, (1.0, 0.0)), Step(1.0, (1.0, 0.0, 0.0))])
    assert crawler.time == 2.0 and crawler.eps[0] == 2.0


def test_callbacks_and_progress_see_the_same_run() -> None:
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    steps = gait_steps("backward", 4.0, 1.0) * 3000
    seen: list[int] = []
    a = Crawler(params, compiled=True)
    a.run(steps, on_progress=seen.append)
    assert seen[-1] == len(steps) and seen == sorted(seen) and len(seen) >= 2
    b = Crawler(params, compiled=True)
    b.run(steps, on_step=lambda _s, _c: None)  # a per-step callback: the Python solver
    assert_same(b, a)


def test_kernel_rejects_foreign_input_without_crashing() -> None:
    crawler = Crawler(CrawlerParams([1.0], [1.0], 1.0, 2.0), compiled=True)
    with pytest.raises(AttributeError):
        crawler._run_compiled([(1.0, (1.0,))])
    with pytest.raises(TypeError):
        crawler._run_compiled([SimpleNamespace(duration="1", eps_rate=(1.0,))])
    with pytest.raises(TypeError):
        crawler._run_compiled(iter([Step(1.0, (1.0,))]))
    assert crawler.time == 0.0
    crawler.advance((1.0,), 1.0)  # and it still works
    assert crawler.time == 1.0


def test_pure_python_switch() -> None:
    code = ("from crawler_ros.model import Crawler, CrawlerParams;"
            "print(Crawler(CrawlerParams([1.0], [1.0], 1.0, 2.0)).compiled)")
    env = {**os.environ, kernel.PURE_PYTHON_ENV: "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=60, check=True)
    assert out.stdout.strip() == "False"
