# Joint limits of the Franka Emika Panda, in the joint_limits format of MoveIt and ros2_control.
# All from Franka's published datasheet (FCI documentation, "Robot and interface
# specifications", limits in the joint space): velocity 2.175 rad/s (joints 1-4) and
# 2.61 rad/s (5-7), as the URDF; acceleration 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2; jerk 7500,
# 3750, 5000, 6250, 7500, 10000, 10000 rad/s^3. The arm aborts a command stream above them
# (a "reflex"), judged on its own 1 kHz samples. Joint names: example-robot-data's panda.urdf.
# MoveIt's panda_moveit_config sets a quarter of these accelerations for planning; this file
# holds the hardware's.
joint_limits:
  panda_joint1: {has_velocity_limits: true, max_velocity: 2.175,
                 has_acceleration_limits: true, max_acceleration: 15.0,
                 has_jerk_limits: true, max_jerk: 7500.0}
  panda_joint2: {has_velocity_limits: true, max_velocity: 2.175,
                 has_acceleration_limits: true, max_acceleration: 7.5,
                 has_jerk_limits: true, max_jerk: 3750.0}
  panda_joint3: {has_velocity_limits: true, max_velocity: 2.175,
                 has_acceleration_limits: true, max_acceleration: 10.0,
                 has_jerk_limits: true, max_jerk: 5000.0}
  panda_joint4: {has_velocity_limits: true, max_velocity: 2.175,
                 has_acceleration_limits: true, max_acceleration: 12.5,
                 has_jerk_limits: true, max_jerk: 6250.0}
  panda_joint5: {has_velocity_limits: true, max_velocity: 2.61,
                 has_acceleration_limits: true, max_acceleration: 15.0,
                 has_jerk_limits: true, max_jerk: 7500.0}
  panda_joint6: {has_velocity_limits: true, max_velocity: 2.61,
                 has_acceleration_limits: true, max_acceleration: 20.0,
                 has_jerk_limits: true, max_jerk: 10000.0}
  panda_joint7: {has_velocity_limits: true, max_velocity: 2.61,
                 has_acceleration_limits: true, max_acceleration: 20.0,
                 has_jerk_limits: true, max_jerk: 10000.0}
