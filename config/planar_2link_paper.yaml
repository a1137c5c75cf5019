# singular_filter on the built-in two-link planar arm of the paper's Figure 2 (links 1.10 m
# and 1.00 m, motion in the base x-y plane) with the paper's solver settings: a named preset
# for comparison, not the default (config/planar_2link_paper.yaml is).
# The paper's 2-link settings converted from cm to m: normalised solution norm 0.02 rad/cm
# = 2 rad/m, so eq. 10 gives lambda_max = 1/(2*2) = 0.25 m/rad (the paper's 25 cm/rad).
#   ros2 run singular_filter filter_node --ros-args --params-file config/planar_2link_paper.yaml
/**/singular_filter:
  ros__parameters:
    robot_model: planar_2link
    base_frame: base_link
    tip_frame: tool
    task_axes: "vx,vy"             # two joints: only the planar linear velocity
    formulation: filtered
    damping_law: joint_speed
    max_joint_speed_ratio: 2.0     # rad/m
    lambda_max: 0.0                # 0 = derive from eq. 10 (0.25 m/rad)
    alpha_law: joint_speed         # alpha from eq. 14 at the estimated sigma_min, as in the paper
    estimator: norm                # eq. 25
    singular_directions: 1         # the paper estimates one direction
    alpha_max: 0.0                 # 0 = the lambda_max in force
    rate_hz: 250.0
