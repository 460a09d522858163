"""ROS 2 nodes: thin rclpy adapters around ``crawler_ros.model``."""
