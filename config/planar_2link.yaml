# singular_filter on the built-in two-link planar arm of the paper's Figure 2 (links 1.10 m
# and 1.00 m, motion in the base x-y plane), with the library's defaults: the bound derived
# from the arm at start-up (logged). config/planar_2link_paper.yaml holds the paper's.
#   ros2 run singular_filter filter_node --ros-args --params-file config/planar_2link.yaml
/**/singular_filter:
  ros__parameters:
    robot_model: planar_2link
    base_frame: base_link
    tip_frame: tool
    task_axes: "vx,vy"             # two joints: only the planar linear velocity
    rate_hz: 250.0
