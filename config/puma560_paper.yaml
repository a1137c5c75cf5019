# singular_filter on the built-in PUMA 560 with the paper's solver settings: a named preset
# for comparison, not the default (config/puma560.yaml is). The paper's PUMA simulations
# (section VI): lambda_max 0.08, alpha 0.01 constant, eq. 25 with one direction, no guard.
# This bound damps 74 % of the PUMA's poses (python -m benchmarks.damping_zone).
#   ros2 run singular_filter filter_node --ros-args --params-file config/puma560_paper.yaml
/**/singular_filter:
  ros__parameters:
    robot_model: puma560
    base_frame: base_link
    tip_frame: tool
    task_axes: "vx,vy,vz,wx,wy,wz"
    characteristic_length: 1.0     # m; the paper's unscaled Jacobian
    formulation: filtered
    damping_law: joint_speed
    max_joint_speed_ratio: 6.25    # rad/m; eq. 10 gives lambda_max = 1/(2*6.25) = 0.08 m/rad
    lambda_max: 0.08               # m/rad, the paper's value (equal to the eq. 10 value)
    alpha_law: constant            # the paper's PUMA runs use a fixed filter gain
    estimator: norm                # eq. 25
    singular_directions: 1         # the paper estimates one direction
    alpha_max: 0.01                # m/rad
    rate_hz: 250.0
    command_timeout: 0.75          # s; teleop_twist_keyboard key-repeat delay (see README)
    joint_state_timeout: 0.1
    velocity_limit_scale: 1.0
