"""Message classes for type names that come from input (a bag, a DDS peer's graph info).

The one place a message module is imported by name. A name is imported only once
``bag.msgdefs.interface_type`` has accepted it (``pkg/msg/Type`` of an installed ROS
interface package, from the ament index) and the package's Python module is found inside
one of the install prefixes, not in the working directory or beside a bag; with the bag's
schema, only if it matches the installed definition. Anything else is refused with its name
(``MessageDefinitionError``).
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

from ..bag.msgdefs import MessageDefinitionError, check_schema, interface_type, prefixes


def _inside_a_prefix(origin: str | None) -> bool:
    if not origin:
        return False
    path = Path(origin).resolve()
    return any(path.is_relative_to(p.resolve()) for p in prefixes())


def message_class(type_name: str, schema: str | None = None) -> type:
    """The Python class of the ROS message type ``type_name`` (``pkg/msg/Type``).

    ``schema``: the bag's definition text, which must match the installed one.
    """
    package, name, _prefix = interface_type(type_name)
    if schema is not None:
        check_schema(type_name, schema)
    # find_spec of a top-level name runs nothing; only a package found inside an install
    # prefix is imported (a same-named directory in the working directory is not)
    spec = importlib.util.find_spec(package)
    if spec is None or not _inside_a_prefix(spec.origin):
        raise MessageDefinitionError(f"{type_name}: the Python package {package!r} is not "
                                     "installed in a ROS prefix")
    module = importlib.import_module(f"{package}.msg")
    cls = getattr(module, name, None)
    if not isinstance(cls, type) or not hasattr(cls, "_TYPE_SUPPORT") and \
            not hasattr(type(cls), "_TYPE_SUPPORT"):
        raise MessageDefinitionError(f"{type_name}: {package}.msg has no message class {name}")
    return cls
