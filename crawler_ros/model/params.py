"""Validated crawler parameters: segments, legs and their directional friction."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Union

from ..oneline import FieldError, cut

Number = Union[int, float]
FrictionSpec = Union[Number, Sequence[Number]]


class ModelError(FieldError):
    """An invalid model input; the message names the field and the reason (both cut to a
    bounded line: a value quoted whole could be 900 kB)."""


def finite_number(field: str, value: object) -> float:
    """Return ``value`` as a finite float, or raise ModelError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = ""
        if isinstance(value, str):
            try:
                float(value)
                hint = " (text, not a number: remove the quotes)"
            except ValueError:
                pass
        raise ModelError(field, f"expected a number, got {cut(repr(value))}{hint}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the largest double (a 400-digit number)
        raise ModelError(field, f"must be finite, got an integer of {int(value).bit_length()} "
                                "bits") from None
    if not math.isfinite(x):
        raise ModelError(field, f"must be finite, got {x!r}")
    return x


def finite_vector(field: str, values: object, length: int | None = None) -> tuple[float, ...]:
    """Return ``values`` as a tuple of finite floats, optionally of a given length."""
    out = tuple(finite_number(f"{field}[{i}]", v) for i, v in enumerate(_items(field, values)))
    if length is not None and len(out) != length:
        raise ModelError(field, f"expected {length} values, got {len(out)}")
    return out


def _items(field: str, values: object) -> Sequence[object]:
    """A list's items: a sequence as it is, numpy arrays and other iterables listed."""
    if isinstance(values, Sequence) and not isinstance(values, (str, bytes)):
        return values
    if isinstance(values, Iterable) and not isinstance(values, (str, bytes)):
        try:
            return list(values)
        except TypeError:  # a 0-d numpy array, say
            pass
    raise ModelError(field, f"expected a list of numbers, got {cut(repr(values))}")


def _positive_vector(field: str, values: object, length: int | None = None) -> tuple[float, ...]:
    out = finite_vector(field, values, length)
    for i, x in enumerate(out):
        if x <= 0.0:
            raise ModelError(f"{field}[{i}]", f"must be > 0, got {x!r}")
    return out


def _friction(field: str, value: FrictionSpec, legs: int) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        x = finite_number(field, value)
        if x <= 0.0:
            raise ModelError(field, f"must be > 0, got {x!r}")
        return (x,) * legs
    out = _positive_vector(field, value)
    if len(out) == 1:
        return out * legs
    if len(out) != legs:
        raise ModelError(field, f"expected one value or {legs} (one per leg), got {len(out)}")
    return out


def spring_constant(stiffness: Any, rest_length: Any) -> Any:
    """a_i = k_i / L_i, the diagonal of A: of one segment, or of numpy columns alike."""
    return stiffness / rest_length


def segment_tension(spring: Any, rest_length: Any, length: Any, eps: Any) -> Any:
    """T_i = a_i ((u_{i+1} - u_i) - L_i - L_i eps_i), ``length`` = u_{i+1} - u_i the segment's
    length: of one segment, or of numpy columns alike (the same operations in the same order,
    so both give the same bits)."""
    return spring * (length - rest_length - rest_length * eps)


#: The crawler's parameters by name, in order: the fields of ``CrawlerParams``, and the keys of
#: a schedule file's ``crawler:``, of ``state/model``, of a sweep SPEC's ``crawler:`` and of the
#: nodes' crawler parameters (``crawler_ros.tables.crawler_params``).
PARAMETERS = ("stiffness", "rest_length", "friction_forward", "friction_backward")
#: Their defaults wherever a crawler may be left unsaid: the paper's example (k = L = F+ = 1,
#: F- = 1.5, two segments).
DEFAULTS: dict[str, tuple[float, ...]] = {"stiffness": (1.0, 1.0), "rest_length": (1.0, 1.0),
                                          "friction_forward": (1.0,),
                                          "friction_backward": (1.5,)}


#: Magnitudes past this are refused: the solver's sums and products must stay finite.
LARGEST = 1e150


def _check_ranges(k: tuple[float, ...], length: tuple[float, ...], fp: tuple[float, ...],
                  fm: tuple[float, ...]) -> None:
    """Refuse parameters whose derived quantities (k/L, L/k, sums) leave float64's range."""
    for i, (ki, li) in enumerate(zip(k, length)):
        a = ki / li
        if not (1.0 / LARGEST <= a <= LARGEST):
            raise ModelError(f"stiffness[{i}]", f"k/L = {ki!r}/{li!r} = {a!r} is outside "
                                                f"[1e-150, 1e150]: results would not be finite")
        for field, x in (("stiffness", ki), ("rest_length", li)):
            if x > LARGEST:
                raise ModelError(f"{field}[{i}]", f"{x!r} is above 1e150: results would not "
                                                  f"be finite")
    for field, values in (("friction_forward", fp), ("friction_backward", fm)):
        for j, x in enumerate(values):
            if not (1.0 / LARGEST <= x <= LARGEST):
                raise ModelError(f"{field}[{j}]", f"{x!r} is outside [1e-150, 1e150]: results "
                                                  f"would not be finite")


@dataclass(frozen=True)
class CrawlerParams:
    """Mechanical parameters of an N-segment, (N+1)-leg crawler.

    ``friction_forward[j]`` is F+_j, the resistance of leg j to sliding forward;
    ``friction_backward[j]`` is F-_j, to sliding backward. A single number (or a
    one-element list) applies to every leg.
    """

    stiffness: tuple[float, ...]
    rest_length: tuple[float, ...]
    friction_forward: tuple[float, ...]
    friction_backward: tuple[float, ...]

    def __init__(
        self,
        stiffness: Sequence[Number],
        rest_length: Sequence[Number],
        friction_forward: FrictionSpec,
        friction_backward: FrictionSpec,
    ) -> None:
        k = _positive_vector("stiffness", stiffness)
        if not k:
            raise ModelError("stiffness", "need at least one segment")
        length = _positive_vector("rest_length", rest_length, len(k))
        legs = len(k) + 1
        object.__setattr__(self, "stiffness", k)
        object.__setattr__(self, "rest_length", length)
        fp = _friction("friction_forward", friction_forward, legs)
        fm = _friction("friction_backward", friction_backward, legs)
        _check_ranges(k, length, fp, fm)
        object.__setattr__(self, "friction_forward", fp)
        object.__setattr__(self, "friction_backward", fm)

    @classmethod
    def from_mapping(cls, data: object, field: str = "crawler") -> CrawlerParams:
        """CrawlerParams from a mapping with exactly the four ``PARAMETERS`` as keys (a
        schedule file's ``crawler:``, ``state/model``, a node's parameters); ModelError names
        the field, prefixed by ``field``."""
        if not isinstance(data, Mapping):
            raise ModelError(field, f"expected a mapping, got {type(data).__name__}")
        unknown = sorted(str(k) for k in data if k not in PARAMETERS)
        if unknown:
            raise ModelError(field, f"unknown key(s) {unknown}; expected some of "
                                    f"{sorted(PARAMETERS)}")
        missing = sorted(set(PARAMETERS) - set(data))
        if missing:
            raise ModelError(field, f"missing key(s) {missing}")
        try:
            return cls(*(data[k] for k in PARAMETERS))
        except ModelError as e:
            raise ModelError(f"{field}.{e.field}", e.reason) from None

    def as_dict(self) -> dict[str, list[float]]:
        """The four parameters by name, per segment and per leg (JSON- and YAML-ready)."""
        return {k: list(getattr(self, k)) for k in PARAMETERS}

    @property
    def segments(self) -> int:
        """N, the number of segments."""
        return len(self.stiffness)

    @property
    def legs(self) -> int:
        """N + 1, the number of legs."""
        return len(self.stiffness) + 1

    @property
    def spring(self) -> tuple[float, ...]:
        """The diagonal of A = diag(k_i / L_i)."""
        return tuple(spring_constant(k, length)
                     for k, length in zip(self.stiffness, self.rest_length))

    @property
    def reference_positions(self) -> tuple[float, ...]:
        """X_1 = 0, X_{j+1} = X_j + L_j."""
        x = [0.0]
        for length in self.rest_length:
            x.append(x[-1] + length)
        return tuple(x)

    @property
    def force_scale(self) -> float:
        """The largest friction bound, a natural unit for tolerances."""
        return max(max(self.friction_forward), max(self.friction_backward))

    def tension(self, legs: Sequence[float], eps: Sequence[float]) -> tuple[float, ...]:
        """T_i = (k_i / L_i) (z_i - L_i eps_i) from absolute leg positions and distortions."""
        return tuple(segment_tension(a, length, legs[i + 1] - legs[i], e)
                     for i, (a, length, e) in enumerate(zip(self.spring, self.rest_length, eps)))

    def stored_energy(self, tension: Sequence[float]) -> float:
        """E = sum_i L_i T_i^2 / (2 k_i)."""
        return sum(t * t / (2.0 * a) for t, a in zip(tension, self.spring))

    def degenerate_ratios(self) -> list[tuple[int, int]]:
        """The (a, b), a + b = N + 1, with F-/F+ = b/a: leg motion can be non-unique there.

        Only meaningful for uniform friction; returns [] for per-leg friction.
        """
        fp, fm = set(self.friction_forward), set(self.friction_backward)
        if len(fp) != 1 or len(fm) != 1:
            return []
        ratio = fm.pop() / fp.pop()
        n1 = self.legs
        return [(a, n1 - a) for a in range(1, n1)
                if math.isclose(ratio, (n1 - a) / a, rel_tol=1e-12)]
