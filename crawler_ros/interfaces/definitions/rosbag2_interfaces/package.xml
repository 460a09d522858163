<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- Written by crawler_ros for `crawler-ros build-interfaces` (the pip path): the interfaces
     crawler_ros uses, with upstream's names and fields (so upstream's type hashes). A ROS
     install uses the distribution's package of this name instead. -->
<package format="3">
  <name>rosbag2_interfaces</name>
  <version>0.26.5</version>
  <description>The playback-control services of rosbag2_interfaces (pause, resume, toggle, is paused, play next, burst, seek, set and get rate), as crawler_replay serves them.</description>
  <maintainer email="maintainers@users.noreply.crawlerros.example">crawler_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_generator_c</buildtool_depend>
  <buildtool_depend>rosidl_typesupport_fastrtps_c</buildtool_depend>
  <buildtool_depend>rosidl_typesupport_c</buildtool_depend>
  <buildtool_depend>rosidl_generator_py</buildtool_depend>

  <depend>builtin_interfaces</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
