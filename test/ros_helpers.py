"""
In-process ROS 2 test harness: a private Context, an executor, and spin-until helpers.

No launch_testing: every node of a test lives in this process, on its own Context, so a
test can start, stop and inspect nodes directly, and teardown never leaks into other tests.
"""

from contextlib import contextmanager
import os
import time
from typing import Callable, Iterator

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from singular_filter.ros.filter_params import SPEC_BY_NAME

# The executor the tests spin: the filter node's default, or SINGULAR_FILTER_TEST_EXECUTOR
# (events | single_threaded), so the whole suite can be run under either.
TEST_EXECUTOR = os.environ.get('SINGULAR_FILTER_TEST_EXECUTOR') or SPEC_BY_NAME['executor'].default
if TEST_EXECUTOR not in SPEC_BY_NAME['executor'].choices:  # a misspelling must not run the other
    raise ValueError(
        f'SINGULAR_FILTER_TEST_EXECUTOR={TEST_EXECUTOR!r}: expected one of '
        f"{', '.join(SPEC_BY_NAME['executor'].choices)}"
    )


def make_test_executor(context: Context):
    """Return the executor TEST_EXECUTOR names, on `context`."""
    if TEST_EXECUTOR == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class RosHarness:
    """A private rclpy Context with one executor to which tests add their nodes."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = make_test_executor(self.context)
        self._nodes = []

    def add(self, node):
        """Register `node` (created with ``context=harness.context``) with the executor."""
        self.executor.add_node(node)
        self._nodes.append(node)
        return node

    def remove(self, node) -> None:
        """Take `node` out of the executor and destroy it (simulates a process stopping)."""
        self.executor.remove_node(node)
        self._nodes.remove(node)
        node.destroy_node()

    def spin_for(self, seconds: float) -> None:
        """Run callbacks for `seconds` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, deadline - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
        """
        Run callbacks until `predicate()` holds or `timeout` seconds pass.

        Return whether it held.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_future(self, future, timeout: float = 5.0):
        """Spin until an rclpy Future is done; return its result (raises on timeout)."""
        if not self.spin_until(future.done, timeout):
            raise TimeoutError(f'future not done within {timeout} s')
        return future.result()

    def close(self) -> None:
        for node in list(self._nodes):
            self.remove(node)
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


@contextmanager
def ros_harness() -> Iterator[RosHarness]:
    """
    Yield a RosHarness and close it afterwards.

    Use it as a context manager: ``with ros_harness() as ros: ...``.
    """
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


def take_the_stream(node, timeout: float = 5.0):
    """
    Subscribe to a filter node's command topic as a driver does; cycle until the link is up.

    The filter leaves rest only once a subscriber has acknowledged its stream
    (singular_filter.ros.command_link), so a test that drives the node's cycles by hand needs
    one. Until the link is up the cycles run here hold the arm at rest: they send zeros (the
    velocity interface; position and trajectory send nothing before a joint state). Returns
    the subscription (on ``node``; it goes with the node).
    """
    publisher = node.command_link.publisher
    subscription = node.create_subscription(
        publisher.msg_type, publisher.topic_name, lambda _msg: None, 10
    )
    deadline = time.monotonic() + timeout
    while not node.command_link.confirmed:
        if time.monotonic() > deadline:
            raise TimeoutError(f'no acknowledgement on {publisher.topic_name} in {timeout} s')
        node._run_cycle(node._now())
        time.sleep(0.001)
    return subscription
