"""In-process tests of the scripted_teleop node."""

import pytest

rclpy = pytest.importorskip('rclpy')
# The messages come through the guard too: geometry_msgs sorts before pytest, so a
# from-import of it here would break the import order.
geometry_msgs = pytest.importorskip('geometry_msgs.msg')

from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from ros_helpers import ros_harness  # noqa: E402
from singular_filter.core.errors import ConfigError  # noqa: E402
from singular_filter.ros.scripted_teleop import ScriptedTeleop  # noqa: E402
from singular_filter.tools.demo_scenario import get_script  # noqa: E402

Twist, TwistStamped = geometry_msgs.Twist, geometry_msgs.TwistStamped


def _collapse(values):
    """Consecutive duplicates removed: the sequence of distinct commands."""
    out = []
    for v in values:
        if not out or out[-1] != v:
            out.append(v)
    return out


def _record(ros, msg_type, **params):
    received = []
    listener = ros.add(Node('teleop_listener', context=ros.context))
    listener.create_subscription(msg_type, 'cmd_vel', received.append, 100)
    teleop = ros.add(
        ScriptedTeleop(
            context=ros.context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
    )
    return teleop, received


def test_plays_the_script_segments_in_order_then_zeros_then_finishes():
    """
    The script plays its segments in order, then zeros, then finishes.

    The distinct twists received are the script's segments in order, ending at zero; done
    turns True.
    """
    script = get_script('wrist_singularity')
    with ros_harness() as ros:
        # wait_for_subscribers: the script's first (zero) segment lasts only 50 ms at 10x, so
        # it must not start before the listener is matched, or its first segment is missed
        teleop, received = _record(
            ros, Twist, time_scale=10.0, rate_hz=200.0, zero_tail=0.2, wait_for_subscribers=1
        )
        assert ros.spin_until(lambda: teleop.done, timeout=10.0)
        seen = _collapse(
            [
                ((m.linear.x, m.linear.y, m.linear.z), (m.angular.x, m.angular.y, m.angular.z))
                for m in received
            ]
        )
        expected = _collapse([(tuple(s.linear), tuple(s.angular)) for s in script.segments])
        assert seen == expected
        assert seen[-1] == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_speed_scale_multiplies_every_twist():
    """With speed_scale 2 the moving segment arrives with twice the script's linear velocity."""
    script = get_script('wrist_singularity')
    moving = next(s for s in script.segments if any(s.linear))
    with ros_harness() as ros:
        teleop, received = _record(ros, Twist, time_scale=10.0, rate_hz=200.0, speed_scale=2.0)
        assert ros.spin_until(lambda: teleop.done, timeout=10.0)
        linears = {(m.linear.x, m.linear.y, m.linear.z) for m in received}
        assert tuple(2.0 * c for c in moving.linear) in linears
        assert tuple(moving.linear) not in linears


def test_stamped_mode_publishes_twist_stamped_with_the_frame_id():
    """stamped:=true sends TwistStamped carrying the configured frame_id and a stamp."""
    with ros_harness() as ros:
        teleop, received = _record(
            ros,
            TwistStamped,
            script='idle',
            stamped=True,
            frame_id='tool',
            time_scale=10.0,
            rate_hz=100.0,
        )
        assert ros.spin_until(lambda: len(received) >= 3, timeout=10.0)
        assert all(m.header.frame_id == 'tool' for m in received)
        assert received[-1].header.stamp.sec > 0


def test_unknown_script_is_a_config_error_naming_the_choices():
    """An unknown script name raises ConfigError listing the available scripts."""
    with ros_harness() as ros:
        with pytest.raises(ConfigError, match='wrist_singularity'):
            ScriptedTeleop(
                context=ros.context, parameter_overrides=[Parameter('script', value='nope')]
            )


def test_nothing_is_published_until_enough_subscribers_listen():
    """
    Nothing is published until enough subscribers listen.

    With wait_for_subscribers=2 and one listener, no twist is sent and the script does not
    start.
    """
    with ros_harness() as ros:
        teleop, received = _record(ros, Twist, wait_for_subscribers=2, rate_hz=100.0)
        ros.spin_for(0.5)
        assert received == [] and not teleop.done
        second = ros.add(Node('second_listener', context=ros.context))
        second.create_subscription(Twist, 'cmd_vel', lambda m: None, 10)
        assert ros.spin_until(lambda: len(received) > 0, timeout=10.0)
