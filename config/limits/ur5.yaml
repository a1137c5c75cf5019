# Joint limits of the Universal Robots UR5 (CB3), in the joint_limits format of MoveIt and
# ros2_control. Joint names: ur_description's ur5_robot.urdf.
# Velocity: the URDF's <limit velocity>, 3.15 rad/s (base, shoulder, elbow) and 3.2 rad/s
#   (wrists), i.e. the datasheet's 180 deg/s.
# Acceleration: UR publishes none (the arm limits torques, not accelerations).
#   5 rad/s^2 is the value Universal Robots' own MoveIt config (ur_moveit_config,
#   config/joint_limits.yaml) sets for every joint, "chosen conservatively to work in most
#   use cases".
# Jerk: UR publishes none and ur_moveit_config sets none, so none is given here: both nodes
#   then take the package's convention, 1000 x the velocity limit per s^2 (core.driver_limits;
#   3150-3200 rad/s^3), 630 x this file's acceleration, near Franka's ratio of 500. A lower
#   jerk limit makes a zero-order-hold stream crawl: each message's change is bounded by
#   j t^2 as well as by a t (t the driver's period; docs/command_stream.md).
joint_limits:
  shoulder_pan_joint: {has_velocity_limits: true, max_velocity: 3.15,
                       has_acceleration_limits: true, max_acceleration: 5.0,
                       has_jerk_limits: false}
  shoulder_lift_joint: {has_velocity_limits: true, max_velocity: 3.15,
                        has_acceleration_limits: true, max_acceleration: 5.0,
                        has_jerk_limits: false}
  elbow_joint: {has_velocity_limits: true, max_velocity: 3.15,
                has_acceleration_limits: true, max_acceleration: 5.0,
                has_jerk_limits: false}
  wrist_1_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: false}
  wrist_2_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: false}
  wrist_3_joint: {has_velocity_limits: true, max_velocity: 3.2,
                  has_acceleration_limits: true, max_acceleration: 5.0,
                  has_jerk_limits: false}
