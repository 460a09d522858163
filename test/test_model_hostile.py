"""Hostile schedule files at the library level: bounded, fast, one clear ModelError."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
import yaml

from crawler_ros.cli.progress import Progress
from crawler_ros.documents import yaml_parser
from crawler_ros.model import CrawlerParams, ModelError, load_scenario
from crawler_ros.model.scenario import MAX_YAML_NODES

HEADER = """crawler: {stiffness: [1.0], rest_length: [1.0], friction_forward: 1.0,
          friction_backward: 1.5}
"""


def test_the_fast_loader_is_used_where_libyaml_is_built() -> None:
    if yaml.__with_libyaml__:
        assert issubclass(yaml_parser(), yaml.CSafeLoader)
    assert issubclass(yaml_parser(), yaml.SafeLoader) or issubclass(
        yaml_parser(), yaml.CSafeLoader)


def test_an_alias_bomb_is_refused_before_it_is_walked(tmp_path: Path) -> None:
    lines = [HEADER, "a0: &a0 [{duration: 1.0, eps_rate: [1.0]}]"]
    for i in range(1, 12):
        lines.append(f"a{i}: &a{i} [{', '.join(f'*a{i - 1}' for _ in range(9))}]")
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\nschedule: *a11\n")
    assert path.stat().st_size < 2000
    with pytest.raises(ModelError, match=f"more than {MAX_YAML_NODES:,} YAML nodes"):
        load_scenario(path)


def test_a_few_honest_aliases_are_fine(tmp_path: Path) -> None:
    path = tmp_path / "alias.yaml"
    path.write_text(HEADER + "step: &s {duration: 1.0, eps_rate: [1.0]}\n"
                    "back: &b {duration: 1.0, eps_rate: [-1.0]}\nschedule: [*s, *b, *s]\n")
    with pytest.raises(ModelError, match="unknown key"):  # 'step' and 'back' are not keys
        load_scenario(path)
    path.write_text(HEADER + "schedule: [&s {duration: 1.0, eps_rate: [1e0]}, *s, *s]\n")
    assert load_scenario(path).schedule.step_count == 3


def test_a_big_flat_schedule_loads_and_reads_exponents_as_numbers(tmp_path: Path) -> None:
    count = 20000
    path = tmp_path / "flat.yaml"
    path.write_text(HEADER + "schedule:\n" + "".join(
        f"  - {{duration: 1e-1, eps_rate: [{(-1) ** i}.5e0]}}\n" for i in range(count)))
    scenario = load_scenario(path)
    assert scenario.schedule.step_count == count
    steps = list(scenario.schedule.steps())
    assert steps[0].duration == 0.1 and steps[0].eps_rate == (1.5,)
    assert steps[1].eps_rate == (-1.5,)


@pytest.mark.parametrize("k,length,field", [(1e-300, 1e300, "stiffness[0]"),
                                            (1e200, 1e-200, "stiffness[0]"),
                                            (1e160, 1e160, "stiffness[0]")])
def test_parameters_whose_results_overflow_are_refused(k: float, length: float,
                                                       field: str) -> None:
    with pytest.raises(ModelError) as err:
        CrawlerParams([k], [length], 1.0, 1.5)
    assert err.value.field == field and "not be finite" in str(err.value)


def test_progress_shows_an_eta() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    p = Progress(1000, "simulate", stream=Tty(), min_total=1)
    line = p.line(250, now=p._start + 30.0)  # a quarter in 30 s: 90 s to go
    assert "25.0%" in line and "ETA  1m30s" in line
    assert "ETA     --" in p.line(0, now=p._start + 1.0)


@pytest.mark.parametrize("rate,duration,field", [((1e308, 0.0), 1.0, "eps_rate"),
                                                 ((float("nan"), 0.0), 1.0, "eps_rate"),
                                                 ((1.0, 0.0), 1e200, "duration"),
                                                 ((1.0, 0.0), float("inf"), "duration")])
def test_advance_refuses_what_would_overflow(rate: tuple, duration: float, field: str) -> None:
    from crawler_ros.model import Crawler

    crawler = Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
    with pytest.raises(ModelError) as err:
        crawler.advance(rate, duration)
    assert err.value.field == field and crawler.time == 0.0
