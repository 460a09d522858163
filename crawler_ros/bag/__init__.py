"""Bags in the rosbag2 dialect of MCAP: plain Python + mcap, no ROS import.

A bag is a directory with ``metadata.yaml`` and one or more ``<name>_<i>.mcap`` files, as
``ros2 bag record -s mcap`` writes it. Everything read is treated as hostile: see ``mcapio``
(bounded, CRC-checked reading, ``Limits``) and ``metadata`` (files inside the bag only).

The names below are imported when first used: a node that needs only ``bag.qos`` (the
simulator, the gait) does not load the mcap reader and writer at start-up.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .mcapio import DEFAULT_LIMITS, BagError, IncompleteBagError, Limits
    from .msgdefs import MessageDefinitionError, message_definition
    from .qos import QosError, QosProfile, dump_offered_qos, parse_offered_qos
    from .reader import BagMessage, BagReader, TopicInfo
    from .repair import repair_bag
    from .writer import BagExistsError, BagWriter, new_bag_path

#: Each public name, by the module that defines it.
_HOMES = {
    "DEFAULT_LIMITS": "mcapio", "BagError": "mcapio", "IncompleteBagError": "mcapio",
    "Limits": "mcapio", "MessageDefinitionError": "msgdefs", "message_definition": "msgdefs",
    "QosError": "qos", "QosProfile": "qos", "dump_offered_qos": "qos",
    "parse_offered_qos": "qos", "BagMessage": "reader", "BagReader": "reader",
    "TopicInfo": "reader", "repair_bag": "repair", "BagExistsError": "writer",
    "BagWriter": "writer", "new_bag_path": "writer",
}

__all__ = [
    "DEFAULT_LIMITS", "BagError", "BagExistsError", "BagMessage", "BagReader", "BagWriter",
    "IncompleteBagError", "Limits", "MessageDefinitionError", "QosError", "QosProfile",
    "TopicInfo", "dump_offered_qos", "message_definition", "new_bag_path", "parse_offered_qos",
    "repair_bag",
]


def __getattr__(name: str) -> object:
    """A public name, from its module (imported now, once)."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value
