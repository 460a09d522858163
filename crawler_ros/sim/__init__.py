"""The simulation engine without ROS: clock modes, pacing, lock-step handshake, watchdog,
pause / step / reset, commands; the ``crawler_sim`` node only moves messages."""

from .clock import Clock, ManualClock, SystemClock
from .config import SimConfig
from .engine import Engine, EventRow, RunState, TickResult

__all__ = ["Clock", "Engine", "EventRow", "ManualClock", "RunState", "SimConfig",
           "SystemClock", "TickResult"]
