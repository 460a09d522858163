"""What every benchmark shares: a figure is a measurement or the run stops, loudly."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence


class NoMeasurement(SystemExit):
    """A figure that could not be measured: exit 1 with one line (never a printed 0)."""

    def __init__(self, what: str, why: str) -> None:
        super().__init__(f"{prog()}: no measurement of {what}: {why}")


def prog() -> str:
    """The running benchmark's module name, for its error lines (``bench.node``)."""
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    return spec.name if spec is not None else sys.argv[0]


def measured(value: float, what: str, why: str = "") -> float:
    """``value`` if it is one (finite and > 0); else stop with a line naming ``what``."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise NoMeasurement(what, why or f"got {value!r}")
    return float(value)


def samples(values: Sequence[float], what: str, why: str = "") -> Sequence[float]:
    """``values`` if there is at least one, each finite; else stop naming ``what``."""
    if not values:
        raise NoMeasurement(what, why or "no sample was taken")
    if not all(math.isfinite(v) for v in values):
        raise NoMeasurement(what, "a sample is not finite")
    return values
