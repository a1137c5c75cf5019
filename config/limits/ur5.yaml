# Joint limits of the Universal Robots UR5 (CB3), in the joint_limits format of MoveIt and
# ros2_control. Joint names: ur_description's ur5_robot.urdf.
# Velocity: the URDF's <limit velocity>, 3.15 rad/s (base, shoulder, elbow) and 3.2 rad/s
#   (wrists), i.e. the datasheet's 180 deg/s.
# Acceleration: UR publishes none (the arm limits torques, not accelerations).
#   5 rad/s^2 is the value Universal Robots' own MoveIt config (ur_moveit_config,
#   config/joint_limits.yaml) sets for every joint, "chosen conservatively to work in most
#   use cases".
# Jerk: UR publishes none and ur_moveit_config sets none. Chosen: 100 rad/s^3, so the
#   acceleration ramps from 0 to its 5 rad/s^2 limit in 0.05 s (25 periods of the UR
#   driver's 500 Hz loop): a smooth onset, where a step would jerk the arm visibly.
joint_limits:
  shoulder_pan_joint: {has_velocity_limits: true, max_velocity: 3.15,
                       has_acceleration_limits: true, max_acceleration: 5.0,
                       has_jerk_limits: true, max_jerk: 100.0}
  shoulder_lift_joint: {has_velocity_limits: true, max_velocity: 3.15,
                        has_acceleration_limits: true, max_acceleration: 5.0,
                        has_jerk_limits: true, max_jerk: 100.0}
  elbow_joint: {has_velocity_limits: true, max_velocity: 3.15,
                has_acceleration_limits: true, max_acceleration: 5.0,
                has_jerk_limits: true, max_jerk: 100.0}
  wrist_1_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: true, max_jerk: 100.0}
  wrist_2_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: true, max_jerk: 100.0}
  wrist_3_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: true, max_jerk: 100.0}
