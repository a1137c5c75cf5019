"""
In-process tests of the joint_simulator node as a driver: each interface, faults and reset.

Streams are ramps far inside the limits the test gives the simulator, so that a test process
descheduled for tens of milliseconds (the commands then bunch up between two driver samples)
still stays within them; a fault is provoked with a step.
"""

from pathlib import Path
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from rclpy.duration import Duration  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from ros_helpers import ros_harness  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from singular_filter.core.driver_limits import JERK_PER_VELOCITY  # noqa: E402
from singular_filter.core.errors import ConfigError  # noqa: E402
from singular_filter.core.kinematics import ArmKinematics  # noqa: E402
from singular_filter.core.models import HOME_POSES  # noqa: E402
from singular_filter.ros.diagnostics import DiagnosticArray, ERROR, OK, WARN  # noqa: E402
from singular_filter.ros.simulator_node import DIAGNOSTIC_NAME, JointSimulator  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402

PUMA = ArmKinematics.from_builtin('puma560')
HOME = np.array(HOME_POSES['puma560'])
LIMITS_DIR = Path(__file__).resolve().parents[1] / 'config' / 'limits'
#: generous limits: a 0.5 rad/s^2 ramp bunched by a 100 ms stall is still 12.5 rad/s^2
ROOMY = {'acceleration_limits': [100.0] * 6, 'jerk_limits': [1e5] * 6}
SLOPE = 0.5  # rad/s^2 of the test ramps


class Probe(Node):
    """Publishes commands or trajectories; keeps joint states and driver diagnostics."""

    def __init__(self, context):
        super().__init__('driver_probe', context=context)
        self.commands = self.create_publisher(Float64MultiArray, 'commands', 10)
        self.trajectories = self.create_publisher(JointTrajectory, 'joint_trajectory', 10)
        self.states, self.reports = [], []
        self.create_subscription(JointState, 'joint_states', self.states.append, 50)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.reset = self.create_client(Trigger, 'joint_simulator/reset_fault')

    def _on_diagnostics(self, msg):
        self.reports += [s for s in msg.status if s.name == DIAGNOSTIC_NAME]

    def send(self, values):
        self.commands.publish(Float64MultiArray(data=[float(v) for v in values]))

    @property
    def q(self):
        return np.array(self.states[-1].position)


def _sim(ros, **params):
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    node = ros.add(JointSimulator(context=ros.context, parameter_overrides=overrides))
    probe = ros.add(Probe(ros.context))
    topic = probe.trajectories if params.get('command_interface') == 'trajectory' else (
        probe.commands)  # fmt: skip
    if not ros.spin_until(lambda: probe.states and topic.get_subscription_count() > 0, 10.0):
        raise TimeoutError('simulator and probe did not discover each other')
    return node, probe


def _ramp(ros, probe, direction, seconds, period=0.02, start=None):
    """
    Send a SLOPE ramp along ``direction`` for ``seconds``; return the last value sent.

    Speeds SLOPE t direction, or with ``start`` positions start + SLOPE t^2 / 2 direction,
    t on the wall clock from the first message.
    """
    direction = np.asarray(direction, dtype=float)
    t0 = time.monotonic()
    while True:
        t = time.monotonic() - t0
        value = SLOPE * t * direction if start is None else start + 0.5 * SLOPE * t**2 * direction
        probe.send(value)
        if t >= seconds:
            return value
        ros.spin_for(period)


def _value(report, key):
    return {kv.key: kv.value for kv in report.values}[key]


def test_strict_a_step_faults_reports_error_keeps_publishing_and_reset_recovers():
    """Strict: a step faults (ERROR, counters, one violation); the arm stays put; reset."""
    with ros_harness() as ros:
        node, probe = _sim(ros, **ROOMY)
        probe.send([0.5, 0, 0, 0, 0, 0])  # 0.5 rad/s in one 4 ms sample: 125 rad/s^2
        assert ros.spin_until(lambda: node.driver.faulted, 5.0)
        assert ros.spin_until(
            lambda: probe.reports and probe.reports[-1].level == ERROR, 5.0
        )
        report = probe.reports[-1]
        assert _value(report, 'faults') == '1' and 'joint1 acceleration' in report.message
        assert node.driver.fault.quantity == 'acceleration'
        frozen, count = probe.q, len(probe.states)
        _ramp(ros, probe, np.eye(6)[1], 0.2)  # ignored while faulted
        assert len(probe.states) > count + 10  # joint_states keep coming
        np.testing.assert_array_equal(probe.q, frozen)
        assert list(probe.states[-1].velocity) == [0.0] * 6

        answer = ros.spin_future(probe.reset.call_async(Trigger.Request()), 5.0)
        assert answer.success and not node.driver.faulted
        assert probe.reports[-1].level == OK
        assert not ros.spin_future(probe.reset.call_async(Trigger.Request()), 5.0).success
        _ramp(ros, probe, np.eye(6)[1], 0.3)
        assert not node.driver.faulted and probe.q[1] > frozen[1]


def test_driver_mode_follows_a_step_within_its_acceleration_limit_and_counts_it():
    """
    Driver mode: a held step is ramped to (not jumped), counted, WARN, no fault.

    The ramp itself is checked sample by sample in test_driver_model; here, that joint_states
    show speeds between 0 and the step (at 2 v per s the ramp lasts 31 samples).
    """
    with ros_harness() as ros:
        node, probe = _sim(ros, mode='driver', diagnostics_period=0.1)
        speeds = []
        probe.create_subscription(JointState, 'joint_states',
                                  lambda m: speeds.append(m.velocity[0]), 50)  # fmt: skip
        for _ in range(25):  # 0.5 s at 50 Hz, within the command timeout
            probe.send([0.5, 0, 0, 0, 0, 0])
            ros.spin_for(0.02)
        assert speeds[-1] == 0.5 and not node.driver.faulted
        assert len({v for v in speeds if 0.0 < v < 0.5}) >= 3
        assert node.driver.violations >= 1
        assert ros.spin_until(lambda: probe.reports and probe.reports[-1].level == WARN, 5.0)


def test_strict_velocity_ramp_moves_the_arm_without_fault_and_the_timeout_stop_is_smooth():
    """A ramped speed stream moves the arm; after the timeout it ramps to rest, no fault."""
    direction = np.array([1.0, -0.5, 0.3, 0.0, 0.0, 0.2])
    with ros_harness() as ros:
        node, probe = _sim(ros, command_timeout=0.05, **ROOMY)
        _ramp(ros, probe, direction, 0.4)
        assert np.any(np.abs(probe.q - HOME) > 1e-3)
        assert ros.spin_until(lambda: not any(probe.states[-1].velocity), 5.0)
        assert node.driver.violations == 0 and not node.driver.faulted


def test_position_interface_follows_the_positions_sent():
    """
    command_interface position: the arm moves and holds exactly the last position sent.

    Held positions are steps at the sender's rate, so the driver runs at 25 Hz here and the
    probe sends at about 100 Hz: a sample then sees at most one step's worth of motion.
    """
    direction = np.array([0.0, 1.0, -1.0, 0.0, 0.5, 0.0])
    with ros_harness() as ros:
        node, probe = _sim(ros, command_interface='position', rate_hz=25.0, **ROOMY)
        last = _ramp(ros, probe, direction, 0.3, period=0.01, start=probe.q)
        assert ros.spin_until(
            lambda: np.array_equal(probe.q, last) and not any(probe.states[-1].velocity), 5.0
        )
        assert not node.driver.faulted, node.driver.fault


def _trajectory(names, positions, velocities, accelerations, times):
    msg = JointTrajectory(joint_names=list(names))
    for p, v, a, t in zip(positions, velocities, accelerations, times):
        msg.points.append(
            JointTrajectoryPoint(
                positions=[float(x) for x in p],
                velocities=[float(x) for x in v],
                accelerations=[float(x) for x in a],
                time_from_start=Duration(seconds=t).to_msg(),
            )
        )
    return msg


def test_trajectory_interface_reaches_the_last_point_in_any_joint_order():
    """A JointTrajectory (stamp 0, names reversed) is followed to its last point; no fault."""
    with ros_harness() as ros:
        node, probe = _sim(ros, command_interface='trajectory', **ROOMY)
        q0 = probe.q
        goal = q0 + np.array([0.05, -0.03, 0.02, 0.0, 0.04, -0.01])
        names = list(reversed(PUMA.joint_names))
        zeros = np.zeros(6)
        probe.trajectories.publish(
            _trajectory(names, [goal[::-1]], [zeros], [zeros], [0.5])
        )
        assert ros.spin_until(lambda: np.allclose(probe.q, goal, atol=1e-12), 5.0)
        assert not node.driver.faulted and node.rejected_commands == 0
        probe.trajectories.publish(_trajectory(['a'] * 6, [goal], [zeros], [zeros], [0.5]))
        assert ros.spin_until(lambda: node.rejected_commands == 1, 5.0)


def test_the_limits_file_and_defaults_are_in_the_parameters():
    """A limits file's values are what the parameters show; without one, 2 v and 1000 v."""
    with ros_harness() as ros:
        node, _ = _sim(ros, joint_limits_file=str(LIMITS_DIR / 'puma560.yaml'))
        assert node.get_parameter('acceleration_limits').value == [10.0] * 6
        assert node.get_parameter('jerk_limits').value == [5000.0] * 6
    with ros_harness() as ros:
        node, _ = _sim(ros)
        expected = 2.0 * PUMA.velocity_limits
        assert node.get_parameter('acceleration_limits').value == expected.tolist()
        jerk = JERK_PER_VELOCITY * PUMA.velocity_limits
        assert node.get_parameter('jerk_limits').value == jerk.tolist()


@pytest.mark.parametrize(
    'params, words',
    [
        ({'joint_limits_file': '/nonexistent/limits.yaml'}, 'limits.yaml'),
        ({'mode': 'ideal', 'command_interface': 'trajectory'}, 'mode=ideal'),
        ({'acceleration_limits': [1.0, 2.0]}, 'acceleration_limits'),
    ],
)
def test_bad_driver_settings_refuse_to_start(params, words):
    """A missing limits file, ideal with positions, a wrong-length limit: a ConfigError."""
    with ros_harness() as ros:
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        with pytest.raises(ConfigError, match=words):
            JointSimulator(context=ros.context, parameter_overrides=overrides)
