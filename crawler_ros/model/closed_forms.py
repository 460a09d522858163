"""The paper's closed forms, as corrected in docs/model.md: the displacement per period of a
gait once its motion is periodic, and the amplitude a gait needs before it moves.

They hold for a crawler with one stiffness ``k``, one length ``L`` and one pair of frictions
``F+ < F-`` (the sawtooth of N = 2 actuates segment 1 only: its ``k_1`` and ``L_1``). They are
independent of the solver (plain arithmetic), so the tests check the solver against them; the
demo prints them beside its measurements and the atlas draws the thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Threshold:
    """The amplitude (``eta tau``) above which a gait moves, and the formula as text."""

    amplitude: float
    formula: str


def hexagon(fp: float, fm: float) -> bool:
    """``F+ < F- < 2F+``: K is the paper's hexagon (N = 2), backward motion is possible."""
    return fp < fm < 2.0 * fp


def threshold(gait: str, segments: int, k: float = 1.0, fp: float = 1.0,
              fm: float = 1.5) -> Threshold | None:
    """The amplitude threshold of ``gait`` for this crawler, or None where none is known.

    Sawtooth: ``2F+/k`` (N = 1), ``3F+/k`` (N = 2 with ``F- > 2F+``). Hexagon (N = 2):
    backward ``(4F- - 2F+)/k``, forward ``(5F+ - F-)/2k``, both ways ``3F-/k`` (the full
    stride; it moves less below).
    """
    if not fm > fp:
        return None  # every form assumes F- > F+
    if gait == "sawtooth" and segments == 1:
        return Threshold(2.0 * fp / k, "2F+/k")
    if segments != 2:
        return None
    if gait == "sawtooth":
        return Threshold(3.0 * fp / k, "3F+/k") if fm > 2.0 * fp else None
    if not hexagon(fp, fm):
        return None
    if gait == "backward":
        return Threshold((4.0 * fm - 2.0 * fp) / k, "(4F- - 2F+)/k")
    if gait == "forward":
        return Threshold((5.0 * fp - fm) / (2.0 * k), "(5F+ - F-)/2k")
    if gait in ("both_ways", "both_ways_reverse"):
        return Threshold(3.0 * fm / k, "3F-/k (full stride)")
    return None


def displacement(gait: str, amplitude: float, segments: int = 2, k: float = 1.0,
                 length: float = 1.0, fp: float = 1.0, fm: float = 1.5) -> float | None:
    """The displacement per period once periodic, or None where no closed form is known.

    - sawtooth, N = 1: ``L max(0, d - 2F+/k)``; N = 2 with ``F- > 2F+``:
      ``L_1 max(0, d - 3F+/k_1)``; N = 2 with ``F+ < F- < 2F+``: 0 after the first cycle;
    - hexagon, N = 2: backward ``-L max(0, eta tau - (4F- - 2F+)/k)``, forward
      ``+L max(0, eta tau - (5F+ - F-)/2k)``, both ways (and its reverse) ``+L (2F- - F+)/k``
      once ``eta tau >= 3F-/k`` (no closed form below).
    """
    if not fm > fp:
        return None
    if gait == "sawtooth" and segments == 2 and hexagon(fp, fm):
        return 0.0
    if gait in ("both_ways", "both_ways_reverse"):
        if segments != 2 or not hexagon(fp, fm) or amplitude < 3.0 * fm / k:
            return None
        return length * (2.0 * fm - fp) / k
    limit = threshold(gait, segments, k, fp, fm)
    if limit is None:
        return None
    moved = length * max(0.0, amplitude - limit.amplitude)
    return -moved if gait == "backward" else moved


def twin_difference(k: float, length: float, fp: float, fm: float) -> float:
    """``Delta+ u - Delta- u = (9/2) L (F- - F+) / k``: forward minus the backward magnitude,
    both above their thresholds (the paper's formula lacks the ``1/k``)."""
    return 4.5 * length * (fm - fp) / k
