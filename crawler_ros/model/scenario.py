"""A scenario: crawler parameters, initial state and a schedule, as read from a YAML/JSON file."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from .evolution import Crawler
from .params import DEFAULTS, LARGEST, CrawlerParams, ModelError, finite_vector
from .polytope import initial_state
from .schedule import MAX_DEPTH, Schedule, parse_schedule, stroke
from .steps import Item, Step
from .strategies import gait_schedule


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
    if "schedule" in top:
        schedule = parse_schedule(top["schedule"], n, eps0=eps)
    else:
        gait = _mapping("gait", top["gait"])
        _reject_unknown("gait", gait, {"name", "amplitude", "phase_duration", "periods"})
        if "name" not in gait or "amplitude" not in gait:
            raise ModelError("gait", "needs at least 'name' and 'amplitude'")
        schedule = gait_schedule(str(gait["name"]), gait["amplitude"],  # type: ignore[arg-type]
                                 gait.get("phase_duration", 1.0),  # type: ignore[arg-type]
                                 gait.get("periods", 1), n)  # type: ignore[arg-type]
    initial_state(params, eps, legs)  # the initial tension is in K
    check_finite(params, schedule)
    return Scenario(params, eps, legs, schedule)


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


#: Files larger than this are refused before reading.
MAX_FILE_BYTES = 256 * 1024 * 1024
#: YAML nodes after expanding aliases (a 1e5-step flat schedule has about 8e5).
MAX_YAML_NODES = 5_000_000
#: Nesting of YAML/JSON collections (a repeat nests two: its mapping and its steps list).
MAX_NESTING = 2 * MAX_DEPTH + 8


_YAML: tuple[type, object, object] | None = None
_SCALARS = {"tag:yaml.org,2002:" + t for t in ("null", "bool", "int", "float", "str")}
_STR = "tag:yaml.org,2002:str"
_NO_KEY = object()


def _yaml_tools() -> tuple[type, object, object]:
    """(parser class, resolver, constructor): libyaml's parser where built (100x faster).

    The resolver reads ``1e5`` and ``1.0e300`` as numbers, as YAML 1.2 and JSON do (YAML 1.1,
    PyYAML's dialect, reads them as text for want of a dot and a sign).
    """
    global _YAML
    if _YAML is None:
        import re

        import yaml

        parser = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        resolver_type = type("ScheduleResolver", (yaml.resolver.Resolver,), {})
        resolver_type.add_implicit_resolver(  # type: ignore[attr-defined]
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
            list("-+0123456789."))
        _YAML = (parser, resolver_type(), yaml.constructor.SafeConstructor())
    return _YAML


def _yaml_loader() -> type:
    """The YAML parser class used (libyaml's where built)."""
    return _yaml_tools()[0]


def load_yaml(text: str) -> object:
    """Parse one YAML document into plain Python values, safely and in bounded work.

    Built straight from the parser's event stream (no recursion, so any nesting is one clear
    error past MAX_NESTING, and no per-node Python constructor, 5x faster on big files).
    Aliases share their anchor's value, and the nodes they stand for are counted as if
    expanded: a small file standing for a huge tree (an alias bomb), which any walk over it
    would never finish, is refused past MAX_YAML_NODES. Only the plain scalar types (null,
    bool, int, float, str) are built; any other tag is refused.
    """
    import yaml

    parser, resolver, constructor = _yaml_tools()
    anchors: dict[str, tuple[object, int]] = {}
    stack: list[list] = []  # per open collection: value, anchor, size, pending key
    root: object = None
    total = documents = 0

    def add(value: object, size: int) -> None:
        nonlocal root
        if not stack:
            root = value
            return
        frame = stack[-1]
        frame[2] += size
        container = frame[0]
        if isinstance(container, list):
            container.append(value)
        elif frame[3] is _NO_KEY:
            if isinstance(value, (list, dict)):
                raise ModelError("file", "a YAML mapping key must be a plain value")
            frame[3] = value
        else:
            container[frame[3]] = value
            frame[3] = _NO_KEY

    for event in yaml.parse(text, Loader=parser):
        if isinstance(event, yaml.ScalarEvent):
            tag = event.tag
            if tag is None or tag == "!":
                tag = resolver.resolve(yaml.ScalarNode, event.value, event.implicit)
                if tag not in _SCALARS:  # a date, say: kept as the text it is
                    tag = _STR
            if tag == _STR:
                value: object = event.value
            elif tag in _SCALARS:
                value = constructor.yaml_constructors[tag](  # type: ignore[attr-defined]
                    constructor, yaml.ScalarNode(tag, event.value))
            else:
                raise ModelError("file", f"unsupported YAML tag {tag!r}")
            if event.anchor:
                anchors[event.anchor] = (value, 1)
            add(value, 1)
            total += 1
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in anchors:
                raise ModelError("file", f"YAML alias *{event.anchor} has no anchor before it")
            value, size = anchors[event.anchor]
            add(value, size)
            total += size
        elif isinstance(event, yaml.CollectionStartEvent):
            tag = event.tag
            if tag not in (None, "!", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:map"):
                raise ModelError("file", f"unsupported YAML tag {tag!r}")
            if len(stack) >= MAX_NESTING:
                raise ModelError("file", f"nested deeper than {MAX_NESTING} levels")
            container = [] if isinstance(event, yaml.SequenceStartEvent) else {}
            if event.anchor:
                anchors[event.anchor] = (container, 1)  # an alias inside itself: a cycle
            stack.append([container, event.anchor, 1, _NO_KEY])
            total += 1
        elif isinstance(event, yaml.CollectionEndEvent):
            container, anchor, size, _ = stack.pop()
            if anchor:
                anchors[anchor] = (container, size)
            add(container, size)
        elif isinstance(event, yaml.DocumentStartEvent):
            documents += 1
            if documents > 1:
                raise ModelError("file", "more than one YAML document")
        if total > MAX_YAML_NODES:
            raise ModelError("file", f"more than {MAX_YAML_NODES:,} YAML nodes once aliases "
                                     f"are expanded (an alias bomb?)")
    return root


def _read(path: Path) -> object:
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ModelError("file", f"{size:,} bytes; at most {MAX_FILE_BYTES:,}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ModelError("file", f"not UTF-8 text: {e.reason} at byte {e.start}") from None
    try:
        if path.suffix.lower() == ".json":
            try:
                return json.loads(text)
            except json.JSONDecodeError as e:
                raise ModelError("file", f"not valid JSON: {e}") from None
        import yaml

        try:
            return load_yaml(text)
        except yaml.YAMLError as e:
            raise ModelError("file", f"not valid YAML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise ModelError("file", f"nested too deep (at most {MAX_NESTING} levels)") from None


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
