# Parameters of the gdls_ik nodes, one section per node (ROS 2 params-file format):
#   ik_node --ros-args --params-file config/ik_node.yaml --params-file config/irb2000.yaml
# A later --params-file (the tuner's config/<robot>.yaml) and -p name:=value after it override these.
# "/**/ik_node" matches a node named ik_node in any namespace; the tuner's files say "ik_node", which
# matches only the root namespace (use "/**/ik_node" or "/<ns>/ik_node" there to tune a namespaced node).
# Units: s, m, rad. Entries marked [runtime] may change while the node runs (`ros2 param set`); a value
# outside its domain is rejected with the reason and the node keeps the old one. The others are read at start.
# docs/nodes.md describes topics, status codes and the safety behaviour.
/**/ik_node:
  ros__parameters:
    # Robot model: a built-in name (irb2000, amtec, ur5e, panda, iiwa14) or a robot YAML/URDF path,
    # or URDF text in robot_description with base_link/tip_link (then robot is ignored).
    robot: irb2000
    robot_description: ""
    base_link: ""
    tip_link: ""
    # Frames a TwistStamped may name (twist_stamped: true); an empty frame_id means base_frame.
    base_frame: base_link
    tool_frame: tool0
    # Resolver and its parameters (paper eq. 9, 10): the tuner's config/<robot>.yaml overrides these four.
    method: gdls              # [runtime] gdls, dls, cdls, mdls, nakamura, sdls, pinv
    lambda_max: 0.09          # [runtime] λ_max ≥ 0, largest damping factor
    epsilon: 0.037            # [runtime] ε > 0, size of the singular region
    gamma_max: 0.7853981633974483  # [runtime] γ_max > 0 of sdls (rad/s)
    max_joint_velocity: 0.8   # [runtime] Δ > 0: ‖q̇‖ is scaled down to it, direction kept (rad/s)
    # Loop
    rate_hz: 100.0            # control rate; 1000.0 is sustained (bench/node_latency.py)
    trigger: timer            # timer: a cycle each 1/rate_hz; twist: also a cycle on each twist (lowest latency)
    executor: events          # events (rclpy EventsExecutor, lower CPU) or single (SingleThreadedExecutor)
    qos_depth: 10             # history depth of the subscriptions (reliable, keep last)
    diagnostics_period: 1.0   # /diagnostics summary period
    # Safety
    command_timeout: 0.1      # [runtime] twist older than this: ramp q̇ to zero, then publish zeros
    joint_state_timeout: 0.1  # [runtime] joint state older than this: same
    joint_limit_margin: 0.05  # [runtime] a joint this close to a position limit never moves further toward it
    max_joint_acceleration: 20.0  # [runtime] per-joint |q̈| bound of the output (rad/s²); .inf: none
    max_twist_linear: 1.5     # [runtime] twists with ‖v‖ above this are rejected (INVALID_INPUT)
    max_twist_angular: 3.0    # [runtime] twists with ‖ω‖ above this are rejected
    twist_stamped: false      # subscribe geometry_msgs/TwistStamped instead of Twist
    # Recording (docs/recording.md): every run goes to <folder>/<robot>_<method>_<UTC time>.mcap
    recording:
      enabled: true
      folder: runs
      file: ""                # a fixed file name instead of the generated one
      trajectory: ""          # trajectory name for the metadata (the demo sets it)
      flush_period: 0.5       # a SIGKILL loses at most this much
      chunk_size: 65536       # bytes before compression
      compression: zstd       # zstd, lz4 or none

/**/sim_arm:
  ros__parameters:
    robot: irb2000
    robot_description: ""
    base_link: ""
    tip_link: ""
    base_frame: base_link     # frame_id of ee_pose
    rate_hz: 100.0            # integration and publishing rate
    command_timeout: 0.1      # no command for this long: the arm stops
    executor: events
    # initial_positions: [0.0, 0.2618, -1.5708, 0.0, 0.15, 0.0]   # default: the model's home

/**/twist_player:
  ros__parameters:
    trajectory: irb2000_1     # paper trajectory (closed loop from ee_pose) ...
    profile_file: ""          # ... or a CSV/YAML table t,vx,vy,vz,wx,wy,wz (open loop)
    robot: ""                 # default: the trajectory's robot
    rate_hz: 100.0
    start_delay: 0.5          # after ee_pose and a twist_cmd subscriber appear
    settle_time: 0.5          # keep correcting after the trajectory ends
    pose_timeout: 0.2         # stale ee_pose: publish nothing (ik_node then stops)
    twist_stamped: false
    frame_id: ""
    exit_when_done: false
    executor: events
