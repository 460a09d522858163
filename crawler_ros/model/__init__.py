"""The crawler model: exact quasi-static solver with no ROS dependency.

Read top to bottom: parameters -> stasis domain (polytope) -> projection (LCP on the active
faces) -> event-driven evolution -> regime, events and energy. The algorithm (projection and
evolution) exists once, in the compiled solver ``csrc/`` (see ``kernel``); the Python
modules hold the concepts around it and bind it (``evolution.Crawler``).
"""

from . import kernel
from .commands import target_steps, trajectory_steps
from .events import Event, EventLog, Regime, Slip
from .evolution import Crawler, CrawlerState, EnergyBudget
from .params import CrawlerParams, ModelError
from .periodic import PeriodicResult, run_periodic, run_periodic_batch, run_periodic_many
from .polytope import Bound, Face, StasisDomain, friction_forces
from .projection import Projection, Projector
from .scenario import Scenario, load_scenario, params_from_dict, scenario_from_dict
from .schedule import Repeat, Schedule, Step, parse_schedule
from .strategies import GAITS, gait_schedule

__all__ = [
    "GAITS", "Bound", "Crawler", "CrawlerParams", "CrawlerState", "EnergyBudget", "Event",
    "EventLog",
    "Face", "ModelError", "Projection", "Projector", "Regime", "Repeat", "Schedule", "Slip",
    "Scenario", "StasisDomain", "Step", "friction_forces", "gait_schedule", "load_scenario",
    "kernel", "params_from_dict", "parse_schedule", "scenario_from_dict", "PeriodicResult",
    "run_periodic", "run_periodic_batch", "run_periodic_many", "target_steps", "trajectory_steps",
]
