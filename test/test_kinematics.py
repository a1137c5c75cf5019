"""ArmKinematics: Jacobians differentiate forward(), chains reduce correctly, bad input fails."""

import math
from pathlib import Path
import sysconfig

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest
from singular_filter.core.errors import ConfigError, InputError, ModelError, ShapeError
from singular_filter.core.kinematics import ArmKinematics, pose_error
from singular_filter.core.models import builtin_urdf_path
from singular_filter.core.models.dh import dh_forward, dh_matrix, PUMA_DH

UR5_URDF = (
    Path(sysconfig.get_paths()['purelib'])
    / 'cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf'
)
needs_ur5 = pytest.mark.skipif(not UR5_URDF.is_file(), reason='example-robot-data not installed')

PLANAR_XML = builtin_urdf_path('planar_2link').read_text()


def _arm(name):
    if name == 'ur5':
        if not UR5_URDF.is_file():
            pytest.skip('example-robot-data not installed')
        return ArmKinematics.from_urdf_file(UR5_URDF, tip_frame='tool0')
    if name == 'puma_from_link2':
        return ArmKinematics.from_builtin('puma560', base_frame='link2')
    return ArmKinematics.from_builtin(name)


ARMS = ('planar_2link', 'puma560', 'ur5', 'puma_from_link2')
_cache = {}


def arm(name):
    if name not in _cache:
        _cache[name] = _arm(name)
    return _cache[name]


def fd_jacobian(kin, q, expressed_in, h=1e-6):
    """Central differences of forward(): translation, and log3 of the relative rotation."""
    J = np.zeros((6, kin.n))
    R0, _ = kin.forward(q)
    for i in range(kin.n):
        dq = np.zeros(kin.n)
        dq[i] = h
        Rp, pp = kin.forward(q + dq)
        Rm, pm = kin.forward(q - dq)
        if expressed_in == 'base':
            J[:3, i] = (pp - pm) / (2 * h)
            J[3:, i] = pin.log3(Rp @ Rm.T) / (2 * h)
        else:
            J[:3, i] = R0.T @ (pp - pm) / (2 * h)
            J[3:, i] = pin.log3(Rm.T @ Rp) / (2 * h)
    return J


@pytest.mark.parametrize('name', ARMS)
@pytest.mark.parametrize('expressed_in', ['base', 'tip'])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_jacobian_matches_finite_differences(name, expressed_in, seed):
    """Each Jacobian column is the central-difference derivative of the tip pose."""
    kin = arm(name)
    q = np.random.default_rng(seed).uniform(-math.pi, math.pi, kin.n)
    J = kin.jacobian(q, expressed_in)
    assert J.shape == (6, kin.n)
    np.testing.assert_allclose(J, fd_jacobian(kin, q, expressed_in), atol=1e-7)


@pytest.mark.parametrize('name', ARMS)
def test_forward_and_jacobian_agree_with_separate_calls(name):
    """forward_and_jacobian equals forward + jacobian, and its results are not aliased."""
    kin = arm(name)
    rng = np.random.default_rng(7)
    q1, q2 = rng.uniform(-2, 2, (2, kin.n))
    for expressed_in in ('base', 'tip'):
        R1, p1, J1 = kin.forward_and_jacobian(q1, expressed_in)
        saved = (R1.copy(), p1.copy(), J1.copy())
        kin.forward_and_jacobian(q2, expressed_in)  # must not overwrite the first result
        for a, b in zip((R1, p1, J1), saved):
            np.testing.assert_array_equal(a, b)
        R, p = kin.forward(q1)
        np.testing.assert_allclose(R1, R, atol=1e-14)
        np.testing.assert_allclose(p1, p, atol=1e-14)
        np.testing.assert_allclose(J1, kin.jacobian(q1, expressed_in), atol=1e-14)


@pytest.mark.parametrize('name', ARMS)
def test_tip_jacobian_is_base_jacobian_in_tip_axes(name):
    """J_tip = diag(R^T, R^T) J_base: the same twist, expressed in tip axes."""
    kin = arm(name)
    q = np.random.default_rng(8).uniform(-2, 2, kin.n)
    R, _, Jb = kin.forward_and_jacobian(q, 'base')
    Jt = kin.jacobian(q, 'tip')
    np.testing.assert_allclose(Jt[:3], R.T @ Jb[:3], atol=1e-13)
    np.testing.assert_allclose(Jt[3:], R.T @ Jb[3:], atol=1e-13)


def test_base_frame_inside_the_chain():
    """With base link2, joints 1-2 are locked at 0 and the pose is T(row 2 constant) T3..T6."""
    kin = arm('puma_from_link2')
    assert kin.joint_names == ('joint3', 'joint4', 'joint5', 'joint6')
    q = np.random.default_rng(9).uniform(-2, 2, 4)
    R, p = kin.forward(q)
    T = dh_matrix(PUMA_DH[1], 0.0) @ dh_forward(PUMA_DH[2:], q)
    np.testing.assert_allclose(R, T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(p, T[:3, 3], atol=1e-12)
    pts = kin.frame_positions(q)
    np.testing.assert_allclose(pts[0], dh_matrix(PUMA_DH[1], 0.0)[:3, 3], atol=1e-12)
    np.testing.assert_allclose(pts[-1], p, atol=1e-12)


@needs_ur5
def test_ur5_defaults_and_limits():
    """UR5 defaults to the root link and the deepest link, and reads limits from the URDF."""
    kin = ArmKinematics.from_urdf_file(UR5_URDF)
    assert kin.base_frame == 'world'
    assert kin.tip_frame == 'tool0'
    assert kin.n == 6
    assert np.all(kin.lower < kin.upper)
    assert np.all(np.isfinite(kin.velocity_limits)) and np.all(kin.velocity_limits > 0)
    assert kin.urdf == UR5_URDF.read_text()


def test_joint_names_order_permutes_q_and_columns():
    """A reordered joint_names list reorders q and the Jacobian columns, nothing else."""
    ref = arm('puma560')
    order = ['joint6', 'joint2', 'joint4', 'joint1', 'joint5', 'joint3']
    kin = ArmKinematics.from_builtin('puma560', joint_names=order)
    perm = [ref.joint_names.index(nm) for nm in order]
    q = np.random.default_rng(10).uniform(-2, 2, 6)
    R, p, J = kin.forward_and_jacobian(q[perm])
    R0, p0, J0 = ref.forward_and_jacobian(q)
    np.testing.assert_allclose(R, R0, atol=1e-14)
    np.testing.assert_allclose(p, p0, atol=1e-14)
    np.testing.assert_allclose(J, J0[:, perm], atol=1e-14)
    np.testing.assert_allclose(kin.lower, ref.lower[perm])
    np.testing.assert_allclose(kin.velocity_limits, ref.velocity_limits[perm])


def test_subset_of_joints_locks_the_rest_at_zero():
    """Controlling joints 2 and 3 only equals the full arm with the other joints at 0."""
    ref = arm('puma560')
    kin = ArmKinematics.from_builtin('puma560', joint_names=['joint3', 'joint2'])
    R, p, J = kin.forward_and_jacobian([0.4, -0.7])
    R0, p0, J0 = ref.forward_and_jacobian([0, -0.7, 0.4, 0, 0, 0])
    np.testing.assert_allclose(p, p0, atol=1e-14)
    np.testing.assert_allclose(R, R0, atol=1e-14)
    np.testing.assert_allclose(J, J0[:, [2, 1]], atol=1e-14)


def test_continuous_joint_takes_one_angle():
    """A continuous joint is one angle: revolute kinematics, infinite limits, inf unset speed."""
    xml = PLANAR_XML.replace('type="revolute"', 'type="continuous"', 1)
    # Joint 1 keeps its velocity limit; give joint 2 none (velocity 0 -> unlimited).
    last_limit = xml.rindex('velocity="3.0"')
    after_limit = last_limit + len('velocity="3.0"')
    xml = xml[:last_limit] + 'velocity="0"' + xml[after_limit:]
    kin = ArmKinematics.from_urdf_string(xml)
    ref = arm('planar_2link')
    np.testing.assert_array_equal(kin.continuous, [True, False])
    assert kin.lower[0] == -math.inf and kin.upper[0] == math.inf
    np.testing.assert_array_equal(kin.velocity_limits, [3.0, math.inf])
    for q in ([0.3, -1.2], [2.9, 0.1], [-7.0, 1.0]):
        R, p, J = kin.forward_and_jacobian(q)
        R0, p0, J0 = ref.forward_and_jacobian(q)
        np.testing.assert_allclose(p, p0, atol=1e-13)
        np.testing.assert_allclose(J, J0, atol=1e-13)


def test_load_resolves_name_path_and_xml():
    """load() accepts a built-in name, a file path, and URDF text, giving the same chain."""
    path = builtin_urdf_path('planar_2link')
    q = [0.2, 0.5]
    poses = [
        ArmKinematics.load(src).forward(q)[1]
        for src in ('planar_2link', str(path), path, PLANAR_XML)
    ]
    for p in poses[1:]:
        np.testing.assert_allclose(p, poses[0], atol=1e-15)
    with pytest.raises(ModelError, match='neither URDF XML'):
        ArmKinematics.load('/no/such/robot.urdf')


def test_frame_positions_planar():
    """Stick figure of the planar arm: base, elbow at 1.10 m, tip at forward(q)."""
    kin = arm('planar_2link')
    q = np.array([0.7, -1.1])
    pts = kin.frame_positions(q)
    np.testing.assert_allclose(pts[1], [1.10 * math.cos(0.7), 1.10 * math.sin(0.7), 0], atol=1e-12)
    np.testing.assert_allclose(pts[-1], kin.forward(q)[1], atol=1e-15)


def test_pose_error_recovers_the_displacement():
    """pose_error gives back the translation and rotation vector applied to a pose."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        R_a = pin.exp3(rng.uniform(-1, 1, 3))
        p_a = rng.uniform(-1, 1, 3)
        w = rng.uniform(-1, 1, 3)
        dp = rng.uniform(-1, 1, 3)
        e = pose_error(pin.exp3(w) @ R_a, p_a + dp, R_a, p_a)
        np.testing.assert_allclose(e, np.concatenate((dp, w)), atol=1e-12)


# ---------------------------------------------------------------- errors


def test_malformed_urdf_reports_parser_reason():
    """Broken XML and a joint naming a missing link both raise ModelError saying why."""
    with pytest.raises(ModelError, match='mismatched tag'):
        ArmKinematics.from_urdf_string("<robot name='x'><link name='a'></robot>")
    bad = PLANAR_XML.replace('<child link="link2"/>', '<child link="link9"/>')
    with pytest.raises(ModelError, match='link9'):
        ArmKinematics.from_urdf_string(bad)
    with pytest.raises(ModelError, match='cannot read'):
        ArmKinematics.from_urdf_file('/no/such/file.urdf')


def test_unknown_frames_list_available_links():
    """An unknown base or tip frame raises ModelError naming the links that exist."""
    with pytest.raises(ModelError, match='link2'):
        ArmKinematics.from_builtin('planar_2link', tip_frame='gripper')
    with pytest.raises(ModelError, match='base_link'):
        ArmKinematics.from_builtin('planar_2link', base_frame='world')


def test_joint_not_in_chain_rejected():
    """joint_names outside the base->tip chain (or unknown, or repeated) raise ModelError."""
    with pytest.raises(ModelError, match='joint1'):
        ArmKinematics.from_builtin('puma560', base_frame='link2', joint_names=['joint1', 'joint3'])
    with pytest.raises(ModelError, match='elbow'):
        ArmKinematics.from_builtin('puma560', joint_names=['elbow'])
    with pytest.raises(ModelError):
        ArmKinematics.from_builtin('puma560', joint_names=['joint2', 'joint2'])


def test_tip_without_joints_and_moving_base_rejected():
    """A tip that no joint moves, or a base carried by joints the tip does not ride on, fails."""
    with pytest.raises(ModelError, match='depends on no joint'):
        ArmKinematics.from_builtin('planar_2link', tip_frame='base_link')
    with pytest.raises(ModelError, match='depends on no joint'):
        ArmKinematics.from_builtin('puma560', base_frame='link6', tip_frame='tool')
    with pytest.raises(ModelError, match='moved by joints'):
        ArmKinematics.from_builtin('puma560', base_frame='tool', tip_frame='link3')


@pytest.mark.parametrize('q', [np.zeros(5), np.zeros((6, 1)), np.zeros((1, 6)), 0.0])
def test_wrong_q_shape_raises_shape_error(q):
    """Q must be exactly an (n,) vector; the message prints both shapes."""
    with pytest.raises(ShapeError, match=r'expected \(6,\)'):
        arm('puma560').forward_and_jacobian(q)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_q_raises_input_error(bad):
    """A NaN or inf in q raises InputError from every evaluation method."""
    kin = arm('puma560')
    q = np.zeros(6)
    q[3] = bad
    for method in (kin.forward, kin.jacobian, kin.forward_and_jacobian, kin.frame_positions):
        with pytest.raises(InputError):
            method(q)


def test_unknown_expression_rejected():
    """expressed_in must be "base" or "tip"."""
    with pytest.raises(ConfigError, match='expressed_in'):
        arm('planar_2link').jacobian([0.0, 0.0], expressed_in='world')


def _with_side_branch(xml):
    """Return the planar arm plus a revolute branch 'side' from base_link, off the chain."""
    branch = (
        '  <link name="side_link"/>\n'
        '  <joint name="side" type="revolute">\n'
        '    <parent link="base_link"/>\n    <child link="side_link"/>\n'
        '    <origin xyz="0 0.5 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
        '    <limit lower="-1" upper="1" velocity="1" effort="1"/>\n'
        '  </joint>\n'
    )
    return xml.replace('</robot>', branch + '</robot>')


def test_side_branch_is_locked_and_cannot_be_base_or_controlled():
    """Joints off the base->tip path are locked; a base on another branch is rejected."""
    xml = _with_side_branch(PLANAR_XML)
    kin = ArmKinematics.from_urdf_string(xml, tip_frame='tool')
    assert kin.joint_names == ('joint1', 'joint2')
    np.testing.assert_allclose(
        kin.jacobian([0.4, 0.9]), arm('planar_2link').jacobian([0.4, 0.9]), atol=1e-15
    )
    with pytest.raises(ModelError, match="not in chain: \\['side'\\]"):
        ArmKinematics.from_urdf_string(xml, tip_frame='tool', joint_names=['joint1', 'side'])
    with pytest.raises(ModelError, match="moved by joints \\['side'\\]"):
        ArmKinematics.from_urdf_string(xml, base_frame='side_link', tip_frame='tool')


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_continuous_chain_jacobian_matches_finite_differences(seed):
    """With continuous joints (Pinocchio nq = 2), J is still d(pose)/dq for the n angles."""
    xml = PLANAR_XML.replace('type="revolute"', 'type="continuous"')
    kin = ArmKinematics.from_urdf_string(xml, joint_names=['joint2', 'joint1'])
    q = np.random.default_rng(seed).uniform(-7, 7, 2)
    for expressed_in in ('base', 'tip'):
        np.testing.assert_allclose(
            kin.jacobian(q, expressed_in), fd_jacobian(kin, q, expressed_in), atol=1e-7
        )


def test_solve_pose_reaches_a_reachable_pose_and_refuses_an_unreachable_one():
    """solve_pose returns q with forward(q) = target, and ModelError beyond the reach."""
    from singular_filter.core.errors import ModelError
    from singular_filter.core.kinematics import solve_pose

    kin = ArmKinematics.from_builtin('puma560')
    q_true = np.array([0.3, -0.8, 2.2, 0.4, 0.6, -0.2])
    R, p = kin.forward(q_true)
    q = solve_pose(kin, R, p, q_true + 0.1)
    R2, p2 = kin.forward(q)
    assert np.allclose(p2, p, atol=1e-9) and np.allclose(R2, R, atol=1e-9)
    with pytest.raises(ModelError, match='solve_pose'):
        solve_pose(kin, R, p + np.array([5.0, 0.0, 0.0]), q_true, iterations=50)


PANDA_URDF = UR5_URDF.parents[2] / 'panda_description/urdf/panda.urdf'


def test_default_tip_ending_in_a_gripper_finger_is_refused_with_the_fix():
    """
    Panda with no tip_frame: the deepest link is a finger; one message names the fix.

    The chain to it would pull in panda_finger_joint2 (8 joints); an explicit tip works.
    """
    if not PANDA_URDF.is_file():
        pytest.skip('example-robot-data not installed')
    with pytest.raises(ModelError) as caught:
        ArmKinematics.from_urdf_file(PANDA_URDF)
    text = str(caught.value)
    assert 'panda_finger_joint2' in text and 'set tip_frame' in text and "'panda_hand'" in text
    assert '\n' not in text
    arm = ArmKinematics.from_urdf_file(PANDA_URDF, tip_frame='panda_link8')
    assert arm.n == 7 and not any('finger' in nm for nm in arm.joint_names)
    assert ArmKinematics.from_urdf_file(PANDA_URDF, tip_frame='panda_leftfinger').n == 8
