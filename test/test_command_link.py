"""
The filter leaves rest only once a subscriber takes its stream live (ros/command_link.py).

A driver still joining is resent the messages it missed all at once: the gate keeps them all
rest. The link's rules on a stand-in publisher, then the node on a real one: held at rest with
no driver, moving once one acknowledged (on a command sent after that), braking within the
stream's step box when it leaves; on the position interface, which publishes only with a
joint state, a subscriber matched before the first state does not open the gate unsent to;
and a driver that restarts (the strict simulator, stopped and started again) is driven
again from rest without a fault.
"""

from geometry_msgs.msg import Twist, Vector3
import numpy as np
import pytest
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros2_cli import wait_until
from ros_helpers import take_the_stream
from sensor_msgs.msg import JointState
from singular_filter.core.status import Status
from singular_filter.ros.command_link import CommandLink
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import JointSimulator
from std_msgs.msg import Float64MultiArray

HOME = [0.0, -0.78, 2.36, 0.0, 0.52, 0.0]
REST, MOVING = True, False  # the stream's state, as up() is told it


class StandInPublisher:
    """What CommandLink reads of an rclpy Publisher: matches and acknowledgements."""

    topic_name = '/commands'

    def __init__(self) -> None:
        self.subscribers = 0
        self.acked = True
        self.error: Exception | None = None

    def get_subscription_count(self) -> int:
        return self.subscribers

    def wait_for_all_acked(self, timeout) -> bool:
        if self.error is not None:
            raise self.error
        return self.acked


class Logger:
    """A stand-in logger that keeps its warnings."""

    def __init__(self) -> None:
        self.warnings = []

    def warning(self, text: str) -> None:
        self.warnings.append(text)


def _cycle(link: CommandLink, at_rest: bool = REST) -> bool:
    """One cycle as the node runs it: judge the link, publish, record the publish."""
    up = link.up(at_rest)
    link.sent()
    return up


def _linked() -> tuple[StandInPublisher, CommandLink]:
    """Return a publisher with one subscriber and its link, up after two cycles."""
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    publisher.subscribers = 1
    _cycle(link)
    assert _cycle(link)
    return publisher, link


def test_no_subscriber_is_no_link():
    """With nobody matched the link is down, whatever the acknowledgements say."""
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    assert not any(_cycle(link) for _ in range(3))
    assert 'no subscriber on /commands' in link.describe()


def test_a_match_counts_only_after_a_message_sent_to_it_is_acknowledged():
    """Acknowledged vacuously (nothing sent since the match) is not up: the reader may lag."""
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    _cycle(link)  # sent with no subscriber: it does not count
    publisher.subscribers = 1
    assert not link.up(REST)  # all acked, but nothing went out to the new subscriber yet
    link.sent()
    publisher.acked = False  # the subscriber's half of the match is pending
    assert not _cycle(link)
    assert 'not yet acknowledged' in link.describe()
    publisher.acked = True
    assert link.up(REST) and link.confirmed


def test_a_subscriber_joining_at_rest_must_take_the_stream_before_the_next_motion():
    """A driver restarting finds the arm at rest: its join closes the gate until it acks."""
    publisher, link = _linked()
    publisher.subscribers, publisher.acked = 2, True
    assert not link.up(REST)  # acknowledged vacuously: nothing sent to the newcomer yet
    link.sent()
    publisher.acked = False
    assert not _cycle(link)
    publisher.acked = True
    assert _cycle(link)


def test_a_subscriber_joining_a_moving_stream_does_not_stop_it():
    """A ros2 topic echo joining while the arm moves never brakes it."""
    publisher, link = _linked()
    publisher.subscribers, publisher.acked = 2, False
    assert all(_cycle(link, MOVING) for _ in range(3))


def test_the_last_subscriber_leaving_takes_the_link_down_until_a_new_one_acknowledges():
    """No subscriber: down, also while moving; the next one must ack a message sent to it."""
    publisher, link = _linked()
    publisher.subscribers = 0  # the driver is gone
    assert not _cycle(link, MOVING) and not link.confirmed
    publisher.subscribers = 1
    assert not link.up(REST)
    link.sent()
    assert link.up(REST)


def test_an_rmw_that_cannot_report_acknowledgements_gates_on_the_match_and_says_so():
    """An RCLError from wait_for_all_acked (unsupported): the match alone, one warning."""
    publisher = StandInPublisher()
    publisher.error = _rclpy.RCLError('failed to wait for all acked: unsupported')
    logger = Logger()
    link = CommandLink(publisher, logger)
    assert not _cycle(link)
    publisher.subscribers = 1
    _cycle(link)
    assert link.up(REST) and link.acks_unsupported
    assert len(logger.warnings) == 1 and 'cannot report acknowledgements' in logger.warnings[0]


def test_another_error_of_the_publisher_is_not_taken_for_an_unsupported_rmw():
    """Only RCLError means "unsupported": anything else propagates (the cycle's guard)."""
    publisher = StandInPublisher()
    publisher.error = ValueError('not an RMW answer')
    link = CommandLink(publisher)
    publisher.subscribers = 1
    _cycle(link)
    with pytest.raises(ValueError):
        link.up(REST)


# ------------------------------------------------------------------------ the node


def _node(ros, *overrides):
    puma = [Parameter('robot_model', value='puma560'), *overrides]
    return ros.add(FilterNode(context=ros.context, parameter_overrides=puma))


def _run(node, cycles: int, twist: bool = True) -> list:
    """Run ``cycles`` cycles with a fresh state (and twist) each; return their ticks."""
    ticks = []
    for _ in range(cycles):
        node._on_joint_state(JointState(name=list(node.joint_names), position=HOME))
        if twist:
            node._on_twist(Twist(linear=Vector3(x=0.05)))
        node._run_cycle(node._now())
        ticks.append(node.last_tick)
    return ticks


def test_the_node_holds_rest_until_a_driver_takes_the_stream_and_brakes_when_it_leaves(ros):
    """No subscriber: zeros; one that acknowledged: motion; none left: a ramp to exact zeros."""
    node = _node(ros)
    ticks = _run(node, 20)
    assert all(t.status is Status.WAITING_FOR_DRIVER and not t.qdot.any() for t in ticks)
    assert 'no subscriber on /commands' in ticks[-1].message
    subscription = take_the_stream(node)
    # the twist stored before the link came up does not move the arm; a new one does
    assert not any(t.qdot.any() for t in _run(node, 5, twist=False))
    moving = _run(node, 40)
    assert np.abs(moving[-1].qdot).max() > 0.0
    node.destroy_subscription(subscription)
    publisher = node.command_link.publisher
    assert wait_until(lambda: publisher.get_subscription_count() == 0, 5.0, 0.001)
    braking = _run(node, 200)
    assert all(t.status is Status.WAITING_FOR_DRIVER for t in braking)
    speeds = [moving[-1].qdot] + [t.qdot for t in braking]
    B, _ = node.stream.limits.step_bounds()
    steps = np.abs(np.diff(speeds, axis=0))
    assert np.all(steps <= B * (1 + 1e-9)), 'a step over the stream box: the stop jumped'
    assert not braking[-1].qdot.any(), 'the stream did not come to exact rest'


def test_a_position_stream_opens_only_after_a_message_went_to_the_subscriber(ros):
    """Matched before any joint state, the position interface has sent nothing: still shut."""
    node = _node(ros, Parameter('command_interface', value='position'))
    publisher = node.command_link.publisher
    node.create_subscription(Float64MultiArray, publisher.topic_name, lambda _msg: None, 10)
    assert wait_until(lambda: publisher.get_subscription_count() == 1, 5.0, 0.001)
    for _ in range(5):  # no joint state: no position to send, so nothing is sent
        node._run_cycle(node._now())
    first = _run(node, 1)[0]  # the first state: this cycle sends the subscriber's first message
    assert first.status is Status.WAITING_FOR_DRIVER and not first.qdot.any()
    opened = wait_until(lambda: _run(node, 1)[0].status is not Status.WAITING_FOR_DRIVER, 5.0,
                        0.001)  # fmt: skip
    assert opened


def test_a_restarted_driver_is_driven_again_from_rest_without_a_fault(ros):
    """The strict simulator stops and starts again: the filter rests, then moves it anew."""
    robot = [Parameter('robot_model', value='puma560')]
    filt = _node(ros)
    operator = ros.add(Node('operator', context=ros.context))
    twist = operator.create_publisher(Twist, 'cmd_vel', 10)
    operator.create_timer(0.02, lambda: twist.publish(Twist(linear=Vector3(x=0.03))))

    def moving():
        return filt.last_tick is not None and filt.last_tick.qdot.any()

    first = ros.add(JointSimulator(context=ros.context, parameter_overrides=robot))
    assert ros.spin_until(moving, 10.0), 'the filter never moved the first driver'
    ros.remove(first)  # the driver's process ends
    assert ros.spin_until(lambda: filt.stream.at_rest and not filt.command_link.confirmed, 5.0)
    assert filt.last_tick.status in (Status.WAITING_FOR_DRIVER, Status.JOINT_STATE_STALE)
    second = ros.add(JointSimulator(context=ros.context, parameter_overrides=robot))
    q0 = second.driver.q
    assert ros.spin_until(moving, 10.0), 'the filter never moved the restarted driver'
    ros.spin_for(0.5)
    assert np.abs(second.driver.q - q0).max() > 1e-3, 'the restarted driver did not move'
    assert second.driver.faults == 0, second.driver.fault
