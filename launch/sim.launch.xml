<?xml version="1.0"?>
<!--
  crawler_sim alone, with its parameter file (wall clock, 100 Hz: send it rates yourself).

    ros2 launch crawler_ros sim.launch.xml
    ros2 launch crawler_ros sim.launch.xml params_file:=my_crawler.yaml namespace:=robot1
    ros2 launch crawler_ros sim.launch.xml command_topic:=/my_controller/eps_rate

  Needs a ROS 2 Jazzy install with crawler_ros built by colcon (ros2 launch is not on PyPI).
-->
<launch>
  <arg name="params_file" default="$(find-pkg-share crawler_ros)/config/crawler.yaml"
       description="crawler_sim parameters (config/crawler.yaml lists them all)"/>
  <arg name="namespace" default="" description="the crawler's namespace, e.g. robot1"/>
  <arg name="command_topic" default="actuation/eps_rate"
       description="where the rate commands come from (std_msgs/Float64MultiArray)"/>

  <node pkg="crawler_ros" exec="crawler_sim" name="crawler_sim" namespace="$(var namespace)"
        output="screen">
    <param from="$(var params_file)"/>
    <remap from="actuation/eps_rate" to="$(var command_topic)"/>
  </node>
</launch>
