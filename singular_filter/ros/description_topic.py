"""
Wait for the robot's URDF on the ``robot_description`` topic, as ros2_control does.

In Jazzy, robot_state_publisher publishes the URDF on ``robot_description``
(std_msgs/String, transient local: a subscriber that comes later still gets the last one),
and the controller manager reads it there. A node given neither the ``robot_description``
parameter nor ``robot_model`` waits for it, and says so: in the log at once and then every
:data:`REMIND_S` seconds, and on ``/diagnostics`` (WARN) every ``period``. Until it arrives
the node has no joints and publishes no command, so it never drives an arm it guessed.
"""

from __future__ import annotations

from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

TOPIC = 'robot_description'
#: what robot_state_publisher offers: late subscribers get the last URDF
QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
REMIND_S = 10.0  # s between log reminders while waiting


class DescriptionWaiter:
    """
    Subscribe ``robot_description`` on ``node``; call ``on_urdf(text)`` for the first URDF.

    ``period`` [s, steady]: how often the wait is reported on ``/diagnostics``. ``close()``
    removes the subscription and the timer (the node has its model then).
    """

    def __init__(self, node: Node, on_urdf: Callable[[str], None], period: float) -> None:
        self._node = node
        self._on_urdf = on_urdf
        self.topic = node.resolve_topic_name(TOPIC)
        self.waiting = (
            f'no robot_description or robot_model parameter: waiting for the URDF on '
            f'{self.topic} (std_msgs/String, transient local, as robot_state_publisher '
            'publishes it); for the built-in arm set robot_model:=puma560'
        )
        self._sub = node.create_subscription(String, TOPIC, self._on_message, QOS)
        self._diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(period, self._report, clock=steady)
        self._reminded = 0.0
        node.get_logger().warning(self.waiting)

    def _on_message(self, msg: String) -> None:
        if not msg.data.strip():
            self._node.get_logger().warning(f'empty URDF on {self.topic} ignored; still waiting')
            return
        self.close()
        self._on_urdf(msg.data)

    def _report(self) -> None:
        self._reminded += self._timer.timer_period_ns * 1e-9
        if self._reminded >= REMIND_S:
            self._reminded = 0.0
            self._node.get_logger().warning(self.waiting)
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN,
            name=f'{self._node.get_name()}: filter',
            message=f'waiting for the URDF on {self.topic}: no command is sent',
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._diag.publish(msg)

    def close(self) -> None:
        """Stop listening and reporting (idempotent)."""
        if self._sub is not None:
            self._node.destroy_subscription(self._sub)
            self._node.destroy_timer(self._timer)
            self._node.destroy_publisher(self._diag)
            self._sub = None
