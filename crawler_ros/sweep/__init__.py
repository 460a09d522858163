"""Exact parameter sweeps: a SPEC of points, chunked, run locally or on Dask, resumable.

``spec`` reads and validates a SPEC, ``compute`` runs one chunk through the solver's
periodic entry point, ``store`` owns the output directory, ``execute`` schedules the chunks,
``atlas`` draws the motility maps.
"""

from .execute import default_workers, run_sweep
from .spec import SpecError, Sweep, load_sweep, sweep_from_dict
from .store import SweepDir

__all__ = ["SpecError", "Sweep", "SweepDir", "default_workers", "load_sweep", "run_sweep",
           "sweep_from_dict"]
