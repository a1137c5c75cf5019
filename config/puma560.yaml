# singular_filter on the built-in PUMA 560 (Maciejewski & Klein 1988, Table I), with the
# library's defaults: the joint-speed bound and the characteristic length derived from the
# arm at start-up (logged; 75 rad/m and 0.93 m), so only 10 % of its poses are damped.
# config/puma560_paper.yaml holds the paper's own settings.
#   ros2 run singular_filter filter_node --ros-args --params-file config/puma560.yaml
/**/singular_filter:
  ros__parameters:
    robot_model: puma560
    base_frame: base_link
    tip_frame: tool
    task_axes: "vx,vy,vz,wx,wy,wz"
    rate_hz: 250.0
    command_timeout: 0.75          # s; teleop_twist_keyboard key-repeat delay (see README)
    joint_state_timeout: 0.1
