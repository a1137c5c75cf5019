"""
In-process tests of the filter node.

The node is a translation of the core, so what it publishes must be what a
TeleopController fed the same inputs computes.
"""

import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from singular_filter.core.controller import TeleopController
from singular_filter.core.status import field_names, Status
from singular_filter.ros import (
    filter_config,
    filter_params,
    param_schema,
    robot_params,
)
from singular_filter.ros.filter_node import FILTER_STATE_FIELDS, FilterNode
from std_msgs.msg import Float64MultiArray

ROOT = Path(__file__).resolve().parents[1]

#: a PUMA pose away from every singularity, and one near the wrist singularity (q5 ~ 0)
Q_FREE = {
    'joint1': 0.1,
    'joint2': -0.8,
    'joint3': 0.9,
    'joint4': 0.2,
    'joint5': 0.5,
    'joint6': 0.3,
}
Q_WRIST = {**Q_FREE, 'joint5': 0.02}
EXTRA = {'gripper_finger': 0.01, 'camera_pan': -0.3}  # joints of other devices on /joint_states


class Rig:
    """
    The node under test plus a peer node that fakes the robot and the operator.

    The peer publishes ``joint_states`` (all of ``positions``, shuffled, with extra joints)
    at 100 Hz while ``js_on`` and ``twist`` (linear, angular) at 50 Hz while it is not None.
    Every call of the node's controller is recorded in ``calls`` as
    (q, twist, frame, out, (period, age)), and every cycle of its command stream in
    ``steps`` as (the controller's output, the StreamStep sent).
    """

    def __init__(self, ros, overrides=None, q=Q_FREE, cli_args=None):
        self.ros = ros
        if not cli_args:  # name the built-in unless a params file says what to run
            overrides = {'robot_model': 'puma560', **(overrides or {})}
        kwargs = {
            'context': ros.context,
            'parameter_overrides': [Parameter(k, value=v) for k, v in (overrides or {}).items()],
        }
        if cli_args:
            kwargs['cli_args'] = cli_args
        self.node = ros.add(FilterNode(**kwargs))
        self.calls = []  # (q, twist, frame, out, (period, age)) of every controller.update
        self.events = []  # the same entries plus "reset" for every controller.reset
        controller = self.node.controller
        real_update, real_reset = controller.update, controller.reset

        def recording_update(q_, twist, frame='base', period=0.01, age=0.0, **options):
            out = real_update(q_, twist, frame, period, age, **options)
            self.calls.append((np.array(q_), np.array(twist), frame, out, (period, age)))
            self.events.append(self.calls[-1])
            return out

        def recording_reset():
            real_reset()
            self.events.append('reset')

        controller.update, controller.reset = recording_update, recording_reset
        self.steps = []  # (ControlOutput, StreamStep) of every stream.update: what was sent
        stream = self.node.stream
        real_step = stream.update

        def recording_step(*args, **options):
            res = real_step(*args, **options)
            self.steps.append((res.control, res))
            return res

        stream.update = recording_step
        self.peer = ros.add(Node('peer', context=ros.context))
        self.positions = {**q, **EXTRA}
        self.js_on = True
        self.js_mutator = None  # callable(JointState) -> JointState, to inject faults
        self.last_js_time = None  # time.monotonic() of the last joint state sent
        self.twist = None
        self.twist_frame = None  # None: publish Twist on cmd_vel; a string: TwistStamped
        self.stamp_offset = 0.0  # [s] added to the TwistStamped header stamp
        self.last_twist_time = None
        self.commands, self.command_times, self.states, self.diagnostics = [], [], [], []
        deep = QoSProfile(depth=1000)
        sub = self.peer.create_subscription
        sub(Float64MultiArray, 'commands', self._on_command, deep)
        sub(Float64MultiArray, '/singular_filter/filter_state', self.states.append, deep)
        sub(DiagnosticArray, '/diagnostics', self.diagnostics.append, deep)
        self.js_pub = self.peer.create_publisher(JointState, 'joint_states', 10)
        self.twist_pub = self.peer.create_publisher(Twist, 'cmd_vel', 10)
        self.stamped_pub = self.peer.create_publisher(TwistStamped, 'cmd_vel_stamped', 10)
        self.peer.create_timer(0.01, self.publish_joint_state)
        self.peer.create_timer(0.02, self.publish_twist)
        self.rng = random.Random(7)

    # --- fake robot and operator
    def joint_state_msg(self):
        names = list(self.positions)
        self.rng.shuffle(names)
        return JointState(name=names, position=[self.positions[n] for n in names])

    def publish_joint_state(self):
        if self.js_on:
            msg = self.joint_state_msg()
            self.js_pub.publish(self.js_mutator(msg) if self.js_mutator else msg)
            self.last_js_time = time.monotonic()

    def _on_command(self, msg):
        self.commands.append(np.array(msg.data))
        self.command_times.append(time.monotonic())

    def publish_twist(self):
        if self.twist is None:
            return
        lin, ang = self.twist
        if self.twist_frame is None:
            msg = Twist()
            body = msg
        else:
            msg = TwistStamped()
            msg.header.frame_id = self.twist_frame
            stamp = self.peer.get_clock().now().nanoseconds + int(self.stamp_offset * 1e9)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            body = msg.twist
        body.linear.x, body.linear.y, body.linear.z = lin
        body.angular.x, body.angular.y, body.angular.z = ang
        (self.twist_pub if self.twist_frame is None else self.stamped_pub).publish(msg)
        self.last_twist_time = time.monotonic()

    # --- observation
    def q_expected(self):
        return np.array([self.positions[n] for n in self.node.joint_names])

    def spin_until_commands(self, predicate, count=3, timeout=5.0):
        """Spin until ``count`` consecutive new commands satisfy ``predicate``."""
        start = len(self.commands)

        def done():
            new = self.commands[start:]
            return len(new) >= count and all(predicate(c) for c in new[-count:])

        return self.ros.spin_until(done, timeout)

    def moving(self):
        return self.spin_until_commands(lambda c: np.linalg.norm(c) > 1e-6)

    def stopped(self):
        return self.spin_until_commands(lambda c: not np.any(c))

    def reference(self):
        """Return a fresh TeleopController with the node's current model and configuration."""
        kin = robot_params.load_kinematics(self.node.values)
        return TeleopController(kin, filter_config.build_config(self.node.values, kin))


def replay_matches(events, controller):
    """
    Feed the recorded inputs (and resets) to ``controller`` in order.

    Return True if every output is equal.
    """
    for event in events:
        if event == 'reset':
            controller.reset()
            continue
        q, twist, frame, out, timing = event
        ref = controller.update(q, twist, frame, *timing)
        if not (
            np.allclose(ref.qdot, out.qdot, rtol=1e-12, atol=1e-15) and ref.status == out.status
        ):
            return False
    return True


#: what the stream reports instead of the core's status (filter_node._stream_status)
STREAM_STATUSES = {float(Status.ACCELERATION_LIMITED), float(Status.SLOWED_FOR_SINGULARITY)}


def state_row(o, res):
    """Return the ~/filter_state row (status excluded) of a cycle: core figures, stream's."""
    return (
        o.step.sigma_min,
        o.step.lam,
        o.step.alpha,
        o.step.sigma_eff,
        o.tracking_error,
        float(np.linalg.norm(res.qdot)),  # what was sent
        o.velocity_scale,
        o.limit_damping,
        res.speed_scale,
        res.acceleration_ratio,
    )


#: the statuses that say the arm is near a singularity: damped (the core), or slowed (stream)
NEAR_SINGULARITY = {
    Status.SLOWED_FOR_SINGULARITY,
    Status.DECELERATE_FOR_APPROACHING_SINGULARITY,
    Status.DECELERATE_FOR_LEAVING_SINGULARITY,
}


def is_subsequence(received, produced):
    """Return True when the arrays ``received`` appear, exactly and in order, in ``produced``."""
    it = iter(produced)
    return all(any(np.array_equal(r, p) for p in it) for r in received)


def test_command_is_the_core_output_for_the_inputs_sent(ros):
    """
    Check that commands equal the core's output for the inputs that were sent.

    The core saw exactly the joint state (mapped by name from a shuffled message with extra
    joints) and the twist that were sent.
    """
    rig = Rig(ros)
    rig.twist = ((0.05, -0.02, 0.03), (0.0, 0.1, 0.0))
    assert rig.moving()
    assert ros.spin_until(lambda: sum(np.any(c[1]) for c in rig.calls) > 10, 5.0)
    moving_calls = [c for c in rig.calls if np.any(c[1])]
    for q, twist, frame, *_ in moving_calls:
        assert np.array_equal(q, rig.q_expected())
        assert np.array_equal(twist, [0.05, -0.02, 0.03, 0.0, 0.1, 0.0]) and frame == 'base'
    assert replay_matches(rig.events, rig.reference())
    # what is sent is the stream's ramp towards each cycle's solution (core.command_stream)
    produced = [res.qdot for _, res in rig.steps]
    received = [c for c in rig.commands if np.any(c)]
    assert received and is_subsequence(received, produced)
    # towards the core's solution, times the ramp along the command (1 once at speed)
    assert all(np.array_equal(res.target, o.qdot if res.ramp == 1.0 else res.ramp * o.qdot)
               for o, res in rig.steps)


def test_commands_are_ordered_as_joint_names(ros):
    """With joint_names in a non-chain order, the output entries follow that order."""
    order = ['joint3', 'joint1', 'joint2', 'joint6', 'joint5', 'joint4']
    rig = Rig(ros, {'joint_names': order})
    assert rig.node.joint_names == tuple(order)
    rig.twist = ((0.05, 0.0, 0.02), (0.0, 0.0, 0.0))
    assert rig.moving()
    assert np.array_equal(rig.calls[-1][0], [Q_FREE[n] for n in order])
    kin = robot_params.load_kinematics({'robot_model': 'puma560'})  # chain order joint1..6
    ref = TeleopController(kin, filter_config.build_config({}, kin))
    perm = [kin.joint_names.index(n) for n in order]  # order[i] == kin.joint_names[perm[i]]
    for q, twist, frame, out, timing in rig.calls:
        q_chain = np.empty_like(q)
        q_chain[perm] = q
        expected = ref.update(q_chain, twist, frame, *timing).qdot[perm]
        np.testing.assert_allclose(out.qdot, expected, rtol=1e-9, atol=1e-12)


def test_tip_frame_twist_is_passed_as_tip(ros):
    """A TwistStamped in the tip frame reaches the core as a tip-frame twist, base_link as base."""
    rig = Rig(ros)
    rig.twist, rig.twist_frame = ((0.0, 0.0, 0.05), (0.0, 0.0, 0.0)), 'tool'
    assert rig.moving()
    assert rig.calls[-1][2] == 'tip'
    assert np.array_equal(rig.calls[-1][1], [0, 0, 0.05, 0, 0, 0])
    rig.twist_frame = 'base_link'
    assert ros.spin_until(lambda: rig.calls[-1][2] == 'base', 3.0)
    assert replay_matches(rig.events, rig.reference())


def test_filter_state_and_diagnostics_carry_the_core_values(ros):
    """
    Check that ~/filter_state rows and /diagnostics values are the numbers of a core cycle.

    Near the wrist singularity the diagnostics say so at WARN level.
    """
    # the paper's bound: the derived one (75 rad/m) damps only much closer to theta5 = 0
    rig = Rig(ros, {'diagnostics_period': 0.2, 'max_joint_speed_ratio': 6.25}, q=Q_WRIST)
    # A rotation about x that the wrist near theta5 = 0 cannot follow: the budget laws track
    # a pure translation there within 1 %, and then no warning is the right answer.
    rig.twist = ((0.0, 0.05, 0.0), (0.05, 0.0, 0.0))
    assert rig.moving()
    start = len(rig.diagnostics)
    assert ros.spin_until(lambda: len(rig.diagnostics) > start, 3.0)
    rows = [state_row(o, res) for o, res in rig.steps]
    assert field_names(rig.states[-1].layout.dim[0].label) == list(FILTER_STATE_FIELDS)
    status, loop = rig.diagnostics[-1].status
    values = {kv.key: kv.value for kv in status.values}
    reported = tuple(float(values[name]) for name in FILTER_STATE_FIELDS[:-1])
    # exactly (repr round-trips a double) one core cycle's numbers
    assert reported in rows
    assert Status[values['status']] in NEAR_SINGULARITY
    assert status.level == DiagnosticStatus.WARN
    assert 'near singularity' in status.message and 'damping' in status.message
    loop_values = {kv.key: kv.value for kv in loop.values}
    assert int(values['twist_rejected']) == 0 and int(loop_values['cycles']) > 0


def test_filter_state_rows_match_core_cycles(ros):
    """Every filter_state row of a moving cycle is one core cycle's numbers, in order."""
    rig = Rig(ros)
    rig.twist = ((0.03, 0.03, 0.0), (0.0, 0.0, 0.2))
    assert rig.moving()
    produced = [np.array(state_row(o, res)) for o, res in rig.steps if o.step is not None]
    waiting = {float(s) for s in (Status.COMMAND_STALE, Status.WAITING_FOR_JOINT_STATE,
                                  Status.WAITING_FOR_DRIVER)}  # fmt: skip
    rows = [np.array(s.data[:-1]) for s in rig.states if s.data[-1] not in waiting]
    assert rows and is_subsequence(rows, produced)
    allowed = {float(o.status) for o, _ in rig.steps} | STREAM_STATUSES
    assert all(s.data[-1] in allowed for s in rig.states if s.data[-1] not in waiting)


def _set(ros, client, **values):
    future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    return ros.spin_future(future).results


def test_parameter_service_changes_take_effect(ros):
    """
    Check that a set through the parameter service reaches the core within a few cycles.

    The set is what `ros2 param set` calls, with an integer for a double; rate_hz retimes
    the loop.
    """
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    (result,) = _set(
        ros, client, max_joint_speed_ratio=3
    )  # an integer, as `ros2 param set ... 3` sends
    assert result.successful, result.reason
    assert rig.node.controller.config.solver.qdot_max == 3.0
    got = ros.spin_future(client.get_parameters(['max_joint_speed_ratio'])).values[0]
    assert got.type == Parameter.Type.DOUBLE.value and got.double_value == 3.0
    (result,) = _set(ros, client, twist_scale_linear=0)
    assert result.successful, result.reason
    assert rig.stopped()  # zero scale: the fresh command now yields zero speeds
    (result,) = _set(ros, client, rate_hz=100)
    assert result.successful and rig.node._timer.timer_period_ns == 10_000_000


def test_velocity_limits_set_as_integers_tighten_the_urdf(ros):
    """
    Check that an integer array for velocity_limits is accepted and tightens the URDF's.

    The limits in force are the smaller of it and the URDF's, and the commands respect them.
    """
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    urdf = rig.node.kinematics.velocity_limits
    tighter = [1, 1, 1, 3, 3, 3]  # integers, each below the PUMA's 2 / 4 rad/s
    assert np.all(np.array(tighter) < urdf)
    (result,) = _set(ros, client, velocity_limits=tighter)
    assert result.successful, result.reason
    np.testing.assert_array_equal(rig.node.controller.velocity_limits, tighter)
    rig.twist = ((0.5, 0.5, 0.0), (0.0, 0.0, 1.0))  # fast enough to hit the limits
    assert rig.moving()
    assert all(
        np.all(np.abs(c) <= rig.node.controller.velocity_limits * (1 + 1e-12))
        for c in rig.commands
    )


def test_descriptors_come_from_the_table(ros):
    """Each declared parameter carries its spec's description, range and read-only flag."""
    puma = [Parameter('robot_model', value='puma560')]
    node = ros.add(FilterNode(context=ros.context, parameter_overrides=puma))
    for spec in filter_params.SPECS:
        d = node.describe_parameter(spec.name)
        assert d.description.startswith(spec.description) and d.read_only == spec.read_only
        if spec.bounds is not None:
            integer = spec.kind == param_schema.INTEGER
            (r,) = d.integer_range if integer else d.floating_point_range
            assert (r.from_value, r.to_value) == (spec.bounds.low, spec.bounds.high)


@pytest.mark.parametrize(
    'values,needle',
    [
        ({'lambda_max': 0.001}, 'lambda_max'),  # below eq. 10 for the derived bound
        ({'formulation': 'magic'}, 'formulation'),  # choices
        ({'stamp_max_age': 5.0}, 'stamp_max_age'),  # exceeds command_timeout
        ({'max_joint_speed_ratio': 'fast'}, 'max_joint_speed_ratio'),  # not a number
        ({'rate_hz': 5000.0}, 'rate_hz'),  # outside the FloatingPointRange
        ({'robot_model': 'planar_2link'}, 'read-only'),
    ],
)
def test_invalid_parameter_is_refused_with_reason(ros, values, needle):
    """An invalid set is refused with a reason naming it, and the old configuration stays."""
    rig = Rig(ros)
    client = AsyncParameterClient(rig.peer, 'singular_filter')
    assert client.wait_for_services(5.0)
    before, values_before = rig.node.controller.config, dict(rig.node.values)
    (result,) = _set(ros, client, **values)
    assert not result.successful and needle in result.reason
    assert rig.node.controller.config is before
    # every value as before the refused set, the refused names included
    assert rig.node.values == values_before
    assert all(rig.node.values.get(name) != value for name, value in values.items())


def test_zero_on_command_timeout(ros):
    """When the operator stops publishing, the output becomes exactly zero (COMMAND_STALE)."""
    rig = Rig(ros, {'command_timeout': 0.2, 'stamp_max_age': 0.2})
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    rig.twist = None
    assert rig.stopped()
    assert ros.spin_until(lambda: rig.states[-1].data[-1] == float(Status.COMMAND_STALE), 2.0)


def test_zero_on_joint_state_timeout(ros):
    """When joint states stop, the output is zero and diagnostics report an ERROR."""
    rig = Rig(ros, {'diagnostics_period': 0.1})
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    rig.js_on = False
    assert rig.stopped()
    assert rig.states[-1].data[-1] == float(Status.JOINT_STATE_STALE)
    assert all(np.isnan(rig.states[-1].data[:-3]))  # the solver did not run
    start = len(rig.diagnostics)
    assert ros.spin_until(lambda: len(rig.diagnostics) > start, 2.0)
    assert rig.diagnostics[-1].status[0].level == DiagnosticStatus.ERROR


def test_zeros_on_shutdown(ros):
    """Destroying the node while it moves the arm publishes one last all-zero command."""
    rig = Rig(ros)
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    ros.remove(rig.node)
    assert ros.spin_until(lambda: not np.any(rig.commands[-1]), 2.0)


def test_params_file_with_wildcard_node_name(ros):
    """config/planar_2link.yaml (matched by /**/singular_filter) configures the 2-link arm."""
    path = str(ROOT / 'config' / 'planar_2link.yaml')
    rig = Rig(
        ros, cli_args=['--ros-args', '--params-file', path], q={'joint1': 0.3, 'joint2': 1.2}
    )
    assert rig.node.values['task_axes'] == 'vx,vy' and rig.node.joint_names == ('joint1', 'joint2')
    rig.twist = ((0.05, 0.05, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    assert replay_matches(rig.events, rig.reference())


@pytest.mark.slow  # starts processes
def test_events_executor_option_runs_the_loop(tmp_path):
    """With executor:=events the filter_node executable publishes commands (it uses spin_once)."""
    # the probe waits for the commands themselves, however long the node takes to start
    script = (
        'import rclpy, time\n'
        'from std_msgs.msg import Float64MultiArray\n'
        "rclpy.init(); n = rclpy.create_node('probe'); got = []\n"
        "n.create_subscription(Float64MultiArray, 'commands', got.append, 10)\n"
        'end = time.monotonic() + 30\n'
        'while time.monotonic() < end and len(got) < 20: rclpy.spin_once(n, timeout_sec=0.05)\n'
        'print(len(got))\n'
    )
    env = dict(os.environ)
    node = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'singular_filter.ros.filter_node',
            '--ros-args',
            '-p',
            'executor:=events',
            '-p',
            'robot_model:=puma560',
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        out = subprocess.run(
            [sys.executable, '-c', script], env=env, capture_output=True, text=True, timeout=60
        )
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(10)
    assert int(out.stdout.strip() or 0) >= 20


def test_filter_state_reports_the_limit_damping_the_core_applied(ros):
    """
    At the wrist singularity with tight limits, ~/filter_state carries the core's limit_damping.

    The joint limits take part of the singular component (issue 16): the published share is
    the one the controller returned in that cycle, and it is > 0.
    """
    from singular_filter.core.status import FILTER_STATE_FIELDS

    wrist = {**Q_FREE, 'joint5': 0.0}
    rig = Rig(ros, overrides={'velocity_limits': [0.05] * 6}, q=wrist)
    rig.twist = ((0.03, -0.02, 0.02), (0.0, 0.0, 0.0))
    field = FILTER_STATE_FIELDS.index('limit_damping')

    def published():
        n = len(FILTER_STATE_FIELDS)
        return {float(m.data[field]) for m in rig.states if len(m.data) == n}

    assert ros.spin_until(lambda: any(v > 0.0 for v in published()), 5.0), rig.states[-1:]
    from_core = {float(c[3].limit_damping) for c in rig.calls}
    shares = {v for v in published() if v > 0.0}
    assert shares and shares <= from_core and all(0.0 < v <= 1.0 for v in shares)


@pytest.mark.parametrize('stop', ['stale', 'rejected'])
def test_a_stop_makes_the_next_motion_capture_a_new_posture(ros, stop):
    """
    A stale or refused command is a stop: the posture captured before it is forgotten.

    PUMA with three task axes (posture auto: on). The fake robot stands still, so its joint
    state is moved by hand during the stop; the next motion must capture the new one. (Both
    stops run a cycle with a zero twist; the stops that send zeros without one call
    controller.hold(), test_posture.)
    """
    rig = Rig(ros, {'task_axes': 'vx,vy,vz', 'command_timeout': 0.2, 'stamp_max_age': 0.2})
    posture = lambda: rig.node.controller._posture  # noqa: E731  rebuilt by a retune
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    first = rig.q_expected()
    assert np.allclose(posture().nominal, first)
    if stop == 'stale':
        rig.twist = None
    else:  # above linear_speed_reject_threshold (5 m/s): refused on arrival
        rig.twist = ((50.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.stopped()
    assert ros.spin_until(lambda: posture().nominal is None, 2.0)
    rig.positions = {k: v + 0.05 if k in rig.node.joint_names else v
                     for k, v in rig.positions.items()}
    assert ros.spin_until(lambda: np.allclose(rig.calls[-1][0], rig.q_expected()), 2.0)
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    assert np.allclose(posture().nominal, rig.q_expected())
    assert not np.allclose(posture().nominal, first)
