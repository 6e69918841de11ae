# Every parameter a user can set, declared once (in the spirit of MoveIt Servo's servo_parameters.yaml).
# From this file come: the nodes' declarations and their ROS descriptors (read-only flag, the range as a
# FloatingPointRange / IntegerRange, so `ros2 param describe` shows it), the validation in the nodes, the
# Python API (Resolver) and the tuner, every executable's --help, and the check that config/ik_node.yaml
# documents exactly what the nodes declare (test/test_schema.py).
#
# An entry:  name: {type, default, description, unit, read_only (default true), and a domain:
#   min / max (inclusive; min_open / max_open: true for a strict bound; .inf allowed as max), choices,
#   length (arrays)}.  Types: bool, int, double, string, double_array.
# Sections that other sections share are anchors (&name) merged with YAML's `<<:`.
#
# Why the numeric bounds (the arithmetic of eq. 7-9 must never over- or underflow into inf or NaN):
#   Resolver inputs are refused unless ‖J‖² + ‖Ẋ‖² ≤ 1e60, so every σ_i ≤ 1e30.
#   epsilon ≥ 1e-12:  (σ/ε)² ≤ (1e30/1e-12)² = 1e84, finite; the damping laws divide σ by ε before squaring
#                     (ε² alone underflows to 0 below ε ≈ 1.5e-162: the old form divided by zero).
#                     Any ε below ~1e-8·σ_1 (the resolution of σ at an exact singularity) damps nothing anyway.
#   epsilon ≤ 1e6, lambda_max ≤ 1e6: λ² ≤ 1e12 and σ² + λ² ≤ 1e60 + 1e12, finite (λ = 1e6 is "fully damped").
#   manipulability_threshold (w₀) in [1e-30, 1e30]: w = Π σ_i ≤ 1e180 and w/w₀ ≤ 1e210, finite.
#   gamma_max in [1e-9, 1e3] rad/s: a joint-speed clamp.
#   max_joint_velocity, max_joint_acceleration, max_twist_*: ≥ 1e-9, .inf (where allowed) means no bound; below
#                     ~1e-150 a command scaled to the bound squares into subnormals and ‖q̇‖ ≤ Δ fails by rounding.
#   rates in [0.01, 10000] Hz (the period must be a finite timer), times (timeouts, periods) ≤ 3600 s.

resolver: &resolver
  method:
    type: string
    default: gdls
    read_only: false
    choices: [gdls, dls, cdls, mdls, nakamura, sdls, pinv, servo, gdls_adaptive]
    description: "resolver: the damping law (docs/methods.md)"
  lambda_max:
    type: double
    default: 0.09
    read_only: false
    min: 0.0
    max: 1.0e+6
    unit: "σ's unit"
    description: "λ_max, the largest damping factor (eq. 9)"
  epsilon:
    type: double
    default: 0.037
    read_only: false
    min: 1.0e-12
    max: 1.0e+6
    unit: "σ's unit"
    description: "ε, the size of the singular region (eq. 9; gdls, mdls, cdls)"
  manipulability_threshold:
    type: double
    default: 0.034
    read_only: false
    min: 1.0e-30
    max: 1.0e+30
    unit: "Π σ_i"
    description: "w₀ of nakamura: damping acts where the manipulability w = Π σ_i < w₀"
  gamma_max:
    type: double
    default: 0.7853981633974483
    read_only: false
    min: 1.0e-9
    max: 1000.0
    unit: rad/s
    description: "γ_max of sdls: the per-direction joint-speed clamp"
  cdls_scope:
    type: string
    default: smallest
    read_only: false
    choices: [smallest, singular, all]
    description: "which directions cdls damps: smallest (Chiaverini), singular (σ_i < ε, KDL's wdls) or all"
  lower_singularity_threshold:
    type: double
    default: 17.0
    read_only: false
    min: 0.0
    min_open: true
    max: 1.0e+30
    unit: "σ_1/σ_6"
    description: "servo: start decelerating when the condition number κ = σ_1/σ_6 exceeds this (MoveIt Servo's, Jazzy default)"
  hard_stop_singularity_threshold:
    type: double
    default: 30.0
    read_only: false
    min: 0.0
    min_open: true
    max: 1.0e+30
    unit: "σ_1/σ_6"
    description: "servo: halt (scale 0, whatever the direction) when κ reaches this (MoveIt Servo's, Jazzy default); must be above lower_singularity_threshold with method servo (to move them past each other, set both in one SetParametersAtomically call; through SetParameters each is checked against the other's current value)"
  leaving_singularity_threshold_multiplier:
    type: double
    default: 2.0
    read_only: false
    min: 0.0
    min_open: true
    max: 1.0e+6
    description: "servo: moving away, the ramp reaches 0 at κ_low + this·(κ_hard − κ_low) instead of κ_hard (MoveIt Servo's, Jazzy default)"
  singularity_direction:
    type: string
    default: first_order
    read_only: false
    choices: [first_order, rate]
    description: "servo: 'towards the singularity' from J alone — first_order (Servo's probe test to first order) or rate (dκ/dt > 0 along J⁺Ẋ)"
  adaptive_ratio:
    type: double
    default: 0.53
    read_only: false
    min: 1.0e-3
    max: 1000.0
    description: "gdls_adaptive: a = λ_max/ε, the shape of the Gaussian (0.53: the static tuner's optimum shape)"
  adaptive_tau:
    type: double
    default: 0.2
    read_only: false
    min: 0.0
    max: 3600.0
    unit: s
    description: "gdls_adaptive: ε rises at once and falls with this time constant; 0: no filter"
  adaptive_epsilon_min:
    type: double
    default: 1.0e-3
    read_only: false
    min: 1.0e-12
    max: 1.0e+6
    unit: "σ's unit"
    description: "gdls_adaptive: floor of ε (1e-3: the pure law; the tuned ε, with adaptive_ratio = tuned λ_max/ε: the hybrid)"

# Python API only (gdls_ik.Resolver), not a node parameter; Δ is also ik_node's (its speed limit).
resolver_api:
  max_joint_velocity: &max_joint_velocity
    type: double
    default: 0.8
    read_only: false
    min: 1.0e-9
    max: .inf
    unit: rad/s
    description: "Δ: bound on ‖q̇‖; ik_node scales its output down to it keeping its direction (eq. 10), gdls_adaptive meets it by construction; .inf: none"
  rcond:
    type: double
    default: 1.0e-6
    min: 0.0
    max: 1.0
    description: "directions with σ_i² + λ_i² ≤ (rcond·σ_1)² are dropped (pinv's truncation)"

robot_model: &robot_model
  robot:
    type: string
    default: ""
    required: true
    description: "no default: topic on a real arm (ik_node: the URDF from robot_description_topic, as robot_state_publisher publishes it), or a built-in robot name (irb2000, amtec, ur5e, panda, iiwa14), a robot YAML / URDF path; ignored when robot_description is set"
  robot_description:
    type: string
    default: ""
    description: "URDF text; needs base_link and tip_link"
  base_link:
    type: string
    default: ""
    description: "URDF: first link of the chain"
  tip_link:
    type: string
    default: ""
    description: "URDF: tool link of the chain"

executor: &executor
  executor:
    type: string
    default: events
    choices: [events, single]
    description: "rclpy executor: events (EventsExecutor) or single (SingleThreadedExecutor)"

ik_node:
  <<: [*robot_model, *resolver, *executor]
  robot_description_topic:
    type: string
    default: /robot_description
    description: "with robot: topic, the URDF is read from this topic (transient local, as robot_state_publisher publishes it), with base_link and tip_link; the node waits (NO_ROBOT_MODEL) until it arrives"
  base_frame:
    type: string
    default: ""
    description: "frame id of base-frame twists (an empty frame_id means the base too; read in the chain's base axes); empty: the base_link parameter if set, else base_link"
  tool_frame:
    type: string
    default: ""
    description: "frame id of tool-frame twists (twist_stamped only); empty: the tip_link parameter if set, else tool0; any other link of a URDF chain is accepted too (docs/nodes.md: Twist frames)"
  max_joint_velocity: *max_joint_velocity
  rate_hz:
    type: double
    default: 100.0
    min: 0.01
    max: 10000.0
    unit: Hz
    description: "control rate"
  command_interface:
    type: string
    default: velocity
    read_only: false
    choices: [velocity, position, trajectory]
    description: "velocity: q̇ on joint_velocity_cmd (JointGroupVelocityController); position: q + q̇·T on joint_position_cmd (forward_position_controller); trajectory: a one-point JointTrajectory on joint_trajectory (JointTrajectoryController). Set at runtime, it switches at the next cycle: the old interface gets one stop, the new one starts from the measured joint state, q̇ ramps on (docs/nodes.md)"
  trigger:
    type: string
    default: timer
    choices: [timer, twist]
    description: "timer: one cycle per 1/rate_hz; twist: one per received twist (lowest latency; at most 2 kHz sustained), the timer's cycles taking over 1.6 periods after the last twist"
  autostart:
    type: bool
    default: true
    description: "configure and activate at start, as an unmanaged node (false: a managed node, waiting in unconfigured for ~/change_state: docs/nodes.md, Lifecycle)"
  command_timeout:
    type: double
    default: 0.1
    read_only: false
    min: 0.0
    min_open: true
    max: 3600.0
    unit: s
    description: "a twist older than this is stale: the output ramps to zero"
  twist_hold:
    type: double
    default: 0.0
    read_only: false
    min: 0.0
    max: 10.0
    unit: s
    description: "a twist that follows a pause longer than command_timeout is held this long (a key press until the keyboard's auto-repeat starts, ~0.5 s); once twists stream, command_timeout applies again; 0: off"
  joint_state_timeout:
    type: double
    default: 0.1
    read_only: false
    min: 0.0
    min_open: true
    max: 3600.0
    unit: s
    description: "a joint state older than this is stale: the output ramps to zero"
  joint_limit_margin:
    type: double
    default: 0.05
    read_only: false
    min: 0.0
    max: 1000.0
    unit: rad or m
    description: "a joint this close to a position limit never moves further toward it"
  max_joint_acceleration:
    type: double
    default: 20.0
    read_only: false
    min: 1.0e-9
    max: .inf
    unit: rad/s²
    description: "per-joint bound on every change of the output; .inf: none"
  nullspace.objective:
    type: string
    default: none
    read_only: false
    choices: [none, joint_centering, posture, manipulability]
    description: "secondary task in the null space of J, for arms with more than 6 joints (docs/nullspace.md): none (off), joint_centering (towards each joint's mid-range, weighted by its range), posture (towards nullspace.posture), manipulability (up the gradient of log √det(J Jᵀ))"
  nullspace.gain:
    type: double
    default: 1.0
    read_only: false
    min: 0.0
    max: 1.0e+6
    unit: "rad²/s (posture: 1/s)"
    description: "q̇₀ = gain · the objective's direction: joint_centering −(q − c)/h² (c mid-range, h half range), posture −(q − posture), manipulability ∇ log w"
  nullspace.cap:
    type: double
    default: 0.3
    read_only: false
    min: 0.0
    max: 1.0e+6
    unit: rad/s
    description: "bound on ‖q̇₀‖, hence on the null-space speed ‖N q̇₀‖ (the limits still hold for the sum)"
  nullspace.posture:
    type: double_array
    default: []
    read_only: false
    unit: rad or m
    description: "the posture objective's target in the model's joint order, within the joint limits; empty: the model's home"
  pose.linear_gain:
    type: double
    default: 2.0
    read_only: false
    min: 0.0
    min_open: true
    max: 100.0
    unit: 1/s
    description: "k_v of the pose law v = k_v (p* − p) (~/target_pose; docs/nodes.md: Pose targets); at most rate_hz too (k·dt ≤ 1: no overshoot); 100 = a 10 ms time constant"
  pose.angular_gain:
    type: double
    default: 2.0
    read_only: false
    min: 0.0
    min_open: true
    max: 100.0
    unit: 1/s
    description: "k_ω of the pose law ω = k_ω log(R* Rᵀ); at most rate_hz too"
  pose.max_linear_speed:
    type: double
    default: 0.1
    read_only: false
    min: 0.0
    min_open: true
    max: 1.0e+6
    unit: m/s
    description: "cap on ‖v‖ of the pose law's twist (direction kept)"
  pose.max_angular_speed:
    type: double
    default: 0.5
    read_only: false
    min: 0.0
    min_open: true
    max: 1.0e+6
    unit: rad/s
    description: "cap on ‖ω‖ of the pose law's twist (direction kept)"
  pose.position_tolerance:
    type: double
    default: 1.0e-3
    read_only: false
    min: 0.0
    max: 1000.0
    unit: m
    description: "a pose target within this distance (and pose.orientation_tolerance) is reached: zeros, POSE_REACHED"
  pose.orientation_tolerance:
    type: double
    default: 0.01
    read_only: false
    min: 0.0
    max: 3.2
    unit: rad
    description: "a pose target within this rotation angle (and pose.position_tolerance) is reached"
  max_twist_linear:
    type: double
    default: 1.5
    read_only: false
    min: 1.0e-9
    max: 1.0e+6
    unit: m/s
    description: "twists with ‖v‖ above this are rejected as malformed (INVALID_INPUT)"
  max_twist_angular:
    type: double
    default: 3.0
    read_only: false
    min: 1.0e-9
    max: 1.0e+6
    unit: rad/s
    description: "twists with ‖ω‖ above this are rejected as malformed"
  twist_stamped:
    type: bool
    default: false
    description: "subscribe geometry_msgs/TwistStamped (frame_id: base_frame, tool_frame or a link of the chain: the twist in its axes) instead of Twist"
  qos_depth:
    type: int
    default: 10
    min: 1
    max: 10000
    description: "history depth of the subscriptions (reliable, keep last)"
  diagnostics_period:
    type: double
    default: 1.0
    min: 0.01
    max: 3600.0
    unit: s
    description: "period of the /diagnostics summary"
  status_decimation:
    type: int
    default: 1
    min: 1
    max: 1000
    description: "publish (and record) ~/status every Nth cycle, and at every cycle whose status code or command kind differs from the last one published; 1: every cycle. The command is published every cycle whatever N"
  recording.enabled:
    type: bool
    default: true
    description: "record the run to MCAP"
  recording.required:
    type: bool
    default: false
    description: "the run must be recorded: the node refuses to start when recording is off, its folder cannot be written, or other runs' files leave less than 1 MB under recording.max_total_size; a recording that fails later makes /diagnostics ERROR (WARN when false)"
  recording.folder:
    type: string
    default: ""
    description: "folder of the recordings; empty: $ROS_HOME/gdls_ik/recordings ($ROS_HOME defaults to ~/.ros)"
  recording.file:
    type: string
    default: ""
    description: "file name (default <robot>_<method>_<UTC time>.mcap); a name in use gets a suffix -1, -2, … (never overwritten)"
  recording.trajectory:
    type: string
    default: ""
    description: "trajectory name stored in the metadata (the demo sets it)"
  recording.flush_period:
    type: double
    default: 0.5
    min: 0.01
    max: 3600.0
    unit: s
    description: "close the chunk and flush this often: a SIGKILL loses at most this"
  recording.chunk_size:
    type: int
    default: 65536
    min: 1
    max: 66977792
    unit: bytes
    description: "chunk size before compression; at most 64 MiB less 128 KiB, so that a chunk with the message that fills it stays within the 64 MiB the review inflates"
  recording.compression:
    type: string
    default: zstd
    choices: [zstd, lz4, none]
    description: "chunk compression"
  recording.max_file_size:
    type: int
    default: 67108864
    min: 0
    max: 1099511627776
    unit: bytes
    description: "start the run's next file (<stem>_0001.mcap, …) once a file holds this much; 0: no split by size"
  recording.max_duration:
    type: double
    default: 0.0
    min: 0.0
    max: 1.0e+9
    unit: s
    description: "start the run's next file once a file spans this long; 0: no split by time"
  recording.max_total_size:
    type: int
    default: 2147483648
    min: 0
    max: 1099511627776
    unit: bytes
    description: "cap on the .mcap files in the folder: this node's oldest files are removed (logged) to stay under it; files are then split at a quarter of it at most; 0: no cap"

sim_arm:
  <<: [*robot_model, *executor]
  base_frame:
    type: string
    default: base_link
    description: "frame_id of ee_pose"
  rate_hz:
    type: double
    default: 100.0
    min: 0.01
    max: 10000.0
    unit: Hz
    description: "integration and publishing rate"
  command_timeout:
    type: double
    default: 0.1
    min: 0.0
    min_open: true
    max: 3600.0
    unit: s
    description: "a command older than this is dropped: the arm stops"
  initial_positions:
    type: double_array
    default: []
    unit: rad or m
    description: "start configuration in the model's joint order; empty: the model's home (else zeros)"

twist_player:
  <<: *executor
  trajectory:
    type: string
    default: irb2000_1
    description: "paper trajectory name or trajectory YAML path (closed loop from ee_pose)"
  profile_file:
    type: string
    default: ""
    description: "CSV/YAML twist table t,vx,vy,vz,wx,wy,wz (open loop); overrides trajectory"
  robot:
    type: string
    default: ""
    description: "robot model for the trajectory's reference (default: the trajectory's robot)"
  rate_hz:
    type: double
    default: 100.0
    min: 0.01
    max: 10000.0
    unit: Hz
    description: "publishing rate"
  start_delay:
    type: double
    default: 0.5
    min: 0.0
    max: 3600.0
    unit: s
    description: "wait this long after ee_pose and a twist_cmd subscriber appear"
  settle_time:
    type: double
    default: 0.5
    min: 0.0
    max: 3600.0
    unit: s
    description: "closed loop: keep correcting this long after the trajectory ends"
  pose_timeout:
    type: double
    default: 0.2
    min: 0.0
    min_open: true
    max: 3600.0
    unit: s
    description: "closed loop: publish nothing while ee_pose is older than this"
  twist_stamped:
    type: bool
    default: false
    description: "publish TwistStamped with header.frame_id = frame_id"
  frame_id:
    type: string
    default: ""
    description: "frame of the stamped twists (ik_node's base_frame or tool_frame)"
  exit_when_done:
    type: bool
    default: false
    description: "exit after the profile ends"
  target_pose:
    type: double_array
    default: []
    unit: m and a unit quaternion
    description: "x, y, z, qx, qy, qz, qw in frame_id (empty: the base frame), or 7 values for each of several targets in turn: stream each pose target on ik_node/target_pose for pose_duration instead of a twist profile; empty: off"
  pose_duration:
    type: double
    default: 10.0
    min: 0.0
    min_open: true
    max: 3600.0
    unit: s
    description: "how long each target of target_pose is streamed (after the last, ik_node goes stale and stops)"

# gdls-tune (gdls_ik.tuning.TuneSettings): the problem of eq. 10-12 and the GA of Table 1 (docs/tuning.md).
# Defaults that depend on the robot (Δ, speed caps, trajectories, configuration) come from its model file.
tuner:
  method:
    type: string
    default: gdls
    choices: [gdls, dls, cdls, mdls, nakamura, sdls, servo, gdls_adaptive]
    description: "the method whose parameters are tuned"
  max_joint_velocity:
    type: double
    default: null
    min: 0.0
    min_open: true
    max: 1.0e+6
    unit: rad/s
    description: "Δ, eq. 10's constraint ‖q̇*‖ ≤ Δ (default: with --from-recording the max_joint_velocity the runs were recorded with, the smallest if they differ; else, or if no run records one, the robot file's, config/robots/<robot>.yaml; else, as for a URDF, the model's smallest joint velocity limit)"
  objective:
    type: string
    default: static
    choices: [static, trajectory, replay]
    description: "static: eq. 11-12 on a σ grid at one configuration; trajectory: closed-loop rollouts; replay: recorded runs replayed through ik_node's cycle (the default with --from-recording)"
  reduce:
    type: string
    default: integral
    choices: [integral, mean, max]
    description: "how ‖ė_x‖ is reduced: over σ (static), over time (trajectory), or over the replayed cycles of the recorded runs (replay: Σ of their ∫‖ė_x‖dt, that over their solved time, or the largest)"
  sigma_points:
    type: int
    default: 141
    min: 3
    max: 100000
    description: "σ grid points"
  sigma_sweep:
    type: string
    default: smallest
    choices: [smallest, singular, all]
    description: "which singular values of J(q) the grid σ replaces"
  twist_set:
    type: string
    default: worst
    choices: [worst, axes, sphere]
    description: "how the twists Ẋ are built from the speed caps"
  twist_samples:
    type: int
    default: 64
    min: 1
    max: 100000
    description: "size of the sphere twist set"
  max_linear_speed:
    type: double
    default: null
    min: 0.0
    max: 1000.0
    unit: m/s
    description: "static objective: linear speed cap of the twist set (default: the robot file's; with --from-recording, where it gives none or 0, the largest ‖v‖ the runs solved; else 0)"
  max_angular_speed:
    type: double
    default: null
    min: 0.0
    max: 1000.0
    unit: rad/s
    description: "static objective: angular speed cap of the twist set (default: the robot file's; with --from-recording, where it gives none or 0, the largest ‖ω‖ the runs solved; else 0)"
  cdls_scope:
    type: string
    default: smallest
    choices: [smallest, singular, all]
    description: "the cdls variant, fixed during the search"
  bits:
    type: int
    default: 16
    min: 2
    max: 52
    description: "bits per parameter"
  coding:
    type: string
    default: gray
    choices: [gray, binary]
    description: "how a parameter's bits read as an integer"
  population:
    type: int
    default: 300
    min: 4
    max: 1000000
    description: "population size"
  generations:
    type: int
    default: 100
    min: 1
    max: 1000000
    description: "generation cap"
  saturate:
    type: int
    default: 25
    min: 1
    max: 1000000
    description: "stop after this many generations with less than tolerance relative gain"
  tolerance:
    type: double
    default: 1.0e-6
    min: 0.0
    max: 1.0
    description: "relative gain of the best penalised objective counted as progress"
  crossover_probability:
    type: double
    default: 0.9
    min: 0.0
    max: 1.0
    description: "the paper's crossover fraction"
  elitism:
    type: int
    default: 5
    min: 0
    max: 1000000
    description: "best solutions carried over unchanged (below the population)"
  penalty:
    type: double
    default: 10.0
    min: 0.0
    min_open: true
    max: 1.0e+12
    description: "weight of the relative constraint violation in the penalised objective"
  seed:
    type: int
    default: 1
    min: 0
    max: 4294967295
    description: "random seed (GA and the sphere twists)"
