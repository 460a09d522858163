"""The simulator's parameters as Foxglove parameters, and back. No ROS import.

A Foxglove client names a parameter ``<sim node>.<parameter>`` (``/crawler_sim.rate``, the
naming of foxglove_bridge). What it sends is hostile: the name must be one of the
simulator's table, the value is checked by that table (type, size, range) before anything is
sent to the simulator, and the simulator's own validation has the last word.
"""

from __future__ import annotations

from collections.abc import Iterable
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
    """A parameter value as Foxglove shows it; doubles keep their type (``1.0`` is not 1)."""
    if param.kind is Kind.DOUBLE:
        return FoxgloveParameter(name, value=float(value),  # type: ignore[arg-type]
                                 type=ParameterType.Float64)
    if param.kind is Kind.DOUBLE_ARRAY:
        return FoxgloveParameter(name, value=[float(v) for v in value or []],  # type: ignore
                                 type=ParameterType.Float64Array)
    if param.kind is Kind.STRING_ARRAY:
        return FoxgloveParameter(name, value=[str(v) for v in value or []])  # type: ignore
    return FoxgloveParameter(name, value=value)  # type: ignore[arg-type]
