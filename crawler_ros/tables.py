"""The parameter table of every node, and its topics and services. No ROS import.

Each node declares exactly these parameters (``runner.declare``); ``--help``, the docs and the
launch-file test read them from here too. Cross-parameter rules live with each node's
validation; type, size and range live here.
"""

from __future__ import annotations

from .model.params import DEFAULTS
from .parameters import UNKNOWN_NAMES, Interface, Kind, Param, ParamTable, Unit

D, INT, B, S, DA, SA = (Kind.DOUBLE, Kind.INTEGER, Kind.BOOL, Kind.STRING, Kind.DOUBLE_ARRAY,
                      Kind.STRING_ARRAY)
#: Durations (to integer nanoseconds) and rates (to a period in nanoseconds): bounded by
#: their unit (``parameters.Unit``) to what fits int64 nanoseconds.
SEC, HZ = Unit.SECONDS, Unit.HERTZ
#: The largest count (periods, bytes) a parameter takes: far below int64, and a count times
#: a period in nanoseconds stays a plain Python int anyway.
MAX_COUNT = 10**15

CLOCK_MODES = ("wall", "sim", "lockstep")

#: What each crawler parameter (``model.params.PARAMETERS``) means, for the tables.
_CRAWLER_MEANING = {
    "stiffness": "k_i, one per segment (N values, > 0)",
    "rest_length": "L_i, reference length of each segment (N values, > 0)",
    "friction_forward": "F+: one value for all legs, or N+1 (> 0)",
    "friction_backward": "F-: one value for all legs, or N+1 (> 0)",
}


def crawler_params(prefix: str = "") -> tuple[Param, ...]:
    """The crawler's four parameters as table entries (``prefix`` before each meaning), with
    the model's defaults: the one group the simulator and the gait's closed loop share."""
    return tuple(Param(name, DA, list(DEFAULTS[name]), prefix + meaning, low=0.0,
                       low_open=True) for name, meaning in _CRAWLER_MEANING.items())


SIM = ParamTable(
    node="crawler_sim",
    summary="The exact crawler simulator: eps commands in, exact state out (legs, tensions, "
            "regime, slip events, markers, /diagnostics, /clock in the sim modes).",
    params=(
        *crawler_params(),
        Param("initial_eps", DA, [], "initial distortions eps_i (N values; empty = zeros)"),
        Param("initial_legs", DA, [], "initial absolute leg positions (N+1 values; "
              "empty = reference positions X_j)"),
        Param("rate", D, 100.0, "tick rate in Hz", low=1e-3, high=1e6, unit=HZ),
        Param("command_timeout", D, 0.5, "seconds without a valid rate command before the "
              "rates drop to 0 (node clock; 0 disables)", low=0.0, high=3600.0, unit=SEC),
        Param("max_eps_rate", D, 100.0, "commands with any |epsdot_i| above this are "
              "rejected (1/s), also trajectories that would need it", low=1e-9, high=1e9),
        Param("eps_rate_limit", D, 1.0, "actuation/eps: the speed (1/s, per segment, "
              "<= max_eps_rate) at which each eps_i moves to its target", low=0.0,
              low_open=True, high=1e9),
        Param("clock_mode", S, "wall", "wall: wall-clock ticks; sim: publish /clock, fixed "
              "1/rate steps; lockstep: sim plus one command per clock tick",
              choices=CLOCK_MODES, read_only=True),
        # times rate, a wall tick rate: >= 1e-6 keeps it >= 1e-9 Hz (timebase.MIN_HZ)
        Param("real_time_factor", D, 1.0, "speed of sim and lockstep time; 0 = as fast as "
              "possible", low=1e-6, high=1e6, off=0.0),
        Param("lockstep_timeout", D, 1.0, "lockstep: wall seconds to wait for the "
              "controller's answer before going on with the last command (no controller: "
              "time holds)", low=1e-3, high=3600.0, unit=SEC),
        Param("frame_id", S, "world", "frame of the published states and markers"),
        Param("publish_every", INT, 1, "publish the state every k-th tick", low=1,
              high=1_000_000),
        Param("start_paused", B, False, "start paused (resume with ~/pause false); in "
              "lockstep the handshake begins at the resume", read_only=True),
        Param("marker_rate", D, 20.0, "markers are published at most this often, in wall Hz "
              "(0 = every published tick)", low=1e-3, high=1000.0, unit=HZ, off=0.0),
        Param("ros2_control", B, False, "robot_description carries the <ros2_control> block "
              "(topic_based_ros2_control/TopicBasedSystem on joint_commands / joint_states) "
              "for a controller_manager"),
    ),
    interfaces=(
        Interface("actuation/eps_rate", "std_msgs/msg/Float64MultiArray", "sub",
                  "N distortion rates epsdot_i (1/s); held until replaced (watchdog: "
                  "command_timeout)"),
        Interface("actuation/eps", "std_msgs/msg/Float64MultiArray", "sub",
                  "N target distortions: each eps_i moves there at eps_rate_limit, then holds"),
        Interface("actuation/joint_trajectory", "trajectory_msgs/msg/JointTrajectory", "sub",
                  "joints segment_1..segment_N (a subset keeps the others), positions = eps, "
                  "time_from_start after header.stamp (0 = now); followed piecewise-linearly, "
                  "a new one replaces the rest of the old"),
        Interface("joint_commands", "sensor_msgs/msg/JointState", "sub",
                  "topic_based_ros2_control's commands: names segment_i, positions = eps "
                  "targets approached at eps_rate_limit (velocities then checked, not used); "
                  "without positions, velocities = rates (as actuation/eps_rate); no effort"),
        Interface("state/legs", "sensor_msgs/msg/JointState", "pub",
                  "leg_1..leg_N+1: position, mean velocity over the tick, friction force"),
        Interface("state/segments", "sensor_msgs/msg/JointState", "pub",
                  "segment_1..segment_N: eps_i, applied epsdot_i, tension T_i"),
        Interface("state/centroid", "geometry_msgs/msg/PointStamped", "pub",
                  "mean leg position (x)"),
        Interface("state/regime", "std_msgs/msg/String", "pub",
                  "one character per leg (+ forward, - backward, 0 still), active faces"),
        Interface("state/events", "std_msgs/msg/String", "pub",
                  "one JSON object per slip event, with its exact time"),
        Interface("state/model", "std_msgs/msg/String", "pub",
                  "latched JSON of the parameters a recording needs to be re-simulated"),
        Interface("state/calls", "std_msgs/msg/String", "pub",
                  "one JSON object per service call or action goal that changed the run (or "
                  "was refused): what, when (node time), the request and the result"),
        Interface("state/pieces", "std_msgs/msg/String", "pub",
                  "JSON of a published tick whose rate changed inside it (a target reached, "
                  "a trajectory knot): its exact constant-rate pieces, for resim"),
        Interface("joint_states", "sensor_msgs/msg/JointState", "pub",
                  "every published tick, as state/segments: segment_i, position eps_i, "
                  "velocity epsdot_i, effort T_i (topic_based_ros2_control reads it)"),
        Interface("robot_description", "std_msgs/msg/String", "pub",
                  "latched URDF from the parameters: links leg_1..leg_N+1 (sphere and segment "
                  "halves), joints segment_i (prismatic, position eps_i); again on a change of "
                  "rest_length, frame_id, max_eps_rate or ros2_control"),
        Interface("/tf", "tf2_msgs/msg/TFMessage", "pub",
                  "every published tick: leg_1..leg_N+1 (prefixed robot1/ in /robot1) as "
                  "children of frame_id at x = the leg's position, stamped as the state"),
        Interface("markers", "visualization_msgs/msg/MarkerArray", "pub",
                  "body, legs coloured by regime, the stasis polygon (N = 2)"),
        Interface("~/rejected", "std_msgs/msg/String", "pub",
                  "the reason for every rejected command (any of the three topics)"),
        Interface("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "pub",
                  "1 Hz status: tick rate, commands, watchdog, events, messages published "
                  "per state topic"),
        Interface("/clock", "rosgraph_msgs/msg/Clock", "pub",
                  "sim and lockstep modes: simulated time from 0"),
        Interface("~/instance", "std_msgs/msg/String", "pub",
                  "latched: when this node started and its host:pid (a namesake that started "
                  "later refuses to run); said again every 0.5 s for its first 30 s, and for 30 s "
                  "after a namesake that started later is heard"),
        Interface("~/get_simulator_features", "simulation_interfaces/srv/"
                  "GetSimulatorFeatures", "service", "what is implemented (reset, its scopes, "
                  "state getting/setting/pause, stepping single/multiple/action)"),
        Interface("~/get_simulation_state", "simulation_interfaces/srv/GetSimulationState",
                  "service", "PLAYING, PAUSED or STOPPED (paused and reset)"),
        Interface("~/set_simulation_state", "simulation_interfaces/srv/SetSimulationState",
                  "service", "play, pause, stop (pause and reset all), quit (the node ends, "
                  "exit 0)"),
        Interface("~/reset_simulation", "simulation_interfaces/srv/ResetSimulation", "service",
                  "scope TIME (clock to 0; sim and lockstep), STATE (eps and legs to the initial "
                  "state), DEFAULT/ALL"),
        Interface("~/step_simulation", "simulation_interfaces/srv/StepSimulation", "service",
                  "while paused: exactly `steps` ticks, answered when done"),
        Interface("~/simulate_steps", "simulation_interfaces/action/SimulateSteps", "action",
                  "while paused: `steps` ticks, feedback after each; cancel stops at a tick"),
        Interface("~/follow_joint_trajectory", "control_msgs/action/FollowJointTrajectory",
                  "action", "the joint trajectory controller's action on segment_1..N: error "
                  "codes, tolerances, feedback every tick, preemption, cancel holds eps"),
        Interface("~/reset", "std_srvs/srv/Trigger", "service",
                  "back to the initial state, time goes on (= ResetSimulation STATE)"),
        Interface("~/pause", "std_srvs/srv/SetBool", "service",
                  "pause (true) / resume (false) (= SetSimulationState PAUSED / PLAYING)"),
        Interface("~/step", "std_srvs/srv/Trigger", "service",
                  "one tick while paused (= StepSimulation 1)"),
    ),
    notes=("Commands: the latest valid command to arrive on any command topic (actuation/*,\n"
           "joint_commands) or FollowJointTrajectory goal wins; a command larger than the limit\n"
           "is refused before it is deserialised. Lockstep: the simulator starts as soon as a\n"
           "controller is there (one node subscribed to /clock and publishing on a command\n"
           "topic), publishes /clock after each tick and ticks again when the controller answers\n"
           "on any command topic (or after lockstep_timeout with the last command). Without a\n"
           "controller, time holds and the node says so once; it goes on when one appears.\n"
           "use_sim_time is refused in wall mode. Two simulators of the same name and namespace:\n"
           "the newcomer refuses to start (exit 2). The services and actions are served by the\n"
           "node <name>_interfaces beside it (a call that waits for ticks never holds up the\n"
           "ticks); the standard ones need simulation_interfaces, control_msgs and tf2_msgs\n"
           "(pip path: crawler-ros build-interfaces). Frames: frame_id, then leg_1..leg_N+1\n"
           "(prefixed with the namespace: robot1/leg_1); no robot_state_publisher is needed (nor\n"
           "wanted: friction, not the joints, places the legs)."),
)

GAIT_NAMES = ("backward", "forward", "both_ways", "both_ways_reverse", "sawtooth", "lean",
              "file")

GAIT = ParamTable(
    node="crawler_gait",
    summary="Plays a gait on actuation/eps_rate, open or closed loop. With use_sim_time it "
            "answers every /clock message (the lock-step handshake of crawler_sim).",
    params=(
        Param("gait", S, "backward", "the gait to play (lean takes any N; the others N = 2; "
              "file: gait_file)", choices=GAIT_NAMES),
        Param("amplitude", D, 6.0, "eta*tau: change of eps per phase", low=0.0, low_open=True,
              high=1e9),
        Param("phase_duration", D, 0.5, "tau, seconds per phase", low=1e-9, unit=SEC),
        Param("periods", INT, 0, "periods to play (0 = until stopped)", low=0,
              high=MAX_COUNT),
        Param("gait_file", S, "", "gait: file -> a YAML list of phases, as the schedule: of "
              "a schedule file"),
        Param("closed_loop", B, False, "calibrated gait from the measured tension (backward, "
              "lean, forward)"),
        Param("segments", INT, 0, "N (0 = read it from state/segments)", low=0, high=10_000),
        Param("command_rate", D, 50.0, "Hz of the commands on wall time (without "
              "use_sim_time)", low=1e-3, high=1e5, unit=HZ),
        *crawler_params("closed loop: the simulated crawler's "),
    ),
    interfaces=(
        Interface("state/segments", "sensor_msgs/msg/JointState", "sub",
                  "the crawler's N (and its tension, closed loop)"),
        Interface("/clock", "rosgraph_msgs/msg/Clock", "sub",
                  "with use_sim_time: one answer per clock message"),
        Interface("actuation/eps_rate", "std_msgs/msg/Float64MultiArray", "pub",
                  "the gait's rates"),
        Interface("gait/phase", "std_msgs/msg/String", "pub", "period and phase, on change"),
    ),
    notes="A finite gait (periods > 0) ends the run: its last command is zero rates; once the "
          "simulator has taken it\n(lock-step: the next /clock), the gait prints a one-line "
          "summary and exits 0. A lock-step simulator\nthen holds time and says once that it "
          "waits for a controller.",
)

#: Recorded by default; relative names resolve in the recorder's namespace.
DEFAULT_TOPICS = ["state/legs", "state/segments", "state/centroid", "state/regime",
                  "state/events", "state/model", "state/calls", "state/pieces", "markers",
                  "actuation/eps_rate", "actuation/eps", "actuation/joint_trajectory",
                  "joint_commands", "robot_description", "gait/phase", "crawler_sim/rejected",
                  "/clock", "/diagnostics"]

RECORDER = ParamTable(
    node="crawler_recorder",
    summary="Records topics to a bag (the rosbag2 dialect of MCAP) as they come, byte for "
            "byte; topics are discovered as they appear.",
    params=(
        Param("output", S, "", "bag directory; empty = a new runs/<timestamp> (an existing "
              "path is refused)", read_only=True),
        Param("topics", SA, DEFAULT_TOPICS, "topics to record (relative names are in our "
              "namespace)", read_only=True),
        Param("regex", S, "", "also record every topic whose full name matches this regex",
              read_only=True),
        Param("exclude", SA, [""], "topics never to record", read_only=True),
        Param("exclude_regex", S, "", "never record topics whose full name matches this regex",
              read_only=True),
        Param("compression", S, "zstd", "chunk compression", choices=("zstd", "lz4", "none"),
              read_only=True),
        Param("chunk_size", INT, 1024 * 1024, "bytes per MCAP chunk (at most the bag "
              "readers' 64 MiB, so that every bag stays readable)", low=1024,
              high=64 << 20, read_only=True),
        Param("split_size", INT, 0, "start a new file after this many bytes (0 = never; "
              "else at least 1 MiB)", low=0, high=MAX_COUNT, read_only=True),
        Param("split_duration", D, 0.0, "start a new file after this many seconds (0 = never; "
              "else at least 1 s)", low=0.0, read_only=True, unit=SEC),
        Param("discovery_period", D, 0.2, "seconds between looks for new topics", low=0.01,
              high=3600.0, read_only=True, unit=SEC),
        Param("flush_period", D, 1.0, "seconds between forced chunk flushes (SIGKILL loses "
              "at most this)", low=0.01, high=3600.0, read_only=True, unit=SEC),
        Param("fsync", B, False, "fsync at every flush (survives power loss, costs time)",
              read_only=True),
    ),
    interfaces=(
        Interface("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "pub",
                  "1 Hz: messages recorded per topic, bytes, failures"),
        Interface("~/pause", "std_srvs/srv/Trigger", "service", "stop writing"),
        Interface("~/resume", "std_srvs/srv/Trigger", "service", "write again"),
        Interface("~/split", "std_srvs/srv/Trigger", "service", "start a new file now"),
    ),
    notes="Only topics of installed ROS message types (ament index) are recorded. At the "
          "end it prints what is durably in the bag (flushed) of what was received, and why "
          "the rest is not (paused, a full disk). After a SIGKILL or a full disk, "
          "`crawler-ros repair BAG` completes the bag.",
)

#: Wall seconds the player waits, at the end, for subscribers to acknowledge the tail.
REPLAY_ACK_TIMEOUT_S = 10.0
#: The replay plays once the graph shows another node and has not changed for this long (and
#: every subscriber it shows has matched): the subscribers already running get the head of
#: the bag.
REPLAY_DISCOVERY_QUIET_S = 1.0
#: A play_next or burst gives up once no message has gone out for this long while it waits.
REPLAY_STEP_TIMEOUT_S = 5.0

REPLAY = ParamTable(
    node="crawler_replay",
    summary="Plays a bag (ours or any rosbag2 MCAP) onto its topics with the recorded timing, "
            "with rosbag2's player controls (pause, resume, seek, rate, play next).",
    params=(
        Param("bag", S, "", "bag directory or .mcap file to play (required)", read_only=True),
        Param("rate", D, 1.0, "speed factor at the start (2.0 = twice as fast; ~/set_rate "
              "changes it while playing)", low=1e-6, high=1e6, read_only=True),
        Param("loop", B, False, "start again at the end", read_only=True),
        Param("start_offset", D, 0.0, "seconds into the bag to start at", low=0.0,
              read_only=True, unit=SEC),
        Param("start_paused", B, False, "start paused (~/resume, ~/play_next or a viewer's "
              "play button starts it)", read_only=True),
        Param("hold", B, False, "at the end of the bag, stay (paused at the end, ~/seek plays "
              "again) instead of exiting: for a viewer's playback bar", read_only=True),
        Param("topics", SA, [""], "topics to play (empty = all)", read_only=True),
        Param("remap", SA, [""], "'from:=to' topic remaps", read_only=True),
        Param("publish_clock", B, False, "publish /clock from the recorded log times (the "
              "recorded /clock, if any, is then not played)", read_only=True),
        Param("match_timeout", D, 5.0, "seconds to wait, at most, before playing, until every "
              "subscriber the ROS graph shows on a played topic has matched (a replay alone "
              "on its domain waits all of it; 0 = do not wait)",
              low=0.0, high=3600.0, read_only=True, unit=SEC),
        Param("wait_for_subscribers", D, 0.0, "seconds to wait, at most, for a subscriber on "
              "every played topic before starting (for subscribers that start later)",
              low=0.0, high=3600.0, read_only=True, unit=SEC),
    ),
    interfaces=(
        Interface("(the bag's topics)", "(as recorded)", "pub", "the recorded bytes"),
        Interface("/clock", "rosgraph_msgs/msg/Clock", "pub", "with publish_clock"),
        Interface("~/progress", "std_msgs/msg/String", "pub", "latched JSON: bag, state "
                  "(playing, paused, ended), time_ns, start_ns, end_ns, rate, played, "
                  "generation (+1 per seek or loop), loop; on every change and 10 Hz while "
                  "playing"),
        Interface("~/pause", "rosbag2_interfaces/srv/Pause", "service", "pause where it "
                  "stands"),
        Interface("~/resume", "rosbag2_interfaces/srv/Resume", "service", "play on from where "
                  "it stands (no jump, no racing to catch up)"),
        Interface("~/toggle_paused", "rosbag2_interfaces/srv/TogglePaused", "service",
                  "pause or resume"),
        Interface("~/is_paused", "rosbag2_interfaces/srv/IsPaused", "service", "paused (false "
                  "while playing and at the end)"),
        Interface("~/play_next", "rosbag2_interfaces/srv/PlayNext", "service", "while paused: "
                  "publish the next message now and answer once it is out; false when not "
                  "paused or at the end"),
        Interface("~/burst", "rosbag2_interfaces/srv/Burst", "service", "while paused: the "
                  "next num_messages at once (0 = to the end of the bag); actually_burst says "
                  "how many"),
        Interface("~/seek", "rosbag2_interfaces/srv/Seek", "service", "go to this time of the "
                  "bag (absolute, as the log times): the next message is the first at or "
                  "after it, /clock follows; false outside the bag (nothing changes)"),
        Interface("~/set_rate", "rosbag2_interfaces/srv/SetRate", "service", "a new speed "
                  "factor from now on; false unless 1e-6..1e6 (the rate stays)"),
        Interface("~/get_rate", "rosbag2_interfaces/srv/GetRate", "service", "the speed "
                  "factor"),
    ),
    notes="Every recorded topic is published under its recorded name (or its remap). A "
          "topic is played only if its type is a message of an installed ROS interface "
          "package (ament index) whose definition matches the bag's schema; others are "
          "refused by name. The controls are rosbag2's player services, named as under "
          "/rosbag2_player. Without rosbag2_interfaces (built by crawler-ros "
          "build-interfaces on the pip path) only ~/pause and ~/resume (std_srvs/srv/Trigger) "
          "and the topics ~/seek (builtin_interfaces/msg/Time) and ~/set_rate "
          "(std_msgs/msg/Float64) are served, said once. play_next and burst answer once "
          "their messages are out (after the head wait, if it is still on; giving up after "
          f"{REPLAY_STEP_TIMEOUT_S:g} s without one). Before playing, the player "
          "waits until the graph shows another node, has not changed for "
          f"{REPLAY_DISCOVERY_QUIET_S:g} s, and every subscriber it shows on a played topic "
          "has matched (at most match_timeout; it says so once). "
          "Before exiting, it waits (at most "
          f"{REPLAY_ACK_TIMEOUT_S:g} s) until reliable subscribers have acknowledged the "
          "last messages. Exit status: 0 played to the end (or a loop stopped), 1 playing "
          "failed, 2 invalid parameters or an unusable bag, 130 / 143 stopped by SIGINT / "
          "SIGTERM before the end (it says how much was played).",
)

FOXGLOVE = ParamTable(
    node="crawler_foxglove",
    summary="The live view: serves a running crawler (or a replay) to Foxglove over its "
            "WebSocket protocol (foxglove-sdk): the state topics, a 3D scene, the simulator's "
            "parameters and services, the simulation time.",
    params=(
        Param("host", S, "127.0.0.1", "address to listen on; anything but a loopback address "
              "lets whoever reaches the port set the simulator's parameters and call its "
              "services", read_only=True),
        Param("port", INT, 8765, "TCP port (0 = any free port; the log says which)", low=0,
              high=65535, read_only=True),
        Param("namespace", S, "", "the crawler's namespace (empty = this node's own)",
              read_only=True),
        Param("sim_node", S, "crawler_sim", "the simulator's node name, in that namespace",
              read_only=True),
        Param("scene_rate", D, 20.0, "3D scene and time updates per wall second (0 = no scene)",
              low=1e-3, high=1000.0, read_only=True, unit=HZ, off=0.0),
        Param("call_timeout", D, 3.0, "wall seconds to wait for the simulator (or the replay) "
              "to answer a parameter, service or playback request", low=0.01, high=60.0,
              read_only=True, unit=SEC),
        Param("replay_node", S, "crawler_replay", "the replay's node name, in that namespace: "
              "its ~/progress gives Foxglove's playback bar (empty = none)", read_only=True),
    ),
    interfaces=(
        Interface("state/*, actuation/*, gait/phase, <sim_node>/rejected", "(as published)",
                  "sub", "forwarded as they are (cdr, ros2msg schemas)"),
        Interface("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "sub", "forwarded"),
        Interface("/clock", "rosgraph_msgs/msg/Clock", "sub", "the time sent to Foxglove"),
        Interface("/parameter_events", "rcl_interfaces/msg/ParameterEvent", "sub",
                  "the simulator's parameter changes, pushed to Foxglove"),
        Interface("<sim_node>/reset, pause, step", "std_srvs", "service",
                  "called for Foxglove clients (JSON requests)"),
        Interface("<replay_node>/progress", "std_msgs/msg/String", "sub", "a replay's state: "
                  "Foxglove's playbackControl with the bag's time range"),
        Interface("<replay_node>/pause, resume, seek, set_rate", "rosbag2_interfaces/srv",
                  "service", "called for Foxglove's play, pause, seek and speed (without "
                  "rosbag2_interfaces: the replay's fallback, Trigger services and topics)"),
    ),
    notes="Foxglove channels: every forwarded topic under its full ROS name, live/scene "
          "(foxglove.SceneUpdate) and\nlive/transforms (the frame 'crawler' at the centroid). "
          "Parameters: '<sim node>.<name>'. The port takes clients offering the subprotocol "
          "foxglove.sdk.v1, foxglove.sdk.v1.1 or the older foxglove.websocket.v1 (Lichtblick, "
          "PlotJuggler, roslibjs-foxglove). See docs/live.md.",
)

#: Node name -> table, for --help, the docs and the launch-file test.
TABLES: dict[str, ParamTable] = {t.node: t for t in (SIM, GAIT, RECORDER, REPLAY, FOXGLOVE)}


def reference_markdown() -> str:
    """``docs/nodes.md``: every node's parameters, topics and services, from the tables."""
    head = ("# Node reference\n\nGenerated from `crawler_ros/tables.py` (the tables the "
            "nodes declare their parameters from) by `python -m crawler_ros.tables > "
            "docs/nodes.md`; a test keeps it in sync. Every node prints the same with "
            "`--help`, and its version with `--version`. Relative names resolve in the "
            "node's namespace (`--ros-args -r __ns:=/robot1`).\n\n"
            f"{' '.join(UNKNOWN_NAMES.split()).replace('/**', '`/**`')}\n")
    return "\n".join([head, *(t.markdown_section() for t in TABLES.values())])


if __name__ == "__main__":
    print(reference_markdown(), end="")
