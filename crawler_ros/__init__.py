"""crawler_ros: an exact simulator of a bio-inspired crawler, with ROS 2 nodes and MCAP tools.

Layers, each importable without the ones above it:
``crawler_ros.model`` (the exact solver, no ROS), ``crawler_ros.cli`` (the command line).
"""

__version__ = "0.1.0"
