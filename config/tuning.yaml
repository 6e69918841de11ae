# Per-robot defaults of gdls-tune (gdls_ik/tuning): the choices section 4 of the paper leaves open.
# docs/tuning.md explains each one; every value can be overridden on the command line.
#   max_joint_velocity: Δ (rad/s), the constraint of eq. 10 (the paper's value for its two robots).
#   max_linear_speed / max_angular_speed: the end-effector speed caps Ẋ is built from (m/s, rad/s).
#   trajectories: what `--objective trajectory` rolls out when no --trajectory is given.
# A robot without an entry takes `default` (and needs --max-joint-velocity) and the trajectories whose
# `robot:` field names it.
default:
  max_linear_speed: 0.25
  max_angular_speed: 0.5
irb2000:
  max_joint_velocity: 0.8       # paper 5.1
  # The paper gives no speed for the IRB 2000. 0.25 m/s is the peak of its trajectories 1 and 2
  # (0.66 m in 5 s on a quintic: 1.875 * 0.66 / 5); both hold the orientation, so no angular speed.
  max_linear_speed: 0.25
  max_angular_speed: 0.0
  trajectories: [irb2000_1, irb2000_2]
amtec:
  max_joint_velocity: 0.6       # paper 5.2
  max_linear_speed: 0.28        # paper 5.2: 28 cm/s
  max_angular_speed: 0.2793     # paper 5.2: 16 deg/s
  trajectories: [amtec_1, amtec_2]
