"""Independent references the tests compare with: time-stepped incremental energy
minimisation (``IncrementalStepper``), and the piecewise-linear interpolation of trajectory
knots (``interpolation``).

The stepper:

Each step solves  min_du  E(u + du, eps_{k+1}) + R(du)  with
R(du) = sum_j F+_j max(du_j, 0) + F-_j max(-du_j, 0), written as a bound-constrained smooth
problem in du = p - m (p, m >= 0) and handed to a generic solver (scipy's L-BFGS-B). It
shares no code with the exact solver: tensions, friction forces and leg motion are
recomputed here from the parameters alone.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.optimize import minimize


class IncrementalStepper:
    """The crawler advanced by incremental minimisation with a fixed time step."""

    def __init__(self, k: Sequence[float], length: Sequence[float], fp: Sequence[float] | float,
                 fm: Sequence[float] | float, legs: Sequence[float] | None = None) -> None:
        self.k = np.asarray(k, float)
        self.length = np.asarray(length, float)
        n = len(self.k)
        self.fp = np.broadcast_to(np.asarray(fp, float), (n + 1,)).copy()
        self.fm = np.broadcast_to(np.asarray(fm, float), (n + 1,)).copy()
        ref = np.concatenate([[0.0], np.cumsum(self.length)])
        self.x = ref.copy() if legs is None else np.asarray(legs, float).copy()
        self.eps = np.zeros(n)
        self.steps = 0

    def tension(self, x: np.ndarray | None = None, eps: np.ndarray | None = None) -> np.ndarray:
        """T_i = k_i / L_i (x_{i+1} - x_i - L_i (1 + eps_i))."""
        x = self.x if x is None else x
        eps = self.eps if eps is None else eps
        return self.k / self.length * (np.diff(x) - self.length * (1.0 + eps))

    def _step(self, eps_new: np.ndarray) -> None:
        n1 = len(self.x)
        a = self.k / self.length

        def objective(pm: np.ndarray) -> tuple[float, np.ndarray]:
            du = pm[:n1] - pm[n1:]
            t = self.tension(self.x + du, eps_new)
            energy = float(np.sum(t * t / (2.0 * a)))
            f = np.concatenate([[0.0], t]) - np.concatenate([t, [0.0]])  # dE/du_j
            value = energy + float(self.fp @ pm[:n1] + self.fm @ pm[n1:])
            return value, np.concatenate([f + self.fp, -f + self.fm])

        res = minimize(objective, np.zeros(2 * n1), jac=True, method="L-BFGS-B",
                       bounds=[(0.0, None)] * (2 * n1),
                       options={"ftol": 1e-15, "gtol": 1e-13, "maxiter": 1000})
        self.x = self.x + res.x[:n1] - res.x[n1:]
        self.eps = eps_new
        self.steps += 1

    def advance(self, eps_rate: Sequence[float], duration: float, dt: float) -> None:
        """Hold ``eps_rate`` for ``duration`` in steps of at most ``dt``."""
        count = max(1, int(np.ceil(duration / dt - 1e-9)))
        rate = np.asarray(eps_rate, float)
        h = duration / count
        for _ in range(count):
            self._step(self.eps + h * rate)

    def run(self, steps: Iterable[tuple[float, Sequence[float]]], dt: float) -> None:
        """Play ``(duration, eps_rate)`` pairs."""
        for duration, rate in steps:
            self.advance(rate, duration, dt)


def interpolation(t: float, knots: list[tuple[float, list[float]]]) -> list[float]:
    """Piecewise-linear interpolation of (time, positions) knots at ``t`` (the last knot's
    positions after it): what a joint trajectory's eps must follow, computed here alone."""
    for (t0, p0), (t1, p1) in zip(knots, knots[1:]):
        if t <= t1:
            return [a + (b - a) * (t - t0) / (t1 - t0) for a, b in zip(p0, p1)]
    return list(knots[-1][1])
