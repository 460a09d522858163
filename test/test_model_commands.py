"""Targets and trajectories as exact constant-rate steps (model.commands), and in schedules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crawler_ros.model import Crawler, CrawlerParams, ModelError, parse_schedule
from crawler_ros.model.commands import target_steps, trajectory_steps

PARAMS = CrawlerParams([1.0, 1.3], [1.0, 0.8], 1.0, 1.5)


def test_targets_arrive_at_the_exact_times_and_hold() -> None:
    # from (0, 1) to (2, 0) at 0.5/s: segment 2 arrives at t = 2, segment 1 at t = 4
    steps = target_steps([0.0, 1.0], [2.0, 0.0], 0.5)
    assert [(s.duration, s.eps_rate) for s in steps] == [(2.0, (0.5, -0.5)), (2.0, (0.5, 0.0))]
    held = target_steps([0.0, 1.0], [2.0, 0.0], 0.5, duration=5.0)
    assert [(s.duration, s.eps_rate) for s in held][-1] == (1.0, (0.0, 0.0))
    short = target_steps([0.0, 1.0], [2.0, 0.0], 0.5, duration=1.0)
    assert [(s.duration, s.eps_rate) for s in short] == [(1.0, (0.5, -0.5))]
    assert target_steps([1.0, 1.0], [1.0, 1.0], 2.0) == []


@pytest.mark.parametrize("seed", range(5))
def test_a_crawler_driven_to_targets_ends_on_them(seed: int) -> None:
    rng = np.random.default_rng(seed)
    eps0 = rng.uniform(-2, 2, 2).tolist()
    goal = rng.uniform(-3, 3, 2).tolist()
    crawler = Crawler(PARAMS)
    crawler.run([s for s in target_steps([0.0, 0.0], eps0, 1.7)])
    crawler.run(target_steps(crawler.eps, goal, 0.3))
    assert crawler.eps == pytest.approx(goal, abs=1e-12)


def test_a_trajectory_passes_through_the_linear_interpolation() -> None:
    times = [0.5, 1.25, 3.0, 4.0]
    positions = [[1.0, -0.5], [0.2, 0.7], [-1.5, 0.0], [0.3, 0.3]]
    steps = trajectory_steps([0.0, 0.0], list(zip(times, positions)), max_rate=5.0)
    crawler = Crawler(PARAMS)
    t_all = [0.0, *times]
    p_all = np.array([[0.0, 0.0], *positions])
    seen: list[tuple[float, list[float]]] = []
    crawler.run(steps, on_segment=lambda _t, c: seen.append((c.time, c.eps)))
    assert len(seen) > len(times)
    for t, eps in seen:  # every end of a stretch of motion, events included
        want = [np.interp(t, t_all, p_all[:, i]) for i in range(2)]
        assert eps == pytest.approx(want, abs=1e-12)
    assert crawler.time == pytest.approx(4.0, abs=1e-12)
    assert crawler.eps == pytest.approx(positions[-1], abs=1e-12)


def test_a_trajectory_may_start_with_the_current_point() -> None:
    steps = trajectory_steps([0.5, 0.5], [(0.0, [0.5, 0.5]), (2.0, [1.5, -0.5])])
    assert [(s.duration, s.eps_rate) for s in steps] == [(2.0, (0.5, -0.5))]


BAD = [
    (lambda: target_steps([0.0], [1.0], 0.0), "eps_rate_limit: must be > 0"),
    (lambda: target_steps([0.0], [1.0], math.nan), "must be finite"),
    (lambda: target_steps([0.0], [1.0, 2.0], 1.0), "expected 1 values"),
    (lambda: target_steps([0.0], [math.inf], 1.0), "must be finite"),
    (lambda: target_steps([0.0], [1.0], 1.0, duration=-1.0), "duration: must be >= 0"),
    (lambda: trajectory_steps([0.0], []), "non-empty"),
    (lambda: trajectory_steps([0.0], [(2.0, [1.0]), (1.0, [0.0])]), "times must increase"),
    (lambda: trajectory_steps([0.0], [(1.0, [1.0]), (1.0, [0.0])]), "times must increase"),
    (lambda: trajectory_steps([0.0], [(-1.0, [1.0])]), "must be >= 0"),
    (lambda: trajectory_steps([0.0], [(1.0, [math.nan])]), "must be finite"),
    (lambda: trajectory_steps([0.0], [(1.0, [1.0, 2.0])]), "expected 1 values"),
    (lambda: trajectory_steps([0.0], [(0.0, [1.0])]), "eps cannot jump"),
    (lambda: trajectory_steps([0.0], [(1.0, [3.0])], max_rate=2.0), "> max_rate"),
    (lambda: trajectory_steps([0.0], [(1e-300, [1e300])]), "overflows"),
    (lambda: trajectory_steps([0.0], ["ab"]), "expected (time_from_start, positions)"),
]


@pytest.mark.parametrize("call,message", BAD, ids=[b[1] for b in BAD])
def test_bad_commands_raise_model_error_with_the_reason(call, message: str) -> None:
    with pytest.raises(ModelError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()


def test_schedule_file_forms() -> None:
    schedule = parse_schedule([
        {"duration": 1.0, "eps_rate": [1.0, 0.0]},  # eps = (1, 0)
        {"targets": [0.0, 2.0], "eps_rate_limit": 0.5},  # 2 s, then 2 s more for segment 2
        {"trajectory": {"points": [{"time_from_start": 1.0, "positions": [1.0, 1.0]}]}},
        {"repeat": 3, "steps": [{"targets": [2.0, 1.0], "eps_rate_limit": 1.0, "duration": 2},
                                {"targets": [1.0, 1.0], "eps_rate_limit": 1.0}]},
    ], 2, eps0=[0.0, 0.0])
    crawler = Crawler(PARAMS)
    crawler.run(schedule)
    assert crawler.eps == pytest.approx([1.0, 1.0], abs=1e-12)
    assert crawler.time == pytest.approx(1.0 + 4.0 + 1.0 + 3 * (2.0 + 1.0), abs=1e-12)


def test_a_command_inside_a_repeat_must_come_back() -> None:
    with pytest.raises(ModelError, match=r"schedule\[0\]: a targets or trajectory step inside"):
        parse_schedule([{"repeat": 2, "steps": [
            {"targets": [1.0], "eps_rate_limit": 1.0},
            {"duration": 1.0, "eps_rate": [1.0]}]}], 1)
    with pytest.raises(ModelError, match=r"schedule\[0\].targets.eps_rate_limit"):
        parse_schedule([{"targets": [1.0], "eps_rate_limit": -1}], 1)
    with pytest.raises(ModelError, match=r"schedule\[0\].trajectory: expected exactly"):
        parse_schedule([{"trajectory": {"points": [], "x": 1}}], 1)
