"""A scenario: crawler parameters, initial state and a schedule, as read from a YAML/JSON file."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .evolution import Crawler
from .params import CrawlerParams, ModelError, finite_vector
from .schedule import Schedule, Step, parse_schedule
from .strategies import gait_schedule

DEFAULT_CRAWLER = {
    "stiffness": [1.0, 1.0],
    "rest_length": [1.0, 1.0],
    "friction_forward": 1.0,
    "friction_backward": 1.5,
}


@dataclass(frozen=True)
class Scenario:
    """Everything needed to reproduce a run."""

    params: CrawlerParams
    eps: tuple[float, ...] | None
    legs: tuple[float, ...] | None
    schedule: Schedule

    def crawler(self, record_events: bool = True) -> Crawler:
        """A fresh crawler in this scenario's initial state."""
        return Crawler(self.params, self.eps, self.legs, record_events=record_events)


def _mapping(field: str, data: object) -> Mapping[str, object]:
    if not isinstance(data, Mapping):
        raise ModelError(field, f"expected a mapping, got {type(data).__name__}")
    return data


def _reject_unknown(field: str, data: Mapping[str, object], known: set[str]) -> None:
    unknown = sorted(set(data) - known)
    if unknown:
        raise ModelError(field, f"unknown key(s) {unknown}; expected some of {sorted(known)}")


def params_from_dict(data: object, field: str = "crawler") -> CrawlerParams:
    """CrawlerParams from a ``crawler:`` mapping (all four keys required)."""
    m = _mapping(field, data)
    _reject_unknown(field, m, set(DEFAULT_CRAWLER))
    missing = sorted(set(DEFAULT_CRAWLER) - set(m))
    if missing:
        raise ModelError(field, f"missing key(s) {missing}")
    try:
        return CrawlerParams(
            m["stiffness"], m["rest_length"], m["friction_forward"], m["friction_backward"]
        )
    except ModelError as e:
        raise ModelError(f"{field}.{e.field}", e.reason) from None


def scenario_from_dict(data: object) -> Scenario:
    """Build and validate a Scenario from a parsed schedule file."""
    top = _mapping("file", data)
    _reject_unknown("file", top, {"crawler", "initial", "schedule", "gait"})
    params = params_from_dict(top.get("crawler", DEFAULT_CRAWLER))
    n = params.segments
    initial = _mapping("initial", top.get("initial", {}))
    _reject_unknown("initial", initial, {"eps", "legs"})
    eps = finite_vector("initial.eps", initial["eps"], n) if "eps" in initial else None
    legs = finite_vector("initial.legs", initial["legs"], n + 1) if "legs" in initial else None
    if ("schedule" in top) == ("gait" in top):
        raise ModelError("file", "needs exactly one of 'schedule' or 'gait'")
    if "schedule" in top:
        schedule = parse_schedule(top["schedule"], n)
    else:
        gait = _mapping("gait", top["gait"])
        _reject_unknown("gait", gait, {"name", "amplitude", "phase_duration", "periods"})
        if "name" not in gait or "amplitude" not in gait:
            raise ModelError("gait", "needs at least 'name' and 'amplitude'")
        schedule = gait_schedule(str(gait["name"]), gait["amplitude"],  # type: ignore[arg-type]
                                 gait.get("phase_duration", 1.0),  # type: ignore[arg-type]
                                 gait.get("periods", 1), n)  # type: ignore[arg-type]
    scenario = Scenario(params, eps, legs, schedule)
    scenario.crawler(record_events=False)  # validates the initial tension
    return scenario


#: A gait file is unrolled into phases; a bound keeps a typo (repeat: 1e9) from eating memory.
MAX_GAIT_PHASES = 100_000


def _read(path: Path) -> object:
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as e:
            raise ModelError("file", f"not valid JSON: {e}") from None
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ModelError("file", f"not valid YAML: {' '.join(str(e).split())}") from None


def load_schedule_file(path: str | Path, segments: int) -> list[Step]:
    """One period of a gait file: a YAML/JSON list of steps (repeats allowed), unrolled."""
    try:
        data = _read(Path(path))
    except OSError as e:
        raise ModelError("gait_file", f"cannot read {path}: {e.strerror or e}") from None
    if isinstance(data, Mapping) and "schedule" in data:
        data = data["schedule"]
    schedule = parse_schedule(data, segments, "gait_file")
    if schedule.step_count > MAX_GAIT_PHASES:
        raise ModelError("gait_file", f"{schedule.step_count} phases; at most {MAX_GAIT_PHASES}")
    return list(schedule.steps())


def load_scenario(path: str | Path) -> Scenario:
    """Read a schedule file (YAML, or JSON by a ``.json`` suffix)."""
    return scenario_from_dict(_read(Path(path)))
