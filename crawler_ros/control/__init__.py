"""Gait controllers as plain Python (no ROS): open-loop phase tables and the calibrated gait."""

from .calibrated import CLOSED_LOOP_GAITS, CalibratedGait, calibrated_for
from .open_loop import PhaseTable

__all__ = ["CLOSED_LOOP_GAITS", "CalibratedGait", "PhaseTable", "calibrated_for"]
