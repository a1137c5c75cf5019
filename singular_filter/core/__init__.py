"""The numerical core: plain Python, never imports ROS (a test enforces it)."""
