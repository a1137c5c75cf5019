# singular_filter on a Universal Robots UR5, publishing trajectory_msgs/JointTrajectory to a
# joint_trajectory_controller (the UR driver's scaled_joint_trajectory_controller).
# The same arm settings as ur5.yaml (velocity) and ur5_position.yaml; only the output differs.
#   ros2 launch singular_filter filter.launch.py params_file:=$CONFIG/ur5_trajectory.yaml \
#     command_interface:=trajectory controller:=scaled_joint_trajectory_controller
# The controller splines between points, so 250 Hz is enough. Give it
# open_loop_control: true, so each message is splined from its own last reference (with
# false it starts from the measured state, which puts the arm's lag and noise into each spline).
/**/singular_filter:
  ros__parameters:
    robot_model: ""
    base_frame: base_link
    tip_frame: tool0
    joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint,
                  wrist_1_joint, wrist_2_joint, wrist_3_joint]
    task_axes: "vx,vy,vz,wx,wy,wz"
    formulation: filtered
    velocity_limit_scale: 0.5      # half the URDF limits (3.15-3.2 rad/s) for first trials
    position_margin: 0.02          # rad
    rate_hz: 250.0
    command_interface: trajectory
    # each message: the 2 newest states of the shaped motion at 4 and 8 ms, then a braking
    # tail; one lost message changes nothing (benchmarks.trajectory_points)
    command_horizon: 0.008         # s: 2 periods
    # stamps one period apart on this machine's ROS clock, which the controller manager
    # shares when it runs here (as the UR driver's does): a late message lands on the same
    # motion. Use "zero" if the controller runs on a machine with another clock.
    trajectory_stamp: schedule
    position_source: bounded
    position_tolerance: 0.1        # rad
