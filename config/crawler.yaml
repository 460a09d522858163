# Parameters of crawler_sim, for `--ros-args --params-file config/crawler.yaml`.
# `/**/crawler_sim` matches the node in any namespace (e.g. __ns:=/robot1).
/**/crawler_sim:
  ros__parameters:
    stiffness: [1.0, 1.0]          # k_i, one per segment (N values)
    rest_length: [1.0, 1.0]        # L_i
    friction_forward: [1.0]        # F+: one value for all legs, or N+1
    friction_backward: [1.5]       # F-: F+ < F- < 2F+ lets the two-segment crawler go both ways
    initial_eps: []                # empty = zeros
    initial_legs: []               # empty = reference positions X_j
    rate: 100.0                    # Hz
    command_timeout: 0.5           # s without a valid command -> rates 0 (0 disables)
    max_eps_rate: 100.0            # larger |epsdot_i| commands are rejected
    eps_rate_limit: 1.0            # actuation/eps targets: eps_i moves at this rate (1/s)
    clock_mode: wall               # wall | sim | lockstep
    real_time_factor: 1.0          # sim/lockstep speed; 0 = as fast as possible
    lockstep_timeout: 1.0          # s to wait for a command per lockstep tick
    start_paused: false            # resume with ~/pause false (lockstep: the handshake too)
    frame_id: world
    publish_every: 1               # publish the state every k-th tick
    marker_rate: 20.0              # Hz (wall) at most; 0 = with every published state
    ros2_control: false            # robot_description with the <ros2_control> block (topic_based_ros2_control)
