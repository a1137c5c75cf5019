"""The ROS 2 layer: the nodes and their parameter handling, thin over the core."""
