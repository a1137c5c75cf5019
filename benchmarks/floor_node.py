"""
The floor of the node-loop benchmark: a minimal rclpy node of the filter node's shape.

It has what the filter node cannot do without and nothing else:

- ``cmd_vel`` (geometry_msgs/Twist) and ``joint_states`` (sensor_msgs/JointState)
  subscriptions, best effort, depth 10, whose callbacks only store the message;
- a timer at ``rate_hz``;
- two std_msgs/Float64MultiArray publishes per tick: ``commands`` (one entry per joint,
  each the last twist's ``linear.x``, so that a command reflects a twist with its sign, as
  the benchmark's latency measurement needs) and ``~/filter_state`` (8 numbers).

The executor and the spin loop are the filter node's (``executor`` parameter:
single_threaded or events; ``spin_once`` in a loop), so what the filter costs beyond
this node is its own work. ``shape:=filter`` adds the filter node's other entities, idle
(a ``cmd_vel_stamped`` subscription, a ``/diagnostics`` publisher, a 1 s timer), so the
cost of the executor waiting on more entities can be told from the filter's own work.
``python -m benchmarks.floor_node --ros-args -p rate_hz:=250.0``
"""

from __future__ import annotations

import array
import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

STATE_SIZE = 8  # the filter node's ~/filter_state length


class FloorNode(Node):
    """Subscriptions that store, a timer, two Float64MultiArray publishes per tick."""

    def __init__(self, **kwargs) -> None:
        super().__init__('singular_filter', **kwargs)
        rate = self.declare_parameter('rate_hz', 250.0).value
        self.n = self.declare_parameter('joints', 6).value
        self.executor_kind = self.declare_parameter('executor', 'single_threaded').value
        self._twist = Twist()
        self._joint = None
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Twist, 'cmd_vel', self._on_twist, best_effort)
        self.create_subscription(JointState, 'joint_states', self._on_joint, best_effort)
        self._cmd_pub = self.create_publisher(Float64MultiArray, 'commands', 10)
        self._state_pub = self.create_publisher(Float64MultiArray, '~/filter_state', 10)
        # preallocated array.array('d') data, which rosidl takes without per-element checks:
        # the cheapest publish rclpy offers, as the filter node does it
        self._cmd_msg = Float64MultiArray()
        self._cmd_buf = array.array('d', bytes(8 * self.n))
        self._cmd_view = np.frombuffer(self._cmd_buf, dtype=float)
        self._state_msg = Float64MultiArray()
        self._state_buf = array.array('d', bytes(8 * STATE_SIZE))
        self.create_timer(1.0 / rate, self._on_tick)
        if self.declare_parameter('shape', 'minimal').value == 'filter':
            # the filter node's other entities, idle: a cmd_vel_stamped subscription, a
            # /diagnostics publisher and a 1 s timer (what the executor must also wait on)
            self.create_subscription(TwistStamped, 'cmd_vel_stamped', self._on_twist, best_effort)
            self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            self.create_timer(1.0, lambda: self._diag_pub.publish(DiagnosticArray()))

    def _on_twist(self, msg: Twist) -> None:
        self._twist = msg

    def _on_joint(self, msg: JointState) -> None:
        self._joint = msg

    def _on_tick(self) -> None:
        self._cmd_view[:] = self._twist.linear.x
        self._cmd_msg.data = self._cmd_buf
        self._cmd_pub.publish(self._cmd_msg)
        self._state_msg.data = self._state_buf
        self._state_pub.publish(self._state_msg)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None, node_class=None) -> None:
    """Spin the floor node (or `node_class`, one of its kind) as the filter node is spun."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupt)
    node = (node_class or FloorNode)()
    if node.executor_kind == 'events':
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
