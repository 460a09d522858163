"""How crawler_gait knows N without ROS: segments, the gait file, the closed loop, in order."""

from __future__ import annotations

from pathlib import Path

import pytest

from crawler_ros.control.gait import GaitPlan, known_segments, plan_if_known
from crawler_ros.model import ModelError
from crawler_ros.model.schedule import segments_of
from crawler_ros.tables import GAIT


def values(**changes: object) -> dict[str, object]:
    return GAIT.check(changes)


@pytest.mark.parametrize("data,n", [
    ([{"duration": 1.0, "eps_rate": [1.0, 0.0, 0.0]}], 3),
    ([{"repeat": 2, "steps": [{"targets": [0.1], "eps_rate_limit": 1.0}]}], 1),
    ([{"repeat": 1, "steps": [{"repeat": 1, "steps": [{"trajectory": {"points": [
        {"time_from_start": 1.0, "positions": [0.0] * 4}]}}]}]}], 4),
    ([{"nonsense": 1}], None), ("text", None), ([], None)])
def test_segments_of_a_schedule(data: object, n: int | None) -> None:
    assert segments_of(data) == n


def test_n_comes_from_segments_then_the_file_then_the_closed_loop(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("- {duration: 1.0, eps_rate: [1.0, 0.0, -1.0]}\n")
    assert known_segments(values(gait="file", gait_file=str(path))) == 3
    assert known_segments(values(gait="file", gait_file=str(path), segments=5)) == 5
    assert known_segments(values(gait="lean", closed_loop=True, stiffness=[1.0] * 4,
                                 rest_length=[1.0] * 4)) == 4
    assert known_segments(values(gait="lean")) is None  # learnt from the crawler
    assert plan_if_known(values(gait="backward")) is None
    plan = plan_if_known(values(gait="file", gait_file=str(path)))
    assert plan is not None and plan.segments == 3 and plan.closed is None


def test_checks_that_need_n_are_made_with_the_n_found(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("- {duration: 1.0, eps_rate: [1.0, 0.0, -1.0]}\n")
    with pytest.raises(ModelError, match="expected 2 values, got 3"):
        plan_if_known(values(gait="file", gait_file=str(path), segments=2))
    with pytest.raises(ModelError, match="defined for 2 segments, not 3"):
        GaitPlan(values(gait="backward"), 3)
    with pytest.raises(ModelError, match="closed loop model has 2 segments, the crawler 3"):
        GaitPlan(values(gait="lean", closed_loop=True), 3)
