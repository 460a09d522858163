"""The compiled solver: the one implementation of projection and evolution.

The algorithm is plain C in ``csrc/`` (``solver.h`` maps it: polytope, projection, evolution,
events, schedules, periodic runs); ``_kernel.c`` is its CPython binding, typed in
``_kernel.pyi``.

Building it needs a C compiler and the Python headers at install time. Without them the
package still imports (parameters, schedules, the stasis domain all work), and the first
attempt to simulate raises ``KernelMissingError``, a ModelError that names what to install.
"""

from __future__ import annotations

from types import ModuleType

from .events import Slip
from .params import ModelError
from .polytope import Bound

# ``compiled`` is the binding, typed by its stub; bound only if it was built (``require()``
# first: it raises KernelMissingError otherwise)
try:
    from . import _kernel
except ImportError:  # built without a C compiler or Python headers
    _built = False
else:
    _built = True
    compiled = _kernel
    # the kernel hands back faces and slips as these enum members (values -1, 0, +1)
    compiled.members((Bound.BACKWARD, Bound.NONE, Bound.FORWARD),
                     (Slip.BACKWARD, Slip.STILL, Slip.FORWARD))

INSTALL_HINT = ("the compiled solver crawler_ros.model._kernel was not built: install a C "
                "compiler and the Python headers (e.g. `apt install gcc python3-dev`), then "
                "reinstall crawler_ros (`pip install .` or `colcon build`)")


class KernelMissingError(ModelError):
    """The compiled solver is absent: simulating is impossible until it is built."""

    def __init__(self) -> None:
        super().__init__("solver", INSTALL_HINT)


def available() -> bool:
    """True if the compiled solver was built and can be imported."""
    return _built


def require() -> ModuleType:
    """The compiled solver module, or KernelMissingError saying what to install."""
    if not _built:
        raise KernelMissingError()
    return compiled
