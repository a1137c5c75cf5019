"""
The filter node's joint-state watchdog wired to its callbacks (in-process, no timing).

A late cycle (the node was not scheduled) is given an explicit node time, so the tests do not
depend on how fast the machine is. A subscriber on the node's command topic takes the stream
(ros_helpers.take_the_stream), so that the filter may leave rest.
"""

from geometry_msgs.msg import Twist, Vector3
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from ros_helpers import take_the_stream
from sensor_msgs.msg import JointState
from singular_filter.core.status import Status
from singular_filter.ros.filter_node import FilterNode

NAMES = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6']
HOME = [0.0, -0.78, 2.36, 0.0, 0.52, 0.0]


@pytest.fixture
def node():
    context = Context()
    rclpy.init(context=context)
    puma = [Parameter('robot_model', value='puma560')]
    n = FilterNode(context=context, parameter_overrides=puma)
    take_the_stream(n)  # a driver takes the stream: the filter may leave rest
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


def _state(node):
    msg = JointState(name=NAMES, position=HOME)
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


def _move(node):
    node._on_twist(Twist(linear=Vector3(x=0.05)))


def test_a_late_cycle_waits_for_the_queued_state_instead_of_stopping(node):
    """
    Wait for the queued state after a late cycle, instead of stopping.

    A cycle that runs 0.3 s late with the stream intact publishes nothing (DEFER); the
    queued state then runs the cycle, which moves: no JOINT_STATE_STALE, no zero command.
    """
    node._on_joint_state(_state(node))
    _move(node)
    node._run_cycle(node._now())
    assert node.last_tick.status is not Status.JOINT_STATE_STALE
    cycles = node.counters.cycles
    node._run_cycle(node._now() + 0.3)  # the overdue timer, before the subscription
    assert node.counters.cycles == cycles and node.counters.deferred_cycles == 1
    _move(node)
    node._on_joint_state(_state(node))  # the queued state: the waiting cycle runs now
    assert node.counters.cycles == cycles + 1
    assert node.last_tick.status is not Status.JOINT_STATE_STALE
    assert np.any(node.last_tick.qdot != 0.0)
    assert node.counters.stale_joint_state_cycles == 0


def test_a_silent_source_is_stale_after_the_timeout_of_cycles_on_time(node):
    """Cycles on time and no state: zeros and JOINT_STATE_STALE once the timeout is listened."""
    node._on_joint_state(_state(node))
    _move(node)
    t0 = node._now()
    period = 1.0 / node.values['rate_hz']
    timeout = node.values['joint_state_timeout']
    k = 0
    while node.last_tick is None or node.last_tick.status is not Status.JOINT_STATE_STALE:
        k += 1
        assert k * period <= timeout + period, 'no JOINT_STATE_STALE one period after the timeout'
        _move(node)
        node._run_cycle(t0 + k * period)
    # not before the timeout (the state arrived a moment before t0, hence one period slack)
    assert k * period >= timeout - period
    assert node.last_tick.stop  # the stop has begun: the ramp to rest (stale_state_stop ramp)
    assert node.counters.deferred_cycles == 0


def test_a_pause_with_no_state_queued_stops_on_the_next_cycle(node):
    """One DEFER after the pause; with no state behind it, the next cycle sends zeros."""
    node._on_joint_state(_state(node))
    _move(node)
    t = node._now() + 0.5
    node._run_cycle(t)
    assert node.counters.deferred_cycles == 1
    node._run_cycle(t + 1.0 / node.values['rate_hz'])
    assert node.last_tick.status is Status.JOINT_STATE_STALE
    assert node.last_tick.stop


def test_changing_the_timeout_reaches_the_watchdog(node):
    """A lowered joint_state_timeout applies to the watchdog from the next cycle."""
    results = node.set_parameters([Parameter('joint_state_timeout', value=0.02)])
    assert results[0].successful
    assert node._watch.timeout == pytest.approx(0.02)


def test_lowering_the_reject_threshold_rejects_the_stored_twist(node):
    """A twist accepted earlier is judged again when the threshold drops below it: zeros."""
    node._on_joint_state(_state(node))
    node._on_twist(Twist(linear=Vector3(x=0.5)))
    node._run_cycle(node._now())
    assert np.any(node.last_tick.qdot != 0.0)
    before = node.counters.twist_rejected
    results = node.set_parameters([Parameter('linear_speed_reject_threshold', value=0.1)])
    assert results[0].successful
    node._run_cycle(node._now())
    assert node.last_tick.status is Status.INPUT_REJECTED
    assert not np.any(node.last_tick.qdot)
    assert node.counters.twist_rejected == before + 1
