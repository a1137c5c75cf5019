"""
ROS 2 node ``scripted_teleop``: a joystick that plays back a script of twists.

Publishes ``geometry_msgs/Twist`` on ``cmd_vel`` at ``rate_hz`` (default 50 Hz, like
teleop_twist_joy repeating at the joystick rate), following the script named by ``script``
(see :data:`singular_filter.tools.demo_scenario.SCRIPTS`; default ``wrist_singularity``, which
drives the built-in PUMA from the simulator's home pose through theta_5 = 0 and back).
With ``stamped`` true it publishes ``geometry_msgs/TwistStamped`` instead (header
``frame_id`` from the parameter of that name), as teleop_twist_keyboard does with
``stamped:=true``; remap ``cmd_vel:=cmd_vel_stamped`` to feed the filter node.

The script clock starts when ``cmd_vel`` has ``wait_for_subscribers`` subscribers (default 1,
so no segment is lost to discovery; nothing is published before) plus ``start_delay``
seconds (zero twists meanwhile). After the last segment the node
publishes ``zero_tail`` seconds of zero twists, then exits (status 0), unless ``loop`` is
true, in which case the script starts again. ``speed_scale`` multiplies every twist;
``time_scale`` plays the script faster (2: every segment lasts half as long).
"""

from __future__ import annotations

import time

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from singular_filter.ros import teleop_params
from singular_filter.ros.declare import declare_checked
from singular_filter.ros.param_schema import check_fields
from singular_filter.ros.publish import publish_unless_shutting_down
from singular_filter.ros.runner import main_exit, run
from singular_filter.tools.demo_scenario import get_script, TwistSegment

NODE_NAME = 'scripted_teleop'


class ScriptedTeleop(Node):
    """The scripted teleop node; see the module docstring. ``done`` turns True at the end."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            values = declare_checked(
                self, teleop_params.SPECS, lambda v: check_fields(teleop_params.SPECS, v)
            )
        except BaseException:
            super().destroy_node()
            raise
        name, rate = values['script'], values['rate_hz']
        self.loop, self.scale = values['loop'], values['speed_scale']
        self.stamped, self.frame_id = values['stamped'], values['frame_id']
        self.wait_for_subscribers = values['wait_for_subscribers']
        self.start_delay, self.time_scale = values['start_delay'], values['time_scale']
        self.zero_tail = values['zero_tail']
        self.script = get_script(name)
        self.done = False
        self.published = 0
        self._t0: float | None = None
        self._pub = self.create_publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', 10)
        self._timer = self.create_timer(1.0 / float(rate), self._tick)
        self.get_logger().info(
            f'script {self.script.name!r} ({self.script.duration:g} s, '
            f'{"looping" if self.loop else "once"}): {self.script.description}'
        )

    def _started(self, now: float) -> bool:
        """Start the script clock once enough subscribers listen; nothing is sent before."""
        if self._t0 is None:
            if self._pub.get_subscription_count() < self.wait_for_subscribers:
                return False
            self._t0 = now + self.start_delay
            self.get_logger().info(
                f'cmd_vel has {self._pub.get_subscription_count()} subscriber(s): script '
                f'starts in {self.start_delay:g} s'
            )
        return True

    def _segment(self, now: float) -> TwistSegment | None:
        """
        Return the segment to publish now, or None when the script is done.

        The segment is zero during start_delay and the tail.
        """
        t = (now - self._t0) * self.time_scale
        seg = self.script.twist_at(t)
        if seg is not None:
            return seg
        if self.loop:
            self._t0 = now
            return self.script.twist_at(0.0)
        if t < self.script.duration + self.zero_tail * self.time_scale:
            return TwistSegment(0.0)
        return None

    def _tick(self) -> None:
        now = time.monotonic()
        if self.done or not self._started(now):
            return
        seg = self._segment(now)
        if seg is None:
            self.done = True
            self.get_logger().info(f'script {self.script.name!r} finished')
            return
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.linear.z = (self.scale * c for c in seg.linear)
        twist.angular.x, twist.angular.y, twist.angular.z = (self.scale * c for c in seg.angular)
        if self.stamped:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.frame_id
        else:
            msg = twist
        if publish_unless_shutting_down(self, self._pub, msg):
            self.published += 1


def main(args=None, stop=None) -> None:
    """
    Console entry point ``scripted_teleop``: play the script, then exit 0.

    Exits 0 on SIGINT / SIGTERM too, 2 on a bad parameter (one FATAL line); see
    :mod:`singular_filter.ros.runner`.
    """
    main_exit(run(ScriptedTeleop, NODE_NAME, args=args, stop=stop, until=lambda n: n.done))


if __name__ == '__main__':
    main()
