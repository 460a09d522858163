"""Declarative node parameters: one table per node, no ROS import.

A node's ``ParamTable`` is the single definition of its parameters. It feeds the ROS
descriptors (``crawler_ros.nodes.runner.declare``), the validation of every value that
reaches the node (from a params file, ``-p name:=value`` or a set-parameters request), the
``--help`` text and the documentation. Values are checked here for their type, size and
range; what depends on several parameters at once is the node's own validation on top.
"""

from __future__ import annotations

import array
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TypeVar, cast

from . import timebase
from .oneline import FieldError

#: Longest array a parameter may hold, and longest string: bounds before anything is built.
MAX_ARRAY = 10_000
MAX_STRING = 4096


class ConfigError(FieldError):
    """A parameter value that is not acceptable; ``str()`` is one line naming it."""

    def format(self) -> str:
        """``parameter 'name': reason``."""
        return f"parameter '{self.field}': {self.reason}"

    @property
    def name(self) -> str:
        """The parameter's name."""
        return self.field


class Kind(StrEnum):
    """The ROS parameter type of a table entry (the names ``ros2 param describe`` shows)."""

    DOUBLE = "double"
    INTEGER = "integer"
    BOOL = "bool"
    STRING = "string"
    DOUBLE_ARRAY = "double_array"
    STRING_ARRAY = "string_array"


class Unit(StrEnum):
    """What a number is converted to (``crawler_ros.timebase``): its bounds follow from it.

    A ``SECONDS`` parameter becomes integer nanoseconds (``to_ns``), a ``HERTZ`` one a period
    in integer nanoseconds (``period_ns``): both must fit int64 nanoseconds, so the table
    entry takes its missing bounds from the unit, and one outside them is a definition error.
    """

    NONE = ""
    SECONDS = "s"
    HERTZ = "Hz"


#: The widest range of each unit: (lowest positive value, highest value).
UNIT_RANGE = {Unit.SECONDS: (timebase.MIN_SECONDS, timebase.MAX_SECONDS),
              Unit.HERTZ: (timebase.MIN_HZ, timebase.MAX_HZ)}


def _kind_of(value: object) -> str:
    """The parameter type a value arrived as, for error messages."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "double"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple, array.array)):
        return "array"
    return type(value).__name__


def _shown(value: object) -> str:
    if isinstance(value, array.array):  # rclpy hands double arrays over as array('d')
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class Param:
    """One parameter: its name, type, default, meaning, and what values it takes.

    ``low`` / ``high`` bound numbers (and every element of a double array), inclusive unless
    ``low_open``; ``off`` is one more value accepted outside them (0: "never", "off");
    ``unit`` says what a number is converted to, and bounds it (``Unit``); ``choices`` lists
    the values a string may take; ``read_only`` parameters are set at start-up only.
    """

    name: str
    kind: Kind
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    unit: Unit = Unit.NONE
    off: float | None = None

    def __post_init__(self) -> None:
        if self.unit is Unit.NONE:
            return
        if self.kind is not Kind.DOUBLE:
            raise ValueError(f"{self.name}: a unit is for double parameters")
        lowest, highest = UNIT_RANGE[self.unit]
        low = lowest if self.low is None else self.low
        high = highest if self.high is None else self.high
        # 0 s is a duration (of nothing); any other value must convert to >= 1 ns and fit
        zero_ok = self.unit is Unit.SECONDS and low == 0.0 and not self.low_open
        if not (zero_ok or low >= lowest) or not low <= high <= highest:
            raise ValueError(f"{self.name}: bounds [{low:g}, {high:g}] outside what "
                             f"{self.unit.value} converts to in int64 nanoseconds "
                             f"([{lowest:g}, {highest:g}]; 0 s, or off=0 for 'never')")
        if self.off is not None and self.off != 0.0:
            raise ValueError(f"{self.name}: off is 0 or nothing")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def check(self, value: object) -> object:
        """The value converted to this parameter's type, or ConfigError saying why not.

        Integers are accepted where doubles are expected (``rate:=100``); a parameter set to
        an empty list in a params file reaches rclpy as ``None`` and means an empty array.
        """
        kind = self.kind
        if kind is Kind.DOUBLE:
            return self._number(value)
        if kind is Kind.INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self._type_error(value)
            return int(self._in_range(value))
        if kind is Kind.BOOL:
            if not isinstance(value, bool):
                raise self._type_error(value)
            return value
        if kind is Kind.STRING:
            if not isinstance(value, str):
                raise self._type_error(value)
            if len(value) > MAX_STRING:
                raise ConfigError(self.name, f"longer than {MAX_STRING} characters")
            if self.choices and value not in self.choices:
                raise ConfigError(self.name, f"must be one of {', '.join(self.choices)}, "
                                             f"got {_shown(value)}")
            return value
        if value is None:
            return []
        if isinstance(value, array.array):  # rclpy's double arrays from a set request
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise self._type_error(value)
        if len(value) > MAX_ARRAY:
            raise ConfigError(self.name, f"more than {MAX_ARRAY} values ({len(value)})")
        if kind is Kind.STRING_ARRAY:
            if not all(isinstance(v, str) and len(v) <= MAX_STRING for v in value):
                raise self._type_error(value)
            return list(value)
        return [self._number(v, f"{self.name}[{i}]") for i, v in enumerate(value)]

    def _number(self, value: object, where: str | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self._type_error(value, where)
        x = float(value)
        if not math.isfinite(x):
            raise ConfigError(where or self.name, f"must be finite, got {value!r}")
        return self._in_range(x, where)

    def _in_range(self, x: float, where: str | None = None) -> float:
        name = where or self.name
        if self.off is not None and x == self.off:
            return x
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            off = f"{self.off:g} or " if self.off is not None else ""
            raise ConfigError(name, f"must be {off}{'>' if self.low_open else '>='} "
                                    f"{self._shown_bound(self.low)}, got {x:g}")
        if self.high is not None and x > self.high:
            raise ConfigError(name, f"must be <= {self._shown_bound(self.high)}, got {x:g}")
        return x

    def _shown_bound(self, x: float) -> str:
        return str(int(x)) if self.kind is Kind.INTEGER else f"{x:g}"

    def _type_error(self, value: object, where: str | None = None) -> ConfigError:
        want = {Kind.DOUBLE: "a double (an integer is fine)", Kind.INTEGER: "an integer",
                Kind.BOOL: "a bool (true or false)", Kind.STRING: "a string",
                Kind.DOUBLE_ARRAY: "a list of numbers",
                Kind.STRING_ARRAY: "a list of strings"}[self.kind]
        if where is not None:
            want = "a number"
        return ConfigError(where or self.name,
                           f"expected {want}, got {_shown(value)} ({_kind_of(value)})")

    @property
    def type_name(self) -> str:
        """The type as the help text and docs show it."""
        return {Kind.DOUBLE_ARRAY: "double[]", Kind.STRING_ARRAY: "string[]"}.get(
            self.kind, self.kind.value)

    @property
    def constraints(self) -> str:
        """The accepted values in words ('' when any value of the type will do)."""
        parts = []
        if self.off is not None:
            parts.append(f"{self.off:g} or")
        if self.choices:
            parts.append(" | ".join(self.choices))
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self._shown_bound(self.low)}")
        if self.high is not None:
            parts.append(f"<= {self._shown_bound(self.high)}")
        if self.read_only:
            parts.append("read-only")
        return ", ".join(parts).replace(" or, ", " or ")


#: What a node does with a parameter name it does not have (``runner.unknown_parameters``).
UNKNOWN_NAMES = ("A name given to the node that is none of its parameters (-p, or the "
                 "node's own section of a\nparams file) is refused, naming the closest one; "
                 "one in a wildcard section (/**) may be another\nnode's: it is only warned "
                 "about, if no crawler_ros node has such a parameter.")


@dataclass(frozen=True)
class Interface:
    """A topic or service of a node, for its help text and the launch-file checks."""

    name: str
    type_name: str
    role: str  # "sub", "pub", "service", "action"
    description: str


_T = TypeVar("_T")


class Values(dict[str, object]):
    """A table's checked values by name (``ParamTable.check``), with typed access.

    Each accessor returns the value as the type its table entry's kind gives it (``number``
    for a double, ``integer``, ``flag``, ``text``, ``numbers`` for a double array, ``texts``)
    and raises TypeError if it is another: the table checked it, so that is a caller asking
    for the wrong kind. Indexing gives the plain value (``object``).
    """

    def _of(self, name: str, kind: type[_T]) -> _T:
        value = self[name]
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise TypeError(f"parameter '{name}' is {type(value).__name__}, "
                            f"not {kind.__name__}")
        return value

    def number(self, name: str) -> float:
        """A double parameter."""
        return self._of(name, float)

    def integer(self, name: str) -> int:
        """An integer parameter."""
        return self._of(name, int)

    def flag(self, name: str) -> bool:
        """A bool parameter."""
        return self._of(name, bool)

    def text(self, name: str) -> str:
        """A string parameter."""
        return self._of(name, str)

    def numbers(self, name: str) -> list[float]:
        """A double array parameter (its elements checked by the table)."""
        return cast(list[float], self._of(name, list))

    def texts(self, name: str) -> list[str]:
        """A string array parameter (its elements checked by the table)."""
        return cast(list[str], self._of(name, list))


@dataclass(frozen=True)
class ParamTable:
    """Every parameter of one node, with the node's name, summary and interfaces."""

    node: str
    summary: str
    params: tuple[Param, ...]
    interfaces: tuple[Interface, ...] = ()
    notes: str = ""
    _by_name: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_name = {p.name: p for p in self.params}
        if len(by_name) != len(self.params):
            raise ValueError(f"{self.node}: a parameter is defined twice")
        object.__setattr__(self, "_by_name", by_name)

    def __iter__(self) -> Iterator[Param]:
        return iter(self.params)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> Param:
        return self._by_name[name]

    def names(self) -> list[str]:
        """Parameter names in table order."""
        return [p.name for p in self.params]

    def check(self, values: Mapping[str, object]) -> Values:
        """Every parameter of the table, type- and range-checked; missing ones at default.

        Names the table does not know are left out (``use_sim_time`` and other rclpy ones).
        """
        return Values((p.name, p.check(values.get(p.name, p.default))) for p in self.params)

    def help(self, usage: Sequence[str] = ()) -> str:
        """The ``--help`` text: what the node does, its parameters, topics and services."""
        lines = [f"usage: {self.node} [--ros-args -p NAME:=VALUE ... | --params-file FILE]",
                 *(f"       {u}" for u in usage), f"       {self.node} -h | --help | --version",
                 "", self.summary, "", "parameters:"]
        for p in self.params:
            limits = f"; {p.constraints}" if p.constraints else ""
            lines.append(f"  {p.name} ({p.type_name}, default {_default_text(p)}{limits})")
            lines.append(f"      {p.description}")
        for role, title in (("sub", "subscribes to"), ("pub", "publishes"),
                            ("service", "services"), ("action", "actions")):
            items = [i for i in self.interfaces if i.role == role]
            if items:
                lines += ["", f"{title}:"]
                lines += [f"  {i.name} ({i.type_name}): {i.description}" for i in items]
        if self.notes:
            lines += ["", self.notes]
        lines += ["", "Relative names resolve in the node's namespace "
                      "(--ros-args -r __ns:=/robot1).", UNKNOWN_NAMES]
        return "\n".join(lines) + "\n"

    def markdown(self) -> str:
        """The parameter table as Markdown, for the documentation."""
        rows = ["| parameter | type | default | accepted | meaning |", "|---|---|---|---|---|"]
        rows += [f"| `{p.name}` | {p.type_name} | `{_default_text(p)}` | "
                 f"{_cell(p.constraints or 'any')} | {_cell(p.description)} |"
                 for p in self.params]
        return "\n".join(rows) + "\n"

    def markdown_section(self) -> str:
        """The node's whole reference as Markdown: summary, parameters, interfaces, notes."""
        roles = {"sub": "subscribes", "pub": "publishes", "service": "service",
                 "action": "action"}
        parts = [f"## `{self.node}`", "", self.summary, "", "Parameters "
                 f"(`{self.node} --ros-args -p NAME:=VALUE`, or `--params-file FILE`):", "",
                 self.markdown().rstrip()]
        if self.interfaces:
            parts += ["", "| name | type | role | what |", "|---|---|---|---|"]
            parts += [f"| `{i.name}` | `{i.type_name}` | {roles[i.role]} | "
                      f"{_cell(i.description)} |" for i in self.interfaces]
        if self.notes:
            parts += ["", self.notes]
        return "\n".join(parts) + "\n"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


def _default_text(p: Param) -> str:
    d = p.default
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, str):
        return repr(d) if d else "''"
    if isinstance(d, (list, tuple)):
        return "[" + ", ".join(str(v) for v in d) + "]"
    return f"{d:g}" if isinstance(d, float) else str(d)
