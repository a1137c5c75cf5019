"""
Hypothesis fuzz of the filter node's message handlers: random and adversarial messages.

The handlers are called directly (no DDS, so thousands of messages are cheap), each followed
by one control cycle. Whatever arrives, the cycle's command is finite and within the velocity
limits, the node stays alive, and a rejected message is counted. Run with ``-s`` to print the
number of messages tried and the number of bad outputs (must be 0).
"""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, TwistStamped, Vector3
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from ros_helpers import take_the_stream
from sensor_msgs.msg import JointState
from singular_filter.ros.filter_node import FilterNode

NAMES = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6']
TALLY = {'messages': 0, 'bad_outputs': 0, 'rejected': 0}

adversarial = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf]),
    st.floats(-0.2, 0.2),
)


@pytest.fixture(scope='module')
def node():
    context = Context()
    rclpy.init(context=context)
    puma = [Parameter('robot_model', value='puma560')]
    n = FilterNode(context=context, parameter_overrides=puma)
    take_the_stream(n)  # a driver takes the stream: the filter may leave rest
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture(scope='module', autouse=True)
def report():
    yield
    print(
        f'\nnode fuzz: {TALLY["messages"]} messages tried, {TALLY["rejected"]} rejected, '
        f'{TALLY["bad_outputs"]} non-finite or over-limit outputs'
    )


def vec(values):
    return Vector3(x=values[0], y=values[1], z=values[2])


twists = st.builds(
    lambda lin, ang: Twist(linear=vec(lin), angular=vec(ang)),
    st.lists(adversarial, min_size=3, max_size=3),
    st.lists(adversarial, min_size=3, max_size=3),
)


@st.composite
def stamped(draw, now_s):
    msg = TwistStamped(twist=draw(twists))
    msg.header.frame_id = draw(
        st.sampled_from(['', 'base_link', 'tool', '/tool', 'world', 'link3', 'garbage\x00'])
    )
    offset = draw(st.sampled_from([0.0, -0.01, -5.0, 0.02, 3.0, None]))
    if offset is not None:
        t = max(0.0, now_s + offset)
        msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
    return msg


@st.composite
def joint_states(draw):
    names = draw(
        st.one_of(
            st.permutations(NAMES + ['gripper']),
            st.lists(st.sampled_from(NAMES + ['x']), max_size=8),
        )
    )
    n = len(names) + draw(st.sampled_from([0, 0, 0, -1, 1]))
    positions = draw(
        st.lists(st.one_of(st.floats(-3, 3), adversarial), min_size=max(n, 0), max_size=max(n, 0))
    )
    velocities = draw(st.sampled_from([[], None])) or []
    return JointState(name=list(names), position=positions, velocity=velocities)


def check_cycle(node):
    tick = node.compute(node._now())
    if tick is None:  # deferred to the next joint state (a slow example): nothing published
        return
    limits = node.controller.velocity_limits
    ok = (
        tick.qdot.shape == limits.shape
        and np.all(np.isfinite(tick.qdot))
        and np.all(np.abs(tick.qdot) <= limits * (1 + 1e-12))
    )
    TALLY['bad_outputs'] += int(not ok)
    assert ok, tick


@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_random_message_sequences_never_reach_the_output(node, data):
    """Interleaved random twists, stamped twists and joint states: every cycle is safe."""
    good = JointState(name=NAMES, position=[0.0, -0.78, 2.36, 0.0, 0.52, 0.0])
    node._on_joint_state(good)
    for _ in range(data.draw(st.integers(1, 6))):
        kind = data.draw(st.sampled_from(['twist', 'stamped', 'joint']))
        before = node.counters.twist_rejected + node.counters.joint_state_rejected
        if kind == 'twist':
            node._on_twist(data.draw(twists))
        elif kind == 'stamped':
            node._on_twist_stamped(data.draw(stamped(node._ros_now())))
        else:
            node._on_joint_state(data.draw(joint_states()))
        TALLY['messages'] += 1
        TALLY['rejected'] += (
            node.counters.twist_rejected + node.counters.joint_state_rejected
        ) - before
        check_cycle(node)


def test_non_finite_twist_is_counted_and_stops(node):
    """A NaN twist is rejected, counted, and the cycle's command is zero."""
    node._on_joint_state(JointState(name=NAMES, position=[0.0, -0.78, 2.36, 0.0, 0.52, 0.0]))
    node._on_twist(Twist(linear=vec([0.05, 0.0, 0.0])))
    assert np.any(node.compute(node._now()).qdot != 0.0)
    before = node.counters.twist_rejected
    node._on_twist(Twist(linear=vec([math.nan, 0.0, 0.0])))
    assert node.counters.twist_rejected == before + 1
    assert not np.any(node.compute(node._now()).qdot)


def test_clock_jumping_back_makes_inputs_stale_not_fresh(node):
    """A clock that steps back (sim time reset, NTP) must not turn old inputs into fresh ones."""
    from singular_filter.core.status import Status

    node._on_joint_state(JointState(name=NAMES, position=[0.0, -0.78, 2.36, 0.0, 0.52, 0.0]))
    node._on_twist(Twist(linear=vec([0.05, 0.0, 0.0])))
    tick = node.compute(node._now() - 100.0)
    assert not np.any(tick.qdot) and tick.status is Status.JOINT_STATE_STALE


def test_stamped_command_ages_from_its_stamp(node):
    """A TwistStamped stamped 0.4 s ago stops 0.75 s after its stamp, not after its arrival."""
    node._on_joint_state(JointState(name=NAMES, position=[0.0, -0.78, 2.36, 0.0, 0.52, 0.0]))
    now = node._now()  # steady: arrivals and timeouts
    msg = TwistStamped(twist=Twist(linear=vec([0.05, 0.0, 0.0])))
    t = node._ros_now() - 0.4  # stamps are on the ROS clock
    msg.header.stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
    node._on_twist_stamped(msg)
    node._on_joint_state(JointState(name=NAMES, position=[0.0, -0.78, 2.36, 0.0, 0.52, 0.0]))
    assert np.any(node.compute(node._now()).qdot)
    node._joint = node._joint._replace(time=now + 0.4)  # keep the joint state fresh
    assert not np.any(node.compute(now + 0.4).qdot)  # 0.8 s after the stamp: stale
