"""
ROS 2 node ``joint_simulator``: a simulated arm that behaves like its driver.

It stands in for a robot with a ros2_control controller and a ``joint_state_broadcaster``:

- ``command_interface`` velocity (default; a JointGroupVelocityController) or position (a
  JointGroupPositionController): subscribes ``commands`` (std_msgs/Float64MultiArray, entry i
  for joint i of ``joint_names``, rad/s or rad); trajectory (a joint_trajectory_controller):
  subscribes ``joint_trajectory`` (trajectory_msgs/JointTrajectory, joint_names a permutation
  of the arm's, header.stamp 0 = start on receipt);
- runs the driver at ``rate_hz`` (:mod:`singular_filter.core.driver_model`): zero-order hold
  of the last command, judged on its own samples against the velocity, acceleration and jerk
  limits; publishes ``joint_states`` (names, positions, velocities, stamp) once per period,
  faulted or not;
- ``mode`` strict (default): a command over a limit faults the arm as a Franka's reflex does:
  it stops where it is, an ERROR goes to ``/diagnostics`` (``joint_simulator: driver``, with
  the violation and the counters) and one error line to the log, and commands are ignored
  until the ``~/reset_fault`` service (std_srvs/Trigger) is called. driver: the arm follows
  within its acceleration limits and the violations are only counted. ideal: today's exact
  integrator of joint speeds (:mod:`singular_filter.core.joint_integrator`), no limit but
  position, for the paper's reproduction;
- publishes the URDF it simulates once on ``robot_description`` (std_msgs/String, transient
  local), as robot_state_publisher does, so a filter started without a model reads it there.

Its limits are its own (URDF velocity, ``joint_limits_file``, ``acceleration_limits``,
``jerk_limits``; conservative defaults derived from the velocity limits; the start-up log
names the source of each), never the filter's. Unlike the real velocity controller it stops
the joints when commands stop for ``command_timeout`` (a ramp within the limits except in
ideal mode), clamps at the URDF position limits (the clamped joint reports speed 0; a
throttled warning and the counter ``clamp_events`` report it), and rejects non-finite or
wrong-length commands with a throttled warning (counter ``rejected_commands``).

Parameters: :mod:`singular_filter.ros.simulator_params` (read at start-up).
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from singular_filter.core.driver_limits import resolve_driver_limits
from singular_filter.core.driver_model import DriverModel
from singular_filter.core.errors import InputError, SingularFilterError
from singular_filter.core.joint_integrator import JointIntegrator
from singular_filter.core.joint_limits_file import read_joint_limits
from singular_filter.core.joint_trajectory import TrajectoryPoints
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.core.start_pose import non_singular_start
from singular_filter.ros import description_topic, simulator_params
from singular_filter.ros.declare import declare_checked, declare_derived
from singular_filter.ros.publish import publish_unless_shutting_down
from singular_filter.ros.robot_params import load_kinematics
from singular_filter.ros.runner import main_exit, run
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'joint_simulator'
DIAGNOSTIC_NAME = f'{NODE_NAME}: driver'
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


def trajectory_points(msg: JointTrajectory, joint_names) -> TrajectoryPoints:
    """
    Return the points of ``msg`` in the arm's joint order; InputError/ShapeError if unusable.

    ``msg.joint_names`` must name every joint of the arm once (in any order); every point
    has positions, and velocities (and accelerations) on all points or on none.
    """
    names = list(msg.joint_names)
    if sorted(names) != sorted(joint_names):
        raise InputError(
            f"trajectory joint_names {names} must name each of the arm's joints "
            f'{list(joint_names)} once; it was ignored'
        )
    if not msg.points:
        raise InputError('trajectory has no points; it was ignored')
    order = [names.index(name) for name in joint_names]
    fields = {}
    for field in ('positions', 'velocities', 'accelerations'):
        rows = [list(getattr(point, field)) for point in msg.points]
        if field != 'positions' and not any(rows):
            fields[field] = None
            continue
        if any(len(row) != len(names) for row in rows):
            raise InputError(
                f'trajectory {field}: every point needs {len(names)} entries (or, for '
                f'velocities and accelerations, none on every point); it was ignored'
            )
        fields[field] = np.array(rows, dtype=float)[:, order]
    times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points]
    return TrajectoryPoints(times, **fields)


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
        self.mode, self.interface = values['mode'], values['command_interface']
        self.rejected_commands = 0
        self.integrator = self.driver = None
        if self.mode == 'ideal':
            self.integrator = JointIntegrator(k.lower, k.upper, list(q0), float(timeout))
            limits_line = 'ideal integrator: no velocity, acceleration or jerk limit'
        else:
            self.driver, limits_line = self._make_driver(values, q0, table)

        self._pub = self.create_publisher(JointState, 'joint_states', 10)
        self._description = self.create_publisher(String, description_topic.TOPIC,
                                                  description_topic.QOS)  # fmt: skip
        self._description.publish(String(data=k.urdf))
        if self.interface == 'trajectory':
            self._sub = self.create_subscription(
                JointTrajectory, 'joint_trajectory', self._on_trajectory, 10
            )
        else:
            self._sub = self.create_subscription(
                Float64MultiArray, 'commands', self._on_command, 10
            )
        if self.driver is not None:
            self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
            self._reset = self.create_service(Trigger, '~/reset_fault', self._on_reset)
            self._reported_faults = 0
            self._diag_timer = self.create_timer(values['diagnostics_period'],
                                                 self._publish_diagnostics)  # fmt: skip
            self.driver.advance(time.monotonic())
        else:
            self.integrator.step(time.monotonic())
        self._timer = self.create_timer(1.0 / float(rate), self._tick)
        self.get_logger().info(
            f'simulating {k.n} joints {list(k.joint_names)} from q0={np.round(q0, 4).tolist()} '
            f'rad ({how}) at {rate:g} Hz, mode {self.mode}, {self.interface} interface, '
            f'command timeout {timeout:g} s; {limits_line}'
        )

    def _make_driver(self, values, q0, table) -> tuple[DriverModel, str]:
        """Build the driver model from the simulator's own limits; return it and a log line."""
        k = self.kinematics
        path = values['joint_limits_file'].strip()
        file = read_joint_limits(path, k.joint_names) if path else None
        if file is not None and file.ignored:
            self.get_logger().warning(f'{path}: ignored: {"; ".join(file.ignored)}')
        resolved = resolve_driver_limits(
            k.velocity_limits,
            file,
            values['acceleration_limits'] or None,
            values['jerk_limits'] or None,
        )
        limits = resolved.limits
        for name in ('acceleration_limits', 'jerk_limits'):
            declare_derived(self, table[name], getattr(limits, name.split('_')[0]).tolist())
        driver = DriverModel(
            k.lower,
            k.upper,
            list(q0),
            limits,
            values['rate_hz'],
            interface=self.interface,
            mode=self.mode,
            position_lag=values['position_lag'],
            command_timeout=values['command_timeout'],
        )
        return driver, 'limits in force: ' + resolved.describe(k.joint_names)

    # -------------------------------------------------------------- commands
    def _reject(self, exc: SingularFilterError) -> None:
        self.rejected_commands += 1
        self.get_logger().warning(
            f'command rejected ({self.rejected_commands} so far): {exc}',
            throttle_duration_sec=_WARN_PERIOD,
        )

    def _on_command(self, msg: Float64MultiArray) -> None:
        now = time.monotonic()
        try:
            if self.driver is None:
                # Integrate the previous command up to the arrival of this one, so that
                # command changes take effect at their arrival time, not at the next tick.
                self._apply(self.integrator.step(now))
                self.integrator.set_command(list(msg.data), now)
            elif self.interface == 'velocity':
                self.driver.set_velocity(list(msg.data), now)
            else:
                self.driver.set_position(list(msg.data), now)
        except SingularFilterError as exc:
            self._reject(exc)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        now = time.monotonic()
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        # header.stamp 0: start on receipt; else its times count from the stamp (ROS clock)
        origin = None if stamp == 0 else now + stamp - self.get_clock().now().nanoseconds * 1e-9
        try:
            points = trajectory_points(msg, self.kinematics.joint_names)
            self.driver.set_trajectory(points, now, origin)
        except SingularFilterError as exc:
            self._reject(exc)

    def _on_reset(self, request, response):
        was = self.driver.faulted
        self.driver.reset_fault()
        response.success = was
        response.message = (
            'fault cleared: the arm is at rest and follows the next command' if was
            else 'no fault to clear'
        )  # fmt: skip
        self.get_logger().info(f'~/reset_fault: {response.message}')
        self._publish_diagnostics()
        return response

    # --------------------------------------------------------------- output
    def _apply(self, step) -> None:
        """Warn (throttled) about joints held at a position limit during ``step``."""
        if np.any(step.clamped):
            joints = [self.kinematics.joint_names[i] for i in np.flatnonzero(step.clamped)]
            self.get_logger().warning(
                f'joints {joints} held at their position limits '
                f'({self.clamp_events} clamped steps so far)',
                throttle_duration_sec=_WARN_PERIOD,
            )

    def _tick(self) -> None:
        if self.driver is None:
            step = self.integrator.step(time.monotonic())
            q, qdot = step.q, step.qdot
            self._apply(step)
        else:
            step = self.driver.advance(time.monotonic())
            if step is not None and not step.faulted:
                self._apply(step)
            q, qdot = self.driver.q, self.driver.qdot
            if self.driver.faults > self._reported_faults:
                self._report_fault()
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(self.kinematics.joint_names)
        msg.position = q.tolist()
        msg.velocity = qdot.tolist()
        publish_unless_shutting_down(self, self._pub, msg)

    def _report_fault(self) -> None:
        """Log the new fault on one line and report it on /diagnostics at once."""
        self._reported_faults = self.driver.faults
        self.get_logger().error(
            f'driver fault {self.driver.faults}: '
            f'{self.driver.fault.describe(self.kinematics.joint_names)}; the arm stopped and '
            'ignores commands until ~/reset_fault'
        )
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        driver, names = self.driver, self.kinematics.joint_names
        status = DiagnosticStatus(name=DIAGNOSTIC_NAME, hardware_id=NODE_NAME)
        if driver.faulted:
            status.level = DiagnosticStatus.ERROR
            status.message = 'faulted: ' + driver.fault.describe(names)
        elif driver.violations:
            status.level = DiagnosticStatus.WARN if self.mode == 'driver' else DiagnosticStatus.OK
            status.message = f'{driver.violations} samples over the limits so far'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'within the limits'
        first = driver.first_violation
        pairs = {
            'mode': self.mode,
            'command_interface': self.interface,
            'rate_hz': f'{1.0 / driver.dt:g}',
            'faults': driver.faults,
            'violations': driver.violations,
            'first_violation': first.describe(names) if first is not None else '',
            'rejected_commands': self.rejected_commands,
            'ignored_while_faulted': driver.ignored_while_faulted,
            'clamp_events': driver.clamp_events,
            'samples': driver.samples,
        }
        status.values = [KeyValue(key=key, value=str(value)) for key, value in pairs.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        publish_unless_shutting_down(self, self._diagnostics, msg)

    @property
    def clamp_events(self) -> int:
        """Return the number of steps (driver samples) in which a joint was held at a limit."""
        return (self.driver or self.integrator).clamp_events


def main(args=None, stop=None) -> None:
    """
    Console entry point ``simulator_node``.

    Exits with status 0 on SIGINT / SIGTERM, 2 on a bad model or parameters (one FATAL
    line); see :mod:`singular_filter.ros.runner`.
    """
    main_exit(run(JointSimulator, NODE_NAME, args=args, stop=stop))


if __name__ == '__main__':
    main()
