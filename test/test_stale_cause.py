"""
A stale joint state as a node joins or leaves the graph is reported with its likely cause.

Fast DDS's shared memory stalls a publisher while it opens a newcomer's port (README, "DDS
transport"): the filter's log must name the join or leave and the fix, and must not blame
one when none was near. The joins are real participants (their own rclpy context); the cycles
are given explicit times, as in test_filter_watchdog.py.
"""

import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.core.status import Status
from singular_filter.ros import graph_joins
from singular_filter.ros.filter_node import FilterNode

NAMES = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6']
HOME = [0.0, -0.78, 2.36, 0.0, 0.52, 0.0]


@pytest.fixture
def node(monkeypatch):
    """Return a filter node whose warnings are also kept in ``node.warnings``."""
    context = Context()
    rclpy.init(context=context)
    # the built-in arm named: with no model the node waits for /robot_description
    n = FilterNode(
        context=context, parameter_overrides=[Parameter('robot_model', value='puma560')]
    )
    n.warnings = []
    log = n._warn

    def keep(key, text):
        n.warnings.append((key, text))
        log(key, text)

    monkeypatch.setattr(n, '_warn', keep)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=context)


@pytest.fixture
def newcomer():
    """Return a function that starts a participant with one node; all closed afterwards."""
    opened = []

    def start(name):
        """Start the participant; return a function that ends it (as a CLI process exits)."""
        context = Context()
        rclpy.init(context=context)
        n = rclpy.create_node(name, context=context)

        def close():
            n.destroy_node()
            rclpy.shutdown(context=context)

        opened.append((context, close))
        return close

    yield start
    for context, close in opened:
        if context.ok():
            close()


def _go_stale(node):
    """Feed one joint state, then run cycles on time without one until JOINT_STATE_STALE."""
    msg = JointState(name=NAMES, position=HOME)
    msg.header.stamp = node.get_clock().now().to_msg()
    node._on_joint_state(msg)
    t = node._now()
    while node.last_tick is None or node.last_tick.status is not Status.JOINT_STATE_STALE:
        t += 1.0 / node.values['rate_hz']
        node._run_cycle(t)


def _poll_until_seen(node, name, present=True, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        node._poll_graph()
        if any(name in entry for entry in node._graph._known or ()) == present:
            return
        time.sleep(0.05)
    raise AssertionError(f'{name} {"not " if present else ""}in the graph after {timeout} s')


def _cause_reports(node):
    return [text for key, text in node.warnings if key == 'joint_state_stale_join']


def test_a_stale_joint_state_as_a_node_joins_names_the_join_and_the_fix(node, newcomer):
    """The stale report names the newcomer, the shared-memory cause and the variable to set."""
    newcomer('ros2cli_look')
    _poll_until_seen(node, 'ros2cli_look')
    _go_stale(node)
    node._poll_graph()
    (report,) = _cause_reports(node)
    assert '/ros2cli_look' in report
    assert 'shared-memory' in report and 'FASTDDS_BUILTIN_TRANSPORTS=UDPv4' in report


def test_a_node_that_joins_just_after_the_onset_is_still_named(node, newcomer):
    """The joined node's name may reach the graph after the stall began: within COINCIDENCE."""
    _go_stale(node)
    node._poll_graph()
    assert not _cause_reports(node)
    newcomer('late_look')
    _poll_until_seen(node, 'late_look')
    assert len(_cause_reports(node)) == 1


def test_a_stale_joint_state_without_a_join_blames_no_one(node):
    """No node joined near the onset: only the plain stale warning, and the onset is dropped."""
    _go_stale(node)
    node._poll_graph(time.monotonic() + graph_joins.COINCIDENCE + 0.1)
    assert node._stale_onset is None
    assert not _cause_reports(node)
    assert [key for key, _ in node.warnings] == ['joint_state_stale']


def test_a_node_that_left_before_the_onset_is_named_too(node, newcomer):
    """A ``ros2 topic echo --once`` is gone a second after it came: its leaving counts."""
    close = newcomer('brief_look')
    _poll_until_seen(node, 'brief_look')
    close()
    _poll_until_seen(node, 'brief_look', present=False)
    node.warnings.clear()
    _go_stale(node)
    node._poll_graph()
    (report,) = _cause_reports(node)
    assert '/brief_look left' in report


def test_nodes_already_there_at_start_are_not_joins():
    """The first poll is the baseline: a graph that was there before is nobody's join."""
    watch = graph_joins.GraphChanges()
    watch.observe(0.0, ['/joint_simulator', '/singular_filter'])
    watch.observe(0.5, ['/joint_simulator', '/singular_filter', '/_ros2cli_42'])
    watch.observe(1.0, ['/joint_simulator', '/singular_filter'])
    assert watch.changes_near(0.6) == ['/_ros2cli_42 joined', '/_ros2cli_42 left']
    assert watch.changes_near(1.0 + graph_joins.COINCIDENCE + 0.01) == []
    assert graph_joins.full_names([('a', '/'), ('b', '/ns')]) == ['/a', '/ns/b']
