"""
The filter leaves rest only once a subscriber takes its stream live (ros/command_link.py).

A driver still joining is resent the messages it missed all at once: the gate keeps them all
rest. The link's rules on a stand-in publisher, then the node on a real one: held at rest with
no driver, moving once one acknowledged, braking within the stream's step box when it leaves.
"""

import time

from geometry_msgs.msg import Twist, Vector3
import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_helpers import take_the_stream
from sensor_msgs.msg import JointState
from singular_filter.core.status import Status
from singular_filter.ros.command_link import CommandLink
from singular_filter.ros.filter_node import FilterNode

HOME = [0.0, -0.78, 2.36, 0.0, 0.52, 0.0]


class StandInPublisher:
    """What CommandLink reads of an rclpy Publisher: matches and acknowledgements."""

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


def _cycle(link: CommandLink) -> bool:
    """One cycle as the node runs it: judge the link, publish, record the publish."""
    up = link.up()
    link.sent()
    return up


def test_no_subscriber_is_no_link():
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    assert not any(_cycle(link) for _ in range(3))
    assert 'no subscriber on /commands' in link.describe('/commands')


def test_a_match_counts_only_after_a_message_sent_to_it_is_acknowledged():
    """Acknowledged vacuously (nothing sent since the match) is not up: the reader may lag."""
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    _cycle(link)  # sent with no subscriber: it does not count
    publisher.subscribers = 1
    assert not link.up()  # all acked, but nothing went out to the new subscriber yet
    link.sent()
    publisher.acked = False  # the subscriber's half of the match is pending
    assert not _cycle(link)
    assert 'not yet acknowledged' in link.describe('/commands')
    publisher.acked = True
    assert link.up() and link.confirmed


def _linked() -> tuple[StandInPublisher, CommandLink]:
    """Return a publisher with one subscriber and its link, up after two cycles."""
    publisher = StandInPublisher()
    link = CommandLink(publisher)
    publisher.subscribers = 1
    _cycle(link)
    assert _cycle(link)
    return publisher, link


def test_once_up_a_second_subscriber_joining_does_not_stop_the_stream():
    publisher, link = _linked()
    publisher.subscribers, publisher.acked = 2, False  # e.g. ros2 topic echo joining
    assert all(_cycle(link) for _ in range(3))


def test_the_last_subscriber_leaving_takes_the_link_down_until_a_new_one_acknowledges():
    publisher, link = _linked()
    publisher.subscribers = 0  # the driver is gone
    assert not _cycle(link) and not link.confirmed
    publisher.subscribers = 1  # a new one: it must acknowledge something sent to it
    assert not link.up()
    link.sent()
    assert link.up()


def test_an_rmw_that_cannot_report_acknowledgements_gates_on_the_match():
    publisher = StandInPublisher()
    publisher.error = RuntimeError('wait_for_all_acked is not supported')
    link = CommandLink(publisher)
    assert not _cycle(link)
    publisher.subscribers = 1
    _cycle(link)
    assert link.up() and link.acks_unsupported


# ------------------------------------------------------------------------ the node


@pytest.fixture
def node(ros):
    puma = [Parameter('robot_model', value='puma560')]
    return ros.add(FilterNode(context=ros.context, parameter_overrides=puma))


def _run(node, cycles: int) -> list:
    """Run ``cycles`` cycles with a fresh state and twist each; return their ticks."""
    ticks = []
    for _ in range(cycles):
        node._on_joint_state(JointState(name=list(node.joint_names), position=HOME))
        node._on_twist(Twist(linear=Vector3(x=0.05)))
        node._run_cycle(node._now())
        ticks.append(node.last_tick)
    return ticks


def test_the_node_holds_rest_until_a_driver_takes_the_stream_and_brakes_when_it_leaves(node):
    """No subscriber: zeros; one that acknowledged: motion; none left: a ramp to exact zeros."""
    ticks = _run(node, 20)
    assert all(t.status is Status.WAITING_FOR_DRIVER and not t.qdot.any() for t in ticks)
    assert 'no subscriber on /commands' in ticks[-1].message
    subscription = take_the_stream(node)
    moving = _run(node, 40)
    assert np.abs(moving[-1].qdot).max() > 0.0
    node.destroy_subscription(subscription)
    deadline = time.monotonic() + 5.0
    while node.command_link.publisher.get_subscription_count() and time.monotonic() < deadline:
        time.sleep(0.001)
    braking = _run(node, 200)
    assert all(t.status is Status.WAITING_FOR_DRIVER for t in braking)
    speeds = [moving[-1].qdot] + [t.qdot for t in braking]
    B, _ = node.stream.limits.step_bounds()
    steps = np.abs(np.diff(speeds, axis=0))
    assert np.all(steps <= B * (1 + 1e-9)), 'a step over the stream box: the stop jumped'
    assert not braking[-1].qdot.any(), 'the stream did not come to exact rest'
