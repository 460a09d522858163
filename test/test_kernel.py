"""The package's solver (the compiled kernel) against the independent oracle in test/oracle.

Both implement the same exact algorithm with the same floating-point operations in the same
order (the kernel is built with -ffp-contract=off: no fused multiply-adds), so they agree bit
for bit on every number and every discrete decision (events, faces, uniqueness): asserted
with ``==``, no tolerance. Random histories go through both, including crawlers built to sit
on vertices and degenerate ratios, where ties and position snaps decide.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from array import array
from pathlib import Path
from types import SimpleNamespace

import pytest
from hypothesis import given
from hypothesis import strategies as st
from model_strategies import PROFILE, histories, runs
from oracle import OracleCrawler, Projector

from crawler_ros.model import GAITS, Crawler, CrawlerParams, ModelError, Step, kernel
from crawler_ros.model.projection import Projector as KernelProjector
from crawler_ros.model.strategies import gait_steps


def test_the_kernel_was_built() -> None:
    """The test environment must have the compiled kernel, or every other test here lies."""
    assert kernel.available(), "crawler_ros.model._kernel missing: was the package built?"


def assert_same(a: OracleCrawler, b: Crawler) -> None:
    """Everything observable agrees, bit for bit."""
    assert b.legs == a.legs
    assert b.eps == a.eps
    assert b.tension == a.tension
    assert b.velocity == a.velocity
    assert b.time == a.time
    assert b.work == a.work
    assert b.dissipated == a.dissipated
    assert (b.active, b.slip, b.unique, b.unique_now) == (a.active, a.slip, a.unique,
                                                          a.unique_now)
    assert b.eps_rate == a.eps_rate
    assert b.event_count == a.event_count == len(a.events)
    assert [(e.leg, e.before, e.after) for e in b.events] == \
        [(e.leg, e.before, e.after) for e in a.events]
    assert [e.time for e in b.events] == [e.time for e in a.events]


def both(params: CrawlerParams, steps: list[Step]) -> tuple[OracleCrawler, Crawler]:
    a, b = OracleCrawler(params), Crawler(params)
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
    """The node's path (one call per tick) and the batch path agree, with the oracle too."""
    params = CrawlerParams([1.0, 2.0], [1.0, 0.5], 1.0, 1.7)
    a, b = OracleCrawler(params), Crawler(params)
    a.run(steps)
    for s in steps:
        b.advance(s.eps_rate, s.duration)
    assert_same(a, b)


@pytest.mark.parametrize("make", [OracleCrawler, Crawler])
def test_a_bad_step_stops_the_run_after_the_steps_before_it(make: type) -> None:
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    crawler = make(params)
    with pytest.raises(ModelError, match="eps_rate"):
        crawler.run([Step(2.0, (1.0, 0.0)), Step(1.0, (1.0, 0.0, 0.0))])
    assert crawler.time == 2.0 and crawler.eps[0] == 2.0


def test_callbacks_and_progress_see_the_same_run() -> None:
    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    steps = gait_steps("backward", 4.0, 1.0) * 3000
    seen: list[int] = []
    b = Crawler(params)
    b.run(steps, on_progress=seen.append)
    assert seen[-1] == len(steps) and seen == sorted(seen) and len(seen) >= 2
    a = OracleCrawler(params)
    a.run(steps)
    assert_same(a, b)
    c, stretches, ends = Crawler(params), [], []
    c.run(steps, on_step=lambda _s, cr: ends.append(cr.time),
          on_segment=lambda t0, cr: stretches.append((t0, cr.time)))
    assert_same(a, c)
    o_stretches: list[tuple[float, float]] = []
    OracleCrawler(params).run(steps, on_segment=lambda t0, cr: o_stretches.append((t0, cr.time)))
    assert stretches == o_stretches and len(ends) == len(steps)


def test_a_schedule_with_repeats_plays_as_its_flat_list() -> None:
    """Repeats are expanded by the solver; the result is that of the unrolled steps."""
    from crawler_ros.model import gait_schedule, parse_schedule

    params = CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5)
    schedule = parse_schedule([
        {"duration": 0.5, "eps_rate": [0.0, -1.0]},
        {"repeat": 3, "steps": [{"repeat": 0, "steps": [{"duration": 1, "eps_rate": [9, 9]}]},
                                {"repeat": 2, "steps": [
                                    {"duration": 5.0, "eps_rate": [1.0, 0.0]},
                                    {"duration": 2.0, "eps_rate": [-1.0, 0.5]}]},
                                {"duration": 1.0, "eps_rate": [0.0, 1.0]}]},
        {"duration": 3.0, "eps_rate": [-1.0, 0.0]}], 2)
    a = OracleCrawler(params)
    a.run(list(schedule.steps()))
    b = Crawler(params)
    b.run(schedule)
    assert_same(a, b)
    assert b.time == 0.5 + 3 * (2 * 7.0 + 1.0) + 3.0
    gait = gait_schedule("forward", 3.0, 1.0, 50)
    a, b = OracleCrawler(params), Crawler(params)
    a.run(list(gait.steps()))
    b.run(gait)
    assert_same(a, b)


@PROFILE
@given(runs())
def test_projections_agree(run: tuple) -> None:
    """One projection at every active set met along a random history."""
    params, steps = run
    oracle, ours = Projector(params), KernelProjector(params)
    crawler = OracleCrawler(params)
    seen = []
    crawler.run(steps, on_segment=lambda _t, c: seen.append((c.active, c.eps_rate)))
    for active, rate in seen[:20]:
        p, q = oracle.project(active, rate), ours.project(active, rate)
        assert (q.active, q.unique) == (p.active, p.unique)
        assert (q.udot, q.tdot, q.rates, q.dissipation) == (p.udot, p.tdot, p.rates,
                                                             p.dissipation)


def test_kernel_rejects_foreign_input_without_crashing() -> None:
    crawler = Crawler(CrawlerParams([1.0], [1.0], 1.0, 2.0))
    with pytest.raises(AttributeError):
        crawler.run([(1.0, (1.0,))])  # type: ignore[list-item]
    with pytest.raises(TypeError):
        crawler.run([SimpleNamespace(duration="1", eps_rate=(1.0,))])  # type: ignore[list-item]
    solver = crawler._solver
    with pytest.raises(TypeError):
        solver.run_steps(iter([Step(1.0, (1.0,))]))
    with pytest.raises(ValueError, match="float64"):
        solver.run_program(b"abc", b"")
    with pytest.raises(ValueError, match="malformed"):
        solver.run_program(array("d", [1.0]), array("d", [1.0]), array("q", [-1, 5, 9]))
    with pytest.raises(ValueError, match="out of range"):
        solver.run_program(array("d", [1.0]), array("d", [1.0]), array("q", [3]))
    with pytest.raises(ValueError, match="duration"):
        solver.run_program(array("d", [-1.0]), array("d", [1.0]))
    with pytest.raises(ValueError, match="-1, 0 or 1"):
        solver.reset([0.0], [0.0, 1.0], [0.0], [0, 7])
    with pytest.raises(TypeError):
        kernel.require().Solver([1.0], [1.0], [1.0], [1.0, 1.0], [1.0, 1.0], 0.0, 0.0, "x")
    assert crawler.time == 0.0
    crawler.advance((1.0,), 1.0)  # and it still works
    assert crawler.time == 1.0


def test_without_the_compiled_solver_the_package_imports_and_says_what_to_install() -> None:
    """A build without a C compiler: importing works, simulating is one clear error."""
    code = (
        "import sys; sys.modules['crawler_ros.model._kernel'] = None\n"
        "from crawler_ros.model import Crawler, CrawlerParams, ModelError, gait_schedule\n"
        "p = CrawlerParams([1.0], [1.0], 1.0, 2.0); gait_schedule('sawtooth', 1.0, 1.0, 2, 1)\n"
        "try:\n    Crawler(p)\nexcept ModelError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert "python3-dev" in out.stdout and "gcc" in out.stdout, out.stdout + out.stderr


def test_a_callback_cannot_change_the_state_under_the_solver() -> None:
    crawler = Crawler(CrawlerParams([1.0], [1.0], 1.0, 2.0))
    with pytest.raises(RuntimeError, match="inside a callback"):
        crawler.advance((1.0,), 5.0, on_segment=lambda _t, c: c.advance((1.0,), 1.0))
    with pytest.raises(RuntimeError, match="inside a callback"):
        crawler.run([Step(1.0, (1.0,))] * 5000, on_progress=lambda _d: crawler.reset())
    seen: list[float] = []
    crawler.advance((-1.0,), 5.0, on_segment=lambda _t, c: seen.append(c.time))  # reads: fine
    assert seen and crawler.time == seen[-1]


def test_the_solver_is_plain_c_apart_from_its_binding() -> None:
    """csrc/ never sees CPython; the binding is the only file that does (and its batch)."""
    model = Path(kernel.__file__).parent
    sources = sorted((model / "csrc").glob("*.[ch]"))
    include = re.compile(r'#\s*include\s*[<"]Python\.h[>"]')
    assert sources and not [p.name for p in sources if include.search(p.read_text())]
    assert include.search((model / "_kernel.h").read_text())


def test_the_stub_names_what_the_binding_has() -> None:
    """_kernel.pyi (shipped as package data) declares the binding's functions and the
    Solver's methods and attributes, no more, no fewer."""
    compiled = kernel.require()
    stub = ast.parse((Path(kernel.__file__).parent / "_kernel.pyi").read_text())
    top = {n.name for n in stub.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert top == {n for n in dir(compiled) if not n.startswith("_")}
    solver = next(n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == "Solver")
    declared = {n.name for n in solver.body if isinstance(n, ast.FunctionDef)} - {"__init__"}
    assert declared == {n for n in dir(compiled.Solver) if not n.startswith("_")}


def test_the_batch_takes_keywords_and_refuses_anything_else() -> None:
    batch = kernel.require().periodic_batch
    with pytest.raises(TypeError):
        batch([[1.0]])
    with pytest.raises(TypeError, match="every argument"):
        batch(spring=[[1.0]])


#: The kernel's shape (docs/architecture.md): no C file longer, no function more complex.
MAX_C_LINES = 900
MAX_COMPLEXITY = 20


def test_the_c_kernel_stays_in_small_files_of_simple_functions() -> None:
    """Every C file of the kernel (solver and binding) under MAX_C_LINES lines, every
    function's cyclomatic complexity (lizard's count) at most MAX_COMPLEXITY."""
    lizard = pytest.importorskip("lizard")
    model = Path(__file__).resolve().parents[1] / "crawler_ros" / "model"
    files = sorted([*model.glob("_kernel*.[ch]"), *(model / "csrc").glob("*.[ch]")])
    assert len(files) >= 8
    too_long = {f.name: n for f in files if (n := len(f.read_text().splitlines())) > MAX_C_LINES}
    assert too_long == {}
    functions = [(f.name, fn.name, fn.cyclomatic_complexity)
                 for f in files for fn in lizard.analyze_file(str(f)).function_list]
    assert len(functions) > 50  # lizard read the sources
    assert [x for x in functions if x[2] > MAX_COMPLEXITY] == []
