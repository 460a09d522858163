"""What ``crawler_gait`` plays, as plain Python: the gait's period for N segments, open or
closed loop, and how N is known. No ROS import.

N comes from, in this order: the ``segments`` parameter; the gait file (its steps' length);
the closed loop's crawler parameters (their stiffness list); otherwise from the crawler itself
(``state/model``, ``state/segments``), once the simulator is there. The checks that need N
(a built-in gait's segment count, the closed loop's model against it) wait until it is known.
"""

from __future__ import annotations

from pathlib import Path

from ..model import CrawlerParams, ModelError, Step
from ..model.params import PARAMETERS
from ..model.scenario import load_schedule_file
from ..model.strategies import gait_steps
from ..parameters import Values
from .calibrated import CalibratedGait, calibrated_for
from .open_loop import PhaseTable


def _gait_file(values: Values) -> Path:
    path = values.text("gait_file")
    if not path:
        raise ModelError("gait_file", "gait is 'file' but gait_file is empty")
    return Path(path)


def known_segments(values: Values) -> int | None:
    """N from the parameters alone (see the module docstring), or None until the crawler
    says it. A gait file is read (and checked) here: ModelError if it is unusable."""
    n = values.integer("segments")
    if n:
        return n
    if values.text("gait") == "file":
        return len(load_schedule_file(_gait_file(values))[0].eps_rate)
    if values.flag("closed_loop"):
        return len(values.numbers("stiffness"))
    return None


def phases_for(values: Values, segments: int) -> list[Step]:
    """One period of the configured open-loop gait for ``segments`` segments."""
    name = values.text("gait")
    if name == "file":
        return load_schedule_file(_gait_file(values), segments)
    return gait_steps(name, values.number("amplitude"), values.number("phase_duration"),
                      segments)


def calibrated(values: Values, phases: list[Step], n: int) -> CalibratedGait:
    """The closed-loop controller of the configured gait (ModelError if there is none)."""
    params = CrawlerParams.from_mapping({k: values[k] for k in PARAMETERS}, "closed_loop")
    if params.segments != n:
        raise ModelError("stiffness", f"the closed loop model has {params.segments} "
                                      f"segments, the crawler {n}")
    return calibrated_for(values.text("gait"), params, phases)


class GaitPlan:
    """A validated configuration for N segments: the phase table and the closed loop."""

    def __init__(self, values: Values, segments: int) -> None:
        phases = phases_for(values, segments)
        self.values = values
        self.segments = segments
        self.table = PhaseTable(phases, values.integer("periods"))
        self.closed = calibrated(values, phases, segments) if values.flag("closed_loop") else None


def plan_if_known(values: Values) -> GaitPlan | None:
    """The plan when N is known from the parameters (checked now), else None (checked when
    the crawler says N). Raises ModelError for a configuration that cannot work."""
    n = known_segments(values)
    return None if n is None else GaitPlan(values, n)
