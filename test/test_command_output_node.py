"""In-process tests of ros.command_output: what each interface publishes, and the rest command."""

import math
import time

import numpy as np
import pytest
from quintic_controller import QuinticController

rclpy = pytest.importorskip('rclpy')

from rclpy.node import Node  # noqa: E402
from ros_helpers import ros_harness  # noqa: E402
from singular_filter.core.command_output import OutputLimits, OutputSettings  # noqa: E402
from singular_filter.core.errors import ConfigError, InputError  # noqa: E402
from singular_filter.core.joint_trajectory import state_at  # noqa: E402
from singular_filter.ros.command_output import CommandOutput, duration  # noqa: E402
from singular_filter.ros.simulator_node import trajectory_points  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

JOINTS = ['j1', 'j2', 'j3']
LIMITS = OutputLimits(np.full(3, 10.0), np.full(3, 5000.0))
DT = 0.004


class Listener(Node):
    """Keeps every message on one topic."""

    def __init__(self, context, msg_type, topic):
        super().__init__('command_listener', context=context)
        self.received = []
        self.create_subscription(msg_type, topic, self.received.append, 50)


def _pair(ros, interface, settings=None, msg_type=Float64MultiArray, topic='commands'):
    node = ros.add(Node('command_source', context=ros.context))
    out = CommandOutput(node, interface, JOINTS, settings or OutputSettings())
    listener = ros.add(Listener(ros.context, msg_type, topic))
    assert ros.spin_until(lambda: out.publisher.get_subscription_count() > 0)
    return out, listener


def _stream(cycles=12):
    """Shaped-like velocities ramping at 2.5 rad/s^2 on one joint pattern, from rest."""
    direction = np.array([1.0, -0.5, 0.25])
    return [direction * min(k, 8) * 2.5 * DT for k in range(1, cycles + 1)]


def test_velocity_publishes_the_velocity_and_zeros_at_rest():
    with ros_harness() as ros:
        out, listener = _pair(ros, 'velocity')
        v = np.array([0.1, -0.2, 0.3])
        out.publish(v, np.zeros(3), np.zeros(3), DT, LIMITS)
        assert ros.spin_until(lambda: len(listener.received) == 1)
        np.testing.assert_array_equal(listener.received[0].data, v)
        assert out.publish_rest(DT, LIMITS)
        assert ros.spin_until(lambda: len(listener.received) == 2)
        np.testing.assert_array_equal(listener.received[1].data, np.zeros(3))
        assert out.positions is None


def test_position_publishes_integrated_positions_and_holds_the_last_at_rest():
    with ros_harness() as ros:
        out, listener = _pair(ros, 'position', OutputSettings(position_source='command'))
        assert not out.publish_rest(DT, LIMITS)  # nothing sent yet: nothing to hold
        q = np.array([0.5, -0.5, 1.0])
        velocities = _stream()
        for v in velocities:
            out.publish(v, np.zeros(3), q, DT, LIMITS)
        assert out.publish_rest(DT, LIMITS)
        assert ros.spin_until(lambda: len(listener.received) == len(velocities) + 1)
        sent = np.array([m.data for m in listener.received])
        np.testing.assert_array_equal(out.positions, sent[-1])
        # each message is the previous plus v dt, from the measured start
        np.testing.assert_allclose(sent[0], q + velocities[0] * DT)
        np.testing.assert_allclose(np.diff(sent[:-1], axis=0) / DT, velocities[1:], atol=1e-9)
        np.testing.assert_array_equal(sent[-1], sent[-2])


def test_trajectory_messages_drive_a_quintic_controller_along_the_shaped_curve_to_rest():
    with ros_harness() as ros:
        out, listener = _pair(
            ros, 'trajectory', OutputSettings(horizon=2 * DT, stamp='zero'), JointTrajectory,
            'joint_trajectory'
        )
        q = np.array([0.5, -0.5, 1.0])
        velocities = _stream() + [np.zeros(3)] * 3
        previous = np.zeros(3)
        for v in velocities:
            out.publish(v, (v - previous) / DT, q, DT, LIMITS)
            previous = v
        assert out.publish_rest(DT, LIMITS)
        count = len(velocities) + 1
        assert ros.spin_until(lambda: len(listener.received) == count)
        ctrl = QuinticController(q)
        first = None  # points[0] of the message before
        for k, msg in enumerate(listener.received):
            assert msg.joint_names == JOINTS
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 0)
            times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
            assert times[:2] == pytest.approx([DT, 2 * DT], abs=1e-9)
            assert all(b > a for a, b in zip(times, times[1:]))
            if first is not None:  # one period after the message before, at its first point
                for got, meant in zip(ctrl.state(k * DT), first):
                    np.testing.assert_allclose(got, meant, rtol=0, atol=1e-6)
            ctrl.receive(
                k * DT,
                times,
                [p.positions for p in msg.points],
                [p.velocities for p in msg.points],
                [p.accelerations for p in msg.points],
            )
            point = msg.points[0]
            first = (point.positions, point.velocities, point.accelerations)
        last = listener.received[-1]
        np.testing.assert_array_equal(out.positions, last.points[1].positions)  # the newest
        assert len(last.points) == 2  # at rest: the two curve states, no tail
        assert not np.any([p.velocities for p in last.points])
        assert not np.any([p.accelerations for p in last.points])


def test_trajectory_rest_while_moving_sends_nothing():
    with ros_harness() as ros:
        out, listener = _pair(ros, 'trajectory', None, JointTrajectory, 'joint_trajectory')
        v = np.array([0.01, 0.0, 0.0])
        out.publish(v, v / DT, np.zeros(3), DT, LIMITS)
        assert not out.publish_rest(DT, LIMITS)
        assert ros.spin_until(lambda: len(listener.received) == 1)
        ros.spin_for(0.1)
        assert len(listener.received) == 1
        assert len(listener.received[0].points) > 1  # the braking tail is in the last one


def test_scheduled_stamps_come_from_the_node_clock_and_zero_stays_zero():
    with ros_harness() as ros:
        node = ros.add(Node('command_source', context=ros.context))
        out = CommandOutput(node, 'trajectory', JOINTS, OutputSettings(stamp='schedule'))
        listener = ros.add(Listener(ros.context, JointTrajectory, 'joint_trajectory'))
        assert ros.spin_until(lambda: out.publisher.get_subscription_count() > 0)
        before = node.get_clock().now().nanoseconds
        out.publish(np.zeros(3), np.zeros(3), np.zeros(3), DT, LIMITS)
        after = node.get_clock().now().nanoseconds
        assert ros.spin_until(lambda: len(listener.received) == 1)
        stamp = listener.received[0].header.stamp
        assert before <= stamp.sec * 1_000_000_000 + stamp.nanosec <= after
        assert len(listener.received[0].points) == 2  # at rest: a schedule keeps two states


@pytest.mark.parametrize('stamp', ['zero', 'schedule'])
def test_a_cycle_later_than_the_horizon_goes_on_from_the_message_the_controller_follows(stamp):
    with ros_harness() as ros:
        out, listener = _pair(ros, 'trajectory', OutputSettings(horizon=2 * DT, stamp=stamp),
                              JointTrajectory, 'joint_trajectory')
        previous, start = np.zeros(3), 100.0
        for k, v in enumerate(_stream(6)):  # cycles one period apart on the steady clock
            if stamp == 'zero':  # (schedule: on the ROS clock, which the test cannot hold)
                assert out.begin_cycle(start + k * DT, DT) is None
            out.publish(v, (v - previous) / DT, np.zeros(3), DT, LIMITS)
            previous = v
        assert ros.spin_until(lambda: len(listener.received) == 6)
        late = 2 * DT  # the next cycle two periods late, as a starved process runs
        if stamp == 'schedule':
            time.sleep(DT + late)  # the lateness itself, on the clock the stamps are on
        resumed = out.begin_cycle(start + 6 * DT + late, DT)
        last = trajectory_points(listener.received[-1], JOINTS)
        elapsed = DT + late
        if stamp == 'schedule':  # the schedule restarted at the clock's time: from the stamps
            elapsed = out._origin * 1e-9 - (
                listener.received[-1].header.stamp.sec
                + listener.received[-1].header.stamp.nanosec * 1e-9)
            assert elapsed >= DT + late
        p, velocity, a = state_at(last, elapsed + DT)  # the newest state of the next message
        np.testing.assert_allclose(resumed[0], velocity + a * DT / 2, rtol=0, atol=1e-6)
        np.testing.assert_allclose(resumed[1], a * DT, rtol=0, atol=1e-6)
        assert np.all(np.abs(velocity) < np.abs(previous))  # braking along the tail


def test_new_settings_act_from_the_next_cycle():
    with ros_harness() as ros:
        out, listener = _pair(ros, 'position', OutputSettings(position_source='command'))
        v = np.array([1.0, 0.0, 0.0])
        out.publish(v, np.zeros(3), np.zeros(3), DT, LIMITS)
        out.publish(v, np.zeros(3), np.zeros(3), DT, LIMITS)  # command: 2 steps from 0
        out.apply(OutputSettings(position_source='measured'))
        q = np.array([0.5, 0.0, 0.0])
        out.publish(v, np.zeros(3), q, DT, LIMITS)  # measured: one step from q
        assert ros.spin_until(lambda: len(listener.received) == 3)
        got = [m.data[0] for m in listener.received]
        assert got == pytest.approx([DT, 2 * DT, 0.5 + DT])


def test_bad_interface_and_inputs():
    with ros_harness() as ros:
        node = ros.add(Node('command_source', context=ros.context))
        with pytest.raises(ConfigError):
            CommandOutput(node, 'effort', JOINTS, OutputSettings())
        out = CommandOutput(node, 'position', JOINTS, OutputSettings())
        with pytest.raises(InputError):
            out.publish(np.array([math.nan, 0.0, 0.0]), np.zeros(3), np.zeros(3), DT, LIMITS)


def test_duration_rounds_to_the_nanosecond():
    d = duration(1.0000000016)
    assert (d.sec, d.nanosec) == (1, 2)
    d = duration(0.9999999999)
    assert (d.sec, d.nanosec) == (1, 0)
