"""Exact, event-driven evolution of the crawler under piecewise-constant ``epsdot``.

Within one constant-rate interval the projected tension rate is constant until the tension
reaches a new face of K, so the motion is piecewise linear with finitely many events. The
integrator walks from face to face: project (``cr_project()`` in ``csrc/projection.c``,
see ``projection``), find the first face the tension ray meets (exact division, no time
step), advance, repeat (``cr_advance()`` in ``csrc/evolution.c``). ``Crawler`` is the
binding: it validates inputs, owns the parameters and the stasis domain, and keeps its state
in one compiled ``Solver`` made once per crawler (and per ``reconfigure``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from itertools import islice
from typing import TYPE_CHECKING

from . import kernel
from .events import EventLog, Regime
from .params import LARGEST, CrawlerParams, ModelError
from .polytope import StasisDomain, check_tension, friction_forces, initial_state
from .schedule import Schedule
from .steps import Step

if TYPE_CHECKING:
    from ._kernel import Solver

#: Safety net: a constant-rate interval meets at most this many faces per leg.
MAX_EVENTS_PER_LEG = 8
#: After an event, a leg whose friction force is this close (relative to the largest
#: friction bound) to a bound is on that face: coincident contacts are found together.
#: Above round-off (hundreds of ulps), below any distance the inputs can create.
SNAP = 1e-13
#: Contacts whose times agree to this relative precision happen together.
TIE = 1e-13
#: Progress is reported (and Ctrl-C honoured) every this many intervals.
BATCH = 4096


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


#: The arguments of the compiled ``Solver`` (and ``set_model``): a, k, L, F+, F- per segment
#: or leg, the snap tolerance, the tie break, the contacts per leg.
SolverModel = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], tuple[float, ...],
                    tuple[float, ...], float, float, int]


def solver_model(params: CrawlerParams) -> SolverModel:
    """The arguments of ``_kernel.Solver`` (and ``set_model``) for ``params``."""
    return (params.spring, params.stiffness, params.rest_length, params.friction_forward,
            params.friction_backward, SNAP * params.force_scale, TIE, MAX_EVENTS_PER_LEG)


def new_solver(params: CrawlerParams) -> Solver:
    """A compiled solver for ``params`` (KernelMissingError if it was not built)."""
    kernel.require()
    return kernel.compiled.Solver(*solver_model(params))


class Crawler:
    """The crawler and its exact solver.

    ``eps`` defaults to zeros, ``legs`` (absolute positions) to the reference positions X_j.
    Raises ModelError if the initial tension lies outside the stasis domain, KernelMissingError
    (a ModelError) if the compiled solver was not built. ``record_events`` keeps every slip
    event (as columns, see ``events``); ``event_count`` counts them either way.
    """

    def __init__(
        self,
        params: CrawlerParams,
        eps: Sequence[float] | None = None,
        legs: Sequence[float] | None = None,
        record_events: bool = True,
    ) -> None:
        domain = StasisDomain(params)
        self._initial = initial_state(params, eps, legs)
        self._solver = new_solver(params)
        self._solver.record = record_events
        self.params, self.domain = params, domain
        self._n = params.segments
        self._rate_limit = LARGEST / max(1.0, *params.stiffness)
        self.reset()

    # -- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the initial state, clearing time, energy and events."""
        eps0, legs0 = self._initial
        tension = self.params.tension(legs0, eps0)
        self._solver.reset(eps0, legs0, tension, self.domain.active(tension))
        self.initial_energy = self.params.stored_energy(tension)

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
        tension = params.tension(self.legs, self.eps)
        check_tension(params, tension, "parameters")
        initial = initial_state(params, eps, legs)
        if dry_run:
            return
        domain = StasisDomain(params)
        old = self.params.stored_energy(self.tension)
        self._solver.set_model(*solver_model(params))
        self._solver.set_tension(tension, domain.active(tension))
        self.params, self.domain, self._initial = params, domain, initial
        self._rate_limit = LARGEST / max(1.0, *params.stiffness)
        self.initial_energy += params.stored_energy(tension) - old

    # the state lives in the solver; these read it (lists and tuples are fresh copies)
    time = property(lambda self: self._solver.time, doc="seconds since reset")
    eps = property(lambda self: self._solver.eps, doc="eps_i (a new list)")
    legs = property(lambda self: self._solver.legs, doc="absolute leg positions (a new list)")
    tension = property(lambda self: self._solver.tension, doc="T_i (a new list)")
    velocity = property(lambda self: self._solver.velocity,
                        doc="leg velocities in the last stretch of motion")
    eps_rate = property(lambda self: self._solver.eps_rate, doc="the epsdot last applied")
    active = property(lambda self: self._solver.active,
                      doc="per leg, the Bound (face of K) it sits on")
    slip = property(lambda self: self._solver.slip, doc="per leg, its Slip in the last stretch")
    unique_now = property(lambda self: self._solver.unique_now,
                          doc="False while the leg motion is not unique")
    unique = property(lambda self: self._solver.unique,
                      doc="False once the leg motion was not unique at some moment")
    event_count = property(lambda self: self._solver.event_count,
                           doc="slip events since reset (recorded or not)")
    work = property(lambda self: self._solver.work, doc="actuator work since reset")
    dissipated = property(lambda self: self._solver.dissipated,
                          doc="energy dissipated by friction since reset")

    @property
    def record_events(self) -> bool:
        """True if slip events are kept (``events``); the count is kept either way."""
        return bool(self._solver.record)

    @record_events.setter
    def record_events(self, value: bool) -> None:
        self._solver.record = bool(value)

    @property
    def events(self) -> EventLog:
        """The recorded slip events (a live view; ``.columns()`` for numpy arrays)."""
        return EventLog(self._solver)

    @property
    def regime(self) -> Regime:
        """Per-leg slip in the last stretch of motion, active faces, and uniqueness."""
        return Regime(self.slip, self.active, self.unique_now)

    @property
    def energy(self) -> EnergyBudget:
        """Stored, dissipated and actuator work since the initial state."""
        s = self._solver
        stored = self.params.stored_energy(s.tension)
        return EnergyBudget(self.initial_energy, stored, s.dissipated, s.work)

    def state(self) -> CrawlerState:
        """A snapshot of the current state."""
        tension = tuple(self.tension)
        return CrawlerState(
            time=self.time, eps=tuple(self.eps), legs=tuple(self.legs),
            tension=tension, friction=friction_forces(tension),
            velocity=self.velocity, eps_rate=self.eps_rate, regime=self.regime,
            energy=self.energy,
        )

    # -- evolution ---------------------------------------------------------------------------

    def _segment_hook(self, on_segment: SegmentCallback | None) -> Callable[[float], None] | None:
        if on_segment is None:
            return None
        return lambda t0: on_segment(t0, self)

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
        limit = self._rate_limit
        if len(rate) != n or not all(-limit <= r <= limit for r in rate):
            raise ModelError("eps_rate", f"expected {n} finite values, |eps_rate| * stiffness "
                                         f"at most 1e150, got {rate}")
        if not 0.0 <= duration <= LARGEST:
            raise ModelError("duration", f"must be finite, >= 0 and <= 1e150, got {duration!r}")
        self._solver.advance(rate, float(duration), self._segment_hook(on_segment))

    def run(self, steps: Schedule | Iterable[Step],
            on_step: Callable[[Step, Crawler], None] | None = None,
            on_segment: SegmentCallback | None = None,
            on_progress: Callable[[int], None] | None = None) -> CrawlerState:
        """Play every step of a schedule; return the final state.

        ``on_step(step, crawler)`` after each step, ``on_segment`` after each stretch of
        constant motion, ``on_progress(steps_done)`` every ``BATCH`` steps. A schedule's
        repeats are expanded inside the solver. Ctrl-C (KeyboardInterrupt) stops the run
        between two steps, the state left consistent.
        """
        hook = self._segment_hook(on_segment)
        if on_step is not None:
            self._run_each(steps.steps() if isinstance(steps, Schedule) else steps, on_step,
                           hook, on_progress)
        elif isinstance(steps, Schedule):
            self._check_segments(steps)
            durations, rates, ops = steps.program()
            played, _ = self._solver.run_program(durations, rates, ops, on_progress, BATCH, -1,
                                                 hook)
            if on_progress is not None:
                on_progress(played)
        elif isinstance(steps, (list, tuple)):
            self._run_list(steps, 0, on_progress, hook)
            if on_progress is not None:
                on_progress(len(steps))
        else:
            done, todo = 0, iter(steps)
            while batch := list(islice(todo, BATCH)):
                self._run_list(batch, done, None, hook)
                done += len(batch)
                if on_progress is not None:
                    on_progress(done)
        return self.state()

    def _check_segments(self, schedule: Schedule) -> None:
        if schedule.segments != self._n:
            raise ModelError("schedule", f"made for {schedule.segments} segments, the crawler "
                                         f"has {self._n}")

    def _run_list(self, steps: Sequence[Step], offset: int,
                  on_progress: Callable[[int], None] | None,
                  hook: Callable[[float], None] | None) -> None:
        played, bad = self._solver.run_steps(steps, on_progress, BATCH, hook)
        if bad:
            raise ModelError("eps_rate", f"step {offset + played}: expected {self._n} values, "
                                         f"got {steps[played].eps_rate}")

    def _run_each(self, steps: Iterable[Step], on_step: Callable[[Step, Crawler], None],
                  hook: Callable[[float], None] | None,
                  on_progress: Callable[[int], None] | None) -> None:
        advance, n = self._solver.advance, self._n
        for done, step in enumerate(steps, 1):
            if len(step.eps_rate) != n:  # Steps are validated, except for their length
                raise ModelError("eps_rate", f"step {done - 1}: expected {n} values, "
                                             f"got {step.eps_rate}")
            advance(step.eps_rate, step.duration, hook)
            on_step(step, self)
            if on_progress is not None and done % BATCH == 0:
                on_progress(done)

