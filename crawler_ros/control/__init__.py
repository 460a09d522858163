"""Gait controllers as plain Python (no ROS): open-loop phase tables and the calibrated gait."""

from .calibrated import CalibratedGait
from .open_loop import PhaseTable

__all__ = ["CalibratedGait", "PhaseTable"]
