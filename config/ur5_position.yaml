# singular_filter on a Universal Robots UR5, commanding joint POSITIONS to a
# JointGroupPositionController (forward_position_controller) with the six joints below.
# The same arm settings as ur5.yaml (velocity) and ur5_trajectory.yaml; only the output differs.
#   ros2 launch singular_filter filter.launch.py params_file:=$CONFIG/ur5_position.yaml \
#     command_interface:=position controller:=forward_position_controller
# A position controller holds each message until the next, and the driver judges the
# motion on its own samples: the filter runs at the controller manager's rate (500 Hz for
# the UR driver), so every driver sample steps by exactly one shaped velocity x period.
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
    rate_hz: 500.0                 # = the UR driver's controller manager rate (see above)
    command_interface: position
    # positions integrate from the last command, kept within position_tolerance of the
    # measured ones: the command while the arm follows, no run-away when it is held
    # (benchmarks.position_source); the tolerance must exceed the arm's lag at full speed
    position_source: bounded
    position_tolerance: 0.1        # rad: 3.2 rad/s with up to a 30 ms position-loop lag
