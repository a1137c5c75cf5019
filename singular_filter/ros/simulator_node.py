"""
ROS 2 node ``joint_simulator``: an ideal velocity-controlled arm for trying the filter.

It stands in for a robot with a ros2_control ``JointGroupVelocityController`` and a
``joint_state_broadcaster``:

- subscribes ``commands`` (std_msgs/Float64MultiArray, entry i = speed of joint i of
  ``joint_names`` [rad/s or m/s]), the filter node's output;
- integrates the positions exactly (see :mod:`singular_filter.core.joint_integrator`) and
  publishes ``joint_states`` (sensor_msgs/JointState: names, positions, velocities, stamp)
  at ``rate_hz``.

Unlike the real controller it stops the joints when commands stop for ``command_timeout``,
clamps at the URDF position limits (the clamped joint reports speed 0; a throttled warning
and the counter ``clamp_events`` report it), and rejects non-finite or wrong-length commands
with a throttled warning (counter ``rejected_commands``), never integrating them.

Parameters (read at start-up): ``robot_description`` (URDF XML), ``robot_model`` (built-in
name or URDF path, used when robot_description is empty; default puma560), ``base_frame``,
``tip_frame``, ``joint_names`` (same meaning as for the filter node, so both nodes agree on
the joint order), ``initial_positions`` [rad] (empty: the built-in model's home pose of
:data:`singular_filter.core.models.HOME_POSES`, else 0 clipped into the limits),
``rate_hz`` [Hz], ``command_timeout`` [s].
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.core.errors import SingularFilterError
from singular_filter.core.joint_integrator import JointIntegrator
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.ros.publish import publish_unless_shutting_down
from std_msgs.msg import Float64MultiArray

_WARN_PERIOD = 1.0  # s between repeated warnings of one kind


def default_initial_positions(
    model: str, lower: np.ndarray, upper: np.ndarray, from_description: bool
) -> np.ndarray:
    """Home pose of a built-in model, else zeros clipped into [lower, upper]."""
    if not from_description and model in HOME_POSES and len(HOME_POSES[model]) == len(lower):
        return np.array(HOME_POSES[model], dtype=float)
    return np.clip(np.zeros(len(lower)), lower, upper)


class JointSimulator(Node):
    """The simulator node; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__('joint_simulator', **kwargs)
        ro = {'read_only': True}
        desc = self.declare_parameter(
            'robot_description',
            '',
            ParameterDescriptor(description='URDF XML; empty: use robot_model', **ro),
        ).value
        model = self.declare_parameter(
            'robot_model',
            'puma560',
            ParameterDescriptor(description='built-in model name or URDF file path', **ro),
        ).value
        base = self.declare_parameter(
            'base_frame', '', ParameterDescriptor(description='chain root; empty: URDF root', **ro)
        ).value
        tip = self.declare_parameter(
            'tip_frame',
            '',
            ParameterDescriptor(description='chain tip; empty: deepest link', **ro),
        ).value
        names = self.declare_parameter(
            'joint_names',
            Parameter.Type.STRING_ARRAY,
            ParameterDescriptor(
                description='joint order of commands and joint_states; unset: chain order', **ro
            ),
        ).value
        q0 = self.declare_parameter(
            'initial_positions',
            Parameter.Type.DOUBLE_ARRAY,
            ParameterDescriptor(
                description='initial joint positions [rad], joint_names order; unset: home '
                'pose of the built-in model, else 0 clipped into the limits',
                **ro,
            ),
        ).value
        rate = self.declare_parameter(
            'rate_hz',
            250.0,
            ParameterDescriptor(
                description='joint_states publication rate [Hz] (integration is exact at '
                'any rate)',
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=2000.0)],
                **ro,
            ),
        ).value
        timeout = self.declare_parameter(
            'command_timeout',
            0.1,
            ParameterDescriptor(
                description='joints stop when no valid command arrived for this long [s]',
                floating_point_range=[FloatingPointRange(from_value=1e-3, to_value=10.0)],
                **ro,
            ),
        ).value

        source = desc if desc else model
        self.kinematics = ArmKinematics.load(
            source,
            base_frame=base or None,
            tip_frame=tip or None,
            joint_names=list(names) if names else None,
        )
        k = self.kinematics
        if q0 is None or len(q0) == 0:
            q0 = default_initial_positions(model, k.lower, k.upper, bool(desc))
        self.integrator = JointIntegrator(k.lower, k.upper, list(q0), float(timeout))
        self.rejected_commands = 0

        self._pub = self.create_publisher(JointState, 'joint_states', 10)
        self._sub = self.create_subscription(Float64MultiArray, 'commands', self._on_command, 10)
        self.integrator.step(time.monotonic())
        self._timer = self.create_timer(1.0 / float(rate), self._tick)
        self.get_logger().info(
            f'simulating {k.n} joints {list(k.joint_names)} from q0={np.round(q0, 4).tolist()} '
            f'rad at {rate:g} Hz, command timeout {timeout:g} s'
        )

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        # Integrate the previous command up to the arrival of this one, so that command
        # changes take effect at their arrival time, not at the next tick.
        self._apply(self.integrator.step(now))
        try:
            self.integrator.set_command(list(msg.data), now)
        except SingularFilterError as exc:
            self.rejected_commands += 1
            self.get_logger().warning(
                f'command rejected ({self.rejected_commands} so far): {exc}',
                throttle_duration_sec=_WARN_PERIOD,
            )

    def _apply(self, step) -> None:
        """Warn (throttled) about joints held at a position limit during ``step``."""
        if np.any(step.clamped):
            joints = [self.kinematics.joint_names[i] for i in np.flatnonzero(step.clamped)]
            self.get_logger().warning(
                f'joints {joints} held at their position limits '
                f'({self.integrator.clamp_events} clamped steps so far)',
                throttle_duration_sec=_WARN_PERIOD,
            )

    def _tick(self) -> None:
        step = self.integrator.step(time.monotonic())
        self._apply(step)
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.kinematics.joint_names)
        msg.position = step.q.tolist()
        msg.velocity = step.qdot.tolist()
        publish_unless_shutting_down(self, self._pub, msg)

    @property
    def clamp_events(self) -> int:
        """Number of integration steps in which some joint was held at a position limit."""
        return self.integrator.clamp_events


def main(args=None) -> int:
    """Entry point of ``ros2 run singular_filter simulator_node``; returns the exit status."""
    rclpy.init(args=args)
    node = None
    try:
        node = JointSimulator()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SingularFilterError as exc:  # bad model or parameters: say why, no traceback
        print(f'joint_simulator: {exc}', file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
