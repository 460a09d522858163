"""Full ``ros2msg`` schema text: a type's .msg file followed by every dependency, delimited.

The layout is rosbag2's: the root definition, then for each dependency (depth first, sorted,
each once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's .msg text. The .msg
files are looked up under ``share/<pkg>/msg/`` of every AMENT_PREFIX_PATH entry and of the
running Python's prefix (where the ROS 2 wheels put them).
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
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


class MessageDefinitionError(LookupError):
    """A .msg file could not be found or parsed."""


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return [*paths, Path(sys.prefix)]


def _msg_file(package: str, name: str) -> Path:
    for prefix in _prefixes():
        path = prefix / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise MessageDefinitionError(f"no .msg file for {package}/msg/{name} under "
                                 f"{', '.join(str(p) for p in _prefixes())}")


def _split(type_name: str) -> tuple[str, str]:
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise MessageDefinitionError(f"not a message type name: {type_name!r}")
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
    """The full definition text of ``type_name`` (``pkg/msg/Type`` or ``pkg/Type``)."""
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
