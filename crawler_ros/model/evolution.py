"""Exact, event-driven evolution of the crawler under piecewise-constant ``epsdot``.

Within one constant-rate interval the projected tension rate is constant until the tension
reaches a new face of K, so the motion is piecewise linear with finitely many events. The
integrator walks from face to face: project (``Projector``), find the first face the
tension ray meets (exact division, no time step), advance, repeat.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from .events import Event, Regime, Slip, slip_of
from .params import CrawlerParams, ModelError, finite_vector
from .polytope import Bound, StasisDomain, friction_forces
from .projection import Projection, Projector
from .schedule import Schedule, Step

#: Safety net: a constant-rate interval meets at most this many faces per leg.
MAX_EVENTS_PER_LEG = 8


@dataclass(frozen=True)
class EnergyBudget:
    """Energy accounting since the initial state: ``stored - initial + dissipated = work``."""

    initial: float
    stored: float
    dissipated: float
    work: float

    @property
    def imbalance(self) -> float:
        """``stored - initial + dissipated - work`` (zero up to round-off)."""
        return self.stored - self.initial + self.dissipated - self.work


@dataclass(frozen=True)
class CrawlerState:
    """A snapshot of the crawler."""

    time: float
    eps: tuple[float, ...]
    legs: tuple[float, ...]  # absolute leg positions
    tension: tuple[float, ...]
    friction: tuple[float, ...]  # friction force on each leg, F_j = T_{j-1} - T_j
    velocity: tuple[float, ...]  # leg velocities at the end of the last stretch of motion
    eps_rate: tuple[float, ...]  # the epsdot last applied
    regime: Regime
    energy: EnergyBudget


SegmentCallback = Callable[[float, "Crawler"], None]


class Crawler:
    """The crawler and its exact solver.

    ``eps`` defaults to zeros, ``legs`` (absolute positions) to the reference positions X_j.
    Raises ModelError if the initial tension lies outside the stasis domain.
    """

    def __init__(
        self,
        params: CrawlerParams,
        eps: Sequence[float] | None = None,
        legs: Sequence[float] | None = None,
        record_events: bool = True,
    ) -> None:
        self.params = params
        self.domain = StasisDomain(params)
        self.projector = Projector(params)
        n = params.segments
        eps0 = (0.0,) * n if eps is None else finite_vector("initial.eps", eps, n)
        legs0 = params.reference_positions if legs is None else finite_vector(
            "initial.legs", legs, n + 1)
        tension = params.tension(legs0, eps0)
        self.domain.check(tension, "initial")
        self._initial = (eps0, legs0)
        self.record_events = record_events
        self._lower = self.domain.lower
        self._upper = self.domain.upper
        self._lengths = params.rest_length
        self.reset()

    # -- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the initial state, clearing time, energy and events."""
        eps0, legs0 = self._initial
        n = self.params.segments
        self.time = 0.0
        self.eps = list(eps0)
        self.legs = list(legs0)
        self.tension = list(self.params.tension(legs0, eps0))
        self.active: tuple[Bound, ...] = self.domain.active(self.tension)
        self.slip: tuple[Slip, ...] = (Slip.STILL,) * (n + 1)
        self.velocity: tuple[float, ...] = (0.0,) * (n + 1)
        self.eps_rate: tuple[float, ...] = (0.0,) * n
        self.unique_now = True
        self.unique = True  # False once the leg motion was not unique at some moment
        self.events: list[Event] = []
        self.event_count = 0
        self.initial_energy = self.params.stored_energy(self.tension)
        self.work = 0.0
        self.dissipated = 0.0

    @property
    def regime(self) -> Regime:
        """Per-leg slip in the last stretch of motion, active faces, and uniqueness."""
        return Regime(self.slip, self.active, self.unique_now)

    @property
    def energy(self) -> EnergyBudget:
        """Stored, dissipated and actuator work since the initial state."""
        stored = self.params.stored_energy(self.tension)
        return EnergyBudget(self.initial_energy, stored, self.dissipated, self.work)

    def state(self) -> CrawlerState:
        """A snapshot of the current state."""
        return CrawlerState(
            time=self.time, eps=tuple(self.eps), legs=tuple(self.legs),
            tension=tuple(self.tension), friction=friction_forces(self.tension),
            velocity=self.velocity, eps_rate=self.eps_rate, regime=self.regime,
            energy=self.energy,
        )

    # -- evolution ---------------------------------------------------------------------------

    def advance(self, eps_rate: Sequence[float], duration: float,
                on_segment: SegmentCallback | None = None) -> None:
        """Hold ``eps_rate`` for ``duration`` seconds, exactly.

        ``on_segment(t0, crawler)`` is called after each stretch of constant motion (between
        events), with the stretch's start time.
        """
        rate = tuple(float(e) for e in eps_rate)
        n = self.params.segments
        if len(rate) != n or not all(math.isfinite(e) for e in rate):
            raise ModelError("eps_rate", f"expected {n} finite values, got {tuple(eps_rate)}")
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ModelError("duration", f"must be finite and >= 0, got {duration!r}")
        self.eps_rate = rate
        if duration == 0.0:
            return
        remaining = float(duration)
        lower, upper, lengths = self._lower, self._upper, self._lengths
        project = self.projector.project
        tension, legs, eps = self.tension, self.legs, self.eps
        n1 = n + 1
        for _ in range(MAX_EVENTS_PER_LEG * n1 + 2):
            proj: Projection = project(self.active, rate)
            active = list(proj.active)
            # the first face the tension ray meets: F_j(t) = F_j + t w_j
            hit_time = math.inf
            hits: list[int] = []
            w = proj.rates
            prev = 0.0
            for j in range(n1):
                t_next = tension[j] if j < n else 0.0
                if active[j] == Bound.NONE:
                    wj = w[j]
                    fj = prev - t_next
                    if wj > 0.0:
                        dt = (upper[j] - fj) / wj
                        bound = Bound.BACKWARD
                    elif wj < 0.0:
                        dt = (lower[j] - fj) / wj
                        bound = Bound.FORWARD
                    else:
                        prev = t_next
                        continue
                    if dt < 0.0:
                        dt = 0.0
                    if dt < hit_time * (1.0 - 1e-12):
                        hit_time = dt
                        hits = [j * 2 + (bound == Bound.BACKWARD)]
                    elif dt <= hit_time * (1.0 + 1e-12):
                        hits.append(j * 2 + (bound == Bound.BACKWARD))
                prev = t_next
            step = hit_time if hit_time <= remaining else remaining
            if step > 0.0:
                self._set_slip(proj)
                self._move(proj, rate, step, tension, legs, eps, lengths)
                if on_segment is not None:
                    on_segment(self.time - step, self)
            remaining -= step
            if hit_time > step or (hit_time == math.inf):
                self.active = tuple(active)
                return
            for h in hits:
                active[h // 2] = Bound.BACKWARD if h % 2 else Bound.FORWARD
            self.active = tuple(active)
            if remaining <= 0.0:
                # the interval ends on a face: settle the slip state the new face implies
                return
        raise RuntimeError(  # pragma: no cover - bounded by the geometry of K
            f"more than {MAX_EVENTS_PER_LEG} face contacts per leg in one interval")

    def _set_slip(self, proj: Projection) -> None:
        slip = tuple(slip_of(v) for v in proj.udot)
        if slip != self.slip:
            self.event_count += sum(1 for a, b in zip(self.slip, slip) if a != b)
            if self.record_events:
                t = self.time
                self.events.extend(
                    Event(t, j, a, b) for j, (a, b) in enumerate(zip(self.slip, slip)) if a != b)
            self.slip = slip
        self.velocity = proj.udot
        self.unique_now = proj.unique
        if not proj.unique:
            self.unique = False

    def _move(self, proj: Projection, rate: tuple[float, ...], step: float,
              tension: list[float], legs: list[float], eps: list[float],
              lengths: Sequence[float]) -> None:
        work = 0.0
        for i, (td, e) in enumerate(zip(proj.tdot, rate)):
            t0 = tension[i]
            t1 = t0 + td * step
            work -= lengths[i] * e * (t0 + t1)
            tension[i] = t1
            eps[i] += e * step
        for j, v in enumerate(proj.udot):
            if v != 0.0:
                legs[j] += v * step
        self.work += 0.5 * work * step
        self.dissipated += proj.dissipation * step
        self.time += step

    def run(self, steps: Schedule | Iterable[Step],
            on_step: Callable[[Step, Crawler], None] | None = None,
            on_segment: SegmentCallback | None = None) -> CrawlerState:
        """Play every step of a schedule; return the final state."""
        for step in steps.steps() if isinstance(steps, Schedule) else steps:
            self.advance(step.eps_rate, step.duration, on_segment)
            if on_step is not None:
                on_step(step, self)
        return self.state()
