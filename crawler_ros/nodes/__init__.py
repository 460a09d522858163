"""ROS 2 nodes: thin rclpy adapters that move messages between DDS and the ROS-free engines
(``crawler_ros.sim``, ``control``, ``bag``, ``live``); no node imports another."""
