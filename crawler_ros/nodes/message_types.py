"""Interface classes by type name: the one place a ROS interface module is imported by name.

Message type names can come from input (a bag, a DDS peer's graph info): ``message_class``
imports one only once ``bag.msgdefs.interface_type`` has accepted it (``pkg/msg/Type`` of an
installed ROS interface package, from the ament index) and the package's Python module is
found inside one of the install prefixes, not in the working directory or beside a bag; with
the bag's schema, only if it matches the installed definition. Service types are named by
the code itself (the services the bridges forward); ``service_class`` applies the same
prefix rule. Anything else is refused with its name (``MessageDefinitionError``).
"""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path
from typing import Any, Protocol, cast

from ..bag.msgdefs import MessageDefinitionError, check_schema, interface_type, prefixes

_SERVICE_NAME = re.compile(r"^([a-z][a-z0-9_]*)/srv/([A-Z][A-Za-z0-9]*)$")


def _inside_a_prefix(origin: str | None) -> bool:
    if not origin:
        return False
    path = Path(origin).resolve()
    return any(path.is_relative_to(p.resolve()) for p in prefixes())


def _interface_module(type_name: str, package: str, kind: str) -> Any:
    # find_spec of a top-level name runs nothing; only a package found inside an install
    # prefix is imported (a same-named directory in the working directory is not)
    spec = importlib.util.find_spec(package)
    if spec is None or not _inside_a_prefix(spec.origin):
        raise MessageDefinitionError(f"{type_name}: the Python package {package!r} is not "
                                     "installed in a ROS prefix")
    return importlib.import_module(f"{package}.{kind}")


def message_class(type_name: str, schema: str | None = None) -> type:
    """The Python class of the ROS message type ``type_name`` (``pkg/msg/Type``).

    ``schema``: the bag's definition text, which must match the installed one.
    """
    package, name, _prefix = interface_type(type_name)
    if schema is not None:
        check_schema(type_name, schema)
    cls = getattr(_interface_module(type_name, package, "msg"), name, None)
    if not isinstance(cls, type) or not hasattr(cls, "_TYPE_SUPPORT") and \
            not hasattr(type(cls), "_TYPE_SUPPORT"):
        raise MessageDefinitionError(f"{type_name}: {package}.msg has no message class {name}")
    return cls


class ServiceType(Protocol):
    """A ROS service class (rosidl's, ``std_srvs.srv.Trigger``): its message classes."""

    Request: type
    Response: type


def service_class(type_name: str) -> ServiceType:
    """The Python class of the ROS service type ``type_name`` (``pkg/srv/Type``)."""
    m = _SERVICE_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(f"not a pkg/srv/Type service type name: "
                                     f"{type_name[:80]!r}")
    package, name = m.groups()
    cls = getattr(_interface_module(type_name, package, "srv"), name, None)
    if not isinstance(cls, type) or not hasattr(cls, "Request"):
        raise MessageDefinitionError(f"{type_name}: {package}.srv has no service class {name}")
    return cast(ServiceType, cls)  # a class with Request (checked): rosidl's, untyped
