<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>crawler_ros</name>
  <version>0.1.0</version>
  <description>
    Exact quasi-static simulator of a bio-inspired N-segment crawler with directional dry
    friction (Gidoni and DeSimone), with ROS 2 nodes, gaits, and MCAP recording tools.
  </description>
  <!-- the address the repository's own commits are authored with (a noreply form) -->
  <maintainer email="maintainers@users.noreply.crawlerros.example">crawler_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- the standard interfaces (simulation control, FollowJointTrajectory, /tf, the replay's
       player services): a ROS install has them from its distribution; the pip path builds
       them (crawler-ros build-interfaces) -->
  <exec_depend>simulation_interfaces</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rosbag2_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- plots (crawler-ros plot, demo) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- mcap and mcap-ros2-support (runtime) have no rosdep key: setup.py's install_requires
       declares them and the README's colcon recipe installs them with pip, as it does the
       optional extras sweep (dask, distributed, pyarrow) and live (foxglove-sdk). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
