<?xml version="1.0"?>
<!--
  crawler_sim as a ros2_control system through topic_based_ros2_control: the real joint
  trajectory controller (and through it MoveIt) drives eps on segment_1..segment_N.

    ros2 launch crawler_ros ros2_control.launch.xml
    ros2 action send_goal /joint_trajectory_controller/follow_joint_trajectory \
      control_msgs/action/FollowJointTrajectory "{trajectory: {joint_names: [segment_1], \
      points: [{positions: [0.3], time_from_start: {sec: 2}}]}}"

  Needs a ROS 2 Jazzy install with ros-jazzy-ros2-control, ros-jazzy-ros2-controllers and
  ros-jazzy-topic-based-ros2-control, and crawler_ros built by colcon. crawler_sim serves the
  URDF with the <ros2_control> block (ros2_control:=true) on <namespace>/robot_description,
  which the controller_manager reads; its hardware writes <namespace>/joint_commands and reads
  <namespace>/joint_states. Checked against that contract (topics, types, QoS, names); not run
  on these machines (no ros2_control on PyPI).
-->
<launch>
  <arg name="namespace" default="crawler" description="crawler_sim's namespace"/>
  <arg name="params_file" default="$(find-pkg-share crawler_ros)/config/crawler.yaml"
       description="crawler_sim parameters (N must match the controllers' joints)"/>
  <arg name="controllers" default="$(find-pkg-share crawler_ros)/config/ros2_control/controllers.yaml"
       description="controller_manager parameters"/>

  <node pkg="crawler_ros" exec="crawler_sim" name="crawler_sim" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
    <param name="ros2_control" value="true"/>
  </node>
  <node pkg="controller_manager" exec="ros2_control_node" output="screen">
    <param from="$(var controllers)"/>
    <remap from="~/robot_description" to="/$(var namespace)/robot_description"/>
  </node>
  <node pkg="controller_manager" exec="spawner" args="joint_state_broadcaster" output="screen"/>
  <node pkg="controller_manager" exec="spawner" args="joint_trajectory_controller"
        output="screen"/>
</launch>
