"""The stasis domain K: admissible tensions, a polytope with one pair of faces per leg.

Leg j carries the friction force F_j = T_{j-1} - T_j (T_0 = T_{N+1} = 0). K is
``-F+_j <= F_j <= F-_j`` for every leg. On the *forward* face of leg j (F_j = -F+_j) the
leg may slide forward; on its *backward* face (F_j = F-_j) it may slide backward.
The solver (``csrc/polytope.c``) holds the same bounds per leg (``cr_model.lower``/``upper``)
and puts a leg on a face it reaches in ``cr_snap()``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum

from .params import CrawlerParams, ModelError, finite_vector

#: Tension within this fraction of the friction scale of a bound is on it (and in K).
DOMAIN_TOL = 1e-12


class Bound(IntEnum):
    """Which bound of its friction interval a leg sits on (the sign of its allowed slip)."""

    NONE = 0
    FORWARD = 1  # F_j = -F+_j: the leg may slide forward (udot_j >= 0)
    BACKWARD = -1  # F_j = F-_j: the leg may slide backward (udot_j <= 0)


@dataclass(frozen=True)
class Face:
    """One slip surface of K: leg ``leg`` (0-based) on bound ``bound``."""

    leg: int
    bound: Bound

    @property
    def name(self) -> str:
        """A readable name: ``leg_2+`` is leg 2 (1-based) sliding forward."""
        return f"leg_{self.leg + 1}{'+' if self.bound is Bound.FORWARD else '-'}"


def friction_forces(tension: Sequence[float]) -> tuple[float, ...]:
    """F_j = T_{j-1} - T_j for the N+1 legs."""
    padded = (0.0, *tension, 0.0)
    return tuple(padded[j] - padded[j + 1] for j in range(len(tension) + 1))


def check_tension(params: CrawlerParams, tension: Sequence[float],
                  field: str = "initial") -> None:
    """Raise ModelError naming the first leg whose friction bound ``tension`` breaks (beyond
    DOMAIN_TOL of the friction scale): the rule of ``StasisDomain.check``, without building
    the domain."""
    tol = DOMAIN_TOL * params.force_scale
    forces = friction_forces(tension)
    for j, (f, fp, fm) in enumerate(zip(forces, params.friction_forward,
                                        params.friction_backward)):
        if f < -fp - tol or f > fm + tol:
            raise ModelError(
                field,
                f"tension {tuple(tension)} is outside the stasis domain: friction "
                f"force on leg {j + 1} is {f:.6g}, admissible [{-fp:.6g}, {fm:.6g}]",
            )


def initial_state(params: CrawlerParams, eps: Sequence[float] | None = None,
                  legs: Sequence[float] | None = None
                  ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A validated initial ``(eps, legs)``: zeros and the reference positions X_j by default,
    the right lengths, finite, and a tension inside K (ModelError naming what is wrong).

    The check every start uses (``Crawler``, schedule files, node parameters), with no
    solver built."""
    n = params.segments
    eps0 = (0.0,) * n if eps is None else finite_vector("initial.eps", eps, n)
    legs0 = params.reference_positions if legs is None else finite_vector(
        "initial.legs", legs, n + 1)
    check_tension(params, params.tension(legs0, eps0), "initial")
    return eps0, legs0


@dataclass(frozen=True)
class Margin:
    """How far a motion without slip stayed inside K: the largest friction force as a
    fraction of its bound (leg 0-based, the face it approached), and the factor by which the
    eps path (every stroke) could grow, from the same start, before that leg would slide."""

    ratio: float
    leg: int
    bound: Bound
    scale: float


#: Steps a margin is computed over at most (a longer schedule: no margin, not a guess).
MAX_MARGIN_STEPS = 10_000_000


def stasis_margin(params: CrawlerParams, eps0: Sequence[float], legs0: Sequence[float],
                  steps: Iterable[tuple[float, Sequence[float]]]) -> Margin | None:
    """The margin of a motion in which no leg slides: the shape stays put, so each tension
    changes by ``-k_i (eps_i - eps0_i)`` and every friction force is affine in eps; along a
    path of constant-rate ``(duration, eps_rate)`` steps its extremes are at the steps' ends.
    None for an empty path, or one of more than MAX_MARGIN_STEPS steps."""
    f0 = friction_forces(params.tension(legs0, eps0))
    eps = list(eps0)
    k = params.stiffness
    fp, fm = params.friction_forward, params.friction_backward
    best: tuple[float, int, Bound] | None = None
    scale = math.inf
    for count, (duration, rate) in enumerate(steps):
        if count >= MAX_MARGIN_STEPS:
            return None
        eps = [e + r * duration for e, r in zip(eps, rate)]
        dt = [-ki * (e - e0) for ki, e, e0 in zip(k, eps, eps0)]
        for j, (d, start) in enumerate(zip(friction_forces(dt), f0)):
            f = start + d
            ratio, bound = (f / fm[j], Bound.BACKWARD) if f >= 0 else (-f / fp[j],
                                                                        Bound.FORWARD)
            if best is None or ratio > best[0]:
                best = (ratio, j, bound)
            if d > 0:
                scale = min(scale, (fm[j] - start) / d)
            elif d < 0:
                scale = min(scale, (-fp[j] - start) / d)
    if best is None:
        return None
    return Margin(best[0], best[1], best[2], scale)


class StasisDomain:
    """K = {T : -F+_j <= T_{j-1} - T_j <= F-_j}, as half-spaces ``normal . T <= offset``."""

    def __init__(self, params: CrawlerParams) -> None:
        self.params = params
        self.lower = tuple(-f for f in params.friction_forward)
        self.upper = params.friction_backward
        self.tol = DOMAIN_TOL * params.force_scale

    @property
    def faces(self) -> list[Face]:
        """All 2 (N+1) faces, forward then backward for each leg."""
        bounds = (Bound.FORWARD, Bound.BACKWARD)
        return [Face(j, b) for j in range(self.params.legs) for b in bounds]

    def halfspace(self, face: Face) -> tuple[tuple[float, ...], float]:
        """``(normal, offset)`` with K on the side ``normal . T <= offset``."""
        n = self.params.segments
        row = [0.0] * n
        if face.leg >= 1:
            row[face.leg - 1] = 1.0
        if face.leg < n:
            row[face.leg] = -1.0
        if face.bound is Bound.BACKWARD:
            return tuple(row), self.upper[face.leg]
        return tuple(-r for r in row), -self.lower[face.leg]

    def violation(self, tension: Sequence[float]) -> float:
        """The largest amount by which a friction bound is exceeded (<= 0 inside K)."""
        worst = -math.inf
        for f, lo, hi in zip(friction_forces(tension), self.lower, self.upper):
            worst = max(worst, lo - f, f - hi)
        return worst

    def contains(self, tension: Sequence[float], tol: float | None = None) -> bool:
        """True if ``tension`` lies in K, up to ``tol`` (default 1e-12 of the friction scale)."""
        return self.violation(tension) <= (self.tol if tol is None else tol)

    def active(self, tension: Sequence[float], tol: float | None = None) -> tuple[Bound, ...]:
        """Per leg, the bound it sits on (within ``tol``), or NONE."""
        tol = self.tol if tol is None else tol
        out = []
        for f, lo, hi in zip(friction_forces(tension), self.lower, self.upper):
            if abs(f - lo) <= tol:
                out.append(Bound.FORWARD)
            elif abs(f - hi) <= tol:
                out.append(Bound.BACKWARD)
            else:
                out.append(Bound.NONE)
        return tuple(out)

    def check(self, tension: Sequence[float], field: str = "initial") -> None:
        """Raise ModelError naming the first leg whose friction bound ``tension`` breaks."""
        check_tension(self.params, tension, field)

    def vertices(self) -> list[tuple[float, ...]]:
        """The vertices of K, by enumerating N-subsets of faces; ordered by angle for N = 2."""
        import numpy as np

        n = self.params.segments
        planes = [self.halfspace(f) for f in self.faces]
        found: list[tuple[float, ...]] = []
        for combo in itertools.combinations(planes, n):
            a = np.array([p[0] for p in combo])
            b = np.array([p[1] for p in combo])
            if abs(np.linalg.det(a)) < 1e-12:
                continue
            v = tuple(float(x) for x in np.linalg.solve(a, b))
            if self.contains(v, tol=1e-9 * self.params.force_scale) and not any(
                max(abs(p - q) for p, q in zip(v, w)) < 1e-9 * self.params.force_scale
                for w in found
            ):
                found.append(v)
        if n == 2 and found:
            cx = sum(v[0] for v in found) / len(found)
            cy = sum(v[1] for v in found) / len(found)
            found.sort(key=lambda v: math.atan2(v[1] - cy, v[0] - cx))
        return found

    def facets(self) -> list[Face]:
        """The faces that are not redundant (touch K in more than a lower-dimensional set)."""
        verts = self.vertices()
        n = self.params.segments
        out = []
        for face in self.faces:
            normal, offset = self.halfspace(face)
            tol = 1e-9 * self.params.force_scale
            on = [v for v in verts if abs(sum(a * b for a, b in zip(normal, v)) - offset) <= tol]
            if len(on) >= n:
                out.append(face)
        return out
