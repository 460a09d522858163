"""Bags in the rosbag2 dialect of MCAP: plain Python + mcap, no ROS import.

A bag is a directory with ``metadata.yaml`` and one or more ``<name>_<i>.mcap`` files, as
``ros2 bag record -s mcap`` writes it. Everything read is treated as hostile: see ``mcapio``
(bounded, CRC-checked reading, ``Limits``) and ``metadata`` (files inside the bag only).
"""

from .mcapio import DEFAULT_LIMITS, BagError, IncompleteBagError, Limits
from .msgdefs import MessageDefinitionError, message_definition
from .qos import QosError, QosProfile, dump_offered_qos, parse_offered_qos
from .reader import BagMessage, BagReader, TopicInfo
from .repair import repair_bag
from .writer import BagExistsError, BagWriter, new_bag_path

__all__ = [
    "DEFAULT_LIMITS", "BagError", "BagExistsError", "BagMessage", "BagReader", "BagWriter",
    "IncompleteBagError", "Limits", "MessageDefinitionError", "QosError", "QosProfile",
    "TopicInfo", "dump_offered_qos", "message_definition", "new_bag_path", "parse_offered_qos",
    "repair_bag",
]
