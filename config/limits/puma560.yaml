# Joint limits of the built-in PUMA 560, in the joint_limits format of MoveIt and ros2_control.
# Velocity: the URDF's <limit velocity> (singular_filter/core/models/puma560.urdf).
# Acceleration 10 rad/s^2 and jerk 5000 rad/s^3 on every joint: Franka-like demo limits
# (issue 17; a Franka allows 7.5-20 rad/s^2 and 3750-10000 rad/s^3), not Unimation's data.
#   ros2 run singular_filter simulator_node --ros-args \
#     -p joint_limits_file:=config/limits/puma560.yaml
joint_limits:
  joint1: {has_velocity_limits: true, max_velocity: 2.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
  joint2: {has_velocity_limits: true, max_velocity: 2.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
  joint3: {has_velocity_limits: true, max_velocity: 2.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
  joint4: {has_velocity_limits: true, max_velocity: 4.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
  joint5: {has_velocity_limits: true, max_velocity: 4.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
  joint6: {has_velocity_limits: true, max_velocity: 4.0,
           has_acceleration_limits: true, max_acceleration: 10.0,
           has_jerk_limits: true, max_jerk: 5000.0}
