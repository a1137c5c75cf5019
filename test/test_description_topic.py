"""
The filter's robot from the robot_description topic, and the precedence of the three sources.

robot_description parameter > robot_model parameter > the topic (std_msgs/String, transient
local, as robot_state_publisher publishes it). With neither parameter the filter waits for
the topic, publishes no command meanwhile and says so.
"""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.core.errors import ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import builtin_urdf_path, HOME_POSES
from singular_filter.ros import description_topic
from singular_filter.ros.filter_node import FilterNode
from std_msgs.msg import Float64MultiArray, String

PLANAR = ArmKinematics.from_builtin('planar_2link')
PUMA = ArmKinematics.from_builtin('puma560')


class Peer:
    """Publishes a URDF on robot_description (before the filter exists), joint states, twists."""

    def __init__(self, ros, urdf):
        self.node = ros.add(Node('peer', context=ros.context))
        self.description = self.node.create_publisher(
            String, 'robot_description', description_topic.QOS
        )
        if urdf is not None:
            self.description.publish(String(data=urdf))
        self.commands, self.diagnostics = [], []
        self.node.create_subscription(Float64MultiArray, 'commands', self.commands.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)
        self.js = self.node.create_publisher(JointState, 'joint_states', 10)
        self.twist = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.kin = None
        self.node.create_timer(0.01, self._tick)

    def _tick(self):
        if self.kin is not None:
            q = HOME_POSES.get('puma560' if self.kin.n == 6 else 'planar_2link')
            self.js.publish(JointState(name=list(self.kin.joint_names), position=list(q)))
        twist = Twist()
        twist.linear.y = 0.05
        self.twist.publish(twist)


def _filter(ros, **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(FilterNode(context=ros.context, parameter_overrides=overrides))


def test_no_model_given_waits_for_the_topic_sending_nothing_then_runs_on_it(ros):
    """With neither parameter: no command and a WARN while waiting; then the topic's robot."""
    node = _filter(ros, task_axes='vx,vy')
    peer = Peer(ros, None)
    assert ros.spin_until(lambda: peer.diagnostics, 5.0), 'no /diagnostics while waiting'
    waiting = peer.diagnostics[-1].status[0]
    assert waiting.level == DiagnosticStatus.WARN and '/robot_description' in waiting.message
    refused = node.set_parameters([Parameter('max_joint_speed_ratio', value=3.0)])[0]
    assert not refused.successful and 'waiting for the URDF' in refused.reason
    ros.spin_for(0.3)
    assert not peer.commands, 'a command before any robot model'
    peer.description.publish(String(data=builtin_urdf_path('planar_2link').read_text()))
    assert ros.spin_until(lambda: not node.starting, 5.0), 'the URDF on the topic was not read'
    assert node.joint_names == PLANAR.joint_names
    peer.kin = node.kinematics
    assert ros.spin_until(lambda: peer.commands and np.any(peer.commands[-1].data), 10.0)
    assert len(peer.commands[-1].data) == PLANAR.n
    assert node.set_parameters([Parameter('max_joint_speed_ratio', value=3.0)])[0].successful


def test_a_description_published_before_the_filter_starts_is_received(ros):
    """Transient local: a URDF published earlier (robot_state_publisher at launch) arrives."""
    Peer(ros, builtin_urdf_path('planar_2link').read_text())
    node = _filter(ros, task_axes='vx,vy')
    assert ros.spin_until(lambda: not node.starting, 10.0)
    assert node.kinematics.joint_names == PLANAR.joint_names


def test_precedence_description_parameter_then_robot_model_then_the_topic(ros):
    """
    Precedence: the robot_description parameter, then robot_model, then the topic.

    The topic's robot (planar) only when no parameter names one; robot_model next; the URDF
    text of robot_description first, whatever the other two say.
    """
    Peer(ros, builtin_urdf_path('planar_2link').read_text())
    planar_text = builtin_urdf_path('planar_2link').read_text()
    cases = [
        ({'task_axes': 'vx,vy'}, PLANAR),  # the topic
        ({'robot_model': 'puma560'}, PUMA),
        ({'robot_description': planar_text, 'robot_model': 'puma560', 'task_axes': 'vx,vy'},
         PLANAR),
    ]  # fmt: skip
    for params, expected in cases:
        node = _filter(ros, **params)
        assert ros.spin_until(lambda: not node.starting, 10.0), params
        ros.spin_for(0.2)  # a topic message, if one were read, would have arrived
        assert node.joint_names == expected.joint_names, params
        ros.remove(node)


def test_an_unusable_urdf_on_the_topic_is_a_start_up_error(ros):
    """A URDF that cannot be loaded (here: tip_frame not in it) raises ModelError, not a guess."""
    node = _filter(ros, tip_frame='no_such_link')
    peer = Peer(ros, None)
    peer.description.publish(String(data=PUMA.urdf))
    with pytest.raises(ModelError, match='no_such_link'):
        ros.spin_until(lambda: False, 5.0)
    assert node.starting and not peer.commands


def test_entry_point_exits_2_with_one_fatal_line_on_an_unusable_urdf_from_the_topic(capfd):
    """filter_node's main: the topic's URDF unusable (tip not in it) is a start-up error."""
    import os

    import rclpy
    import ros2_cli
    from singular_filter.ros import filter_node

    publisher = ros2_cli.Observer(int(os.environ['ROS_DOMAIN_ID']))
    try:
        pub = publisher.node.create_publisher(String, 'robot_description', description_topic.QOS)
        pub.publish(String(data=PUMA.urdf))
        with pytest.raises(SystemExit) as exc:
            filter_node.main(['--ros-args', '-p', 'tip_frame:=no_such_link'])
    finally:
        publisher.close()
    assert exc.value.code == 2
    err = capfd.readouterr().err
    fatal = [line for line in err.splitlines() if 'cannot start' in line]
    assert len(fatal) == 1 and 'no_such_link' in fatal[0], err
    assert 'Traceback' not in err and not rclpy.ok()
