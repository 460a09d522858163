"""The calibrated (closed-loop) gait the paper mentions but does not build.

It moves one leg at a time in the intended direction and never lets another leg slip.
For the leg j of the phase it

1. steers the tension straight across the stasis domain (a straight line between two points
   of K stays in K, so no leg slides) to the point ``T*_j`` of the face where leg j slides in
   the intended direction while the other legs share the reaction equally
   (``F_m = -F_j / N``, strictly inside their bounds when ``F-_j < N F+`` for backward motion);
2. slides leg j at constant tension: for backward motion the segment behind it shortens by
   ``delta / L_{j-1}`` and the one ahead lengthens by ``delta / L_j`` (mirrored forward).

Every leg slides the same ``delta`` per period, so the shape is periodic. The stroke (total
variation of eps) per period is fixed to ``stroke``; what steering does not use goes into
sliding. It needs the model (k, L, F+, F-): that is the calibration.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..model import CrawlerParams, ModelError, Step
from .open_loop import PhaseTable

#: The gaits a calibrated closed loop exists for, and their direction (-1 backward).
CLOSED_LOOP_GAITS = {"backward": -1, "lean": -1, "forward": 1}


class CalibratedGait:
    """Closed-loop controller: ``rate(tension, dt)`` for the next tick of length ``dt``."""

    def __init__(self, params: CrawlerParams, stroke: float, max_rate: float,
                 direction: int = -1) -> None:
        if direction not in (-1, 1):
            raise ModelError("direction", "must be -1 (backward) or +1 (forward)")
        self.params = params
        self.n = params.segments
        self.direction = direction
        self.max_rate = max_rate
        # backward: front leg first; forward: rear leg first
        legs = range(self.n, -1, -1) if direction < 0 else range(self.n + 1)
        self.order = list(legs)
        self.targets = {j: self._target(j) for j in self.order}
        cycle = self.order + self.order[:1]
        self.steer_cost = sum(self._stroke_between(self.targets[a], self.targets[b])
                              for a, b in zip(cycle, cycle[1:]))
        inv = [1.0 / length for length in params.rest_length]
        slide_per_delta = 2.0 * sum(inv)  # each segment lengthens once and shortens once
        self.stroke = stroke
        self.delta = max(0.0, (stroke - self.steer_cost) / slide_per_delta)
        self._k = 0  # index in self.order
        self._sliding = False
        self._left = 0.0  # stroke left for the current slide
        self.period = 0

    @property
    def leg(self) -> int:
        """The leg (0-based) this phase moves."""
        return self.order[self._k]

    @property
    def phase(self) -> int:
        """0-based phase index within the period (one phase per leg)."""
        return self._k

    def _target(self, j: int) -> tuple[float, ...]:
        p = self.params
        n = self.n
        f_j = p.friction_backward[j] if self.direction < 0 else -p.friction_forward[j]
        forces = [-f_j / n] * (n + 1)
        forces[j] = f_j
        for m, f in enumerate(forces):
            if m != j and not (-p.friction_forward[m] < f < p.friction_backward[m]):
                raise ModelError("closed_loop", f"leg {j + 1} cannot slide alone: the other "
                                 f"legs cannot hold {abs(f_j):g} (need F- < N F+)")
        tension, acc = [], 0.0
        for i in range(n):
            acc += forces[i]
            tension.append(-acc)  # T_i = -(F_1 + ... + F_i)
        return tuple(tension)

    def _stroke_between(self, a: Sequence[float], b: Sequence[float]) -> float:
        return sum(abs(x - y) / k for x, y, k in zip(a, b, self.params.stiffness))

    def _slide_rates(self) -> list[float]:
        """Unit-speed rate that slides leg j at constant tension (leg speed 1)."""
        j, n, lengths = self.leg, self.n, self.params.rest_length
        rate = [0.0] * n
        if j >= 1:
            rate[j - 1] = self.direction / lengths[j - 1]
        if j < n:
            rate[j] = -self.direction / lengths[j]
        return rate

    def rate(self, tension: Sequence[float], dt: float) -> tuple[float, ...]:
        """The rate for the next ``dt`` seconds, given the tension now."""
        if not self._sliding:
            target = self.targets[self.leg]
            # in stasis Tdot = -k epsdot: the straight line to the target
            want = [(t - s) / k for t, s, k in zip(tension, target, self.params.stiffness)]
            biggest = max((abs(w) for w in want), default=0.0)
            if biggest <= self.max_rate * dt:  # arrives within this tick
                self._sliding = True
                self._left = self.delta * sum(abs(r) for r in self._slide_rates())
                return tuple(w / dt for w in want)
            return tuple(w * self.max_rate / biggest for w in want)
        unit = self._slide_rates()
        speed = self.max_rate / max(abs(r) for r in unit)  # leg speed with |epsdot| <= max
        per_second = speed * sum(abs(r) for r in unit)
        if per_second * dt >= self._left:
            speed *= self._left / (per_second * dt)
            self._next_leg()
        else:
            self._left -= per_second * dt
        return tuple(r * speed for r in unit)

    def _next_leg(self) -> None:
        self._sliding = False
        self._k += 1
        if self._k == len(self.order):
            self._k = 0
            self.period += 1


def calibrated_for(name: str, params: CrawlerParams, phases: Sequence[Step]) -> CalibratedGait:
    """The closed loop of open-loop gait ``name``: its stroke per period and top rate, on
    ``params`` (ModelError if ``name`` has no closed loop)."""
    if name not in CLOSED_LOOP_GAITS:
        raise ModelError("closed_loop", f"supported for {', '.join(CLOSED_LOOP_GAITS)}, "
                                        f"not {name!r}")
    max_rate = max(max(abs(r) for r in p.eps_rate) for p in phases)
    return CalibratedGait(params, PhaseTable(phases).stroke_per_period(), max_rate,
                          CLOSED_LOOP_GAITS[name])
