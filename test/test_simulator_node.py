"""
In-process tests of the joint_simulator node: topics, integration, timeout, limits, rejects.

The tests of exact integration feed step commands, so they run the node in ``mode: ideal``
(the integrator they test); the driver's modes get ramped streams, and a step where a fault
is the point.
"""

import math

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from ros_helpers import ros_harness  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from singular_filter.core.kinematics import ArmKinematics  # noqa: E402
from singular_filter.core.models import HOME_POSES  # noqa: E402
from singular_filter.core.start_pose import MARGIN, non_singular_start  # noqa: E402
from singular_filter.ros.simulator_node import JointSimulator  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

PUMA = ArmKinematics.from_builtin('puma560')


class Probe(Node):
    """Publishes commands and keeps the latest joint state."""

    def __init__(self, context):
        super().__init__('sim_probe', context=context)
        self.pub = self.create_publisher(Float64MultiArray, 'commands', 10)
        self.states = []
        self.create_subscription(JointState, 'joint_states', self.states.append, 50)

    def send(self, values):
        self.pub.publish(Float64MultiArray(data=[float(v) for v in values]))

    @property
    def last(self):
        return self.states[-1]


def _sim(ros, **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = JointSimulator(context=ros.context, parameter_overrides=overrides)
    ros.add(node)
    probe = ros.add(Probe(ros.context))
    if not ros.spin_until(lambda: probe.states and probe.pub.get_subscription_count() > 0, 10.0):
        raise TimeoutError('simulator and probe did not discover each other')
    return node, probe


def _stream(ros, probe, values, seconds, period=0.02):
    """Publish `values` every `period` s for `seconds` (a teleop at 50 Hz)."""
    for _ in range(int(round(seconds / period))):
        probe.send(values)
        ros.spin_for(period)


def test_publishes_the_chain_joints_at_the_home_pose():
    """joint_states names the PUMA joints in chain order, at the documented home pose, at rest."""
    with ros_harness() as ros:
        _, probe = _sim(ros)
        msg = probe.last
        assert list(msg.name) == list(PUMA.joint_names)
        np.testing.assert_allclose(msg.position, HOME_POSES['puma560'], atol=1e-12)
        assert list(msg.velocity) == [0.0] * 6
        assert msg.header.stamp.sec > 0


def test_displacement_is_along_the_commanded_speed_vector_and_reported_speed_matches():
    """Q - q0 = v T for one common T > 0 (exact integration), and JointState.velocity = v."""
    v = np.array([0.2, -0.1, 0.05, 0.3, -0.2, 0.1])
    with ros_harness() as ros:
        _, probe = _sim(ros, mode='ideal')
        q0 = np.array(probe.last.position)
        _stream(ros, probe, v, 0.4)
        moving = probe.last
        dq = np.array(moving.position) - q0
        T = float(dq @ v / (v @ v))
        assert 0.2 < T < 0.6
        np.testing.assert_allclose(dq, v * T, rtol=0, atol=1e-9)
        np.testing.assert_allclose(moving.velocity, v, rtol=0, atol=0)


def test_joints_stop_when_commands_stop():
    """
    Joints stop when commands stop.

    After the command stream ends, positions freeze and velocities read 0 once the timeout
    passes.
    """
    with ros_harness() as ros:
        _, probe = _sim(ros, command_timeout=0.05, mode='ideal')
        _stream(ros, probe, [0.5] * 6, 0.2)
        ros.spin_for(0.2)
        frozen = np.array(probe.last.position)
        ros.spin_for(0.2)
        assert np.array_equal(np.array(probe.last.position), frozen)
        assert list(probe.last.velocity) == [0.0] * 6


@pytest.mark.parametrize(
    'bad',
    [
        [math.nan, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, math.inf, 0.0, 0.0, 0.0],
        [0.1, 0.1],
        [0.1] * 7,
    ],
)
def test_invalid_commands_are_rejected_and_never_integrated(bad):
    """Non-finite or wrong-length commands leave the arm at rest and count as rejected."""
    with ros_harness() as ros:
        node, probe = _sim(ros)
        q0 = np.array(probe.last.position)
        _stream(ros, probe, bad, 0.2)
        assert np.array_equal(np.array(probe.last.position), q0)
        assert np.all(np.isfinite(probe.last.position))
        assert node.rejected_commands >= 5


def test_position_limits_clamp_and_report_zero_speed():
    """A joint driven into its URDF limit stops exactly on it, reports speed 0, and is counted."""
    q0 = list(HOME_POSES['puma560'])
    q0[0] = PUMA.upper[0] - 0.01
    with ros_harness() as ros:
        node, probe = _sim(ros, initial_positions=q0, mode='ideal')
        _stream(ros, probe, [1.0, 0.1, 0, 0, 0, 0], 0.3)
        msg = probe.last
        assert msg.position[0] == PUMA.upper[0]
        assert msg.velocity[0] == 0.0 and msg.velocity[1] == pytest.approx(0.1)
        assert node.clamp_events > 0


def test_joint_names_parameter_sets_the_order_of_commands_and_states():
    """
    The joint_names parameter sets the order of commands and states.

    With joint_names reversed, entry i of commands drives joint_names[i] and states follow
    that order.
    """
    names = list(reversed(PUMA.joint_names))
    with ros_harness() as ros:
        _, probe = _sim(ros, joint_names=names, mode='ideal')
        assert list(probe.last.name) == names
        q0 = np.array(probe.last.position)
        _stream(ros, probe, [0.3, 0, 0, 0, 0, 0], 0.2)
        dq = np.array(probe.last.position) - q0
        assert dq[0] > 0.03 and np.all(dq[1:] == 0.0)
        assert list(probe.last.name) == names


def test_urdf_text_in_robot_description_is_used():
    """
    robot_description (URDF XML) overrides robot_model, and q0 is the searched start.

    A URDF has no home pose: the simulator starts at non_singular_start's pose, whose σ_min
    lies outside the damping zone by its margin.
    """
    urdf = PUMA.urdf
    with ros_harness() as ros:
        _, probe = _sim(ros, robot_description=urdf, robot_model='planar_2link')
        assert list(probe.last.name) == list(PUMA.joint_names)
        start = non_singular_start(PUMA)
        assert start.sigma_min >= MARGIN * start.zone_sigma
        np.testing.assert_allclose(probe.last.position, start.q, atol=1e-12)
