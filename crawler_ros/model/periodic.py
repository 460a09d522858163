"""Periodic runs: a gait's period played until the motion repeats, for parameter sweeps.

Over one period the motion is a piecewise-affine map of the state (eps, legs up to a
translation). The compiled solver plays whole periods (``run_periods`` in ``_kernel.c``)
until the state after period p equals the state after period p - 1 up to a common
translation of the legs, or ``max_periods`` is reached, and measures the last period.

**The periodicity test** (unchanged by the batch). Shapes ``z_i = u_{i+1} - u_i`` are compared
relative to the body length, tensions relative to the largest friction bound, ``eps`` as they
are; each pair must agree to ``PERIODIC_TOL`` relative to ``max(1, |a|, |b|)`` of the scaled
values. It is a test on the *state*, not on the displacement. A state that repeats exactly
(most gaits, after 1-3 periods) gives exactly the periodic orbit's displacement. A gait that
settles geometrically (docs/model.md, "Once periodic": the period map contracts the state
difference by a ratio rho < 1 each period) is declared periodic at the first period whose
state differs from the previous one by at most ``PERIODIC_TOL`` (scaled); it is then within
about ``PERIODIC_TOL * rho / (1 - rho)`` of the periodic orbit, and the displacement reported (that
of the last period) is the orbit's plus a leftover of the same order times the body length:
about 1e-12 for the halving settlers (rho = 1/2), where the orbit's own displacement is 0.
The test cannot see rho: a map contracting very slowly (rho near 1) would be declared
periodic while its displacement still drifts by more than that. Readers that need an exact
zero treat ``|displacement| <= 1e-9 L`` as no motion (the atlas does).

``run_periodic_batch`` runs M crawlers of one N in one C call (parameters as columns,
validated here with numpy); ``run_periodic`` and ``run_periodic_many`` are thin wrappers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from . import kernel
from .evolution import MAX_EVENTS_PER_LEG, SNAP, TIE
from .params import LARGEST, CrawlerParams, ModelError, finite_vector
from .polytope import DOMAIN_TOL, StasisDomain
from .steps import Step

if TYPE_CHECKING:  # numpy is imported by the functions that run, as elsewhere in the
    import numpy as np  # model: `import crawler_ros.model` stays light for nodes and the CLI

#: The state after two consecutive periods agrees to this (relative) tolerance: periodic.
PERIODIC_TOL = 1e-12

#: The result columns of ``run_periodic_batch`` (``periods_to_periodic`` is -1 for never).
COLUMNS = ("displacement_per_period", "periodic", "periods_to_periodic", "events_per_period",
           "dissipated_per_period", "stroke_per_period", "unique", "periods_run")


@dataclass(frozen=True)
class PeriodicResult:
    """What one period does, once the motion is periodic (else: over the last period run)."""

    displacement_per_period: float  # mean over legs
    periodic: bool
    periods_to_periodic: int | None  # first p: state after p == state after p - 1
    events_per_period: int
    dissipated_per_period: float
    stroke_per_period: float  # total variation of eps over a period, summed over segments
    unique: bool  # no stretch of the whole run had a non-unique leg motion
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
    columns. Only detection: the message comes from CrawlerParams itself."""
    import numpy as np

    small = 1.0 / LARGEST
    with np.errstate(all="ignore"):
        a = k / length
        ok = (np.isfinite(k) & np.isfinite(length) & (k > 0) & (length > 0)
              & (k <= LARGEST) & (length <= LARGEST) & (a >= small) & (a <= LARGEST)).all(1)
        ok &= ((fp >= small) & (fp <= LARGEST) & (fm >= small) & (fm <= LARGEST)).all(1)
    return np.flatnonzero(~ok)


def _refuse_row(i: int, k: np.ndarray, length: np.ndarray, fp: np.ndarray,
                fm: np.ndarray) -> None:
    try:
        CrawlerParams(k[i].tolist(), length[i].tolist(), fp[i].tolist(), fm[i].tolist())
    except ModelError as e:
        raise ModelError(f"points[{i}].{e.field}", e.reason) from None
    raise ModelError(f"points[{i}]", "parameters out of range")  # not reached


def run_periodic_batch(stiffness: Any, rest_length: Any, friction_forward: Any,
                       friction_backward: Any, durations: Any, rates: Any, max_periods: int,
                       eps0: Any = None, legs0: Any = None) -> dict[str, np.ndarray]:
    """Run M crawlers of N segments, each until periodic or ``max_periods``, in one C call.

    ``stiffness``, ``rest_length``: [M, N]; ``friction_forward``, ``friction_backward``:
    [M, N + 1]; the period: ``durations`` [P] and ``rates`` [P, N] shared by every point, or
    [M, P] and [M, P, N] per point; ``eps0`` [M, N] and ``legs0`` [M, N + 1] the initial
    states (zeros and the reference positions by default; the tension must lie in K). The
    parameters obey ``CrawlerParams``'s rules. Returns the numpy columns ``COLUMNS`` of M
    rows, bit-identical to ``run_periodic`` point by point. Raises ModelError on bad input.
    """
    import numpy as np

    max_periods = _whole_periods(max_periods)
    k = _column("stiffness", stiffness, 2)
    length = _column("rest_length", rest_length, 2)
    fp = _column("friction_forward", friction_forward, 2)
    fm = _column("friction_backward", friction_backward, 2)
    m, n = k.shape
    if n < 1:
        raise ModelError("stiffness", "need at least one segment")
    for field, a, width in (("rest_length", length, n), ("friction_forward", fp, n + 1),
                            ("friction_backward", fm, n + 1)):
        if a.shape != (m, width):
            raise ModelError(field, f"expected shape ({m}, {width}), got {a.shape}")
    bad = _bad_rows(k, length, fp, fm)
    if bad.size:
        _refuse_row(int(bad[0]), k, length, fp, fm)
    per_point = np.ndim(durations) == 2
    d = _column("durations", durations, 2 if per_point else 1)
    r = _column("rates", rates, 3 if per_point else 2)
    steps = d.shape[-1]
    if steps < 1:
        raise ModelError("durations", "the period is empty")
    want = (m, steps, n) if per_point else (steps, n)
    if d.shape != want[:-1] or r.shape != want:
        raise ModelError("rates", f"expected shape {want} with durations {want[:-1]}, got "
                                  f"{r.shape} and {d.shape}")
    if not (np.isfinite(d).all() and (d >= 0).all()):
        raise ModelError("durations", "must be finite and >= 0")
    if not np.isfinite(r).all():
        raise ModelError("rates", "must be finite")
    starts = []
    for field, a, width in (("eps0", eps0, n), ("legs0", legs0, n + 1)):
        if a is not None:
            a = _column(field, a, 2)
            if a.shape != (m, width):
                raise ModelError(field, f"expected shape ({m}, {width}), got {a.shape}")
            if not np.isfinite(a).all():
                raise ModelError(field, "must be finite")
        starts.append(a)
    return _solve(k, length, fp, fm, d, r, max_periods, starts[0], starts[1])


def _solve(k: np.ndarray, length: np.ndarray, fp: np.ndarray, fm: np.ndarray, d: np.ndarray,
           r: np.ndarray, max_periods: int, eps0: np.ndarray | None,
           legs0: np.ndarray | None) -> dict[str, np.ndarray]:
    """The C call on validated float64 columns (C-contiguous, shapes checked)."""
    import numpy as np

    m, steps = len(k), d.shape[-1]
    _check_finite(k, length, d, r, max_periods)
    out_f = np.zeros((3, m))
    out_i = np.zeros((5, m), dtype=np.int64)
    if m:
        solver = kernel.require().Solver(k[0] / length[0], k[0], length[0], fp[0], fm[0],
                                         SNAP, TIE, MAX_EVENTS_PER_LEG)
        solver.periodic_batch(k, length, fp, fm, d, r, steps, d.ndim == 2, max_periods,
                              PERIODIC_TOL, SNAP, DOMAIN_TOL, TIE, MAX_EVENTS_PER_LEG,
                              eps0, legs0, out_f, out_i)
        outside = np.flatnonzero(out_i[4])
        if outside.size:
            _refuse_start(int(outside[0]), m, k, length, fp, fm, [eps0, legs0])
    at = out_i[1]
    return {"displacement_per_period": out_f[0], "periodic": at >= 0,
            "periods_to_periodic": at, "events_per_period": out_i[2],
            "dissipated_per_period": out_f[1], "stroke_per_period": out_f[2],
            "unique": out_i[3].astype(bool), "periods_run": out_i[0]}


def _check_finite(k: np.ndarray, length: np.ndarray, d: np.ndarray, r: np.ndarray,
                  max_periods: int) -> None:
    """Refuse points whose run could leave float64's range, by ``scenario.check_finite`` (the
    home of those limits: rates times stiffness, strokes times length, total duration) on
    ``max_periods`` periods; numpy only picks the rows that come near them (a factor 4)."""
    import numpy as np

    big = LARGEST / 4
    if not len(k):
        return
    # the whole batch at once first: the usual case, a few reductions
    rate, period = float(np.abs(r).max()), float(d.sum(axis=-1).max()) * max_periods
    if (rate * max(float(k.max()), 1.0) <= big and period <= big
            and rate * period * k.shape[1] * max(float(length.max()), 1.0) <= big):
        return
    per_point = d.ndim == 2
    rmax = np.abs(r).max(axis=(-2, -1))
    duration = d.sum(axis=-1) * max_periods
    travel = (np.abs(r) * d[..., None]).sum(axis=(-2, -1)) * max_periods
    near = ((rmax * np.maximum(k.max(axis=1), 1.0) > big) | (duration > big)
            | (travel * np.maximum(length.max(axis=1), 1.0) > big))
    rows = np.flatnonzero(near)
    if not rows.size:
        return
    from .scenario import check_finite
    from .schedule import Schedule
    from .steps import Repeat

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
    import numpy as np

    if not period:
        raise ModelError("period", "is empty")
    for i, step in enumerate(period):
        if not isinstance(step, Step):
            raise ModelError(f"period[{i}]", f"expected a Step, got {type(step).__name__}")
        if len(step.eps_rate) != segments:
            raise ModelError(f"period[{i}].eps_rate",
                             f"expected {segments} values, got {len(step.eps_rate)}")
    return (np.array([s.duration for s in period]),
            np.array([s.eps_rate for s in period], dtype=np.float64).reshape(len(period),
                                                                           segments))


def _result(cols: dict[str, np.ndarray], i: int) -> PeriodicResult:
    at = int(cols["periods_to_periodic"][i])
    return PeriodicResult(float(cols["displacement_per_period"][i]), at >= 0,
                          at if at >= 0 else None, int(cols["events_per_period"][i]),
                          float(cols["dissipated_per_period"][i]),
                          float(cols["stroke_per_period"][i]), bool(cols["unique"][i]),
                          int(cols["periods_run"][i]))


def _params_columns(group: Sequence[CrawlerParams]) -> tuple[np.ndarray, ...]:
    import numpy as np

    return tuple(np.array([getattr(p, f) for p in group]) for f in
                 ("stiffness", "rest_length", "friction_forward", "friction_backward"))


def run_periodic(params: CrawlerParams, period: Sequence[Step], max_periods: int,
                 eps0: Sequence[float] | None = None,
                 legs0: Sequence[float] | None = None) -> PeriodicResult:
    """Play ``period`` until the motion is periodic or ``max_periods`` periods have run.

    ``eps0``/``legs0`` set the initial state (zeros and the reference positions by default);
    its tension must lie in the stasis domain. Raises ModelError on bad input.
    """
    import numpy as np

    max_periods = _whole_periods(max_periods)
    n = params.segments
    durations, rates = _columns(period, n)  # Steps are validated: finite, durations >= 0
    e = None if eps0 is None else np.array([finite_vector("eps0", eps0, n)])
    legs = None if legs0 is None else np.array([finite_vector("legs0", legs0, n + 1)])
    # CrawlerParams are validated: straight to the C call
    return _result(_solve(*_params_columns([params]), durations, rates, max_periods, e, legs),
                   0)


def run_periodic_many(items: Sequence[tuple[CrawlerParams, Sequence[Step]]],
                      max_periods: int) -> list[PeriodicResult]:
    """``run_periodic`` for each ``(params, period)``, from the default initial state.

    Points are grouped by N and period length, one batch call per group."""
    import numpy as np

    max_periods = _whole_periods(max_periods)
    groups: dict[tuple[int, int], list[int]] = {}
    for i, (params, period) in enumerate(items):
        groups.setdefault((params.segments, len(period)), []).append(i)
    out: list[PeriodicResult | None] = [None] * len(items)
    for (n, _), rows in groups.items():
        periods = [_columns(items[i][1], n) for i in rows]
        cols = _solve(*_params_columns([items[i][0] for i in rows]),  # validated params
                      np.array([p[0] for p in periods]), np.array([p[1] for p in periods]),
                      max_periods, None, None)
        for j, i in enumerate(rows):
            out[i] = _result(cols, j)
    return out  # type: ignore[return-value]
