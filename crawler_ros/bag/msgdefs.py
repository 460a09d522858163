"""Message types: which names are acceptable, their full ``ros2msg`` schema text, and
whether a bag's schema matches the installed definition.

A type name from input (a bag's schema, a DDS peer's graph info) is never imported or
opened as it comes: it must read ``pkg/msg/Type`` (``^[a-z][a-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$``)
and ``pkg`` must be a ROS interface package of the ament index
(``share/ament_index/resource_index/rosidl_interfaces/<pkg>``, listing ``msg/Type.msg``) under
an AMENT_PREFIX_PATH entry or the running Python's prefix (where the ROS 2 wheels put it).

The schema layout is rosbag2's: the root definition, then for each dependency (depth first,
sorted, each once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's .msg text.
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache
from pathlib import Path

DELIMITER = "=" * 80 + "\n"
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
              "int32", "uint32", "int64", "uint64", "string", "wstring"}
#: A type name as it may come from input: ``pkg/msg/Type``.
TYPE_NAME = re.compile(r"^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$")
#: A dependency inside a .msg file (``pkg/Type``, ``pkg/msg/Type`` or ``Type``).
_DEP_NAME = re.compile(r"^([a-z][a-z0-9_]*)/(?:msg/)?([A-Z][A-Za-z0-9]*)$")
MAX_SCHEMA = 1 << 20  # bytes of a schema text compared


class MessageDefinitionError(LookupError):
    """A type that is not an installed ROS message type, or whose .msg cannot be read."""


def prefixes() -> list[Path]:
    """Install prefixes searched: AMENT_PREFIX_PATH, then the running Python's prefix."""
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
             if p and os.path.isabs(p)]
    return [*paths, Path(sys.prefix)]


@lru_cache(maxsize=1024)
def _interface_prefix(package: str, name: str) -> Path:
    """The prefix whose ament index lists ``msg/<name>.msg`` for ``package``."""
    for prefix in prefixes():
        marker = prefix / "share" / "ament_index" / "resource_index" / "rosidl_interfaces" \
            / package
        try:
            if marker.stat().st_size > 1 << 20:
                continue
            listed = marker.read_text(encoding="utf-8").split()
        except OSError:
            continue
        if f"msg/{name}.msg" in listed:
            return prefix
    raise MessageDefinitionError(f"{package}/msg/{name} is not a message of an installed ROS "
                                 f"interface package (ament index under "
                                 f"{', '.join(str(p) for p in prefixes())})")


def interface_type(type_name: str) -> tuple[str, str, Path]:
    """``(package, Type, prefix)`` of an acceptable type name; MessageDefinitionError if not.

    Nothing is imported or executed: the name is matched, then looked up in the ament index.
    """
    if not isinstance(type_name, str) or len(type_name) > 256:
        raise MessageDefinitionError("not a message type name")
    m = TYPE_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(f"not a pkg/msg/Type message type name: "
                                     f"{type_name[:80]!r}")
    return m.group(1), m.group(2), _interface_prefix(m.group(1), m.group(2))


def _msg_file(package: str, name: str) -> Path:
    prefix = _interface_prefix(package, name)
    path = prefix / "share" / package / "msg" / f"{name}.msg"
    if not path.is_file():
        raise MessageDefinitionError(f"{package}/msg/{name}: the ament index lists it but "
                                     f"{path} is missing")
    return path


def _split(type_name: str) -> tuple[str, str]:
    m = _DEP_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(f"not a message type name: {type_name[:80]!r}")
    return m.group(1), m.group(2)


def dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text, as written (``pkg/Type``), sorted."""
    deps = set()
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = re.split(r"[\s\[<]", line, maxsplit=1)[0]
        if field_type in PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(deps)


@lru_cache(maxsize=256)
def _load(type_name: str) -> tuple[str, tuple[str, ...]]:
    package, name = _split(type_name)
    text = _msg_file(package, name).read_text(encoding="utf-8")
    return text, tuple(dependencies(text, package))


@lru_cache(maxsize=256)
def message_definition(type_name: str) -> str:
    """The full definition text of ``type_name`` (``pkg/msg/Type`` or ``pkg/Type``) from the
    installed .msg files of interface packages only; MessageDefinitionError otherwise."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise MessageDefinitionError(f"definition of {type_name} nests too deep")
        text, deps = _load(name)
        out = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DELIMITER + f"MSG: {dep}\n" + expand(dep, depth + 1)
        return out

    return expand(type_name, 0)


# -- comparing a bag's schema with the installed definition ---------------------------------

def _sections(text: str, root: str) -> dict[str, list[str]]:
    """Type -> its fields (``type name``, normalised), from a full definition text.

    Comments, blank lines, default values and constants are left out: what is compared is
    what decides the bytes on the wire. Field types become ``pkg/Type``.
    """
    sections: dict[str, list[str]] = {}
    current = root
    package = root.split("/")[0]
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if set(line) == {"="}:
            continue
        if line.startswith("MSG:"):
            current = _normal(line[4:].strip(), package)
            package = current.split("/")[0]
            continue
        parts = line.split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # a constant
        ftype, name = parts[0], parts[1]
        base, bracket, rest = ftype.partition("[")
        if base not in PRIMITIVES and not base.startswith(("string<", "wstring<")):
            base = _normal(base, package)
        sections.setdefault(current, []).append(f"{base}{bracket}{rest} {name}")
    return sections


def _normal(name: str, package: str) -> str:
    if name == "Header":  # the one implicit dependency of ROS 1 heritage
        return "std_msgs/Header"
    if "/" not in name:
        return f"{package}/{name}"
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def check_schema(type_name: str, schema_text: str) -> None:
    """MessageDefinitionError unless a bag's schema for ``type_name`` describes the same
    fields as the installed definition (every type reachable from it, field by field)."""
    if len(schema_text) > MAX_SCHEMA:
        raise MessageDefinitionError(f"{type_name}: schema longer than {MAX_SCHEMA} bytes")
    root = _normal(type_name, "")
    ours = _sections(message_definition(type_name), root)
    theirs = _sections(schema_text, root)
    for name, fields in ours.items():
        if theirs.get(name, []) != fields:
            raise MessageDefinitionError(
                f"{type_name}: the bag's schema does not match the installed definition "
                f"(type {name} differs)")
