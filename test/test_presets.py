"""Damping settings derived from the arm: the zone covers only the poses nearest singular."""

import math

import numpy as np
import pytest
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.core.presets import (
    arm_reach,
    derive_arm_defaults,
    sample_poses,
    zone_shares,
)
from singular_filter.core.solver import SolverConfig
from singular_filter.core.task_space import TaskSpace

PUMA = ArmKinematics.from_builtin('puma560')
PLANAR = ArmKinematics.from_builtin('planar_2link')
CASES = [(PUMA, ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')), (PLANAR, ('vx', 'vy'))]


@pytest.mark.parametrize('kin,axes', CASES, ids=['puma560', 'planar_2link'])
def test_derived_zone_holds_at_most_15_percent_of_a_fresh_sample(kin, axes):
    """Poses drawn anew (another seed) fall in the derived damping zone at most 15 % of times."""
    d = derive_arm_defaults(kin, axes, samples=600, seed=0)
    task = TaskSpace(axes, d.characteristic_length)
    inside, full = zone_shares(kin, task, d.qdot_max, sample_poses(kin, 600, seed=5))
    assert inside <= 0.15 and full <= inside


@pytest.mark.parametrize('kin,axes', CASES, ids=['puma560', 'planar_2link'])
def test_derived_settings_obey_eq10_and_the_reach(kin, axes):
    """θ̇_max = 1/σ_z, λ_max = 1/(2θ̇_max) (eq. 10); L is the largest sampled tip distance."""
    d = derive_arm_defaults(kin, axes, samples=300, seed=0)
    assert d.qdot_max == pytest.approx(1.0 / d.zone_sigma)
    assert d.lambda_max == pytest.approx(0.5 / d.qdot_max)
    poses = sample_poses(kin, 300, seed=0)
    assert d.characteristic_length == pytest.approx(arm_reach(kin, poses))
    tips = [np.linalg.norm(kin.forward(q)[1]) for q in poses]
    assert d.characteristic_length >= max(tips) - 1e-12
    limits = np.min(kin.velocity_limits)
    assert d.command_speed_at_limits == pytest.approx(limits / d.qdot_max)


def test_poses_are_within_the_joint_limits():
    """Every sampled joint vector lies within the limits (continuous joints within ±π)."""
    q = sample_poses(PUMA, 500, seed=3)
    lower = np.where(np.isfinite(PUMA.lower), PUMA.lower, -math.pi)
    upper = np.where(np.isfinite(PUMA.upper), PUMA.upper, math.pi)
    assert np.all(q >= lower) and np.all(q <= upper)


def test_puma_home_twists_move_the_tool_as_commanded_with_derived_settings():
    """At the PUMA's home pose linear twists move the tool within 1° and 2 % of the command."""
    axes = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
    d = derive_arm_defaults(PUMA, axes, samples=600)
    task = TaskSpace(axes, d.characteristic_length)
    solver = SolverConfig(qdot_max=d.qdot_max, lambda_max=d.lambda_max)
    q0 = np.array(HOME_POSES['puma560'])
    R0, p0 = PUMA.forward(q0)
    for i in range(3):  # linear twists: tip displacement by forward kinematics
        for sign in (1.0, -1.0):
            ctrl = TeleopController(PUMA, ControllerConfig(solver=solver, task=task))
            twist = np.zeros(6)
            twist[i] = sign * 0.02
            q = q0.copy()
            for _ in range(500):
                q = q + 0.004 * ctrl.update(q, twist, period=0.004).qdot
            moved = PUMA.forward(q)[1] - p0
            want = 2.0 * twist[:3]
            cos = moved @ want / (np.linalg.norm(moved) * np.linalg.norm(want))
            assert math.degrees(math.acos(min(cos, 1.0))) <= 1.0
            assert abs(np.linalg.norm(moved) / np.linalg.norm(want) - 1.0) <= 0.02


def test_a_zone_share_outside_0_1_is_refused():
    """zone_share must be a fraction strictly between 0 and 1."""
    with pytest.raises(ConfigError, match='zone_share'):
        derive_arm_defaults(PLANAR, ('vx', 'vy'), zone_share=1.0, samples=10)


def test_exact_wrist_singularity_with_derived_settings_keeps_speeds_small_and_limited():
    """At θ5 = 0 exactly, small commands give joint speeds within the limits and the bound."""
    axes = ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')
    d = derive_arm_defaults(PUMA, axes, samples=600)
    task, solver = d.task(axes), d.solver_config()
    assert (solver.qdot_max, solver.lambda_max) == (d.qdot_max, d.lambda_max)
    q = np.array(HOME_POSES['puma560'])
    q[4] = 0.0  # axes 4 and 6 aligned
    limits = PUMA.velocity_limits
    for i in range(6):
        ctrl = TeleopController(PUMA, ControllerConfig(solver=solver, task=task))
        twist = np.zeros(6)
        twist[i] = 0.001 if i < 3 else 0.001 / d.characteristic_length  # 1 mm/s in task units
        for _ in range(20):
            out = ctrl.update(q, twist, period=0.004)
            x_norm = np.linalg.norm(task.twist_to_task(twist[:3], twist[3:]))
            assert np.all(np.abs(out.qdot) <= limits * (1 + 1e-12))
            assert np.linalg.norm(out.qdot) <= d.qdot_max * x_norm * (1 + 1e-9)
