"""Oracle: exact, event-driven evolution of the crawler under piecewise-constant ``epsdot``.

Within one constant-rate interval the projected tension rate is constant until the tension
reaches a new face of K, so the motion is piecewise linear with finitely many events. The
integrator walks from face to face: project (``Projector``), find the first face the
tension ray meets (exact division, no time step), advance, repeat.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence

from crawler_ros.model.events import Event, Regime, Slip
from crawler_ros.model.evolution import MAX_EVENTS_PER_LEG, SNAP, TIE, EnergyBudget
from crawler_ros.model.params import CrawlerParams, ModelError, finite_vector
from crawler_ros.model.polytope import Bound, StasisDomain
from crawler_ros.model.schedule import Schedule, Step

from .projection import Projector

SegmentCallback = Callable[[float, "OracleCrawler"], None]


def _initial_state(params: CrawlerParams, domain: StasisDomain, eps: Sequence[float] | None,
                   legs: Sequence[float] | None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Validated initial ``(eps, legs)``: zeros and X_j by default, tension inside K."""
    n = params.segments
    eps0 = (0.0,) * n if eps is None else finite_vector("initial.eps", eps, n)
    legs0 = params.reference_positions if legs is None else finite_vector(
        "initial.legs", legs, n + 1)
    domain.check(params.tension(legs0, eps0), "initial")
    return eps0, legs0


class OracleCrawler:
    """The crawler and the oracle's exact solver (the same observable attributes as Crawler).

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
        domain = StasisDomain(params)
        self._initial = _initial_state(params, domain, eps, legs)
        self._max_contacts = MAX_EVENTS_PER_LEG * params.legs + 2
        self._use(params, domain)
        self.record_events = record_events
        self._n = params.segments
        self._transitions: dict[tuple[tuple[Slip, ...], tuple[Slip, ...]], tuple[int, ...]] = {}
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

    def reconfigure(self, params: CrawlerParams, eps: Sequence[float] | None = None,
                    legs: Sequence[float] | None = None, dry_run: bool = False) -> None:
        """Swap in new parameters (same N), keeping the current legs and distortions.

        The tension is recomputed from them and must lie in the new stasis domain, else
        ModelError and nothing changes. The jump in stored energy is booked into
        ``initial_energy`` so that the energy balance still holds. ``eps`` and ``legs`` set
        the initial state used by ``reset`` (None keeps the defaults). ``dry_run`` only checks.
        """
        if params.segments != self.params.segments:
            raise ModelError("stiffness", f"the number of segments is fixed at "
                                          f"{self.params.segments} while running")
        domain = StasisDomain(params)
        tension = params.tension(self.legs, self.eps)
        domain.check(tension, "parameters")
        initial = _initial_state(params, domain, eps, legs)
        if dry_run:
            return
        old = self.params.stored_energy(self.tension)
        self._use(params, domain)
        self._initial = initial
        self.tension[:] = tension
        self.active = domain.active(tension)
        self.initial_energy += params.stored_energy(tension) - old

    def _use(self, params: CrawlerParams, domain: StasisDomain) -> None:
        """Adopt ``params`` and what the solver derives from them."""
        self.params, self.domain, self.projector = params, domain, Projector(params)
        self._snap_tol = SNAP * params.force_scale
        self._lower, self._upper = domain.lower, domain.upper

    @property
    def regime(self) -> Regime:
        """Per-leg slip in the last stretch of motion, active faces, and uniqueness."""
        return Regime(self.slip, self.active, self.unique_now)

    @property
    def energy(self) -> EnergyBudget:
        """Stored, dissipated and actuator work since the initial state."""
        stored = self.params.stored_energy(self.tension)
        return EnergyBudget(self.initial_energy, stored, self.dissipated, self.work)

    # -- evolution ---------------------------------------------------------------------------

    def advance(self, eps_rate: Sequence[float], duration: float,
                on_segment: SegmentCallback | None = None) -> None:
        """Hold ``eps_rate`` for ``duration`` seconds, exactly.

        ``on_segment(t0, crawler)`` is called after each stretch of constant motion (between
        events), with the stretch's start time.
        """
        n = self._n
        try:
            rate = tuple(map(float, eps_rate))
        except (TypeError, ValueError):
            raise ModelError("eps_rate", f"expected {n} numbers, got {eps_rate!r}") from None
        if len(rate) != n or not all(map(math.isfinite, rate)):
            raise ModelError("eps_rate", f"expected {n} finite values, got {rate}")
        if not (duration >= 0.0 and math.isfinite(duration)):
            raise ModelError("duration", f"must be finite and >= 0, got {duration!r}")
        self._advance(rate, float(duration), on_segment)

    def _advance(self, rate: tuple[float, ...], duration: float,
                 on_segment: SegmentCallback | None) -> None:
        """``advance`` without the input checks (``rate``: N finite floats)."""
        n = self._n
        self.eps_rate = rate
        if duration == 0.0:
            return
        remaining = duration
        project = self.projector.project
        tension, legs, eps = self.tension, self.legs, self.eps
        for _ in range(self._max_contacts):
            proj = project(self.active, rate)
            # the first face the tension ray meets: F_j(t) = F_j + t w_j reaches a bound
            hit_time = math.inf
            hits: list[tuple[int, Bound]] = []
            for j, wj, bound, face in proj.approaching:
                fj = (tension[j - 1] if j else 0.0) - (tension[j] if j < n else 0.0)
                dt = (bound - fj) / wj
                if dt < 0.0:  # already on (round-off beyond) the bound
                    dt = 0.0
                if dt < hit_time * (1.0 - TIE):
                    hit_time = dt
                    hits = [(j, face)]
                elif dt <= hit_time * (1.0 + TIE):
                    hits.append((j, face))
            step = hit_time if hit_time <= remaining else remaining
            if step > 0.0:
                if proj.slip != self.slip:
                    self._record_slip(proj.slip)
                self.velocity = proj.udot
                self.unique_now = proj.unique
                if not proj.unique:
                    self.unique = False
                work = 0.0
                for i, c, td in proj.power:
                    t0 = tension[i]
                    work += c * (t0 + 0.5 * td * step)
                    tension[i] = t0 + td * step
                    eps[i] += rate[i] * step
                for j, v in proj.moving:
                    legs[j] += v * step
                self.work += work * step
                self.dissipated += proj.dissipation * step
                self.time += step
                if on_segment is not None:
                    on_segment(self.time - step, self)
            remaining -= step
            if hit_time > step:
                self.active = proj.active
                return
            active = list(proj.active)
            for j, face in hits:
                active[j] = face
            self._snap(active, tension)
            self.active = tuple(active)
            if remaining <= 0.0:
                return  # the interval ends on a new face
        raise RuntimeError(  # pragma: no cover - bounded by the geometry of K
            f"more than {MAX_EVENTS_PER_LEG} face contacts per leg in one interval")

    def _snap(self, active: list[Bound], tension: Sequence[float]) -> None:
        """Put on its face every leg whose friction force is on a bound (within SNAP).

        Contacts that coincide in exact arithmetic (a vertex of K) arrive a few ulps apart
        in floating point; going by time alone, one of them can be missed, and with it the
        non-uniqueness at a degenerate vertex. Going by position catches them all, including
        a leg whose force sits on its bound without moving toward it.
        """
        snap = self._snap_tol
        lower, upper = self._lower, self._upper
        prev = 0.0
        n = len(tension)
        for j in range(n + 1):
            nxt = tension[j] if j < n else 0.0
            if not active[j]:
                f = prev - nxt
                if abs(f - lower[j]) <= snap:
                    active[j] = Bound.FORWARD
                elif abs(f - upper[j]) <= snap:
                    active[j] = Bound.BACKWARD
            prev = nxt

    def _record_slip(self, slip: tuple[Slip, ...]) -> None:
        key = (self.slip, slip)
        changed = self._transitions.get(key)
        if changed is None:  # few distinct transitions recur: remember which legs change
            changed = tuple(j for j, (a, b) in enumerate(zip(self.slip, slip)) if a != b)
            if len(self._transitions) < 4096:
                self._transitions[key] = changed
        self.event_count += len(changed)
        if self.record_events:
            t = self.time
            self.events.extend(Event(t, j, self.slip[j], slip[j]) for j in changed)
        self.slip = slip

    def run(self, steps: Schedule | Iterable[Step],
            on_step: Callable[[Step, OracleCrawler], None] | None = None,
            on_segment: SegmentCallback | None = None,
            on_progress: Callable[[int], None] | None = None) -> None:
        """Play every step of a schedule.

        ``on_step(step, crawler)`` after each step, ``on_segment`` after each stretch of
        constant motion, ``on_progress(steps_done)`` after each step.
        """
        todo = iter(steps.steps() if isinstance(steps, Schedule) else steps)
        n = self._n
        for done, step in enumerate(todo, 1):
            if len(step.eps_rate) != n:  # Steps are validated, except for their length
                raise ModelError("eps_rate", f"expected {n} values, got {step.eps_rate}")
            self._advance(step.eps_rate, step.duration, on_segment)
            if on_step is not None:
                on_step(step, self)
            if on_progress is not None:
                on_progress(done)
