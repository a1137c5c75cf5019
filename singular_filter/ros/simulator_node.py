"""
ROS 2 node ``joint_simulator``: an ideal velocity-controlled arm for trying the filter.

It stands in for a robot with a ros2_control ``JointGroupVelocityController`` and a
``joint_state_broadcaster``:

- subscribes ``commands`` (std_msgs/Float64MultiArray, entry i = speed of joint i of
  ``joint_names`` [rad/s or m/s]), the filter node's output;
- integrates the positions exactly (see :mod:`singular_filter.core.joint_integrator`) and
  publishes ``joint_states`` (sensor_msgs/JointState: names, positions, velocities, stamp)
  at ``rate_hz``;
- publishes the URDF it simulates once on ``robot_description`` (std_msgs/String, transient
  local), as robot_state_publisher does, so a filter started without a model reads it there.

Unlike the real controller it stops the joints when commands stop for ``command_timeout``,
clamps at the URDF position limits (the clamped joint reports speed 0; a throttled warning
and the counter ``clamp_events`` report it), and rejects non-finite or wrong-length commands
with a throttled warning (counter ``rejected_commands``), never integrating them.

Parameters: :mod:`singular_filter.ros.simulator_params` (read at start-up).
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from singular_filter.core.errors import SingularFilterError
from singular_filter.core.joint_integrator import JointIntegrator
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.core.start_pose import non_singular_start
from singular_filter.ros import description_topic, simulator_params
from singular_filter.ros.declare import declare_checked, declare_derived
from singular_filter.ros.publish import publish_unless_shutting_down
from singular_filter.ros.robot_params import load_kinematics
from singular_filter.ros.runner import main_exit, run
from std_msgs.msg import Float64MultiArray, String

NODE_NAME = 'joint_simulator'
_WARN_PERIOD = 1.0  # s between repeated warnings of one kind


def default_initial_positions(kin, model: str, from_description: bool) -> tuple[np.ndarray, str]:
    """
    Return the start pose when none is configured, and how it was chosen.

    The home pose of a built-in model, else a non-singular pose searched from the middle of
    the joint ranges (:func:`~singular_filter.core.start_pose.non_singular_start`).
    """
    if not from_description and model in HOME_POSES:
        chain = ArmKinematics.from_builtin(model).joint_names  # the order of HOME_POSES
        if sorted(chain) == sorted(kin.joint_names):  # mapped by name: joint_names may reorder
            home = dict(zip(chain, HOME_POSES[model]))
            return np.array([home[nm] for nm in kin.joint_names]), f'home pose of {model}'
    start = non_singular_start(kin)
    judged = '' if math.isnan(start.sigma_min) else (
        f', sigma_min {start.sigma_min:.3g} m/rad, damping zone below {start.zone_sigma:.3g}'
    )  # fmt: skip
    return start.q, start.how + judged


class JointSimulator(Node):
    """The simulator node; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._setup()
        except BaseException:
            super().destroy_node()
            raise

    def _setup(self) -> None:
        table = simulator_params.SPEC_BY_NAME
        values = declare_checked(self, simulator_params.SPECS, simulator_params.validate)
        self.kinematics = k = load_kinematics(values)
        values['joint_names'] = declare_derived(self, table['joint_names'], list(k.joint_names))
        from_description = bool(values['robot_description'].strip())
        if values['initial_positions']:
            how = 'initial_positions'
        else:  # searched only when not configured: it costs about 0.2 s
            home, how = default_initial_positions(k, values['robot_model'], from_description)
            values['initial_positions'] = home.tolist()
        q0 = declare_derived(self, table['initial_positions'], values['initial_positions'])
        rate, timeout = values['rate_hz'], values['command_timeout']
        self.integrator = JointIntegrator(k.lower, k.upper, list(q0), float(timeout))
        self.rejected_commands = 0

        self._pub = self.create_publisher(JointState, 'joint_states', 10)
        self._description = self.create_publisher(String, description_topic.TOPIC,
                                                  description_topic.QOS)  # fmt: skip
        self._description.publish(String(data=k.urdf))
        self._sub = self.create_subscription(Float64MultiArray, 'commands', self._on_command, 10)
        self.integrator.step(time.monotonic())
        self._timer = self.create_timer(1.0 / float(rate), self._tick)
        self.get_logger().info(
            f'simulating {k.n} joints {list(k.joint_names)} from q0={np.round(q0, 4).tolist()} '
            f'rad ({how}) at {rate:g} Hz, command timeout {timeout:g} s'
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
        """Return the number of integration steps in which a joint was held at a limit."""
        return self.integrator.clamp_events


def main(args=None, stop=None) -> None:
    """
    Console entry point ``simulator_node``.

    Exits with status 0 on SIGINT / SIGTERM, 2 on a bad model or parameters (one FATAL
    line); see :mod:`singular_filter.ros.runner`.
    """
    main_exit(run(JointSimulator, NODE_NAME, args=args, stop=stop))


if __name__ == '__main__':
    main()
