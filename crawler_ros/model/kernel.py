"""The compiled kernel of the solver (``_kernel.c``), when the build produced it.

It runs the same algorithm as ``projection.py`` and ``evolution.py``, operation for operation,
on batches of constant-rate intervals; those Python modules stay the reference (and the
fallback where no C compiler was found at install time). ``CRAWLER_ROS_PURE_PYTHON=1`` makes
every ``Crawler`` use the Python solver.
"""

from __future__ import annotations

import os
from types import ModuleType

try:
    from . import _kernel as _compiled
except ImportError:  # built without a C compiler or Python headers
    _compiled = None

#: Environment variable that switches the compiled kernel off.
PURE_PYTHON_ENV = "CRAWLER_ROS_PURE_PYTHON"


def available() -> bool:
    """True if the compiled kernel was built and can be imported."""
    return _compiled is not None


def default_kernel() -> ModuleType | None:
    """The kernel a new ``Crawler`` uses: compiled unless absent or switched off."""
    if os.environ.get(PURE_PYTHON_ENV, "") not in ("", "0"):
        return None
    return _compiled


def require_kernel() -> ModuleType:
    """The compiled kernel, or RuntimeError saying why it is missing."""
    if _compiled is None:
        raise RuntimeError("the compiled solver kernel was not built (a C compiler and the "
                           "Python headers, e.g. python3-dev, are needed at install time)")
    return _compiled
