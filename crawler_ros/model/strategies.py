"""The paper's periodic strategies (gaits) as schedules.

Each gait is a list of phases; a phase holds ``epsdot = eta * direction`` for ``tau`` seconds,
with ``eta = amplitude / tau``, so every active segment changes its distortion by
``amplitude`` (the paper's ``eta tau``) per phase. Rate independence makes ``tau`` matter only
for timing.
"""

from __future__ import annotations

from .params import ModelError, finite_number
from .schedule import Schedule
from .steps import Repeat, Step

#: Phase directions per gait for N = 2 (paper, Section 5); ``sawtooth`` works for any N.
GAITS: dict[str, tuple[tuple[float, ...], ...]] = {
    "backward": ((0.0, -1.0), (1.0, 0.0), (-1.0, 1.0)),  # eq. (example)
    "forward": ((1.0, -1.0), (-1.0, 0.0), (0.0, 1.0)),  # eq. (example2), its time reverse
    "both_ways": ((1.0, 0.0), (0.0, 1.0), (-1.0, -1.0)),  # eq. (example3)
    "both_ways_reverse": ((1.0, 1.0), (0.0, -1.0), (-1.0, 0.0)),
    "sawtooth": ((1.0,), (-1.0,)),  # eps_1 up then down, the other segments held
}


def lean_phases(segments: int) -> list[tuple[float, ...]]:
    """Move one leg back at a time, front leg first, each leaning on the other N legs.

    Leg j is moved back by contracting the segment behind it (j-1) and lengthening the one
    ahead (j); the front leg only needs the contraction, the rear leg only the lengthening.
    Every segment is lengthened once and contracted once per period. Backward motion needs
    ``F- < N F+`` (MODEL.md).
    """
    phases = []
    for leg in range(segments, -1, -1):
        rate = [0.0] * segments
        if leg >= 1:
            rate[leg - 1] = -1.0
        if leg < segments:
            rate[leg] = 1.0
        phases.append(tuple(rate))
    return phases


def gait_phases(name: str, segments: int = 2) -> list[tuple[float, ...]]:
    """The phase directions of gait ``name`` for a crawler of ``segments`` segments."""
    if name == "lean":
        return lean_phases(segments)
    if name not in GAITS:
        known = ", ".join(sorted([*GAITS, "lean"]))
        raise ModelError("gait", f"unknown gait {name!r}; known: {known}")
    phases = GAITS[name]
    if name == "sawtooth":
        return [p + (0.0,) * (segments - 1) for p in phases]
    if segments != len(phases[0]):
        raise ModelError("gait", f"gait {name!r} is defined for {len(phases[0])} segments, "
                                 f"not {segments}")
    return [tuple(p) for p in phases]


def gait_steps(name: str, amplitude: float, phase_duration: float,
               segments: int = 2) -> list[Step]:
    """One period of gait ``name``: a Step per phase."""
    amplitude = finite_number("amplitude", amplitude)
    tau = finite_number("phase_duration", phase_duration)
    if amplitude <= 0.0:
        raise ModelError("amplitude", f"must be > 0, got {amplitude!r}")
    if tau <= 0.0:
        raise ModelError("phase_duration", f"must be > 0, got {tau!r}")
    eta = amplitude / tau
    return [Step(tau, tuple(eta * d for d in p)) for p in gait_phases(name, segments)]


def whole_periods(value: object) -> int:
    """A count of periods: a whole number >= 0 (else ModelError)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ModelError("periods", f"expected a whole number >= 0, got {value!r}")
    return value


def gait_schedule(name: str, amplitude: float, phase_duration: float = 1.0,
                  periods: int = 1, segments: int = 2) -> Schedule:
    """``periods`` periods of gait ``name`` as a Schedule."""
    periods = whole_periods(periods)
    body = tuple(gait_steps(name, amplitude, phase_duration, segments))
    return Schedule(segments, (Repeat(periods, body),))
