"""The test folder's independent implementations (the oracle, the reference time-stepper),
for the benches. Loaded from their files: test/ is not a package, and ``test`` is the name of
the standard library's own test package, so ``import test.oracle`` cannot name it."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

TEST = Path(__file__).resolve().parents[1] / "test"


def load(name: str) -> ModuleType:
    """``test/NAME`` (a package directory or ``NAME.py``) as the module ``NAME``."""
    if name in sys.modules:
        return sys.modules[name]
    package = TEST / name / "__init__.py"
    path = package if package.exists() else TEST / f"{name}.py"
    spec = importlib.util.spec_from_file_location(
        name, path, submodule_search_locations=[str(path.parent)] if package.exists() else None)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
