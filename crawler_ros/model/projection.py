"""Projection of the elastic predictor onto the tangent cone of K, solved for the leg velocities.

With ``w = D Tdot`` (the friction-force rates) and ``M = D A D^T`` (the weighted chain
Laplacian, tridiagonal), the leg velocities solve, for every leg j on a bound with sign
``s_j`` (+1 forward face, -1 backward face)::

    w = M udot + q,   q_j = k_j epsdot_j - k_{j-1} epsdot_{j-1},
    s_j udot_j >= 0,  s_j w_j >= 0,  udot_j w_j = 0,

and ``udot_j = 0`` off the bounds. This is a linear complementarity problem (LCP) whose
matrix is a principal submatrix of M with signs flipped: positive definite as long as one
leg is off its bound, so the solution is unique and Murty's least-index principal pivoting
finds it. When every leg is on a bound, ``udot`` is only fixed up to a common translation
``c``; the rule picks, among the admissible ``c``, the one of least ``sum udot_j^2`` (no more
sliding than the tensions force), and flags the motion as not unique.

The algorithm is ``cr_project()`` in ``csrc/projection.c`` (Murty's pivoting, the exhaustive
search and the least-squares rule, each a function there); this module exposes one
projection for inspection.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from .evolution import new_solver
from .params import CrawlerParams
from .polytope import Bound


class Projection(NamedTuple):
    """The constant-rate motion for one active set and one ``epsdot``."""

    udot: tuple[float, ...]  # leg velocities
    tdot: tuple[float, ...]  # tension rates
    rates: tuple[float, ...]  # friction-force rates w = D Tdot, per leg
    active: tuple[Bound, ...]  # faces still active (legs that leave their bound dropped)
    unique: bool  # False when the leg velocities were chosen by the least-squares rule
    dissipation: float  # sum_j F+_j max(udot_j, 0) - F-_j min(udot_j, 0)


class Projector:
    """Solves the LCP above for a fixed crawler (one compiled solver, reused)."""

    def __init__(self, params: CrawlerParams) -> None:
        self.params = params
        self._solver = new_solver(params)

    def project(self, active: Sequence[Bound], epsdot: Sequence[float]) -> Projection:
        """The motion on active set ``active`` under distortion rate ``epsdot``."""
        return Projection(*self._solver.project(tuple(active), tuple(epsdot)))
