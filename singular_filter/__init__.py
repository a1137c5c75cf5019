"""
singular_filter: teleoperate a robot arm through kinematic singularities.

The numerical core (``solver``, ``damping``, ``kinematics``, ``limits``, ``validation``) is
plain Python and never imports ROS; the ROS 2 nodes (``filter_node``, ``simulator_node``)
are thin translations between messages and that core.
"""

__version__ = '0.1.0'
