"""Input documents (YAML or JSON files), read safely and in bounded work: the one reader.

Every file the package reads as a document comes through here: schedule and gait files,
sweep SPECs, a bag's ``metadata.yaml`` and its QoS texts. Each caller states its limits in a
``Policy`` (bytes, nodes, nesting, whether aliases are allowed) and gets plain Python values
(dicts, lists, str, int, float, bool, None) or one ``DocumentError`` line. What is refused
everywhere: more bytes than the policy allows (read with a bound, so ``/dev/zero`` or a fifo
cannot make it read forever), text that is not UTF-8, a mapping with the same key twice
(YAML and JSON allow it and the last one silently wins), an integer beyond 64 bits (a
4000-digit ``repeat`` is a typo, not a count), YAML tags other than the plain scalars,
more than one YAML document, and (past the policy's count) aliases expanded.
No ROS import, no import of the package's other floors (but ``oneline``, the lowest).
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from .oneline import FieldError

if TYPE_CHECKING:  # yaml is imported when a document is parsed
    from yaml.constructor import SafeConstructor
    from yaml.resolver import Resolver


class DocumentError(FieldError):
    """A document that cannot be read; ``field`` names what it is, ``reason`` why."""


@dataclass(frozen=True)
class Policy:
    """A caller's limits: ``field`` names the document in errors."""

    field: str
    max_bytes: int
    max_nodes: int
    max_nesting: int
    aliases: bool = True


#: Integers beyond this magnitude are refused (no count, index or time fits beyond it).
MAX_INT = 2**63 - 1

_TOOLS: tuple[type, Resolver, SafeConstructor] | None = None
_SCALARS = {"tag:yaml.org,2002:" + t for t in ("null", "bool", "int", "float", "str")}
_STR = "tag:yaml.org,2002:str"
_NO_KEY = object()


def _yaml_tools() -> tuple[type, Resolver, SafeConstructor]:
    """(parser class, resolver, constructor): libyaml's parser where built (100x faster).

    The resolver reads ``1e5`` and ``1.0e300`` as numbers, as YAML 1.2 and JSON do (YAML 1.1,
    PyYAML's dialect, reads them as text for want of a dot and a sign).
    """
    global _TOOLS
    if _TOOLS is None:
        import re

        import yaml

        parser = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        class DocumentResolver(yaml.resolver.Resolver):
            """PyYAML's resolver, with YAML 1.2's floats."""

        DocumentResolver.add_implicit_resolver(
            "tag:yaml.org,2002:float",
            re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
            list("-+0123456789."))
        _TOOLS = (parser, DocumentResolver(), yaml.constructor.SafeConstructor())
    return _TOOLS


def yaml_parser() -> type:
    """The YAML parser class used (libyaml's where built)."""
    return _yaml_tools()[0]


def read_text(path: str | Path, policy: Policy, follow_symlinks: bool = True) -> str:
    """The file's text, at most ``policy.max_bytes`` of UTF-8 (bounded read; regular files
    only, so a device or a fifo is refused rather than read). The reasons of its errors do not
    repeat the path: the caller says which file it was. A file that cannot be opened raises
    the OSError (with its filename)."""
    p = Path(path)
    flags = os.O_RDONLY | os.O_NONBLOCK | (0 if follow_symlinks else os.O_NOFOLLOW)
    try:
        fd = os.open(p, flags)
    except OSError:
        if not follow_symlinks and p.is_symlink():
            raise DocumentError(policy.field, "a symlink (refused)") from None
        raise  # the caller says which file could not be opened, and why
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise DocumentError(policy.field, "not a regular file")
        data = f.read(policy.max_bytes + 1)
    if len(data) > policy.max_bytes:
        raise DocumentError(policy.field, f"larger than {policy.max_bytes:,} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise DocumentError(policy.field, f"not UTF-8 text: {e.reason} at byte "
                                          f"{e.start}") from None


def load(path: str | Path, policy: Policy, follow_symlinks: bool = True) -> object:
    """Read and parse a document: JSON for a ``.json`` suffix, YAML otherwise."""
    text = read_text(path, policy, follow_symlinks)
    if Path(path).suffix.lower() == ".json":
        return parse_json(text, policy)
    return parse_yaml(text, policy)


def _bounded_int(policy: Policy, text: str) -> int:
    value = int(text)
    if abs(value) > MAX_INT:
        raise DocumentError(policy.field, f"integer {text[:20]}... ({len(text)} digits) is "
                                          "beyond 64 bits")
    return value


def parse_json(text: str, policy: Policy) -> object:
    """Strict JSON: no NaN/Infinity, no duplicate keys, 64-bit integers, bounded nesting."""
    def pairs(items: list[tuple[str, object]]) -> dict[str, object]:
        out: dict[str, object] = {}
        for key, value in items:
            if key in out:
                raise DocumentError(policy.field, f"duplicate key {key[:60]!r}")
            out[key] = value
        return out

    def no_constant(name: str) -> object:
        raise DocumentError(policy.field, f"{name} is not a JSON number")

    if len(text) > policy.max_bytes:
        raise DocumentError(policy.field, f"larger than {policy.max_bytes:,} bytes")
    try:
        return json.loads(text, object_pairs_hook=pairs, parse_constant=no_constant,
                          parse_int=lambda s: _bounded_int(policy, s))
    except json.JSONDecodeError as e:
        raise DocumentError(policy.field, f"not valid JSON: {e}") from None
    except RecursionError:  # the C parser's own bound on nesting
        raise DocumentError(policy.field, "nested too deep") from None


def parse_yaml(text: str, policy: Policy) -> object:
    """Parse one YAML document into plain Python values, safely and in bounded work.

    Built straight from the parser's event stream (no recursion, so any nesting is one clear
    error past the policy's, and no per-node Python constructor, 5x faster on big files).
    Aliases share their anchor's value, and the nodes they stand for are counted as if
    expanded: a small file standing for a huge tree (an alias bomb), which any walk over it
    would never finish, is refused past ``max_nodes``. Only the plain scalar types (null,
    bool, int, float, str) are built; any other tag is refused.
    """
    import yaml

    try:
        return _build(yaml, text, policy)
    except yaml.YAMLError as e:
        raise DocumentError(policy.field, f"not valid YAML: {' '.join(str(e).split())[:300]}"
                            ) from None


def _build(yaml: ModuleType, text: str, policy: Policy) -> object:
    parser, resolver, constructor = _yaml_tools()
    field = policy.field
    anchors: dict[str, tuple[object, int]] = {}
    stack: list[list[Any]] = []  # per open collection: value, anchor, size, pending key
    root: object = None
    total = documents = 0

    def add(value: object, size: int) -> None:
        nonlocal root
        if not stack:
            root = value
            return
        frame = stack[-1]
        frame[2] += size
        container = frame[0]
        if isinstance(container, list):
            container.append(value)
        elif frame[3] is _NO_KEY:
            if isinstance(value, (list, dict)):
                raise DocumentError(field, "a YAML mapping key must be a plain value")
            if value in container:
                raise DocumentError(field, f"duplicate key {str(value)[:60]!r}")
            frame[3] = value
        else:
            container[frame[3]] = value
            frame[3] = _NO_KEY

    for event in yaml.parse(text, Loader=parser):
        if isinstance(event, yaml.ScalarEvent):
            tag = event.tag
            if tag is None or tag == "!":
                tag = resolver.resolve(yaml.ScalarNode, event.value, event.implicit)
                if tag not in _SCALARS:  # a date, say: kept as the text it is
                    tag = _STR
            if tag == _STR:
                value: object = event.value
            elif tag == "tag:yaml.org,2002:int":
                value = constructor.yaml_constructors[tag](
                    constructor, yaml.ScalarNode(tag, event.value))
                if isinstance(value, int) and abs(value) > MAX_INT:
                    raise DocumentError(field, f"integer {event.value[:20]}... is beyond "
                                               "64 bits")
            elif tag in _SCALARS:
                value = constructor.yaml_constructors[tag](
                    constructor, yaml.ScalarNode(tag, event.value))
            else:
                raise DocumentError(field, f"unsupported YAML tag {str(tag)[:60]!r}")
            if event.anchor:
                anchors[event.anchor] = (value, 1)
            add(value, 1)
            total += 1
        elif isinstance(event, yaml.AliasEvent):
            if not policy.aliases:
                raise DocumentError(field, "YAML aliases (*name) are not accepted")
            if event.anchor not in anchors:
                raise DocumentError(field, f"YAML alias *{str(event.anchor)[:60]} has no "
                                           "anchor before it")
            value, size = anchors[event.anchor]
            add(value, size)
            total += size
        elif isinstance(event, yaml.CollectionStartEvent):
            tag = event.tag
            if tag not in (None, "!", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:map"):
                raise DocumentError(field, f"unsupported YAML tag {str(tag)[:60]!r}")
            if len(stack) >= policy.max_nesting:
                raise DocumentError(field, f"nested deeper than {policy.max_nesting} levels")
            container: list[object] | dict[object, object] = (
                [] if isinstance(event, yaml.SequenceStartEvent) else {})
            if event.anchor:
                anchors[event.anchor] = (container, 1)  # an alias inside itself: a cycle
            stack.append([container, event.anchor, 1, _NO_KEY])
            total += 1
        elif isinstance(event, yaml.CollectionEndEvent):
            done, anchor, size, _ = stack.pop()
            if anchor:
                anchors[anchor] = (done, size)
            add(done, size)
        elif isinstance(event, yaml.DocumentStartEvent):
            documents += 1
            if documents > 1:
                raise DocumentError(field, "more than one YAML document")
        if total > policy.max_nodes:
            what = " once aliases are expanded (an alias bomb?)" if anchors else ""
            raise DocumentError(field, f"more than {policy.max_nodes:,} YAML nodes{what}")
    return root
