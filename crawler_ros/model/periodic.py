"""Periodic runs: a gait's limit cycle, solved exactly, for one crawler or many.

Over one period the motion is a piecewise-affine map of the state (docs/model.md, "Exact limit
cycles"): with eps back where it started, the tension T (N numbers; the shape up to a
translation follows from it) goes to ``A T + b``, one affine map per combinatorial type of
the period (the sequence of active sets). The compiled solver (``csrc/periodic.c``) plays
periods until two in a row have the same type, propagates the tangent through that period to
get A exactly, solves ``(I - A) T* = b`` and verifies the orbit by playing one period from T*
(back to T* to a few ulps, else Newton steps). What is reported is **the orbit's own**
period: its displacement, dissipation and events; ``contraction`` is the spectral radius of A
(how fast nearby starts settle onto it: 0 for gaits that repeat after finitely many periods,
1/2 for the halving settlers), ``orbit_exact`` says the orbit was solved and verified.

Where 1 is an eigenvalue of A (a family of periodic orbits, e.g. a gait too small to move
any leg), no type repeats within ``max_periods``, or the verification fails, the solver goes
on iterating as before, flagged (``orbit_exact`` false): periodic once the state after a
period equals the state before to ``PERIODIC_TOL`` (shapes relative to the body length,
tensions to the largest friction bound, eps to 1); the last period is then reported.
``periods_to_periodic`` counts the periods played before the orbit's piece was entered (the
first period of the last run of one type, minus one); ``periods_run`` every period played,
the verification's included. ``exact=False`` runs only the iteration, with its own
``periods_to_periodic`` (the first p whose state equals the one after p - 1): the previous
behaviour, kept as the baseline of ``bench/sweep.py``.

``run_periodic_batch`` runs M crawlers of one N in one C call (parameters as columns,
validated here with numpy, which also computes what the solver needs: springs, initial
tensions, tolerances); ``run_periodic`` and ``run_periodic_many`` are thin wrappers.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

from . import kernel
from .evolution import MAX_EVENTS_PER_LEG, SNAP, TIE
from .params import (
    LARGEST,
    CrawlerParams,
    ModelError,
    finite_vector,
    segment_tension,
    spring_constant,
)
from .polytope import DOMAIN_TOL, StasisDomain
from .schedule import Schedule
from .steps import Repeat, Step

if TYPE_CHECKING:  # numpy is imported by the functions that run, as elsewhere in the
    import numpy as np  # model: `import crawler_ros.model` stays light for nodes and the CLI

#: The iteration's test: the state after two consecutive periods agrees to this (relative).
PERIODIC_TOL = 1e-12


class Column(NamedTuple):
    """A result column: its Arrow type (``float``, ``int``, ``bool``), what it means, the
    value that stands for "none" (stored as null: -1, NaN; None if it has none) and the value
    of a point that did not run (None: the null, else NaN, 0 or False by type)."""

    kind: str
    meaning: str
    null: float | None = None
    absent: object = None

    @property
    def missing(self) -> object:
        """The value of a point that did not run."""
        if self.absent is not None:
            return self.absent
        if self.null is not None:
            return self.null
        return {"float": math.nan, "int": 0, "bool": False}[self.kind]


#: The result columns of a periodic run, in order: the one home of their names, types and
#: meanings (``PeriodicResult``, ``run_periodic_batch``, the sweep's results.parquet and its
#: atlas, docs/atlas.md's table, which a test compares with this).
COLUMNS: dict[str, Column] = {
    "displacement_per_period": Column("float", "mean leg displacement over one period of the "
                                               "orbit"),
    "periodic": Column("bool", "a periodic orbit was found within `periods`"),
    "periods_to_periodic": Column("int", "periods played before the orbit's piece was "
                                         "entered (null when not periodic)", null=-1),
    "events_per_period": Column("int", "slip events (a leg starting, stopping or reversing) "
                                       "per period of the orbit"),
    "dissipated_per_period": Column("float", "energy dissipated by friction per period of "
                                             "the orbit"),
    "stroke_per_period": Column("float", "total variation of eps over the period, summed "
                                         "over segments"),
    "contraction": Column("float", "spectral radius of the period map's A: how fast nearby "
                                   "starts settle onto the orbit (null when not periodic)",
                          null=math.nan),
    "orbit_exact": Column("bool", "the orbit was solved as the fixed point of the period map "
                                  "and verified (false: found by iteration)"),
    "unique": Column("bool", "no stretch of the run had a non-unique leg motion",
                     absent=True),
    "periods_run": Column("int", "periods played, the verification's included"),
}


@dataclass(frozen=True)
class PeriodicResult:
    """One period of the limit cycle (else: the last period run); fields as ``COLUMNS``."""

    displacement_per_period: float
    periodic: bool
    periods_to_periodic: int | None  # None when not periodic
    events_per_period: int
    dissipated_per_period: float
    stroke_per_period: float
    contraction: float | None  # None when not periodic
    orbit_exact: bool
    unique: bool
    periods_run: int


def _whole_periods(max_periods: object) -> int:
    import numpy as np

    if isinstance(max_periods, (bool, np.bool_)) or not isinstance(
            max_periods, (int, np.integer)) or max_periods < 1:
        raise ModelError("max_periods", f"expected a whole number >= 1, got {max_periods!r}")
    return int(max_periods)


def _column(field: str, values: object, ndim: int) -> np.ndarray:
    """``values`` as a C-contiguous float64 array of ``ndim`` dimensions, numbers only."""
    import numpy as np

    try:
        a = np.asarray(values)
    except (TypeError, ValueError):
        raise ModelError(field, "expected an array of numbers") from None
    if a.dtype.kind not in "fiu" or a.ndim != ndim:
        raise ModelError(field, f"expected a {ndim}-d array of numbers, got "
                                f"{a.ndim}-d of {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float64)


def _bad_rows(k: np.ndarray, length: np.ndarray, fp: np.ndarray, fm: np.ndarray) -> np.ndarray:
    """Rows that ``CrawlerParams`` refuses: the same rules (finite, > 0, params.LARGEST) on
    columns. Only detection: the message comes from CrawlerParams itself. Whole-array tests
    first (the usual case: nothing to refuse), rows only when one fails."""
    import numpy as np

    small = 1.0 / LARGEST
    with np.errstate(all="ignore"):
        a = spring_constant(k, length)
        segments = (np.isfinite(k) & np.isfinite(length) & (k > 0) & (length > 0)
                    & (k <= LARGEST) & (length <= LARGEST) & (a >= small) & (a <= LARGEST))
        legs = (fp >= small) & (fp <= LARGEST) & (fm >= small) & (fm <= LARGEST)
        if segments.all() and legs.all():
            return np.zeros(0, dtype=np.intp)
        return np.flatnonzero(~(segments.all(1) & legs.all(1)))


def _refuse_row(i: int, k: np.ndarray, length: np.ndarray, fp: np.ndarray,
                fm: np.ndarray) -> None:
    try:
        CrawlerParams(k[i].tolist(), length[i].tolist(), fp[i].tolist(), fm[i].tolist())
    except ModelError as e:
        raise ModelError(f"points[{i}].{e.field}", e.reason) from None
    raise ModelError(f"points[{i}]", "parameters out of range")  # not reached


def run_periodic_batch(stiffness: Any, rest_length: Any, friction_forward: Any,
                       friction_backward: Any, durations: Any, rates: Any, max_periods: int,
                       eps0: Any = None, legs0: Any = None, *,
                       exact: bool = True) -> dict[str, np.ndarray]:
    """Run M crawlers of N segments, each to its limit cycle or ``max_periods``, in one C call.

    ``stiffness``, ``rest_length``: [M, N]; ``friction_forward``, ``friction_backward``:
    [M, N + 1]; the period: ``durations`` [P] or [M, P], ``rates`` [P, N] or [M, P, N];
    ``eps0`` [M, N] and ``legs0`` [M, N + 1] the initial states (zeros and the reference
    positions by default; the tension must lie in K). Any of them may have one row instead
    of M (or no point axis, for the period): the same for every point, given once (a grid
    that varies one parameter passes the others so, and nothing is copied or computed M
    times; M is the rows of the columns given per point, 1 if every one has one row). The
    parameters obey ``CrawlerParams``'s rules. Returns the numpy columns ``COLUMNS`` of M
    rows, bit-identical to ``run_periodic`` point by point;
    ``exact=False`` only iterates (module docstring). Raises ModelError on bad input.
    """
    import numpy as np

    max_periods = _whole_periods(max_periods)
    k = _column("stiffness", stiffness, 2)
    length = _column("rest_length", rest_length, 2)
    fp = _column("friction_forward", friction_forward, 2)
    fm = _column("friction_backward", friction_backward, 2)
    n = k.shape[1]
    if n < 1:
        raise ModelError("stiffness", "need at least one segment")
    d = _column("durations", durations, 2 if np.ndim(durations) == 2 else 1)
    r = _column("rates", rates, 3 if np.ndim(rates) == 3 else 2)
    steps = d.shape[-1]
    if steps < 1:
        raise ModelError("durations", "the period is empty")
    if r.shape[-2:] != (steps, n):
        raise ModelError("rates", f"expected shape {(steps, n)} or (M, {steps}, {n}) with "
                                  f"durations {d.shape}, got {r.shape}")
    starts = [None if a is None else _column(field, a, 2)
              for field, a in (("eps0", eps0), ("legs0", legs0))]
    m = _points((("stiffness", k, (n,)), ("rest_length", length, (n,)),
                 ("friction_forward", fp, (n + 1,)), ("friction_backward", fm, (n + 1,)),
                 ("durations", d if d.ndim == 2 else None, (steps,)),
                 ("rates", r if r.ndim == 3 else None, (steps, n)),
                 ("eps0", starts[0], (n,)), ("legs0", starts[1], (n + 1,))))
    bad = _bad_rows(k, length, fp, fm)
    if bad.size:
        _refuse_row(int(bad[0]), *_every_point(m, k, length, fp, fm))
    if not (np.isfinite(d).all() and (d >= 0).all()):
        raise ModelError("durations", "must be finite and >= 0")
    if not np.isfinite(r).all():
        raise ModelError("rates", "must be finite")
    for field, a in zip(("eps0", "legs0"), starts):
        if a is not None and not np.isfinite(a).all():
            raise ModelError(field, "must be finite")
    return _solve(k, length, fp, fm, d, r, max_periods, starts[0], starts[1], exact, m)


def _points(inputs: Sequence[tuple[str, np.ndarray | None, tuple[int, ...]]]) -> int:
    """M: the rows of the inputs that have M rows, each checked to have M or 1 (of its row
    ``shape``); 1 if every one has 1."""
    m = next((len(a) for _, a, _ in inputs if a is not None and len(a) != 1), 1)
    for field, a, shape in inputs:
        if a is not None and (len(a) not in (1, m) or a.shape[1:] != shape):
            raise ModelError(field, f"expected shape {(m, *shape)} or {(1, *shape)} (the same "
                                    f"for every point), got {a.shape}")
    return m


def _every_point(m: int, *arrays: np.ndarray) -> list[np.ndarray]:
    """``arrays`` with one row per point (a row given once, read M times: a view)."""
    import numpy as np

    return [np.broadcast_to(a, (m, *a.shape[1:])) for a in arrays]


def _start(k: np.ndarray, length: np.ndarray, fp: np.ndarray, fm: np.ndarray,
           eps0: np.ndarray | None, legs0: np.ndarray | None) -> dict[str, np.ndarray]:
    """What the solver needs of each point, by the package's own formulas on columns: the
    springs, the initial state (zeros and the reference positions by default) and its
    tension, the snap and domain tolerances (relative to each point's largest friction). The
    solver checks that tension against K and puts it on its faces (``cr_outside``,
    ``cr_mark_faces``: StasisDomain's rules, compared bit for bit by the tests)."""
    import numpy as np

    n = k.shape[1]
    spring = spring_constant(k, length)
    eps = np.zeros((1, n)) if eps0 is None else eps0
    if legs0 is None:  # CrawlerParams.reference_positions: X_1 = 0, X_{j+1} = X_j + L_j
        legs = np.zeros((len(length), n + 1))
        for i in range(n):
            legs[:, i + 1] = legs[:, i] + length[:, i]
    else:
        legs = legs0
    # CrawlerParams.force_scale, leg by leg: numpy's max along a short axis is slow
    force = np.maximum(fp[:, 0], fm[:, 0])
    for j in range(1, n + 1):
        np.maximum(force, fp[:, j], out=force)
        np.maximum(force, fm[:, j], out=force)
    return {"spring": spring, "eps0": eps, "legs0": legs,
            "tension0": segment_tension(spring, length, legs[:, 1:] - legs[:, :-1], eps),
            "snap_tol": SNAP * force, "domain_tol": DOMAIN_TOL * force}


def _solve(k: np.ndarray, length: np.ndarray, fp: np.ndarray, fm: np.ndarray, d: np.ndarray,
           r: np.ndarray, max_periods: int, eps0: np.ndarray | None,
           legs0: np.ndarray | None, exact: bool = True, m: int | None = None
           ) -> dict[str, np.ndarray]:
    """The C call on validated float64 columns (C-contiguous, shapes checked) of ``m``
    points (default: the rows of ``k``); a column of one row is every point's."""
    import numpy as np

    m = len(k) if m is None else m
    _check_finite(k, length, d, r, max_periods, m)
    if not m:
        return {name: np.zeros(0, dtype=_DTYPES[c.kind]) for name, c in COLUMNS.items()}
    kernel.require()
    out = kernel.compiled.periodic_batch(
        stiffness=k, rest_length=length, friction_forward=fp, friction_backward=fm,
        durations=d, rates=r, max_periods=max_periods, tol=PERIODIC_TOL, tie=TIE,
        max_contacts_per_leg=MAX_EVENTS_PER_LEG, exact=exact,
        **_start(k, length, fp, fm, eps0, legs0))
    cols = {name: np.asarray(view) for name, view in out.items()}
    outside = np.flatnonzero(cols["outside"])  # the kernel's check against K (polytope.c)
    if outside.size:
        kf, lf, pf, mf = _every_point(m, k, length, fp, fm)
        _refuse_start(int(outside[0]), m, kf, lf, pf, mf,
                      [None if a is None else _every_point(m, a)[0] for a in (eps0, legs0)])
    return {name: cols[name] for name in COLUMNS}


_DTYPES = {"float": "float64", "int": "int64", "bool": "bool"}


def _check_finite(k: np.ndarray, length: np.ndarray, d: np.ndarray, r: np.ndarray,
                  max_periods: int, m: int) -> None:
    """Refuse points whose run could leave float64's range, by ``scenario.check_finite`` (the
    home of those limits: rates times stiffness, strokes times length, total duration) on
    ``max_periods`` periods; numpy only picks the rows that come near them (a factor 4)."""
    import numpy as np

    big = LARGEST / 4
    if not m:
        return
    # the whole batch at once first: the usual case, a few reductions
    # (the longest period bounded by steps x the longest step: a sum along a short axis is
    # slow, and the bound only decides whether the rows are looked at)
    rate, longest = float(np.abs(r).max()), float(d.max()) * d.shape[-1] * max_periods
    if (rate * max(float(k.max()), 1.0) <= big and longest <= big
            and rate * longest * k.shape[1] * max(float(length.max()), 1.0) <= big):
        return
    k, length = _every_point(m, k, length)
    per_point = d.ndim == 2 or r.ndim == 3
    if per_point:
        d, r = _every_point(m, np.atleast_2d(d), r if r.ndim == 3 else r[None])
    rmax = np.abs(r).max(axis=(-2, -1))
    duration = d.sum(axis=-1) * max_periods
    travel = (np.abs(r) * d[..., None]).sum(axis=(-2, -1)) * max_periods
    near = ((rmax * np.maximum(k.max(axis=1), 1.0) > big) | (duration > big)
            | (travel * np.maximum(length.max(axis=1), 1.0) > big))
    rows = np.flatnonzero(near)
    if not rows.size:
        return
    from .scenario import check_finite

    for i in rows.tolist():
        j = i if per_point else 0
        params = CrawlerParams(k[i].tolist(), length[i].tolist(), [1.0] * (k.shape[1] + 1),
                               [1.0] * (k.shape[1] + 1))  # frictions play no part here
        period = tuple(Step(x, tuple(row)) for x, row in zip(d[j].tolist() if per_point
                                                              else d.tolist(),
                                                              r[j].tolist() if per_point
                                                              else r.tolist()))
        field = "period" if len(k) == 1 else f"points[{i}].period"
        check_finite(params, Schedule(k.shape[1], (Repeat(max_periods, period),)), field)


def _refuse_start(i: int, m: int, k: np.ndarray, length: np.ndarray, fp: np.ndarray,
                  fm: np.ndarray, starts: list[np.ndarray | None]) -> None:
    """The initial tension of point ``i`` lies outside K: StasisDomain.check says why."""
    params = CrawlerParams(k[i].tolist(), length[i].tolist(), fp[i].tolist(), fm[i].tolist())
    eps = (0.0,) * params.segments if starts[0] is None else tuple(starts[0][i].tolist())
    legs = params.reference_positions if starts[1] is None else tuple(starts[1][i].tolist())
    field = "initial" if m == 1 else f"points[{i}].initial"
    StasisDomain(params).check(params.tension(legs, eps), field)
    raise ModelError(field, "tension outside the stasis domain")  # not reached


def _columns(period: Sequence[Step], segments: int) -> tuple[np.ndarray, np.ndarray]:
    """``_steps`` as arrays: the durations, and the rates one row a step."""
    import numpy as np

    durations, rates = _steps(period, segments)
    return (np.array(durations, dtype=np.float64),
            np.array(rates, dtype=np.float64).reshape(len(durations), segments))


def result_of(row: dict[str, Any]) -> PeriodicResult:
    """A PeriodicResult from one row of ``COLUMNS`` (numpy or Python scalars)."""
    convert = {"float": float, "int": int, "bool": bool}
    values: dict[str, Any] = {}
    for name, c in COLUMNS.items():
        v = convert[c.kind](row[name])
        values[name] = None if c.null is not None and is_null(v, c) else v
    return PeriodicResult(**values)


def is_null(value: Any, column: Column) -> Any:
    """Where ``value`` (a scalar or a numpy column) is ``column``'s "none" (it has one)."""
    assert column.null is not None
    if math.isnan(column.null):
        return value != value  # NaN
    return value == column.null


def _result(cols: dict[str, np.ndarray], i: int) -> PeriodicResult:
    return result_of({name: cols[name][i] for name in COLUMNS})


def _params_columns(group: Sequence[CrawlerParams]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    import numpy as np

    k, length, fp, fm = (np.array([getattr(p, f) for p in group]) for f in
                         ("stiffness", "rest_length", "friction_forward", "friction_backward"))
    return k, length, fp, fm


def repeated_body(schedule: Schedule) -> tuple[Schedule, list[Step], int]:
    """A schedule's periodic part: the steps before its last top-level ``repeat`` (played once
    to reach the start), that repeat's body as one period, and its count. The items after it
    come after the periodic regime and are not part of it."""
    last = max((i for i, item in enumerate(schedule.items) if isinstance(item, Repeat)),
               default=None)
    if last is None:
        raise ModelError("schedule", "has no repeat: no repeated body to find the limit "
                                     "cycle of")
    body = schedule.items[last]
    assert isinstance(body, Repeat)
    steps = list(Schedule(schedule.segments, body.body).steps())
    if not steps or body.count < 1:
        raise ModelError("schedule", "its last repeat plays nothing: no period to find the "
                                     "limit cycle of")
    return Schedule(schedule.segments, schedule.items[:last]), steps, body.count


def run_periodic(params: CrawlerParams, period: Sequence[Step] | Schedule,
                 max_periods: int | None = None, eps0: Sequence[float] | None = None,
                 legs0: Sequence[float] | None = None, *, exact: bool = True
                 ) -> PeriodicResult:
    """The limit cycle of ``period`` played from the initial state (``max_periods`` at most).

    ``period`` is one period's steps, or a ``Schedule`` (as ``gait_schedule`` returns): its
    last top-level repeat is the period, the steps before it are played once first
    (``repeated_body``), and ``max_periods`` defaults to that repeat's count. ``eps0``/
    ``legs0`` set the initial state (zeros and the reference positions by default); its
    tension must lie in the stasis domain. Raises ModelError on bad input.
    """
    n = params.segments
    prefix: Schedule | None = None
    if isinstance(period, Schedule):
        if period.segments != n:
            raise ModelError("schedule", f"made for {period.segments} segments, the crawler "
                                         f"has {n}")
        prefix, period, count = repeated_body(period)
        if max_periods is None:
            max_periods = count
    max_periods = _whole_periods(max_periods)
    durations, rates = _steps(period, n)  # Steps are validated: finite, durations >= 0
    e = None if eps0 is None else finite_vector("eps0", eps0, n)
    legs = None if legs0 is None else finite_vector("legs0", legs0, n + 1)
    _check_finite_one(params, durations, rates, max_periods)
    if prefix is not None and prefix.items:
        return _after_prefix(params, prefix, durations, rates, max_periods, e, legs, exact)
    return _run_one(params, durations, rates, max_periods, e, legs, exact)


def _steps(period: Sequence[Step], segments: int) -> tuple[list[float], list[float]]:
    """One period's durations and rates (row by row), every step checked to be a Step of
    ``segments`` rates."""
    if not period:
        raise ModelError("period", "is empty")
    durations: list[float] = []
    rates: list[float] = []
    for i, step in enumerate(period):
        if not isinstance(step, Step):
            raise ModelError(f"period[{i}]", f"expected a Step, got {type(step).__name__}")
        if len(step.eps_rate) != segments:
            raise ModelError(f"period[{i}].eps_rate",
                             f"expected {segments} values, got {len(step.eps_rate)}")
        durations.append(step.duration)
        rates.extend(step.eps_rate)
    return durations, rates


def _check_finite_one(params: CrawlerParams, durations: list[float], rates: list[float],
                      max_periods: int) -> None:
    """``_check_finite`` for one crawler, in Python floats (the same test, no numpy)."""
    big = LARGEST / 4
    rate = max(map(abs, rates))
    longest = sum(durations) * max_periods
    if (rate * max(max(params.stiffness), 1.0) <= big and longest <= big
            and rate * longest * params.segments * max(max(params.rest_length), 1.0) <= big):
        return
    from .scenario import check_finite

    n = params.segments
    steps = tuple(Step(d, tuple(rates[i * n:(i + 1) * n])) for i, d in enumerate(durations))
    check_finite(params, Schedule(n, (Repeat(max_periods, steps),)), "period")


#: The batch's inputs for one crawler, in the order ``_run_one`` lays them out: name and
#: row width (``n``: segments, ``n1``: legs, 1: one value, ``steps``/``rates``: the period).
_ONE = (("spring", "n"), ("stiffness", "n"), ("rest_length", "n"), ("friction_forward", "n1"),
        ("friction_backward", "n1"), ("snap_tol", 1), ("domain_tol", 1), ("eps0", "n"),
        ("legs0", "n1"), ("tension0", "n"), ("durations", "steps"), ("rates", "rates"))


def _run_one(params: CrawlerParams, durations: list[float], rates: list[float],
             max_periods: int, eps0: tuple[float, ...] | None, legs0: tuple[float, ...] | None,
             exact: bool) -> PeriodicResult:
    """One crawler through the batch's C call, its set-up in Python floats: ``_start`` on
    one row, the same formulas in the same order (the tests compare the
    two bit for bit), every input a view of one float64 array (no numpy for one point)."""
    n = params.segments
    eps = eps0 if eps0 is not None else (0.0,) * n
    legs = legs0 if legs0 is not None else params.reference_positions
    force = params.force_scale
    spring = params.spring
    tension = tuple(segment_tension(a, length, legs[i + 1] - legs[i], e)
                    for i, (a, length, e) in enumerate(zip(spring, params.rest_length, eps)))
    values = (spring, params.stiffness, params.rest_length, params.friction_forward,
              params.friction_backward, (SNAP * force,), (DOMAIN_TOL * force,), eps, legs,
              tension, durations, rates)
    flat = array("d")
    for v in values:
        flat.extend(v)
    raw = memoryview(flat).cast("B")
    steps = len(durations)
    widths = {"n": n, "n1": n + 1, 1: 1, "steps": steps, "rates": steps * n}
    views: dict[str, memoryview[float]] = {}
    at = 0
    for name, width in _ONE:
        size = widths[width]
        part = raw[8 * at:8 * (at + size)]
        views[name] = (part.cast("d") if width in (1, "steps") else
                       part.cast("d", (steps, n) if width == "rates" else (1, size)))
        at += size
    kernel.require()
    out = kernel.compiled.periodic_batch(
        **views, max_periods=max_periods, tol=PERIODIC_TOL, tie=TIE,
        max_contacts_per_leg=MAX_EVENTS_PER_LEG, exact=exact)
    if out["outside"][0]:
        StasisDomain(params).check(tension, "initial")
        raise ModelError("initial", "tension outside the stasis domain")  # not reached
    return result_of({name: view[0] for name, view in out.items()})


def _after_prefix(params: CrawlerParams, prefix: Schedule, durations: list[float],
                  rates: list[float], max_periods: int, eps0: tuple[float, ...] | None,
                  legs0: tuple[float, ...] | None, exact: bool) -> PeriodicResult:
    """``prefix`` played once from the initial state, then the periodic run from there."""
    from .evolution import Crawler

    crawler = Crawler(params, eps0, legs0, record_events=False)
    crawler.run(prefix)
    solver = crawler._solver  # the same solver goes on from the prefix's end
    return result_of(solver.periodic(array("d", durations), array("d", rates), max_periods,
                                     PERIODIC_TOL, exact))


def run_periodic_many(items: Sequence[tuple[CrawlerParams, Sequence[Step]]],
                      max_periods: int) -> list[PeriodicResult]:
    """``run_periodic`` for each ``(params, period)``, from the default initial state.

    Points are grouped by N and period length, one batch call per group."""
    import numpy as np

    max_periods = _whole_periods(max_periods)
    groups: dict[tuple[int, int], list[int]] = {}
    for i, (params, period) in enumerate(items):
        groups.setdefault((params.segments, len(period)), []).append(i)
    out: dict[int, PeriodicResult] = {}
    for (n, _), rows in groups.items():
        periods = [_columns(items[i][1], n) for i in rows]
        cols = _solve(*_params_columns([items[i][0] for i in rows]),  # validated params
                      np.array([p[0] for p in periods]), np.array([p[1] for p in periods]),
                      max_periods, None, None)
        for j, i in enumerate(rows):
            out[i] = _result(cols, j)
    return [out[i] for i in range(len(items))]

