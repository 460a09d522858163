"""A scenario: crawler parameters, initial state and a schedule, as read from a YAML/JSON file."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .. import documents
from ..documents import DocumentError, Policy
from .evolution import Crawler
from .params import DEFAULTS, LARGEST, CrawlerParams, ModelError, finite_number, finite_vector
from .polytope import initial_state
from .schedule import MAX_DEPTH, Schedule, parse_schedule, segments_of, stroke
from .steps import Item, Step
from .strategies import gait_schedule, whole_periods


@dataclass(frozen=True)
class Scenario:
    """Everything needed to reproduce a run."""

    params: CrawlerParams
    eps: tuple[float, ...] | None
    legs: tuple[float, ...] | None
    schedule: Schedule
    amplitude: float | None = None  # the gait's, when the file plays a built-in gait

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
    return CrawlerParams.from_mapping(data, field)


def scenario_from_dict(data: object) -> Scenario:
    """Build and validate a Scenario from a parsed schedule file."""
    top = _mapping("file", data)
    _reject_unknown("file", top, {"crawler", "initial", "schedule", "gait"})
    params = params_from_dict(top.get("crawler", DEFAULTS))
    n = params.segments
    initial = _mapping("initial", top.get("initial", {}))
    _reject_unknown("initial", initial, {"eps", "legs"})
    eps = finite_vector("initial.eps", initial["eps"], n) if "eps" in initial else None
    legs = finite_vector("initial.legs", initial["legs"], n + 1) if "legs" in initial else None
    if ("schedule" in top) == ("gait" in top):
        raise ModelError("file", "needs exactly one of 'schedule' or 'gait'")
    amplitude = None
    if "schedule" in top:
        schedule = parse_schedule(top["schedule"], n, eps0=eps)
    else:
        gait = _mapping("gait", top["gait"])
        _reject_unknown("gait", gait, {"name", "amplitude", "phase_duration", "periods"})
        if "name" not in gait or "amplitude" not in gait:
            raise ModelError("gait", "needs at least 'name' and 'amplitude'")
        # checked in gait_schedule's order (periods, then its steps' numbers), for their types
        periods = whole_periods(gait.get("periods", 1))
        amplitude = finite_number("amplitude", gait["amplitude"])
        tau = finite_number("phase_duration", gait.get("phase_duration", 1.0))
        schedule = gait_schedule(str(gait["name"]), amplitude, tau, periods, n)
    initial_state(params, eps, legs)  # the initial tension is in K
    check_finite(params, schedule)
    return Scenario(params, eps, legs, schedule, amplitude)


def _check_rates(params: CrawlerParams, items: tuple[Item, ...], field: str) -> None:
    for item in items:
        if isinstance(item, Step):
            for i, (r, k) in enumerate(zip(item.eps_rate, params.stiffness)):
                if abs(r) * max(k, 1.0) > LARGEST:
                    raise ModelError(f"{field}.eps_rate[{i}]",
                                     f"{r!r} times stiffness {k!r} is above 1e150: results "
                                     f"would not be finite")
        else:
            _check_rates(params, item.body, field)


def check_finite(params: CrawlerParams, schedule: Schedule, field: str = "schedule") -> None:
    """Refuse a schedule whose results could leave float64's range (ModelError with why).

    Rates times stiffness, each segment's total stroke times its length, and the total
    duration must stay below 1e150 (their products, below 1e300, stay finite).
    """
    _check_rates(params, schedule.items, field)
    duration = schedule.duration
    if not duration <= LARGEST:
        raise ModelError(field, f"lasts {duration:.3g} s, above 1e150: results would not be "
                                f"finite")
    for i, (total, length) in enumerate(zip(stroke(schedule.items, params.segments),
                                            params.rest_length)):
        if not total * max(length, 1.0) <= LARGEST:
            raise ModelError(field, f"segment {i + 1} strokes {total:.3g} in all (length "
                                    f"{length:.3g}): above 1e150, results would not be finite")


#: A gait file is unrolled into phases; a bound keeps a typo (repeat: 1e9) from eating memory.
MAX_GAIT_PHASES = 100_000


#: Schedule and gait files: at most 256 MiB, 5M YAML nodes once aliases are expanded (a 1e5-step
#: flat schedule has about 8e5), nested at most two levels per repeat (its mapping and its
#: steps list) plus a margin.
MAX_FILE_BYTES = 256 * 1024 * 1024
MAX_YAML_NODES = 5_000_000
MAX_NESTING = 2 * MAX_DEPTH + 8
SCHEDULE_FILE = Policy("file", MAX_FILE_BYTES, MAX_YAML_NODES, MAX_NESTING)
#: A gait file plays one period (at most MAX_GAIT_PHASES phases): 16 MiB is ample.
GAIT_FILE = Policy("gait_file", 16 * 1024 * 1024, MAX_YAML_NODES, MAX_NESTING)


def _read(path: Path, policy: Policy = SCHEDULE_FILE, named: bool = False) -> object:
    """A schedule file's values; ModelError with the reason (``documents`` does the work),
    the path in it when ``named``."""
    try:
        return documents.load(path, policy)
    except OSError as e:
        if not named:
            raise  # the command line names the file and the reason
        raise ModelError(policy.field, f"cannot read {str(path)[:200]}: {e.strerror or e}"
                         ) from None
    except DocumentError as e:
        raise ModelError(e.field, f"{str(path)[:200]}: {e.reason}" if named else e.reason
                         ) from None


def load_schedule_file(path: str | Path, segments: int | None = None) -> list[Step]:
    """One period of a gait file: a YAML/JSON list of steps (repeats allowed), unrolled, for
    a crawler of ``segments`` segments (None: as many as the file's steps have)."""
    data = _read(Path(path), GAIT_FILE, named=True)
    if isinstance(data, Mapping) and "schedule" in data:
        data = data["schedule"]
    if segments is None:
        segments = segments_of(data)
        if segments is None or segments < 1:
            raise ModelError("gait_file", "no step says how many segments (eps_rate, targets "
                                          "or trajectory positions)")
    schedule = parse_schedule(data, segments, "gait_file")
    if schedule.step_count > MAX_GAIT_PHASES:
        raise ModelError("gait_file", f"{schedule.step_count} phases; at most {MAX_GAIT_PHASES}")
    return list(schedule.steps())


def load_scenario(path: str | Path) -> Scenario:
    """Read a schedule file (YAML, or JSON by a ``.json`` suffix)."""
    return scenario_from_dict(_read(Path(path)))
