# Parameters of the gdls_ik nodes, one section per node (ROS 2 params-file format), written from the schema
# (gdls_ik/schema/parameters.yaml) by `python -m gdls_ik.schema.config_yaml > config/ik_node.yaml`:
#   ik_node --ros-args --params-file config/ik_node.yaml -p robot:=topic -p base_link:=base_link -p tip_link:=tool0
# A later --params-file (the tuner's config/tuned/<robot>.yaml) and -p name:=value after it override these.
# "/**/ik_node" matches a node named ik_node in any namespace; the tuner's files say "ik_node", which matches
# only the root namespace (use "/**/ik_node" or "/<ns>/ik_node" there to tune a namespaced node).
# Each comment: what the parameter does, its unit and domain; [runtime] entries may change while the node
# runs (`ros2 param set`), a value outside its domain is rejected and the old one kept; the others are read
# at start, and a bad one stops the node with one line (exit code 2). docs/nodes.md has the details.
/**/ik_node:
  ros__parameters:
    robot: ""                      # no default: topic on a real arm (ik_node: the URDF from robot_description_topic, as robot_state_publisher publishes it), or a built-in robot name (irb2000, amtec, ur5e, panda, iiwa14), a robot YAML / URDF path; ignored when robot_description is set
    robot_description: ""          # URDF text; needs base_link and tip_link
    base_link: ""                  # URDF: first link of the chain
    tip_link: ""                   # URDF: tool link of the chain
    method: gdls                   # [runtime] resolver: the damping law (docs/methods.md); one of gdls, dls, cdls, mdls, nakamura, sdls, pinv, servo, gdls_adaptive
    lambda_max: 0.09               # [runtime] λ_max, the largest damping factor (eq. 9) (σ's unit); in [0, 1e+06]
    epsilon: 0.037                 # [runtime] ε, the size of the singular region (eq. 9; gdls, mdls, cdls) (σ's unit); in [1e-12, 1e+06]
    manipulability_threshold: 0.034 # [runtime] w₀ of nakamura: damping acts where the manipulability w = Π σ_i < w₀ (Π σ_i); in [1e-30, 1e+30]
    gamma_max: 0.7853981633974483  # [runtime] γ_max of sdls: the per-direction joint-speed clamp (rad/s); in [1e-09, 1000]
    cdls_scope: smallest           # [runtime] which directions cdls damps: smallest (Chiaverini), singular (σ_i < ε, KDL's wdls) or all; one of smallest, singular, all
    lower_singularity_threshold: 17.0 # [runtime] servo: start decelerating when the condition number κ = σ_1/σ_6 exceeds this (MoveIt Servo's, Jazzy default) (σ_1/σ_6); in (0, 1e+30]
    hard_stop_singularity_threshold: 30.0 # [runtime] servo: halt (scale 0, whatever the direction) when κ reaches this (MoveIt Servo's, Jazzy default); must be above lower_singularity_threshold with method servo (to move them past each other, set both in one SetParametersAtomically call; through SetParameters each is checked against the other's current value) (σ_1/σ_6); in (0, 1e+30]
    leaving_singularity_threshold_multiplier: 2.0 # [runtime] servo: moving away, the ramp reaches 0 at κ_low + this·(κ_hard − κ_low) instead of κ_hard (MoveIt Servo's, Jazzy default); in (0, 1e+06]
    singularity_direction: first_order # [runtime] servo: 'towards the singularity' from J alone — first_order (Servo's probe test to first order) or rate (dκ/dt > 0 along J⁺Ẋ); one of first_order, rate
    adaptive_ratio: 0.53           # [runtime] gdls_adaptive: a = λ_max/ε, the shape of the Gaussian (0.53: the static tuner's optimum shape); in [0.001, 1000]
    adaptive_tau: 0.2              # [runtime] gdls_adaptive: ε rises at once and falls with this time constant; 0: no filter (s); in [0, 3600]
    adaptive_epsilon_min: 0.001    # [runtime] gdls_adaptive: floor of ε (1e-3: the pure law; the tuned ε, with adaptive_ratio = tuned λ_max/ε: the hybrid) (σ's unit); in [1e-12, 1e+06]
    executor: events               # rclpy executor: events (EventsExecutor) or single (SingleThreadedExecutor); one of events, single
    robot_description_topic: /robot_description # with robot: topic, the URDF is read from this topic (transient local, as robot_state_publisher publishes it), with base_link and tip_link; the node waits (NO_ROBOT_MODEL) until it arrives
    base_frame: ""                 # frame id of base-frame twists (an empty frame_id means the base too; read in the chain's base axes); empty: the base_link parameter if set, else base_link
    tool_frame: ""                 # frame id of tool-frame twists (twist_stamped only); empty: the tip_link parameter if set, else tool0; any other link of a URDF chain is accepted too (docs/nodes.md: Twist frames)
    max_joint_velocity: 0.8        # [runtime] Δ: bound on ‖q̇‖; ik_node scales its output down to it keeping its direction (eq. 10), gdls_adaptive meets it by construction; .inf: none (rad/s); in [1e-09, inf]
    rate_hz: 100.0                 # control rate (Hz); in [0.01, 10000]
    command_interface: velocity    # [runtime] velocity: q̇ on joint_velocity_cmd (JointGroupVelocityController); position: q + q̇·T on joint_position_cmd (forward_position_controller); trajectory: a one-point JointTrajectory on joint_trajectory (JointTrajectoryController). Set at runtime, it switches at the next cycle: the old interface gets one stop, the new one starts from the measured joint state, q̇ ramps on (docs/nodes.md); one of velocity, position, trajectory
    trigger: timer                 # timer: one cycle per 1/rate_hz; twist: one per received twist (lowest latency; at most 2 kHz sustained), the timer's cycles taking over 1.6 periods after the last twist; one of timer, twist
    autostart: true                # configure and activate at start, as an unmanaged node (false: a managed node, waiting in unconfigured for ~/change_state: docs/nodes.md, Lifecycle)
    command_timeout: 0.1           # [runtime] a twist older than this is stale: the output ramps to zero (s); in (0, 3600]
    twist_hold: 0.0                # [runtime] a twist that follows a pause longer than command_timeout is held this long (a key press until the keyboard's auto-repeat starts, ~0.5 s); once twists stream, command_timeout applies again; 0: off (s); in [0, 10]
    joint_state_timeout: 0.1       # [runtime] a joint state older than this is stale: the output ramps to zero (s); in (0, 3600]
    joint_limit_margin: 0.05       # [runtime] a joint this close to a position limit never moves further toward it (rad or m); in [0, 1000]
    max_joint_acceleration: 20.0   # [runtime] per-joint bound on every change of the output; .inf: none (rad/s²); in [1e-09, inf]
    nullspace:
      objective: none              # [runtime] secondary task in the null space of J, for arms with more than 6 joints (docs/nullspace.md): none (off), joint_centering (towards each joint's mid-range, weighted by its range), posture (towards nullspace.posture), manipulability (up the gradient of log √det(J Jᵀ)); one of none, joint_centering, posture, manipulability
      gain: 1.0                    # [runtime] q̇₀ = gain · the objective's direction: joint_centering −(q − c)/h² (c mid-range, h half range), posture −(q − posture), manipulability ∇ log w (rad²/s (posture: 1/s)); in [0, 1e+06]
      cap: 0.3                     # [runtime] bound on ‖q̇₀‖, hence on the null-space speed ‖N q̇₀‖ (the limits still hold for the sum) (rad/s); in [0, 1e+06]
      # posture: []                # [runtime] the posture objective's target in the model's joint order, within the joint limits; empty: the model's home (rad or m); a list of numbers
    pose:
      linear_gain: 2.0             # [runtime] k_v of the pose law v = k_v (p* − p) (~/target_pose; docs/nodes.md: Pose targets); at most rate_hz too (k·dt ≤ 1: no overshoot); 100 = a 10 ms time constant (1/s); in (0, 100]
      angular_gain: 2.0            # [runtime] k_ω of the pose law ω = k_ω log(R* Rᵀ); at most rate_hz too (1/s); in (0, 100]
      max_linear_speed: 0.1        # [runtime] cap on ‖v‖ of the pose law's twist (direction kept) (m/s); in (0, 1e+06]
      max_angular_speed: 0.5       # [runtime] cap on ‖ω‖ of the pose law's twist (direction kept) (rad/s); in (0, 1e+06]
      position_tolerance: 0.001    # [runtime] a pose target within this distance (and pose.orientation_tolerance) is reached: zeros, POSE_REACHED (m); in [0, 1000]
      orientation_tolerance: 0.01  # [runtime] a pose target within this rotation angle (and pose.position_tolerance) is reached (rad); in [0, 3.2]
    max_twist_linear: 1.5          # [runtime] twists with ‖v‖ above this are rejected as malformed (INVALID_INPUT) (m/s); in [1e-09, 1e+06]
    max_twist_angular: 3.0         # [runtime] twists with ‖ω‖ above this are rejected as malformed (rad/s); in [1e-09, 1e+06]
    twist_stamped: false           # subscribe geometry_msgs/TwistStamped (frame_id: base_frame, tool_frame or a link of the chain: the twist in its axes) instead of Twist
    qos_depth: 10                  # history depth of the subscriptions (reliable, keep last); an integer in [1, 10000]
    diagnostics_period: 1.0        # period of the /diagnostics summary (s); in [0.01, 3600]
    status_decimation: 1           # publish (and record) ~/status every Nth cycle, and at every cycle whose status code or command kind differs from the last one published; 1: every cycle. The command is published every cycle whatever N; an integer in [1, 1000]
    recording:
      enabled: true                # record the run to MCAP
      required: false              # the run must be recorded: the node refuses to start when recording is off, its folder cannot be written, or other runs' files leave less than 1 MB under recording.max_total_size; a recording that fails later makes /diagnostics ERROR (WARN when false)
      folder: ""                   # folder of the recordings; empty: $ROS_HOME/gdls_ik/recordings ($ROS_HOME defaults to ~/.ros)
      file: ""                     # file name (default <robot>_<method>_<UTC time>.mcap); a name in use gets a suffix -1, -2, … (never overwritten)
      trajectory: ""               # trajectory name stored in the metadata (the demo sets it)
      flush_period: 0.5            # close the chunk and flush this often: a SIGKILL loses at most this (s); in [0.01, 3600]
      chunk_size: 65536            # chunk size before compression; at most 64 MiB less 128 KiB, so that a chunk with the message that fills it stays within the 64 MiB the review inflates (bytes); an integer in [1, 66977792]
      compression: zstd            # chunk compression; one of zstd, lz4, none
      max_file_size: 67108864      # start the run's next file (<stem>_0001.mcap, …) once a file holds this much; 0: no split by size (bytes); an integer in [0, 1099511627776]
      max_duration: 0.0            # start the run's next file once a file spans this long; 0: no split by time (s); in [0, 1e+09]
      max_total_size: 2147483648   # cap on the .mcap files in the folder: this node's oldest files are removed (logged) to stay under it; files are then split at a quarter of it at most; 0: no cap (bytes); an integer in [0, 1099511627776]

/**/sim_arm:
  ros__parameters:
    robot: ""                      # no default: topic on a real arm (ik_node: the URDF from robot_description_topic, as robot_state_publisher publishes it), or a built-in robot name (irb2000, amtec, ur5e, panda, iiwa14), a robot YAML / URDF path; ignored when robot_description is set
    robot_description: ""          # URDF text; needs base_link and tip_link
    base_link: ""                  # URDF: first link of the chain
    tip_link: ""                   # URDF: tool link of the chain
    executor: events               # rclpy executor: events (EventsExecutor) or single (SingleThreadedExecutor); one of events, single
    base_frame: base_link          # frame_id of ee_pose
    rate_hz: 100.0                 # integration and publishing rate (Hz); in [0.01, 10000]
    command_timeout: 0.1           # a command older than this is dropped: the arm stops (s); in (0, 3600]
    # initial_positions: []        # start configuration in the model's joint order; empty: the model's home (else zeros) (rad or m); a list of numbers

/**/twist_player:
  ros__parameters:
    executor: events               # rclpy executor: events (EventsExecutor) or single (SingleThreadedExecutor); one of events, single
    trajectory: irb2000_1          # paper trajectory name or trajectory YAML path (closed loop from ee_pose)
    profile_file: ""               # CSV/YAML twist table t,vx,vy,vz,wx,wy,wz (open loop); overrides trajectory
    robot: ""                      # robot model for the trajectory's reference (default: the trajectory's robot)
    rate_hz: 100.0                 # publishing rate (Hz); in [0.01, 10000]
    start_delay: 0.5               # wait this long after ee_pose and a twist_cmd subscriber appear (s); in [0, 3600]
    settle_time: 0.5               # closed loop: keep correcting this long after the trajectory ends (s); in [0, 3600]
    pose_timeout: 0.2              # closed loop: publish nothing while ee_pose is older than this (s); in (0, 3600]
    twist_stamped: false           # publish TwistStamped with header.frame_id = frame_id
    frame_id: ""                   # frame of the stamped twists (ik_node's base_frame or tool_frame)
    exit_when_done: false          # exit after the profile ends
    # target_pose: []              # x, y, z, qx, qy, qz, qw in frame_id (empty: the base frame), or 7 values for each of several targets in turn: stream each pose target on ik_node/target_pose for pose_duration instead of a twist profile; empty: off (m and a unit quaternion); a list of numbers
    pose_duration: 10.0            # how long each target of target_pose is streamed (after the last, ik_node goes stale and stops) (s); in (0, 3600]
