"""Oracle: the projection of the elastic predictor onto the tangent cone of K (an LCP).

With ``w = D Tdot`` (the friction-force rates) and ``M = D A D^T`` (the weighted chain
Laplacian, tridiagonal), the leg velocities solve, for every leg j on a bound with sign
``s_j`` (+1 forward face, -1 backward face)::

    w = M udot + q,   q_j = k_j epsdot_j - k_{j-1} epsdot_{j-1},
    s_j udot_j >= 0,  s_j w_j >= 0,  udot_j w_j = 0,

and ``udot_j = 0`` off the bounds. This is a linear complementarity problem (LCP) whose
matrix is a principal submatrix of M with signs flipped: positive definite as long as one
leg is off its bound, so the solution is unique and Murty's least-index principal pivoting
finds it. When every leg is on a bound, ``udot`` is only fixed up to a common translation
``c``; the rule here picks, among the admissible ``c``, the one of least ``sum udot_j^2``
(no more sliding than the tensions force), and flags the motion as not unique.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import NamedTuple

from crawler_ros.model.events import Slip, slip_of
from crawler_ros.model.params import CrawlerParams
from crawler_ros.model.polytope import Bound


def pivot_budget(active: int) -> int:
    """Pivots allowed before the exhaustive search: 2^active + 2, capped at 2^30 + 2."""
    return (1 << min(active, 30)) + 2


class Projection(NamedTuple):
    """The constant-rate motion for one active set and one ``epsdot``."""

    udot: tuple[float, ...]  # leg velocities
    tdot: tuple[float, ...]  # tension rates
    rates: tuple[float, ...]  # friction-force rates w = D Tdot, per leg
    active: tuple[Bound, ...]  # faces still active (legs that leave their bound dropped)
    unique: bool  # False when the leg velocities were chosen by the least-squares rule
    dissipation: float  # dissipation rate sum_j F+_j max(udot_j, 0) - F-_j min(udot_j, 0)
    # derived once per projection, for the integrator's hot loop:
    slip: tuple[Slip, ...]  # per-leg slip state
    moving: tuple[tuple[int, float], ...]  # (leg, udot) of the sliding legs
    approaching: tuple[tuple[int, float, float, Bound], ...]  # (leg, w, bound value, face)
    power: tuple[tuple[int, float, float], ...]  # (segment, -L_i epsdot_i, tdot_i): work terms


class Projector:
    """Solves the LCP above for a fixed crawler; caches by (active set, epsdot)."""

    def __init__(self, params: CrawlerParams, cache_size: int = 4096) -> None:
        self.params = params
        self.n = params.segments
        self.a = params.spring
        self.k = params.stiffness
        a = (0.0, *self.a, 0.0)
        self.diag = tuple(a[j] + a[j + 1] for j in range(self.n + 1))
        self.stiffest = max(self.diag)
        self.fp = params.friction_forward
        self.fm = params.friction_backward
        self._cache: dict[tuple[tuple[Bound, ...], tuple[float, ...]], Projection] = {}
        self._cache_size = cache_size

    def project(self, active: tuple[Bound, ...], epsdot: tuple[float, ...]) -> Projection:
        """The motion on active set ``active`` under distortion rate ``epsdot``."""
        key = (active, epsdot)
        hit = self._cache.get(key)
        if hit is None:
            hit = self._solve(active, epsdot)
            if len(self._cache) >= self._cache_size:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    # -- the LCP ---------------------------------------------------------------------------

    def _q(self, epsdot: Sequence[float]) -> list[float]:
        s = [0.0, *(k * e for k, e in zip(self.k, epsdot)), 0.0]
        return [s[j + 1] - s[j] for j in range(self.n + 1)]

    def _velocities(self, sliding: Sequence[int], q: Sequence[float]) -> list[float]:
        """Solve M_PP udot_P = -q_P (P = ``sliding``, sorted) by the Thomas algorithm."""
        udot = [0.0] * (self.n + 1)
        if not sliding:
            return udot
        a, diag = self.a, self.diag
        # forward sweep over P; legs j, j+1 are coupled only if both slide
        cp: list[float] = []
        dp: list[float] = []
        prev = -2
        for j in sliding:
            b = diag[j]
            r = -q[j]
            if j == prev + 1:
                off = -a[prev]
                m = b - off * cp[-1]
                cp.append((-a[j] / m) if j < self.n else 0.0)
                dp.append((r - off * dp[-1]) / m)
            else:
                cp.append((-a[j] / b) if j < self.n else 0.0)
                dp.append(r / b)
            prev = j
        x = [0.0] * len(sliding)
        x[-1] = dp[-1]
        for i in range(len(sliding) - 2, -1, -1):
            coupled = sliding[i + 1] == sliding[i] + 1
            x[i] = dp[i] - (cp[i] * x[i + 1] if coupled else 0.0)
        for j, v in zip(sliding, x):
            udot[j] = v
        return udot

    def _rates(self, udot: Sequence[float], q: Sequence[float]) -> list[float]:
        a, n = self.a, self.n
        w = []
        for j in range(n + 1):
            r = self.diag[j] * udot[j] + q[j]
            if j >= 1:
                r -= a[j - 1] * udot[j - 1]
            if j < n:
                r -= a[j] * udot[j + 1]
            w.append(r)
        return w

    def _violation(
        self, on: Sequence[int], sliding: set[int], active: Sequence[Bound],
        udot: Sequence[float], w: Sequence[float], vtol: float, ftol: float,
    ) -> int | None:
        for j in on:
            s = active[j]
            if (j in sliding and s * udot[j] < -vtol) or (j not in sliding and s * w[j] < -ftol):
                return j
        return None

    def _solve(self, active: tuple[Bound, ...], epsdot: tuple[float, ...]) -> Projection:
        n1 = self.n + 1
        q = self._q(epsdot)
        scale = sum(abs(k * e) for k, e in zip(self.k, epsdot))
        ftol = 1e-12 * scale
        # a velocity error v changes a force rate by at most max(diag) * v: keep that <= ftol
        # (dividing by min(a) instead let the tension leak out of K on stiff segments)
        vtol = ftol / self.stiffest
        on = [j for j in range(n1) if active[j]]
        everything = len(on) == n1

        sliding: set[int] = set()
        solution = None
        if not on:  # inside K: stasis, the tension follows the elastic predictor
            solution = ([0.0] * n1, q)
        elif not everything:
            # Murty's least-index principal pivoting: finite for P-matrices
            for _ in range(pivot_budget(len(on))):
                udot = self._velocities(sorted(sliding), q)
                w = self._rates(udot, q)
                bad = self._violation(on, sliding, active, udot, w, vtol, ftol)
                if bad is None:
                    solution = (udot, w)
                    break
                sliding ^= {bad}
        if solution is None:
            # every leg on a bound (or pivoting stalled): proper subsets, smallest first
            for size in range(n1):
                for combo in itertools.combinations(on, size):
                    udot = self._velocities(combo, q)
                    w = self._rates(udot, q)
                    if self._violation(on, set(combo), active, udot, w, vtol, ftol) is None:
                        solution = (udot, w)
                        break
                if solution is not None:
                    break
        if solution is None:  # pragma: no cover - excluded by the theory, kept as a guard
            raise RuntimeError(f"sliding LCP unsolved: active={active}, epsdot={epsdot}")
        udot, w = solution

        unique = True
        if everything:
            udot, unique = self._least_squares_translation(active, udot, w, vtol, ftol)

        udot = [0.0 if abs(v) <= vtol else v for v in udot]
        new_active = tuple(
            Bound.NONE if (b and udot[j] == 0.0 and b * w[j] > ftol) else b
            for j, b in enumerate(active)
        )
        a = self.a
        tdot = tuple(a[i] * (udot[i + 1] - udot[i]) - self.k[i] * epsdot[i] for i in range(self.n))
        dissipation = sum(
            fp * v if v > 0.0 else -fm * v for fp, fm, v in zip(self.fp, self.fm, udot)
        )
        # legs off their bounds whose friction force moves toward one: the next events
        approaching = tuple(
            (j, w[j], self.fm[j], Bound.BACKWARD) if w[j] > 0.0 else
            (j, w[j], -self.fp[j], Bound.FORWARD)
            for j in range(n1) if not new_active[j] and w[j] != 0.0
        )
        lengths = self.params.rest_length
        power = tuple((i, -lengths[i] * epsdot[i], tdot[i]) for i in range(self.n)
                      if epsdot[i] != 0.0 or tdot[i] != 0.0)
        return Projection(
            tuple(udot), tdot, tuple(w), new_active, unique, dissipation,
            tuple(map(slip_of, udot)), tuple((j, v) for j, v in enumerate(udot) if v),
            approaching, power)

    def _least_squares_translation(
        self, active: Sequence[Bound], udot: list[float], w: Sequence[float],
        vtol: float, ftol: float,
    ) -> tuple[list[float], bool]:
        """All legs on a bound: udot + c is admissible for c in [lo, hi]; take least squares."""
        lo, hi = -float("inf"), float("inf")
        for j, b in enumerate(active):
            if b * w[j] > ftol:  # leaving its bound: must not slide
                lo, hi = max(lo, -udot[j]), min(hi, -udot[j])
            elif b == Bound.FORWARD:
                lo = max(lo, -udot[j])
            else:
                hi = min(hi, -udot[j])
        if hi - lo <= vtol:
            return udot, True
        c = -sum(udot) / len(udot)
        c = min(max(c, lo), hi)
        return [v + c for v in udot], False
