"""The demo scenario checked with the ROS-free core: home poses and what the scripts do."""

import math

import numpy as np
import pytest
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.ros.filter_params import SPEC_BY_NAME
from singular_filter.tools.demo_scenario import get_script, SCRIPTS, TwistSegment

#: the filter node's default bound, so the check matches what the demo runs
QDOT_MAX = SPEC_BY_NAME['max_joint_speed_ratio'].default
DT = 1.0 / 250.0


def _run(script, formulation, rows):
    """Open-loop Euler integration of the solver's joint speeds along the script."""
    kin = ArmKinematics.from_builtin(script.robot_model)
    solver = Solver(SolverConfig(formulation=formulation, qdot_max=QDOT_MAX))
    q = np.array(HOME_POSES[script.robot_model])
    qs, speeds, cmd_norms = [q.copy()], [], []
    t = 0.0
    while (seg := script.twist_at(t)) is not None:
        xdot = np.r_[seg.linear, seg.angular][rows]
        out = solver.step(kin.jacobian(q)[rows], xdot)
        q = q + out.qdot * DT
        qs.append(q.copy())
        speeds.append(out.qdot)
        cmd_norms.append(np.linalg.norm(xdot))
        t += DT
    return kin, np.array(qs), np.array(speeds), np.array(cmd_norms)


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
    kin, qs, speeds, cmd = _run(script, 'filtered', slice(None))
    assert _sign_changes(qs[:, j5]) == 2
    assert np.all(qs >= kin.lower) and np.all(qs <= kin.upper)
    norms = np.linalg.norm(speeds, axis=1)
    bound = SolverConfig(qdot_max=QDOT_MAX).joint_speed_bound
    # the estimate lags one cycle, so allow 5 % over the exact-sigma bound
    assert np.all(norms <= 1.05 * bound * cmd + 1e-12)
    assert np.all(np.abs(speeds) <= kin.velocity_limits)

    _, qs_p, speeds_p, _ = _run(script, 'pseudoinverse', slice(None))
    assert np.max(np.abs(speeds_p) / kin.velocity_limits) > 2.0
    assert _sign_changes(qs_p[:, j5]) == 0  # it flips the wrist instead of crossing


def test_reach_script_drives_the_two_link_arm_into_its_elbow_singularity():
    """reach_out takes the 2-link elbow to within a few degrees of theta_2 = 0 under the filter."""
    script = get_script('reach_out')
    kin, qs, speeds, cmd = _run(script, 'filtered', [0, 1])
    assert np.min(np.abs(qs[:, 1])) < math.radians(5.0)
    assert np.all(np.isfinite(speeds))
    bound = SolverConfig(qdot_max=QDOT_MAX).joint_speed_bound
    assert np.all(np.linalg.norm(speeds, axis=1) <= 1.05 * bound * cmd + 1e-12)


def test_every_script_names_a_known_model_and_joint():
    """
    Each script names a known model and joint.

    Its robot_model is a built-in model (or empty) and its singular_joint one of its joints.
    """
    for script in SCRIPTS.values():
        if not script.robot_model:
            continue
        kin = ArmKinematics.from_builtin(script.robot_model)
        assert script.robot_model in HOME_POSES
        assert script.singular_joint in kin.joint_names
