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

import sys
import time

from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from singular_filter.core.errors import SingularFilterError
from singular_filter.ros.publish import publish_unless_shutting_down
from singular_filter.tools.demo_scenario import DEFAULT_SCRIPT, get_script, TwistSegment


def _range(lo: float, hi: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=lo, to_value=hi)]


class ScriptedTeleop(Node):
    """The scripted teleop node; see the module docstring. ``done`` turns True at the end."""

    def __init__(self, **kwargs) -> None:
        super().__init__('scripted_teleop', **kwargs)
        ro = {'read_only': True}
        name = self.declare_parameter(
            'script',
            DEFAULT_SCRIPT,
            ParameterDescriptor(description='name of the twist script to play', **ro),
        ).value
        rate = self.declare_parameter(
            'rate_hz',
            50.0,
            ParameterDescriptor(
                description='publication rate [Hz]', floating_point_range=_range(1.0, 1000.0), **ro
            ),
        ).value
        self.loop = self.declare_parameter(
            'loop',
            False,
            ParameterDescriptor(
                description='restart the script when it ends instead of exiting', **ro
            ),
        ).value
        self.scale = self.declare_parameter(
            'speed_scale',
            1.0,
            ParameterDescriptor(
                description='factor on every twist of the script [1]',
                floating_point_range=_range(0.0, 10.0),
                **ro,
            ),
        ).value
        self.stamped = self.declare_parameter(
            'stamped',
            False,
            ParameterDescriptor(description='publish TwistStamped instead of Twist', **ro),
        ).value
        self.frame_id = self.declare_parameter(
            'frame_id',
            '',
            ParameterDescriptor(
                description="header.frame_id of stamped twists (empty: the filter's base frame)",
                **ro,
            ),
        ).value
        self.wait_for_subscribers = self.declare_parameter(
            'wait_for_subscribers',
            1,
            ParameterDescriptor(
                description='start the script clock only once cmd_vel has this many '
                'subscribers (0: at once)',
                integer_range=[IntegerRange(from_value=0, to_value=100)],
                **ro,
            ),
        ).value
        self.start_delay = self.declare_parameter(
            'start_delay',
            0.0,
            ParameterDescriptor(
                description='seconds to wait after start-up (and the first subscriber) [s]',
                floating_point_range=_range(0.0, 3600.0),
                **ro,
            ),
        ).value
        self.time_scale = self.declare_parameter(
            'time_scale',
            1.0,
            ParameterDescriptor(
                description='playback speed [1]: 2 plays every segment in half its duration '
                '(the twists themselves are unchanged)',
                floating_point_range=_range(0.01, 100.0),
                **ro,
            ),
        ).value
        self.zero_tail = self.declare_parameter(
            'zero_tail',
            0.5,
            ParameterDescriptor(
                description='seconds of zero twists published after the script ends [s]',
                floating_point_range=_range(0.0, 60.0),
                **ro,
            ),
        ).value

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


def main(args=None) -> int:
    """Entry point of ``ros2 run singular_filter scripted_teleop``; returns the exit status."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = ScriptedTeleop()
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SingularFilterError as exc:  # unknown script: say which exist, no traceback
        print(f'scripted_teleop: {exc}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
