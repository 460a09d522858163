<?xml version="1.0"?>
<!--
  The demo's run as three processes: crawler_sim in lock-step (it publishes /clock and waits
  for the controller's answer every tick), crawler_gait answering every tick, and
  crawler_recorder writing every topic with the simulation's time.

    ros2 launch crawler_ros lockstep.launch.xml
    ros2 launch crawler_ros lockstep.launch.xml gait:=forward amplitude:=8.0 periods:=10
    ros2 launch crawler_ros lockstep.launch.xml real_time_factor:=0.0

  The simulator starts as soon as the gait is there; the recorder may then miss the first
  ticks. For a complete recording start it paused and resume it once the recorder runs:
    ros2 launch crawler_ros lockstep.launch.xml start_paused:=true
    ros2 service call /crawler_sim/pause std_srvs/srv/SetBool "{data: false}"
  Afterwards: crawler-ros info / plot / resim on the bag (ros2 run crawler_ros crawler-ros).
  Needs a ROS 2 Jazzy install with crawler_ros built by colcon (ros2 launch is not on PyPI).
-->
<launch>
  <arg name="gait" default="backward"
       description="backward | forward | both_ways | both_ways_reverse (N = 2), lean, sawtooth"/>
  <arg name="amplitude" default="6.0" description="eta*tau, the change of eps per phase"/>
  <arg name="phase_duration" default="0.5" description="tau in seconds (a multiple of 1/rate)"/>
  <arg name="periods" default="4" description="periods to play (0 = until stopped)"/>
  <arg name="rate" default="100.0" description="ticks per simulated second"/>
  <arg name="real_time_factor" default="1.0" description="0 = as fast as possible"/>
  <arg name="start_paused" default="false" description="wait for ~/pause false"/>
  <arg name="record" default="true"
       description="start crawler_recorder (a new bag runs/crawler_TIME in the working directory)"/>

  <node pkg="crawler_ros" exec="crawler_sim" name="crawler_sim" output="screen">
    <param from="$(find-pkg-share crawler_ros)/config/crawler.yaml"/>
    <param name="clock_mode" value="lockstep"/>
    <param name="rate" value="$(var rate)"/>
    <param name="real_time_factor" value="$(var real_time_factor)"/>
    <param name="command_timeout" value="0.0"/>
    <param name="lockstep_timeout" value="5.0"/>
    <param name="start_paused" value="$(var start_paused)"/>
  </node>

  <!-- the end of the gait (periods > 0) ends the launch: the recorder finishes its bag -->
  <node pkg="crawler_ros" exec="crawler_gait" name="crawler_gait" output="screen"
        on_exit="shutdown">
    <param name="use_sim_time" value="true"/>
    <param name="gait" value="$(var gait)"/>
    <param name="amplitude" value="$(var amplitude)"/>
    <param name="phase_duration" value="$(var phase_duration)"/>
    <param name="periods" value="$(var periods)"/>
  </node>

  <node pkg="crawler_ros" exec="crawler_recorder" name="crawler_recorder" output="screen"
        if="$(var record)">
    <param name="use_sim_time" value="true"/>
  </node>
</launch>
