"""Bags in the rosbag2 dialect of MCAP: plain Python + mcap, no ROS import.

A bag is a directory with ``metadata.yaml`` and one or more ``<name>_<i>.mcap`` files, as
``ros2 bag record -s mcap`` writes it.
"""

from .msgdefs import MessageDefinitionError, message_definition
from .qos import QosProfile, dump_offered_qos
from .reader import BagMessage, BagReader, TopicInfo
from .repair import repair_bag
from .writer import BagExistsError, BagWriter, new_bag_path

__all__ = [
    "BagExistsError", "BagMessage", "BagReader", "BagWriter", "MessageDefinitionError",
    "QosProfile", "TopicInfo", "dump_offered_qos", "message_definition", "new_bag_path",
    "repair_bag",
]
