"""Periodic runs: a gait's period played until the motion repeats, for parameter sweeps.

Over one period the motion is a piecewise-affine map of the state (eps, legs up to a
translation). ``run_periodic`` plays whole periods inside the compiled solver
(``Solver.periodic`` in ``_kernel.c``) until the state after period p equals the state after
period p - 1 up to a common translation of the legs (relative tolerance ``PERIODIC_TOL``), or
``max_periods`` is reached, and measures the last period. One C call per point: the Python
cost per point is the solver's construction.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from dataclasses import dataclass

from .evolution import new_solver
from .params import CrawlerParams, ModelError, finite_vector
from .polytope import StasisDomain
from .schedule import Step

#: The state after two consecutive periods agrees to this (relative) tolerance: periodic.
PERIODIC_TOL = 1e-12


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


def _columns(period: Sequence[Step], segments: int) -> tuple[array, array]:  # type: ignore[type-arg]
    if not period:
        raise ModelError("period", "is empty")
    durations, rates = array("d"), array("d")
    for i, step in enumerate(period):
        if not isinstance(step, Step):
            raise ModelError(f"period[{i}]", f"expected a Step, got {type(step).__name__}")
        if len(step.eps_rate) != segments:
            raise ModelError(f"period[{i}].eps_rate",
                             f"expected {segments} values, got {len(step.eps_rate)}")
        durations.append(step.duration)
        rates.extend(step.eps_rate)
    return durations, rates


def run_periodic(params: CrawlerParams, period: Sequence[Step], max_periods: int,
                 eps0: Sequence[float] | None = None,
                 legs0: Sequence[float] | None = None) -> PeriodicResult:
    """Play ``period`` until the motion is periodic or ``max_periods`` periods have run.

    ``eps0``/``legs0`` set the initial state (zeros and the reference positions by default);
    its tension must lie in the stasis domain. Raises ModelError on bad input.
    """
    if isinstance(max_periods, bool) or not isinstance(max_periods, int) or max_periods < 1:
        raise ModelError("max_periods", f"expected a whole number >= 1, got {max_periods!r}")
    n = params.segments
    durations, rates = _columns(period, n)
    eps = (0.0,) * n if eps0 is None else finite_vector("eps0", eps0, n)
    legs = params.reference_positions if legs0 is None else finite_vector("legs0", legs0, n + 1)
    domain = StasisDomain(params)
    tension = params.tension(legs, eps)
    domain.check(tension, "initial")
    solver = new_solver(params)
    solver.record = False
    solver.reset(eps, legs, tension, domain.active(tension))
    runs, at, displacement, events, dissipated = solver.periodic(durations, rates, max_periods,
                                                                 PERIODIC_TOL)
    stroke = sum(abs(r) * s.duration for s in period for r in s.eps_rate)
    return PeriodicResult(displacement, at is not None, at, events, dissipated, stroke,
                          solver.unique, runs)


def run_periodic_many(items: Sequence[tuple[CrawlerParams, Sequence[Step]]],
                      max_periods: int) -> list[PeriodicResult]:
    """``run_periodic`` for each ``(params, period)``, from the default initial state."""
    return [run_periodic(params, period, max_periods) for params, period in items]
