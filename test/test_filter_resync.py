"""
The filter node on the trajectory interface when it is starved: the next message resyncs.

A test that does not spin its executor for a while is a node that got no CPU: its next cycle
is later than the horizon, the controller has run into the last message's braking tail, and
the node's next message must start from there (core.command_output.TrajectoryCommand.resync),
not from the curve it left.
"""

from pathlib import Path
import time

from geometry_msgs.msg import Twist
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.core.joint_trajectory import state_at
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import trajectory_points
from trajectory_msgs.msg import JointTrajectory

LIMITS = str(Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml')


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_a_starved_filter_goes_on_from_the_tail_the_controller_is_in(ros):
    filt = ros.add(FilterNode(context=ros.context, parameter_overrides=[
        Parameter('robot_model', value='puma560'),
        Parameter('joint_limits_file', value=LIMITS),
        Parameter('command_interface', value='trajectory'),
    ]))
    peer = ros.add(Node('arm_and_operator', context=ros.context))
    messages = []
    peer.create_subscription(JointTrajectory, 'joint_trajectory', messages.append, 100)
    states = peer.create_publisher(JointState, 'joint_states', 10)
    twists = peer.create_publisher(Twist, 'cmd_vel', 10)
    home = JointState(name=list(filt.joint_names), position=[0.0, -0.52, 3.4, 0.0, 1.05, 0.0])

    def feed(seconds):  # the arm holds still (the test judges messages, not motion)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            home.header.stamp = filt.get_clock().now().to_msg()
            states.publish(home)
            twist = Twist()
            twist.linear.x = 0.05
            twists.publish(twist)
            ros.spin_for(0.01)

    feed(1.0)
    names = filt.joint_names
    assert messages and np.any(trajectory_points(messages[-1], names).velocities), 'it moves'
    before = len(messages)
    time.sleep(0.03)  # no spinning: the node gets no CPU for 30 ms, 7 periods at 250 Hz
    feed(0.2)
    # the gap: the first two messages since then stamped more than the horizon apart (some
    # sent before the sleep may only arrive after it)
    stamps = [_seconds(m.header.stamp) for m in messages]
    horizon = filt.values['command_horizon']
    gap = next(k for k in range(max(before - 5, 1), len(messages))
               if stamps[k] - stamps[k - 1] > horizon)
    sent_before, after = messages[gap - 1], messages[gap]
    elapsed = stamps[gap] - stamps[gap - 1]
    period = 1.0 / filt.values['rate_hz']
    assert filt.counters.trajectory_resyncs >= 1
    # its points up to the newest but one are where the controller is then in the message
    # before (the resampled state one period on, and that message's own points in between)
    last, now = trajectory_points(sent_before, names), trajectory_points(after, names)
    resampled = now.times <= period + 1e-9
    assert resampled.any()
    for k in np.flatnonzero(resampled):
        for got, meant in zip((now.positions[k], now.velocities[k], now.accelerations[k]),
                              state_at(last, elapsed + now.times[k])):
            np.testing.assert_allclose(got, meant, rtol=0, atol=1e-9)
