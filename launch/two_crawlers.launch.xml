<?xml version="1.0"?>
<!--
  Two crawlers side by side, each in its own namespace (robot1 walks backward, robot2
  forward), on the wall clock, and one recorder for both.

    ros2 launch crawler_ros two_crawlers.launch.xml
    ros2 launch crawler_ros two_crawlers.launch.xml amplitude:=8.0

  The simulators run in wall mode: /clock is one per ROS domain, so two lock-step simulators
  cannot share one (run them in two domains instead, ROS_DOMAIN_ID). Every name of a node is
  relative except /clock and /diagnostics, so a namespace is all a second crawler needs.
  The offline tools (plot, export, resim) pick one crawler of the bag by its namespace
  (crawler-ros plot -h).
  Needs a ROS 2 Jazzy install with crawler_ros built by colcon (ros2 launch is not on PyPI).
-->
<launch>
  <arg name="record" default="true"
       description="start crawler_recorder (a new bag runs/crawler_TIME in the working directory)"/>
  <arg name="amplitude" default="6.0" description="eta*tau of both gaits"/>

  <node pkg="crawler_ros" exec="crawler_sim" name="crawler_sim" namespace="robot1"
        output="screen">
    <param from="$(find-pkg-share crawler_ros)/config/crawler.yaml"/>
  </node>
  <node pkg="crawler_ros" exec="crawler_gait" name="crawler_gait" namespace="robot1"
        output="screen">
    <param name="gait" value="backward"/>
    <param name="amplitude" value="$(var amplitude)"/>
    <param name="command_rate" value="50.0"/>
  </node>

  <node pkg="crawler_ros" exec="crawler_sim" name="crawler_sim" namespace="robot2"
        output="screen">
    <param from="$(find-pkg-share crawler_ros)/config/crawler.yaml"/>
  </node>
  <node pkg="crawler_ros" exec="crawler_gait" name="crawler_gait" namespace="robot2"
        output="screen">
    <param name="gait" value="forward"/>
    <param name="amplitude" value="$(var amplitude)"/>
    <param name="command_rate" value="50.0"/>
  </node>

  <node pkg="crawler_ros" exec="crawler_recorder" name="crawler_recorder" output="screen"
        if="$(var record)">
    <param name="topics" value="['/diagnostics']"/>
    <param name="regex"
           value="^/robot[12]/(state|actuation|gait|markers|crawler_sim|joint_commands|joint_states|robot_description)(/.*)?$"/>
  </node>
</launch>
