"""The simulator's parameters as Foxglove parameters, and back. No ROS import.

A Foxglove client names a parameter ``<sim node>.<parameter>`` (``/crawler_sim.rate``, the
naming of foxglove_bridge). What it sends is hostile: the name must be one of the
simulator's table, the value is checked by that table (type, size, range) before anything is
sent to the simulator, and the simulator's own validation has the last word. The values
shown are a cache (``ParameterCache``) kept by the bridge's ROS side.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from foxglove import Parameter as FoxgloveParameter
from foxglove import ParameterType

from ..parameters import ConfigError, Kind, Param, ParamTable
from ..tables import SIM

#: Parameters one set or get request may name; more is refused, not truncated silently.
MAX_REQUEST = 64


@dataclass(frozen=True)
class ParameterMap:
    """Foxglove names <-> the parameters of the simulator node ``node`` (its full name)."""

    node: str
    table: ParamTable = SIM

    def name(self, param: str) -> str:
        """The Foxglove name of parameter ``param``."""
        return f"{self.node}.{param}"

    def names(self) -> list[str]:
        """Every Foxglove name, in table order."""
        return [self.name(p) for p in self.table.names()]

    def param(self, name: object) -> Param | None:
        """The table entry a Foxglove name stands for, or None."""
        prefix = self.node + "."
        if not isinstance(name, str) or not name.startswith(prefix):
            return None
        rest = name[len(prefix):]
        return self.table[rest] if rest in self.table else None

    def check(self, name: object, value: object) -> tuple[Param, object]:
        """(table entry, value converted to its type) of one set request; ConfigError with
        the reason if the name is unknown or the value is not acceptable."""
        param = self.param(name)
        if param is None:
            shown = name[:80] if isinstance(name, str) else type(name).__name__
            raise ConfigError(str(shown), f"not a parameter of {self.node}")
        if value is None:
            raise ConfigError(param.name, "no value given")
        if isinstance(value, (bytes, bytearray, dict)):
            raise ConfigError(param.name, f"expected a {param.type_name}, got "
                                          f"{type(value).__name__}")
        return param, param.check(value)

    def wanted(self, names: Iterable[object]) -> list[Param]:
        """The table entries a get request names (all for an empty request); unknown names
        are skipped, and more than MAX_REQUEST names are refused (ConfigError)."""
        names = list(names)
        if len(names) > MAX_REQUEST:
            raise ConfigError("parameters", f"more than {MAX_REQUEST} names in one request")
        if not names:
            return list(self.table)
        found = [p for p in (self.param(n) for n in names) if p is not None]
        return list({p.name: p for p in found}.values())


def to_foxglove(name: str, param: Param, value: object) -> FoxgloveParameter:
    """A parameter value as Foxglove shows it; doubles keep their type (``1.0`` is not 1).

    ``value`` is what the simulator's parameter events said: TypeError or ValueError if it
    is not of the table's type (the caller leaves it out).
    """
    if param.kind is Kind.DOUBLE:
        return FoxgloveParameter(name, value=_float(value), type=ParameterType.Float64)
    if param.kind is Kind.DOUBLE_ARRAY:
        return FoxgloveParameter(name, value=[_float(v) for v in _items(value)],
                                 type=ParameterType.Float64Array)
    if param.kind is Kind.STRING_ARRAY:
        return FoxgloveParameter(name, value=[str(v) for v in _items(value)])
    if value is None or isinstance(value, (bool, int, float, str)):
        return FoxgloveParameter(name, value=value)
    raise TypeError(f"{type(value).__name__} where a {param.type_name} belongs")


def _float(x: object) -> float:
    """``float(x)`` of a scalar (TypeError for anything else, ValueError for a bad text)."""
    if isinstance(x, (int, float, str)):
        return float(x)
    raise TypeError(f"{type(x).__name__} is not a number")


def _items(value: object) -> Iterable[object]:
    """The elements of an array value (none for an unset or empty one); TypeError if it is
    no array."""
    items = value or []
    if not isinstance(items, Iterable):
        raise TypeError(f"{type(value).__name__} is not an array")
    return items


#: Rejection reasons reported per set request (the rest are counted in one more line).
MAX_REASONS = 8


def check_set(params: ParameterMap, requested: Iterable[tuple[object, object]]
              ) -> tuple[list[tuple[str, object]], list[str]]:
    """(accepted (name, value) pairs, rejection reasons) of one set request of (Foxglove name,
    value) pairs (the caller refuses more than MAX_REQUEST whole)."""
    pairs = list(requested)
    accepted: list[tuple[str, object]] = []
    reasons: list[str] = []
    for name, value in pairs:
        try:
            param, checked = params.check(name, value)
        except ConfigError as e:
            reasons.append(str(e))
            continue
        accepted.append((param.name, checked))
    return accepted, reasons


def bounded_reasons(reasons: Sequence[str]) -> list[str]:
    """At most MAX_REASONS reasons, and one line counting the rest."""
    out = list(reasons[:MAX_REASONS])
    if len(reasons) > MAX_REASONS:
        out.append(f"... and {len(reasons) - MAX_REASONS} more rejections")
    return out


class ParameterCache:
    """The simulator's parameter values as last heard: a prefetch, its parameter events, the
    sets it accepted. Thread-safe (the executor writes, the SDK's threads read)."""

    def __init__(self, params: ParameterMap, retry_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.params = params
        self.retry_s = float(retry_s)
        self._clock = clock
        self._lock = threading.Lock()
        self._values: dict[str, object] = {}
        self._asked_until = 0.0
        #: set once a prefetch was answered: the cache holds every parameter
        self.ready = threading.Event()

    def should_ask(self) -> bool:
        """True if a prefetch is to be sent now (none answered yet, and none pending: an
        unanswered one is asked again after ``retry_s``)."""
        now = self._clock()
        if self.ready.is_set() or now < self._asked_until:
            return False
        self._asked_until = now + self.retry_s
        return True

    def unanswered(self) -> None:
        """The pending prefetch failed: the next tick may ask again."""
        self._asked_until = 0.0

    def fill(self, values: Mapping[str, object]) -> None:
        """A prefetch's answer: every parameter of the table."""
        with self._lock:
            self._values.update({k: v for k, v in values.items() if k in self.params.table})
        self._asked_until = 0.0
        self.ready.set()

    def update(self, values: Mapping[str, object]) -> list[str]:
        """Values the simulator now has (events, accepted sets); the table's names changed."""
        changed = [k for k in values if k in self.params.table]
        with self._lock:
            for k in changed:
                self._values[k] = values[k]
        return changed

    def foxglove(self, names: Iterable[str]) -> list[FoxgloveParameter]:
        """The named parameters as Foxglove shows them (unknown or mistyped values left out)."""
        with self._lock:
            values = dict(self._values)
        out = []
        for name in names:
            if name not in values:
                continue
            try:
                out.append(to_foxglove(self.params.name(name), self.params.table[name],
                                       values[name]))
            except (TypeError, ValueError):
                continue  # a value of another type than the table's: not shown
        return out
