"""crawler_ros: an exact simulator of a bio-inspired crawler, with ROS 2 nodes and MCAP tools.

Layers, each importable without the ones above it (only ``nodes`` imports ROS):

- ``model``: the exact solver (stasis domain, projection, events, gaits, schedules);
- ``control``: gait controllers (open loop, calibrated closed loop);
- ``dialect``, ``parameters``: the topics' message conventions, the nodes' parameter tables;
- ``bag``, ``analysis``: MCAP bags in the rosbag2 dialect, runs read back, re-simulation;
- ``sim``: the simulator's engine (clock modes, lock-step, commands) without ROS;
- ``sweep``, ``live``: parameter sweeps (dask), what the Foxglove bridge serves;
- ``ros_env``: DDS kept on this machine, a domain of one's own (set before rclpy loads);
- ``nodes``: the rclpy nodes; ``cli``: the ``crawler-ros`` command line.
"""

__version__ = "0.1.0"  # == setup.py and package.xml (test_packaging checks)
