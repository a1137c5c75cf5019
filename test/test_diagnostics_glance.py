"""
Diagnostics a person reads at a glance: each figure is what its label says, in its units.

tracking_error is the direction/shape error (uniform velocity scaling is its own field);
cycles that solve nothing report NaN; sigma_min is the arm's, of the L-scaled Jacobian, and
its label says so; /diagnostics leads with the arm, the loop rate is its own entry; the
README's status table is generated from core/status.py.
"""

import math
from pathlib import Path
import re

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, Vector3
import numpy as np
import pytest
from rclpy.parameter import Parameter
from ros_helpers import take_the_stream
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.status import (
    field_names,
    FILTER_STATE_FIELDS,
    FILTER_STATE_LABEL,
    Status,
    STATUS_TABLE,
)
from singular_filter.core.task_space import TaskSpace
from singular_filter.ros import filter_config
from singular_filter.ros.diagnostics import Counters, diagnostic_statuses, LEVELS
from singular_filter.ros.filter_node import FilterNode, Tick
from singular_filter.tools import param_docs
from test_filter_node import Rig

ROOT = Path(__file__).resolve().parents[1]
PUMA = ArmKinematics.load('puma560', base_frame='base_link', tip_frame='tool')
#: the node waits for /robot_description unless told a model (issue 13): these tests name it
PUMA_MODEL = Parameter('robot_model', value='puma560')
Q_FREE = np.array([0.1, -0.8, 0.9, 0.2, 0.5, 0.3])  # the node tests' pose away from singularities
FAST = np.array([1.5, -0.8, 0.6, 0.0, 0.0, 0.0])  # 1.8 m/s
#: the node's defaults at a tenth of the URDF limits: FAST is slowed to about a quarter
SLOW_ARM = filter_config.build_config({'velocity_limit_scale': 0.1}, PUMA)


def _eq37(x, J, qdot, scale):
    """Eq. 37 of what is sent against the command scaled by ``scale``."""
    return np.linalg.norm(scale * x - J @ qdot) / np.linalg.norm(scale * x)


# ---------------------------------------------------------------------------- tracking_error


def test_uniform_scaling_does_not_count_as_tracking_error():
    """
    A command slowed to the velocity limits keeps its direction: its tracking_error is ~0.

    At a pose away from singularities the solver tracks exactly; the velocity scale is well
    below 1 and reported on its own. The error is eq. 37 against the scaled command.
    """
    controller = TeleopController(PUMA, SLOW_ARM)
    out = controller.update(Q_FREE, FAST)
    assert out.velocity_scale < 0.5 and out.status == Status.VELOCITY_LIMITED
    J = controller.config.task.select(PUMA.jacobian(Q_FREE))
    assert out.tracking_error < 1e-9
    assert out.tracking_error == pytest.approx(
        _eq37(out.task_command, J, out.qdot, out.velocity_scale), abs=1e-12
    )


def test_tracking_error_is_the_same_for_a_command_and_its_multiple():
    """
    One tracking_error for x and 4x, though 4x is scaled: uniform scaling keeps the direction.

    Constant damping costs every command something, and no direction is singular at this
    pose, so the limits (set so that x runs unscaled and 4x is slowed) act by uniform scaling.
    """
    q = Q_FREE.copy()
    base = filter_config.build_config({'formulation': 'constant'}, PUMA)
    J = base.task.select(PUMA.jacobian(q))
    U = np.linalg.svd(J)[0]
    x = 0.003 * U[:, -1] + 0.01 * U[:, 0]
    slow = np.r_[x[:3], x[3:] / base.task.characteristic_length]
    probe = TeleopController(PUMA, base).update(q, slow)
    ratio = float(np.max(np.abs(probe.qdot) / PUMA.velocity_limits))
    assert 0.0 < 2.0 * ratio <= 1.0
    config = filter_config.build_config(
        {'formulation': 'constant', 'velocity_limit_scale': 2.0 * ratio}, PUMA
    )
    outs = [TeleopController(PUMA, config).update(q, t) for t in (slow, 4.0 * slow)]
    assert outs[0].velocity_scale == 1.0 and outs[1].velocity_scale < 1.0
    assert outs[0].tracking_error > 1e-4  # damping costs something here
    assert outs[1].tracking_error == pytest.approx(outs[0].tracking_error, rel=1e-6)


def test_blocking_still_counts_as_tracking_error():
    """A joint held at its limit bends the motion: that error is reported, scaled or not."""
    q = Q_FREE.copy()
    q[1] = PUMA.upper[1] - 0.01  # inside joint2's 0.02 rad margin
    e = np.zeros(6)
    e[1] = 1.0
    twist = 3.0 * PUMA.jacobian(q) @ e  # drives joint2 into its limit, fast enough to scale
    controller = TeleopController(PUMA, ControllerConfig())
    out = controller.update(q, twist)
    assert out.status == Status.JOINT_BOUND and out.velocity_scale < 1.0
    J = controller.config.task.select(PUMA.jacobian(q))
    assert out.tracking_error > 0.05
    assert out.tracking_error == pytest.approx(
        _eq37(out.task_command, J, out.qdot, out.velocity_scale), rel=1e-9
    )


# ---------------------------------------------------------------------------- NaN, not 0


def test_a_cycle_that_solved_nothing_reports_nan(ros):
    """A numerical failure (zeros sent) reports NaN for every solver figure, not 0 or 1."""
    node = ros.add(FilterNode(context=ros.context, parameter_overrides=[PUMA_MODEL]))
    take_the_stream(node)
    zeros = node.controller.zero_output(Status.NON_FINITE_OUTPUT, 'injected')
    assert math.isnan(zeros.tracking_error) and math.isnan(zeros.sigma_min)
    node.controller.update = lambda *args, **kwargs: zeros
    node._on_joint_state(_joint_state(node, Q_FREE))
    node._on_twist(Twist(linear=Vector3(x=0.01)))
    tick = node.compute(node._now())
    assert isinstance(tick, Tick) and tick.status == Status.NON_FINITE_OUTPUT
    state = dict(zip(FILTER_STATE_FIELDS, tick.state))
    assert state.pop('qdot_norm') == 0.0  # zeros were sent: that is known
    # the stream ran (it ramped to the zeros): its own figures are known too
    assert state.pop('speed_scale') == 1.0 and 0.0 <= state.pop('acceleration_ratio') <= 1.0
    assert all(math.isnan(x) for x in state.values()), state


def _joint_state(node, q):
    """Return a JointState of ``node``'s joints at ``q``."""
    from sensor_msgs.msg import JointState

    return JointState(name=list(node.joint_names), position=[float(x) for x in q])


def test_joint_bound_cycles_report_the_arms_sigma_min():
    """
    A JOINT_BOUND cycle reports sigma_min of the arm (exact SVD), not the re-solve's 0.

    The re-solve runs on J with the blocked column zeroed, whose smallest singular value is
    0; the operator needs the arm's distance from a singularity. The message says the same.
    """
    q = Q_FREE.copy()
    q[1] = PUMA.upper[1] - 0.01
    e = np.zeros(6)
    e[1] = 0.1
    controller = TeleopController(PUMA, ControllerConfig())
    out = controller.update(q, PUMA.jacobian(q) @ e)
    assert out.status == Status.JOINT_BOUND and out.step.sigma_min < 1e-6
    exact = np.linalg.svd(controller.config.task.select(PUMA.jacobian(q)), compute_uv=False)[-1]
    assert exact > 0.1 and out.sigma_min == pytest.approx(exact, rel=1e-9)
    assert f'σ̂_min {exact:.3g}' in out.message


def test_node_reports_the_arms_sigma_min_while_a_joint_is_bound(ros):
    """On ~/filter_state, JOINT_BOUND cycles carry the arm's sigma_min, as the core gives it."""
    q = dict(zip(['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6'], Q_FREE))
    q['joint2'] = PUMA.upper[1] - 0.01
    rig = Rig(ros, q=q)
    J = PUMA.jacobian(np.array(list(q.values())))
    rig.twist = (tuple(0.1 * J[:3, 1]), tuple(0.1 * J[3:, 1]))  # joint2 into its limit
    code = FILTER_STATE_FIELDS.index('status_code')
    bound = lambda: [m for m in rig.states if m.data[code] == float(Status.JOINT_BOUND)]  # noqa
    assert ros.spin_until(lambda: len(bound()) >= 3)
    task = rig.node.controller.config.task
    exact = np.linalg.svd(task.select(J), compute_uv=False)[-1]
    for msg in bound()[-3:]:
        assert msg.data[0] == pytest.approx(exact, rel=1e-6) and exact > 0.1


# ---------------------------------------------------------------------------- labels


def test_every_filter_state_label_carries_its_units():
    """Each label part is name[units]; the status is called a code; names parse back."""
    parts = FILTER_STATE_LABEL.split(',')
    assert len(parts) == len(FILTER_STATE_FIELDS)
    assert all(re.fullmatch(r'[a-z_]+\[[^\[\],]+\]', p) for p in parts), parts
    assert field_names(FILTER_STATE_LABEL) == list(FILTER_STATE_FIELDS)
    assert 'status_code' in FILTER_STATE_FIELDS and 'status' not in FILTER_STATE_FIELDS
    units = dict(zip(FILTER_STATE_FIELDS, parts))
    assert 'm/rad' in units['sigma_min'] and 'L' in units['sigma_min']  # its scaling
    assert 'rad/s' in units['qdot_norm']


def test_node_publishes_the_labelled_layout(ros):
    """The node's ~/filter_state carries FILTER_STATE_LABEL."""
    rig = Rig(ros)
    assert ros.spin_until(lambda: len(rig.states) > 0)
    assert rig.states[-1].layout.dim[0].label == FILTER_STATE_LABEL


def test_sigma_min_is_that_of_the_jacobian_scaled_by_the_characteristic_length():
    """With L = 0.2 the reported sigma_min is the scaled Jacobian's, not the plain one's."""
    task = TaskSpace(characteristic_length=0.2)
    controller = TeleopController(PUMA, ControllerConfig(task=task))
    out = controller.update(Q_FREE, np.r_[0.01, 0, 0, 0, 0, 0])
    J = PUMA.jacobian(Q_FREE)
    scaled = np.linalg.svd(task.select(J), compute_uv=False)[-1]
    plain = np.linalg.svd(J, compute_uv=False)[-1]
    assert abs(scaled - plain) > 0.1 * plain  # they differ: the test can tell them apart
    assert out.sigma_min == pytest.approx(scaled, rel=1e-9)


# ---------------------------------------------------------------------------- /diagnostics


class _Cycle:
    def __init__(self, status, message):
        self.status, self.message = status, message
        self.state = (0.01, 0.02, 0.0, 0.01, 0.05, 1.0, 1.0)
        self.posture_share = 0.25


def _statuses(worst, achieved):
    latest = _Cycle(Status.NO_WARNING, 'ok')
    return diagnostic_statuses(
        'singular_filter', 'base->tool', latest, worst, FILTER_STATE_FIELDS[:-1], Counters(),
        {}, achieved, 250.0,
    )


def test_diagnostics_lead_with_the_arm_while_the_loop_is_slow():
    """A slow loop is its own WARN entry; the first entry still says the arm's state."""
    near = _Cycle(Status.DECELERATE_FOR_APPROACHING_SINGULARITY, 'near singularity (approaching)')
    arm, loop = _statuses(near, 170.0)
    assert arm.name.endswith(': arm') and loop.name.endswith(': loop')
    assert arm.level == DiagnosticStatus.WARN and arm.message.startswith('near singularity')
    assert loop.level == DiagnosticStatus.WARN and 'loop running at 170 Hz' in loop.message
    arm, loop = _statuses(_Cycle(Status.NO_WARNING, 'ok'), 170.0)
    assert (arm.level, arm.message) == (DiagnosticStatus.OK, 'ok')  # not the loop's warning
    loop_keys = {kv.key for kv in loop.values}
    assert {'achieved_rate_hz', 'late_cycles'} <= loop_keys
    assert not loop_keys & {kv.key for kv in arm.values}


def test_node_publishes_arm_then_loop(ros):
    """The node's /diagnostics array holds the arm's entry first, then the loop's."""
    rig = Rig(ros, {'diagnostics_period': 0.1})
    assert ros.spin_until(lambda: len(rig.diagnostics) > 1)
    names = [s.name for s in rig.diagnostics[-1].status]
    assert names == ['singular_filter: arm', 'singular_filter: loop']


# ---------------------------------------------------------------------------- status table


def test_every_status_has_a_level_and_a_meaning():
    """STATUS_TABLE covers every Status; /diagnostics levels come from it."""
    assert set(STATUS_TABLE) == set(Status)
    for status, (level, meaning) in STATUS_TABLE.items():
        assert LEVELS[status] == getattr(DiagnosticStatus, level) and meaning


def test_readme_status_table_is_generated_from_the_code():
    """README.md's status table is the one param_docs generates from core/status.py."""
    text = (ROOT / 'README.md').read_text()
    current = param_docs.readme_table(text, param_docs.STATUS_BEGIN, param_docs.STATUS_END)
    regenerate = 'python -m singular_filter.tools.param_docs --write README.md'
    assert current == param_docs.status_table(), f'README status table is stale: {regenerate}'

    for status in Status:
        assert f'| {int(status)} | `{status.name}` | {STATUS_TABLE[status][0]} |' in current


def test_diagnostics_report_the_posture_share_of_the_latest_cycle(ros):
    """The arm's entry carries posture_share: the latest cycle's, 0 for a posture-free task."""
    arm, _ = _statuses(_Cycle(Status.NO_WARNING, 'ok'), 250.0)
    assert {kv.key: kv.value for kv in arm.values}['posture_share'] == repr(0.25)
    rig = Rig(ros, {'diagnostics_period': 0.1})  # 6 axes on 6 joints: no posture objective
    rig.twist = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rig.moving()
    start = len(rig.diagnostics)
    assert ros.spin_until(lambda: len(rig.diagnostics) > start + 1)
    values = {kv.key: kv.value for kv in rig.diagnostics[-1].status[0].values}
    assert float(values['posture_share']) == 0.0
    assert 'posture_share' not in FILTER_STATE_FIELDS  # not a ~/filter_state field
    assert math.isnan(Tick(np.zeros(6), Status.NO_WARNING, '', ()).posture_share)  # no core
