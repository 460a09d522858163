# controller_manager for crawler_sim through topic_based_ros2_control (a ROS 2 Jazzy install:
# ros-jazzy-ros2-control, ros-jazzy-ros2-controllers, ros-jazzy-topic-based-ros2-control).
# The joints are the default crawler's (N = 2): list segment_1..segment_N for another N.
# Checked here against the topic contract (names, types, QoS), not run: see docs/simulator.md.
controller_manager:
  ros__parameters:
    update_rate: 100  # Hz; crawler_sim's rate is its own (the hardware reads the latest state)
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    joint_trajectory_controller:
      type: joint_trajectory_controller/JointTrajectoryController

joint_trajectory_controller:
  ros__parameters:
    joints: [segment_1, segment_2]
    command_interfaces: [position]
    state_interfaces: [position, velocity]
    allow_partial_joints_goal: true
    # eps is approached at crawler_sim's eps_rate_limit: keep trajectories slower than it,
    # or the controller's tolerances (if you set any) see the lag
    constraints:
      stopped_velocity_tolerance: 0.01
      goal_time: 0.0
