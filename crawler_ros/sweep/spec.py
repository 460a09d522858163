"""A sweep SPEC: a base crawler and gait, and the parameters to vary (grid or random draws).

The SPEC is hostile until checked: the file is bounded in size and YAML events, aliases are
refused (no "billion laughs"), every value is validated before any point is computed, and the
number of points is computed (never by building the grid) and capped.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import documents
from ..control import CLOSED_LOOP_GAITS
from ..documents import DocumentError, Policy
from ..model import CrawlerParams, ModelError, Step
from ..model.params import PARAMETERS, finite_number
from ..model.strategies import gait_phases

#: The SPEC file: at most this many bytes and YAML events (a grid is given by ranges, not lists).
MAX_SPEC_BYTES = 1 << 20
MAX_SPEC_EVENTS = 200_000
MAX_SPEC_DEPTH = 16  # nesting of mappings and lists (the constructor recurses)
#: At most this many points per sweep (the paper atlas: about 2 min on 2 cores at the measured
#: 1M points per 1.5-3 s; slow settlers and large N cost 5-50x more per point; docs/atlas.md).
MAX_POINTS = 50_000_000
#: At most this many periods per point, and segments per crawler.
MAX_PERIODS = 100_000
MAX_SEGMENTS = 64
#: Random draws come in blocks of this many points, each from its own seeded stream, so a
#: point's values depend only on (seed, its index), never on the chunking or the count.
RANDOM_BLOCK = 4096
#: Points per chunk (the unit of work and of resume): at most about CHUNK_SECONDS of one core,
#: from a cost model measured on the bench (set-up per point in the batched solver + solver
#: per interval, every point running all ``periods`` periods: most chunks take far less), so
#: that scheduling and chunk files (a few ms each) cost little; at least 8 chunks, unless
#: that makes chunks of fewer than MIN_CHUNK_POINTS: a chunk's fixed cost (its solver
#: batches' set-up and its table, about 1 ms) would then weigh on a small sweep, whose points
#: mostly settle in a few periods (1.5-2 us each, where the model assumes all periods), and a
#: sweep of one chunk runs in this process, without a pool (whose start-up, 35-50 ms measured,
#: made the 10,000-point atlas in chunks of 4,096 twice as slow on 2 cores as one process).
CHUNK_SECONDS = 1.0
POINT_SECONDS = 3e-6
INTERVAL_SECONDS = 0.2e-6
MAX_CHUNK_POINTS = 65536
MIN_CHUNK_POINTS = 16384
#: At most this many chunks: each is a file and a line of digests, checked on every resume
#: (a default chunking is made coarser to fit; an explicit ``chunk_points`` is refused).
MAX_CHUNKS = 100_000

#: The varied parameters that split a chunk into solver batches (N, the period's shape).
GROUP_KEYS = ("segments", "gait", "closed_loop")
CRAWLER_KEYS = PARAMETERS
GAIT_KEYS = ("name", "amplitude", "phase_duration", "closed_loop")
TOP_KEYS = ("crawler", "gait", "periods", "vary", "random", "chunk_points")
#: What ``vary`` may name, and the Arrow type of its column.
VARIABLE = {
    "friction_forward": "float", "friction_backward": "float", "stiffness": "float",
    "rest_length": "float", "segments": "int", "gait": "str", "amplitude": "float",
    "phase_duration": "float", "closed_loop": "bool",
}


#: A checked value of a SPEC parameter (``_value``): a number, a crawler list (one number per
#: segment or leg), N, a gait name or the closed loop.
Value = float | int | bool | str | tuple[float, ...]


@dataclass(frozen=True)
class Coded:
    """A column of grid values that are not numbers (gait names, the closed loop, per-segment
    lists): each point's position ``codes`` among the axis's ``values``. Arrow takes it as
    the values indexed by the codes, without a Python object per point."""

    values: tuple[Value, ...]
    codes: np.ndarray

    def __len__(self) -> int:
        return len(self.codes)

    def __getitem__(self, i: int | np.integer) -> Value:
        return self.values[int(self.codes[i])]

    def tolist(self) -> list[Value]:
        """One value per point."""
        return [self.values[c] for c in self.codes.tolist()]


#: A column of varied values (``Sweep.value_columns``): numbers on a grid as a numpy array,
#: other grid values ``Coded``, random values as a list.
Column = np.ndarray | Coded | list[Value]


class SpecError(ModelError):
    """An invalid SPEC; the message names the field."""


# -- reading ---------------------------------------------------------------------------------


#: The SPEC as a document: small, shallow, no aliases (a grid is given by ranges, not lists).
SPEC_DOCUMENT = Policy("spec", MAX_SPEC_BYTES, MAX_SPEC_EVENTS, MAX_SPEC_DEPTH, aliases=False)


def read_spec_text(path: str | Path) -> str:
    """The SPEC file's text, bounded in size."""
    try:
        return documents.read_text(path, SPEC_DOCUMENT)
    except OSError as e:
        raise SpecError("spec", f"cannot read {str(path)[:200]}: {e.strerror or e}") from None
    except DocumentError as e:
        raise SpecError(e.field, e.reason) from None


def parse_yaml(text: str) -> object:
    """The SPEC's values (``documents``: safe YAML, no aliases, bounded, no duplicate keys)."""
    try:
        return documents.parse_yaml(text, SPEC_DOCUMENT)
    except DocumentError as e:
        raise SpecError(e.field, e.reason) from None


# -- values ----------------------------------------------------------------------------------


def _mapping(field: str, data: object) -> Mapping[str, object]:
    if not isinstance(data, Mapping):
        raise SpecError(field, f"expected a mapping, got {type(data).__name__}")
    for key in data:
        if not isinstance(key, str):
            raise SpecError(field, f"keys must be names, got {key!r}")
    return data


def _only(field: str, data: Mapping[str, object], known: Sequence[str]) -> None:
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise SpecError(field, f"unknown key(s) {unknown}; expected some of {sorted(known)}")


def _whole(field: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError(field, f"expected a whole number, got {value!r}")
    if not low <= value <= high:
        raise SpecError(field, f"must be between {low} and {high}, got {value}")
    return value


def _positive(field: str, value: object) -> float:
    x = finite_number(field, value)
    if x <= 0.0:
        raise SpecError(field, f"must be > 0, got {x!r}")
    return x


def _per_part(field: str, value: object) -> float | tuple[float, ...]:
    """A crawler value: a positive number for every segment/leg, or a list of them."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise SpecError(field, "empty list")
        if len(value) > MAX_SEGMENTS + 1:
            raise SpecError(field, f"more than {MAX_SEGMENTS + 1} values")
        return tuple(_positive(f"{field}[{i}]", v) for i, v in enumerate(value))
    return _positive(field, value)


def _value(name: str, field: str, value: object) -> Value:
    """One value of parameter ``name``, checked and normalised."""
    kind = VARIABLE[name]
    if kind == "float":
        if name in CRAWLER_KEYS:
            return _per_part(field, value)
        return _positive(field, value)
    if kind == "int":
        return _whole(field, value, 1, MAX_SEGMENTS)
    if kind == "bool":
        if not isinstance(value, bool):
            raise SpecError(field, f"expected true or false, got {value!r}")
        return value
    if not isinstance(value, str) or not value or len(value) > 64:
        raise SpecError(field, f"expected a gait name, got {value!r}")
    return value


@dataclass(frozen=True)
class Axis:
    """One varied parameter: explicit ``values`` or a range ``low..high`` of ``count`` points."""

    name: str
    values: tuple[Value, ...] | None
    low: float = 0.0
    high: float = 0.0
    count: int = 0
    log: bool = False

    @property
    def size(self) -> int:
        """Points along this axis in a grid."""
        return len(self.values) if self.values is not None else self.count

    def at(self, k: int) -> Value:
        """The ``k``-th grid value (0 <= k < size); the end points are exact."""
        if self.values is not None:
            return self.values[k]
        if self.name == "segments":
            return int(self.low) + k
        if k == self.count - 1:
            return self.high
        if k == 0:
            return self.low
        f = k / (self.count - 1)
        if self.log:
            lo = math.log(self.low)
            return math.exp(lo + f * (math.log(self.high) - lo))
        return self.low + f * (self.high - self.low)

    def column(self, codes: np.ndarray) -> np.ndarray | None:
        """``at`` of every grid position in ``codes``, as numpy computes it bit for bit the
        same (a numeric list, N, a linear range); None where it would not (a log range:
        numpy's exp and log may differ from the math module's in the last bit)."""
        if self.values is not None:
            if not all(type(v) in (int, float) for v in self.values):
                return None
            listed: np.ndarray = np.asarray(self.values)[codes]
            return listed
        if self.name == "segments":
            return codes + int(self.low)
        if self.log:
            return None
        # the operations of ``at``, in its order: IEEE arithmetic, the same in numpy
        out = self.low + (codes / (self.count - 1) if self.count > 1 else codes * 0.0) * (
            self.high - self.low)
        out[codes == 0] = self.low
        out[codes == self.count - 1] = self.high  # checked first by ``at``: it wins
        return out

    def grid(self) -> list[Value]:
        """Every grid value, in order (only for small axes: lists and N)."""
        return [self.at(k) for k in range(self.size)]

    def draw(self, u: np.ndarray) -> list[Value]:
        """Map uniform draws in [0, 1) to values inside the range (or among the list)."""
        if self.values is not None:
            idx = np.minimum((u * len(self.values)).astype(np.int64), len(self.values) - 1)
            return [self.values[i] for i in idx]
        if self.name == "segments":
            span = int(self.high) - int(self.low) + 1
            return [int(self.low) + int(i) for i in np.minimum((u * span).astype(np.int64),
                                                                span - 1)]
        if self.log:
            lo, hi = math.log(self.low), math.log(self.high)
            return [float(x) for x in np.exp(lo + u * (hi - lo))]
        return [float(x) for x in self.low + u * (self.high - self.low)]


def _axis(name: str, data: object, random: bool) -> Axis:
    field = f"vary.{name}"
    if isinstance(data, (list, tuple)):
        if not data:
            raise SpecError(field, "empty list of values")
        if len(data) > MAX_POINTS:
            raise SpecError(field, f"more than {MAX_POINTS} values")
        values = tuple(_value(name, f"{field}[{i}]", v) for i, v in enumerate(data))
        return Axis(name, values)
    if not isinstance(data, Mapping):
        raise SpecError(field, "expected a list of values or {from, to, count}")
    m = _mapping(field, data)
    _only(field, m, ("from", "to", "count", "log"))
    if VARIABLE[name] not in ("float", "int"):
        raise SpecError(field, "a range needs a numeric parameter; give a list")
    for key in ("from", "to"):
        if key not in m:
            raise SpecError(field, f"a range needs '{key}'")
    log = m.get("log", False)
    if not isinstance(log, bool):
        raise SpecError(f"{field}.log", f"expected true or false, got {log!r}")
    if name == "segments":
        first = _whole(f"{field}.from", m["from"], 1, MAX_SEGMENTS)
        last = _whole(f"{field}.to", m["to"], 1, MAX_SEGMENTS)
        if last < first:
            raise SpecError(field, f"empty range: from {first} > to {last}")
        if "count" in m or log:
            raise SpecError(field, "segments ranges take every N from..to (no count, no log)")
        return Axis(name, None, first, last, last - first + 1)
    low = _positive(f"{field}.from", m["from"])
    high = _positive(f"{field}.to", m["to"])
    if high < low:
        raise SpecError(field, f"empty range: from {low!r} > to {high!r}")
    if random:
        count = 0  # draws need only the range
        if "count" in m:
            _whole(f"{field}.count", m["count"], 1, MAX_POINTS)
    else:
        if "count" not in m:
            raise SpecError(field, "a range needs 'count' (or use random:)")
        count = _whole(f"{field}.count", m["count"], 1, MAX_POINTS)
        if count > 1 and high == low:
            raise SpecError(field, f"empty range: from == to ({low!r}) with count {count}")
        if count == 1 and high != low:
            raise SpecError(field, "count 1 needs from == to")
    return Axis(name, None, low, high, count, log)


# -- the sweep -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Point:
    """One point of the sweep, ready for the solver."""

    index: int
    params: CrawlerParams
    steps: tuple[Step, ...]
    gait: str
    closed_loop: bool


@dataclass(frozen=True)
class PointGroup:
    """The points of a chunk that share N, gait and closed loop, as solver columns.

    ``rows`` are their positions in the chunk; the crawler columns are [m, N] (stiffness,
    rest_length) and [m, N + 1] (frictions); one period of the gait per point is
    ``durations`` [m, P] and ``rates`` [m, P, N] (``eta * direction``, ``eta =
    amplitude / phase_duration``, as ``gait_steps`` makes them). A column that the group's
    points share has one row instead of m (``run_periodic_batch`` takes it so).
    """

    rows: np.ndarray
    segments: int
    gait: str
    closed_loop: bool
    stiffness: np.ndarray
    rest_length: np.ndarray
    friction_forward: np.ndarray
    friction_backward: np.ndarray
    durations: np.ndarray
    rates: np.ndarray

    def params(self, j: int) -> CrawlerParams:
        """The validated parameters of the group's ``j``-th point."""
        return CrawlerParams(*(_row(a, j).tolist() for a in (
            self.stiffness, self.rest_length, self.friction_forward, self.friction_backward)))

    def steps(self, j: int) -> tuple[Step, ...]:
        """One period of the gait of the group's ``j``-th point."""
        return tuple(Step(d, tuple(r)) for d, r in zip(_row(self.durations, j).tolist(),
                                                       _row(self.rates, j).tolist()))


def _row(column: np.ndarray, j: int) -> np.ndarray:
    """Point ``j``'s row of a group's column (the one row of a column its points share)."""
    row: np.ndarray = column[j if len(column) > 1 else 0]
    return row


@dataclass(frozen=True)
class Sweep:
    """A validated SPEC. Points are made on demand from their index (never all at once)."""

    crawler: Mapping[str, Value]
    gait: Mapping[str, Value]
    periods: int
    axes: tuple[Axis, ...]
    random_count: int | None
    seed: int
    chunk_points: int
    digest: str  # of the canonical SPEC: what "the same SPEC" means on resume

    @property
    def names(self) -> tuple[str, ...]:
        """The varied parameters, in SPEC order (the first columns of the results)."""
        return tuple(a.name for a in self.axes)

    @property
    def total(self) -> int:
        """Number of points."""
        if self.random_count is not None:
            return self.random_count
        return math.prod(a.size for a in self.axes)

    @property
    def chunks(self) -> int:
        """Number of chunks."""
        return -(-self.total // self.chunk_points)

    def chunk_range(self, chunk: int) -> range:
        """The point indices of chunk ``chunk``."""
        start = chunk * self.chunk_points
        return range(start, min(start + self.chunk_points, self.total))

    def value_columns(self, indices: range, codes: Mapping[str, np.ndarray] | None = None
                      ) -> Mapping[str, Column]:
        """The varied values of the points ``indices`` (consecutive), one column per name
        (``Column``). ``codes``: their ``axis_codes``, if the caller has them."""
        if not indices:
            return {name: [] for name in self.names}
        if codes is None:
            codes = self.axis_codes(indices)
        if codes is not None:
            cols: dict[str, Column] = {}
            kinds = self.column_types()
            for a in self.axes:
                if kinds[a.name] not in ("float", "int"):
                    assert a.values is not None  # a range is numbers
                    cols[a.name] = Coded(a.values, codes[a.name])
                    continue
                fast = a.column(codes[a.name])
                if fast is None:  # a log range: ``at`` of each value present
                    uniq, inverse = np.unique(codes[a.name], return_inverse=True)
                    fast = np.asarray([a.at(int(u)) for u in uniq])[inverse]
                cols[a.name] = fast
            return cols
        out: dict[str, list[Value]] = {name: [] for name in self.names}
        first, last = indices[0] // RANDOM_BLOCK, (indices[-1]) // RANDOM_BLOCK
        for block in range(first, last + 1):
            rng = np.random.default_rng([self.seed, block])
            u = rng.random((RANDOM_BLOCK, len(self.axes)))
            lo = max(indices[0], block * RANDOM_BLOCK) - block * RANDOM_BLOCK
            hi = min(indices[-1] + 1, (block + 1) * RANDOM_BLOCK) - block * RANDOM_BLOCK
            for c, a in enumerate(self.axes):
                out[a.name].extend(a.draw(u[lo:hi, c]))
        return out

    def axis_codes(self, indices: range) -> dict[str, np.ndarray] | None:
        """On a grid, each axis's position (0 .. size - 1) of the points ``indices``, by name
        in SPEC order; None for random points."""
        if self.random_count is not None:
            return None
        codes = {}
        ind = np.arange(indices.start, indices.stop, dtype=np.int64)
        for a in reversed(self.axes):  # the last axis varies fastest
            ind, codes[a.name] = np.divmod(ind, a.size)
        return {name: codes[name] for name in self.names}

    def values(self, indices: range) -> list[dict[str, Value]]:
        """The varied values of the points ``indices`` (consecutive), one dict per point."""
        cols = self.value_columns(indices)
        lists = [c if isinstance(c, list) else c.tolist() for c in cols.values()]
        return [dict(zip(cols, row)) for row in zip(*lists)]

    def groups(self, columns: Mapping[str, Column], count: int,
               codes: Mapping[str, np.ndarray] | None = None) -> list[PointGroup]:
        """The ``count`` points of ``columns`` (``value_columns``) as solver columns, grouped
        by N, gait and closed loop (rows in point order within a group). ``codes``: the
        points' ``axis_codes`` if on a grid (then a group is a combination of axis
        positions, found without looking at the values)."""
        base = {**self.crawler, **self.gait, "segments": _segments_of(self.crawler)}

        def column(name: str) -> Column:
            return columns[name] if name in columns else [base[name]] * count

        # one integer code per point from the varied grouping columns
        code = np.zeros(count, dtype=np.int64)
        for name in GROUP_KEYS:
            if codes is not None and name in codes:
                inverse = codes[name]
                uniq = np.arange(self.axes[self.names.index(name)].size)
            elif name in columns:
                values = columns[name]
                if isinstance(values, Coded):
                    inverse, uniq = values.codes, np.arange(len(values.values))
                elif isinstance(values, np.ndarray):
                    uniq, inverse = np.unique(values, return_inverse=True)
                else:  # names: a code each by first appearance (no string array, no sort)
                    seen: dict[object, int] = {}
                    inverse = np.fromiter((seen.setdefault(v, len(seen)) for v in values),
                                          dtype=np.int64, count=count)
                    uniq = np.arange(len(seen))
            else:
                continue
            code = code * len(uniq) + inverse.reshape(-1)
        kinds = self.column_types()
        out = []
        # (numpy's repeat and tile along a short axis, and its unique, cost more than the
        # solver's set-up of a point: broadcast assignments and a count instead)
        present = np.bincount(code) if count and int(code.max()) < 4 * count else None
        for c in np.unique(code) if present is None else np.flatnonzero(present):
            idx = np.flatnonzero(code == c)
            m = len(idx)
            first = int(idx[0])
            segments, gait, closed = (column(k)[first] for k in (
                "segments", "gait" if "gait" in columns else "name", "closed_loop"))
            n = segments_value(segments)
            rows = consecutive(idx)
            parts = {}
            for k in CRAWLER_KEYS:  # a parameter not varied: one row, for every point
                size = n if k in ("stiffness", "rest_length") else n + 1
                if k not in columns:
                    parts[k] = np.array([_broadcast(k, base[k], size)], dtype=np.float64)
                elif kinds[k] == "list":
                    col = columns[k]
                    parts[k] = np.array([_broadcast(k, col[i], size) for i in idx.tolist()],
                                        dtype=np.float64).reshape(m, size)
                else:
                    parts[k] = np.empty((m, size))
                    parts[k][:] = np.asarray(columns[k], dtype=np.float64)[rows, None]
            amp, tau = (np.asarray(columns[k], dtype=np.float64)[rows] if k in columns
                        else np.array([base[k]], dtype=np.float64)
                        for k in ("amplitude", "phase_duration"))
            directions = np.array(gait_phases(str(gait), n), dtype=np.float64)
            eta = amp / tau
            durations = np.empty((m, len(directions)))  # per point: M is the group's size
            durations[:] = tau[:, None]
            out.append(PointGroup(
                idx, n, str(gait), bool(closed), parts["stiffness"], parts["rest_length"],
                parts["friction_forward"], parts["friction_backward"], durations,
                eta[:, None, None] * directions[None, :, :]))
        return out

    def point(self, index: int, values: Mapping[str, Value]) -> Point:
        """The crawler and one period of its gait at these varied values."""
        group = self.groups({k: [v] for k, v in values.items()}, 1)[0]
        return Point(index, group.params(0), group.steps(0), group.gait, group.closed_loop)

    def column_types(self) -> dict[str, str]:
        """Per varied parameter: float, list (per segment/leg lists), int, str or bool."""
        out = {}
        for a in self.axes:
            kind = VARIABLE[a.name]
            if kind == "float" and a.values is not None and any(
                    isinstance(v, tuple) for v in a.values):
                kind = "list"
            out[a.name] = kind
        return out


def consecutive(idx: np.ndarray) -> slice | np.ndarray:
    """Sorted positions as a slice where they are consecutive (as on a grid whose grouping
    axes come first): numpy takes a slice several times faster than an index."""
    first, last = int(idx[0]), int(idx[-1])
    return slice(first, last + 1) if last - first + 1 == len(idx) else idx


def segments_value(value: object) -> int:
    """N as a column or an axis holds it: an int (numpy's, from a grid)."""
    assert isinstance(value, (int, np.integer)), value
    return int(value)


def _segments_of(crawler: Mapping[str, Value]) -> int:
    for key in ("stiffness", "rest_length"):
        v = crawler[key]
        if isinstance(v, tuple):
            return len(v)
    return 2


def _broadcast(field: str, value: object, size: int) -> tuple[float, ...]:
    if isinstance(value, tuple):
        if len(value) == 1 or len(set(value)) == 1:
            return (value[0],) * size
        if len(value) != size:
            raise SpecError(field, f"{len(value)} values do not fit N+1 = {size} legs"
                            if "friction" in field else
                            f"{len(value)} values do not fit N = {size} segments")
        return value
    assert isinstance(value, (int, float)), value  # a checked crawler value
    return (float(value),) * size


def sweep_from_dict(data: object) -> Sweep:
    """Validate a parsed SPEC and build the Sweep (raises SpecError with a one-line reason)."""
    top = _mapping("spec", data)
    _only("spec", top, TOP_KEYS)
    for key in ("crawler", "gait", "periods", "vary"):
        if key not in top:
            raise SpecError("spec", f"missing '{key}'")
    cm = _mapping("crawler", top["crawler"])
    _only("crawler", cm, CRAWLER_KEYS)
    crawler = {}
    for key in CRAWLER_KEYS:
        if key not in cm:
            raise SpecError("crawler", f"missing '{key}'")
        crawler[key] = _per_part(f"crawler.{key}", cm[key])
    gm = _mapping("gait", top["gait"])
    _only("gait", gm, GAIT_KEYS)
    if "name" not in gm or "amplitude" not in gm:
        raise SpecError("gait", "needs at least 'name' and 'amplitude'")
    gait = {"name": _value("gait", "gait.name", gm["name"]),
            "amplitude": _positive("gait.amplitude", gm["amplitude"]),
            "phase_duration": _positive("gait.phase_duration", gm.get("phase_duration", 1.0)),
            "closed_loop": _value("closed_loop", "gait.closed_loop",
                                  gm.get("closed_loop", False))}
    periods = _whole("periods", top["periods"], 1, MAX_PERIODS)
    random_count, seed = None, 0
    if "random" in top:
        rm = _mapping("random", top["random"])
        _only("random", rm, ("count", "seed"))
        if "count" not in rm:
            raise SpecError("random", "needs 'count'")
        random_count = _whole("random.count", rm["count"], 1, MAX_POINTS)
        seed = _whole("random.seed", rm.get("seed", 0), 0, 2**63 - 1)
    vm = _mapping("vary", top["vary"])
    if not vm:
        raise SpecError("vary", "names no parameter")
    for name in vm:
        if name not in VARIABLE:
            raise SpecError("vary", f"unknown parameter {name!r}; can vary: "
                                    f"{', '.join(VARIABLE)}")
    axes = tuple(_axis(name, vm[name], random_count is not None) for name in vm)
    if random_count is None:
        total = 1
        for a in axes:
            total *= a.size
            if total > MAX_POINTS:
                raise SpecError("vary", f"the grid has more than {MAX_POINTS} points "
                                        f"(the most one sweep takes)")
    else:
        total = random_count
    _check_combinations(crawler, gait, axes)
    _check_runs(crawler, gait, axes, periods)
    chunk = top.get("chunk_points")
    if chunk is None:
        phases = max(len(gait_phases(g, n)) for g, n in _gaits_and_segments(crawler, gait, axes))
        cost = POINT_SECONDS + periods * phases * INTERVAL_SECONDS
        chunk = max(1, min(MAX_CHUNK_POINTS, int(CHUNK_SECONDS / cost),
                           max(-(-total // 8), MIN_CHUNK_POINTS)), -(-total // MAX_CHUNKS))
    else:
        chunk = _whole("chunk_points", chunk, 1, MAX_CHUNK_POINTS)
        if -(-total // chunk) > MAX_CHUNKS:
            raise SpecError("chunk_points", f"{chunk} makes {-(-total // chunk)} chunks of "
                                            f"{total} points; at most {MAX_CHUNKS} (take "
                                            f"{-(-total // MAX_CHUNKS)} or more)")
    canonical = json.dumps(_canonical(top), sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256(canonical.encode()).hexdigest()
    return Sweep(crawler, gait, periods, axes, random_count, seed, chunk, digest)


def _canonical(data: object) -> object:
    """The SPEC as plain JSON values (the vary order kept: it orders the grid and columns)."""
    if isinstance(data, Mapping):
        return [[str(k), _canonical(v)] for k, v in data.items()]
    if isinstance(data, (list, tuple)):
        return [_canonical(v) for v in data]
    if isinstance(data, float):
        return repr(data)
    return data


def _axis_values(axes: Sequence[Axis], name: str, base: Value) -> list[Value]:
    for a in axes:
        if a.name == name:
            return a.grid() if a.values is not None or name == "segments" else [a.low]
    return [base]


def _gaits_and_segments(crawler: Mapping[str, Value], gait: Mapping[str, Value],
                        axes: Sequence[Axis]) -> list[tuple[str, int]]:
    names = _axis_values(axes, "gait", gait["name"])
    segments = _axis_values(axes, "segments", _segments_of(crawler))
    return [(str(g), segments_value(n)) for g in names for n in segments]


def _check_combinations(crawler: Mapping[str, Value], gait: Mapping[str, Value],
                        axes: Sequence[Axis]) -> None:
    """Refuse a SPEC with any (gait, N) pair, list length or closed loop that cannot run."""
    segments = [segments_value(n) for n in _axis_values(axes, "segments", _segments_of(crawler))]
    for g, n in _gaits_and_segments(crawler, gait, axes):
        try:
            gait_phases(g, n)
        except ModelError as e:
            raise SpecError("gait", f"{e.reason} (N = {n})") from None
    for key in CRAWLER_KEYS:
        for v in _axis_values(axes, key, crawler[key]):
            for n in segments:
                _broadcast(f"crawler.{key}" if v is crawler[key] else f"vary.{key}", v,
                           n if key in ("stiffness", "rest_length") else n + 1)
    _check_limits(crawler, axes, segments)
    if any(bool(c) for c in _axis_values(axes, "closed_loop", gait["closed_loop"])):
        for name in _axis_values(axes, "gait", gait["name"]):
            if name not in CLOSED_LOOP_GAITS:
                raise SpecError("gait.closed_loop", f"the closed loop knows "
                                f"{', '.join(CLOSED_LOOP_GAITS)}, not {name!r}")


#: At most this many parameter combinations are checked one by one (else their hull is).
MAX_LIMIT_CHECKS = 4096


def _extremes(axes: Sequence[Axis], key: str, base: Value
              ) -> list[float | tuple[float, ...]]:
    """The values of ``key`` (a number, or a crawler's per-part list) whose combinations bound
    every point's: the smallest and the largest number, and each per-part list."""
    values: list[Value] = [base]
    for a in axes:
        if a.name == key:
            values = list(a.values) if a.values is not None else [a.low, a.high]
    numbers = [v for v in values if isinstance(v, (int, float))]
    lists = list(dict.fromkeys(v for v in values if isinstance(v, tuple)))
    return ([min(numbers), max(numbers)] if numbers else []) + lists


def _check_limits(crawler: Mapping[str, Value], axes: Sequence[Axis],
                  segments: Sequence[int]) -> None:
    """Refuse a SPEC with a point that ``CrawlerParams`` would refuse (its range limits, k/L
    among them): every combination of the extreme values, for every N, is checked by
    CrawlerParams itself, before any point runs (a chunk's error would come too late)."""
    candidates = [_extremes(axes, k, crawler[k]) for k in CRAWLER_KEYS]
    sizes = list(segments)
    if math.prod(len(c) for c in candidates) * len(sizes) > MAX_LIMIT_CHECKS:
        flat = [[x for v in c for x in (v if isinstance(v, tuple) else (v,))]
                for c in candidates]
        candidates, sizes = [[min(f), max(f)] for f in flat], [1]  # their hull: stricter
    varied = any(a.name in CRAWLER_KEYS for a in axes)
    for combo in itertools.product(*candidates):
        for n in sizes:
            parts = {k: _broadcast(k, v, n if k in ("stiffness", "rest_length") else n + 1)
                     for k, v in zip(CRAWLER_KEYS, combo)}
            try:
                CrawlerParams(**parts)
            except ModelError as e:
                raise SpecError("vary" if varied else "crawler",
                                f"some points would have {e}") from None


def _check_runs(crawler: Mapping[str, Value], gait: Mapping[str, Value],
                axes: Sequence[Axis], periods: int) -> None:
    """Refuse a SPEC with a point whose run could leave float64's range, by the schedules'
    own check (``scenario.check_finite``) on ``periods`` periods of each (gait, N) at the
    extremes: the largest amplitude over the shortest and over the longest phase, on a
    crawler with the largest stiffness and length everywhere (stricter than any point)."""
    from ..model import Repeat, Schedule
    from ..model.scenario import check_finite
    from ..model.strategies import gait_steps

    def largest(key: str) -> float:
        return max(x for v in _extremes(axes, key, crawler[key] if key in crawler else
                                        gait[key])
                   for x in (v if isinstance(v, tuple) else (v,)))

    amplitude, k, length = largest("amplitude"), largest("stiffness"), largest("rest_length")
    taus = [t for t in _extremes(axes, "phase_duration", gait["phase_duration"])
            if not isinstance(t, tuple)]  # numbers: phase_duration is one for all
    for name, n in _gaits_and_segments(crawler, gait, axes):
        params = CrawlerParams([k] * n, [length] * n, 1.0, 1.0)  # frictions play no part
        for tau in (min(taus), max(taus)):
            try:
                steps = tuple(gait_steps(name, amplitude, tau, n))
                check_finite(params, Schedule(n, (Repeat(periods, steps),)), "period")
            except ModelError as e:
                raise SpecError("spec", f"some points would have {e} (gait {name}, N = {n}, "
                                f"amplitude {amplitude:g}, phase_duration {tau:g})") from None


def load_sweep(path: str | Path) -> tuple[Sweep, str]:
    """Read, parse and validate a SPEC file; return the Sweep and the SPEC text."""
    text = read_spec_text(path)
    return sweep_from_dict(parse_yaml(text)), text
