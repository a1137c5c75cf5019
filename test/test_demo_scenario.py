"""The demo scenario checked with the ROS-free core: home poses and what the scripts do."""

import math
from typing import NamedTuple

import numpy as np
import pytest
from singular_filter.core.controller import TeleopController
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.ros import filter_config
from singular_filter.tools.demo_scenario import (
    filter_arguments, filter_values, get_script, joint_drift, model_params, script_kinematics,
    SCRIPTS, TwistSegment,
)

DT = 1.0 / 250.0


class Run(NamedTuple):
    """One integrated script: poses, speeds, task-unit command norms, bound, velocity scales."""

    kin: ArmKinematics
    qs: np.ndarray
    speeds: np.ndarray
    cmd: np.ndarray
    bound: float
    velocity_scales: np.ndarray


def _run(script, formulation, axes):
    """
    Integrate the joint speeds of the node's own cycle along the script (open loop, Euler).

    The controller gets the filter node's default configuration for the script's arm (the
    bound and L derived from the arm, the velocity limits), so the check matches the demo.
    """
    kin = ArmKinematics.from_builtin(script.robot_model)
    values = {'robot_model': script.robot_model, 'formulation': formulation, 'task_axes': axes}
    config = filter_config.build_config(values, kin)
    controller = TeleopController(kin, config)
    q = np.array(script.start_pose or HOME_POSES[script.robot_model])
    qs, speeds, cmd_norms = [q.copy()], [], []
    scales = []
    t = 0.0
    while (seg := script.twist_at(t)) is not None:
        out = controller.update(q, np.r_[seg.linear, seg.angular], 'base', DT, 0.0)
        q = q + out.qdot * DT
        qs.append(q.copy())
        speeds.append(out.qdot)
        scales.append(out.velocity_scale)
        cmd_norms.append(np.linalg.norm(config.task.twist_to_task(seg.linear, seg.angular)))
        t += DT
    bound = config.solver.joint_speed_bound
    return Run(kin, np.array(qs), np.array(speeds), np.array(cmd_norms), bound, np.array(scales))


def _sign_changes(x):
    s = np.sign(x)
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


@pytest.mark.parametrize('model', sorted(HOME_POSES))
def test_home_poses_are_inside_the_limits_and_away_from_singularities(model):
    """Each home pose lies within the URDF limits and its Jacobian is well conditioned."""
    kin = ArmKinematics.from_builtin(model)
    q = np.array(HOME_POSES[model])
    assert np.all(q > kin.lower) and np.all(q < kin.upper)
    rows = slice(None) if kin.n == 6 else [0, 1]
    s = np.linalg.svd(kin.jacobian(q)[rows], compute_uv=False)
    assert s[-1] > 0.1


#: base-frame axis twists from the PUMA's home pose and how far each must run [m or rad]
AXIS_TWISTS = [(axis, sign) for axis in range(6) for sign in (1.0, -1.0)]
ROOM = (0.10, 0.10, 0.10, 0.3, 0.3, 0.3)


@pytest.mark.parametrize('axis,sign', AXIS_TWISTS)
def test_puma_home_pose_has_room_along_every_axis_before_the_damping_zone(axis, sign):
    """
    From the PUMA's home pose each axis twist runs 10 cm (0.3 rad) outside the damping zone.

    The node's default configuration drives the arm cycle by cycle (as the filter would) at
    2 cm/s (0.06 rad/s): every cycle has σ_min of the scaled Jacobian at or above the zone
    edge 1/θ̇_max, no damping, no joint blocked or scaled, and the tool moves exactly along
    the commanded axis (forward kinematics, independent of the solver).
    """
    kin = ArmKinematics.from_builtin('puma560')
    config = filter_config.build_config({'robot_model': 'puma560'}, kin)
    controller = TeleopController(kin, config)
    edge = 1.0 / config.solver.qdot_max
    length = config.task.characteristic_length
    speed = 0.02 if axis < 3 else 0.06
    twist = np.zeros(6)
    twist[axis] = sign * speed
    q = np.array(HOME_POSES['puma560'])
    R0, p0 = kin.forward(q)
    steps = int(round(ROOM[axis] / speed / DT))
    for i in range(steps):
        J = kin.jacobian(q)
        J[3:] *= length
        sigma = np.linalg.svd(J, compute_uv=False)[-1]
        assert sigma >= edge, f'in the damping zone after {i * DT * speed:.3f}: {sigma} < {edge}'
        out = controller.update(q, twist, 'base', DT, 0.0)
        assert out.step.lam == 0.0 and out.step.alpha == 0.0, (i, out.step)
        assert out.velocity_scale == 1.0 and not np.any(out.blocked), i
        q = q + out.qdot * DT
    R, p = kin.forward(q)
    moved = np.r_[p - p0, _rotation_vector(R @ R0.T)]
    expected = np.zeros(6)
    expected[axis] = sign * ROOM[axis]
    # Euler integration of an exact resolved rate: error O(DT * path curvature)
    np.testing.assert_allclose(moved, expected, atol=2e-3)


def _rotation_vector(R):
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return angle * w / (2.0 * math.sin(angle))


def test_twist_at_is_piecewise_constant_and_ends():
    """twist_at returns each segment over its own interval, zero before 0 and None at the end."""
    script = get_script('wrist_singularity')
    start = 0.0
    for seg in script.segments:
        assert script.twist_at(start + 0.5 * seg.duration) == seg
        start += seg.duration
    assert start == pytest.approx(script.duration)
    assert script.twist_at(script.duration + 1e-9) is None
    assert script.twist_at(-1.0) == TwistSegment(0.0)


def test_unknown_script_names_the_available_ones():
    """get_script of an unknown name raises ConfigError listing the scripts."""
    with pytest.raises(ConfigError, match='wrist_singularity'):
        get_script('nope')


def test_wrist_script_crosses_theta5_with_the_filter_but_blows_up_the_pseudoinverse():
    """
    Check that the filter crosses theta_5 = 0 where the pseudoinverse blows up.

    Filtered: theta_5 changes sign twice, joints stay within limits and the speed bound;
    pseudoinverse on the same commands: joint speeds beyond the PUMA's velocity limits.
    """
    script = get_script('wrist_singularity')
    j5 = 4
    kin, qs, speeds, cmd, bound, _ = _run(script, 'filtered', 'vx,vy,vz,wx,wy,wz')
    assert _sign_changes(qs[:, j5]) == 2
    assert np.all(qs >= kin.lower) and np.all(qs <= kin.upper)
    norms = np.linalg.norm(speeds, axis=1)
    # the bound guard checks the bound on each result, so it holds exactly
    assert np.all(norms <= bound * cmd * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(speeds) <= kin.velocity_limits * (1 + 1e-12))

    pinv = _run(script, 'pseudoinverse', 'vx,vy,vz,wx,wy,wz')
    # the controller scales it into the velocity limits: it asked for more than twice them
    assert np.min(pinv.velocity_scales) < 0.5
    assert _sign_changes(pinv.qs[:, j5]) == 0  # it flips the wrist instead of crossing


def test_reach_script_drives_the_two_link_arm_into_its_elbow_singularity():
    """reach_out takes the 2-link elbow to within a few degrees of theta_2 = 0 under the filter."""
    script = get_script('reach_out')
    kin, qs, speeds, cmd, bound, _ = _run(script, 'filtered', 'vx,vy')
    assert np.min(np.abs(qs[:, 1])) < math.radians(5.0)
    assert np.all(np.isfinite(speeds))
    assert np.all(np.linalg.norm(speeds, axis=1) <= bound * cmd * (1 + 1e-9) + 1e-12)


def test_every_script_names_a_known_model_and_joint():
    """
    Each script names a known model and joint.

    Its robot_model is a built-in model (or empty, or an example-robot-data URDF) and its
    singular_joint one of its joints.
    """
    for script in SCRIPTS.values():
        if not script.robot_model or script.urdf:
            continue  # the example-robot-data arms: test_panda_loops_*
        kin = ArmKinematics.from_builtin(script.robot_model)
        assert script.robot_model in HOME_POSES
        assert script.singular_joint in kin.joint_names


def _panda_script(name):
    script = get_script(name)
    try:
        return script, script_kinematics(script)
    except ConfigError:
        pytest.skip('example-robot-data (the Panda URDF) is not installed')


def test_panda_loops_close_and_differ_only_in_the_posture_parameter():
    """The loop script's twists add up to no displacement; the two variants are the same path."""
    on, kin = _panda_script('panda_loops')
    off = get_script('panda_loops_no_posture')
    moved = sum(np.array(seg.linear) * seg.duration for seg in on.segments)
    assert np.allclose(moved, 0.0, atol=1e-12)
    assert on.loops == 4 and kin.n == 7 and len(on.start_pose) == 7
    assert on.segments == off.segments and on.start_pose == off.start_pose
    assert filter_values(on) == {'posture': 'auto'}
    assert filter_values(off) == {'posture': 'off'}
    assert filter_arguments(off) == {'posture': "'off'"}  # -p posture:=off is a bool
    assert model_params(on)['tip_frame'] == 'panda_link8'


def test_panda_loops_show_the_drift_the_posture_objective_removes():
    """
    The node's cycle along both scripts (open loop, Euler): the posture holds, the other drifts.

    The demo's drift line, fed the integrated joint positions, reports the same figure.
    """
    drifts = {}
    for name in ('panda_loops', 'panda_loops_no_posture'):
        script, kin = _panda_script(name)
        values = {**model_params(script), **filter_values(script)}
        controller = TeleopController(kin, filter_config.build_config(values, kin))
        q = np.array(script.start_pose)
        times, qs = [0.0], [q.copy()]
        t = 0.0
        while (seg := script.twist_at(t)) is not None:
            q = q + controller.update(q, np.r_[seg.linear, seg.angular], 'base', DT).qdot * DT
            t += DT
            times.append(t)
            qs.append(q.copy())
        drifts[name] = np.linalg.norm(qs[-1] - qs[0])
        line = joint_drift(script, times, qs, 0.0)
        assert f'{drifts[name]:.4f} rad' in line
        # the same recording played four times faster (the demo's --speedup)
        assert joint_drift(script, np.array(times) / 4 + 2.0, qs, 2.0, 4.0) == line
    assert drifts['panda_loops_no_posture'] > 0.05  # four loops of about 0.05 rad each
    assert drifts['panda_loops'] < 0.1 * drifts['panda_loops_no_posture']
    assert joint_drift(get_script('wrist_singularity'), [0.0], [np.zeros(6)], 0.0) is None
