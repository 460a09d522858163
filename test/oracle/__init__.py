"""An independent exact oracle: the solver written in plain Python, kept only for tests.

The package's solver is the C kernel (``crawler_ros/model/_kernel.c``). This is a second,
separately written implementation of the same exact algorithm (the LCP of
``oracle.projection``, the face-to-face walk of ``oracle.evolution``); the tests compare the
two on random and degenerate histories, exactly on every discrete decision and to 1e-12 on
every number. It borrows from the package only what is not the algorithm: the parameters,
the stasis domain, the events and the steps.
"""

from .evolution import OracleCrawler
from .projection import Projection, Projector

__all__ = ["OracleCrawler", "Projection", "Projector"]
