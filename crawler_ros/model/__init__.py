"""The crawler model: exact quasi-static solver with no ROS dependency.

Read top to bottom: parameters -> stasis domain (polytope) -> projection (LCP on the active
faces) -> event-driven evolution -> regime, events and energy. The algorithm (projection and
evolution) exists once, in the compiled solver ``csrc/`` (see ``kernel``); the Python
modules hold the concepts around it and bind it (``evolution.Crawler``).
"""

from . import closed_forms, kernel
from .commands import target_steps, trajectory_steps
from .events import Event, EventLog, Regime, Slip
from .evolution import Crawler, CrawlerState, EnergyBudget
from .params import CrawlerParams, ModelError
from .periodic import PeriodicResult, run_periodic, run_periodic_batch, run_periodic_many
from .polytope import Bound, Face, StasisDomain, check_tension, friction_forces, initial_state
from .projection import Projection, Projector
from .scenario import Scenario, load_scenario, params_from_dict, scenario_from_dict
from .schedule import Schedule, parse_schedule
from .steps import Repeat, Step
from .strategies import GAITS, gait_schedule, gait_steps

__all__ = [
    "Bound", "Crawler", "CrawlerParams", "CrawlerState", "EnergyBudget", "Event", "EventLog",
    "Face", "GAITS", "ModelError", "PeriodicResult", "Projection", "Projector", "Regime",
    "Repeat", "Scenario", "Schedule", "Slip", "StasisDomain", "Step", "check_tension",
    "closed_forms", "friction_forces", "gait_schedule", "gait_steps", "initial_state", "kernel",
    "load_scenario", "params_from_dict", "parse_schedule", "run_periodic",
    "run_periodic_batch", "run_periodic_many", "scenario_from_dict", "target_steps",
    "trajectory_steps",
]
