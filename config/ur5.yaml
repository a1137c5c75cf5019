# singular_filter on a Universal Robots UR5 driven through ros2_control
# (forward_velocity_controller, a JointGroupVelocityController with the six joints below).
# The URDF is not shipped: robot_model is left empty on purpose, so the node reads the URDF
# your robot_state_publisher publishes on /robot_description (it waits for it, and says so):
#   ros2 run singular_filter filter_node --ros-args --params-file config/ur5.yaml \
#     -r commands:=/forward_velocity_controller/commands
# or add -p robot_model:=/path/to/ur5_robot.urdf. Not -p robot_description:="$(xacro ...)":
# rcl parses -p values as YAML, and a ": " anywhere in the XML (comments too) breaks it.
/**/singular_filter:
  ros__parameters:
    robot_model: ""
    base_frame: base_link
    tip_frame: tool0
    joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint,
                  wrist_1_joint, wrist_2_joint, wrist_3_joint]
    task_axes: "vx,vy,vz,wx,wy,wz"
    # characteristic_length and max_joint_speed_ratio left at 0: derived from the arm at
    # start-up (about 1.03 m and 127 rad/m; logged), so only 10 % of its poses are damped
    formulation: filtered
    # = the UR driver's controller manager rate: a velocity controller holds each message,
    # so at a lower rate every step would land within one of its 2 ms samples
    rate_hz: 500.0
    velocity_limit_scale: 0.5      # half the URDF limits (3.15-3.2 rad/s) for first trials
    position_margin: 0.02          # rad
