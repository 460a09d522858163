"""An independent exact oracle: the solver written in plain Python, kept only for tests.

The package's solver is the C kernel (``crawler_ros/model/csrc/``). This is a second,
separately written implementation of the same exact algorithm (the LCP of
``oracle.projection``, the face-to-face walk of ``oracle.evolution``) that performs the same
floating-point operations in the same order; the tests compare the two on random and
degenerate histories with ``==``: every number and every discrete decision, bit for bit.
It borrows from the package only what is not the algorithm: the parameters, the stasis
domain, the events and the steps.
"""

from .evolution import OracleCrawler
from .projection import Projection, Projector

__all__ = ["OracleCrawler", "Projection", "Projector"]
