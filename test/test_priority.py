"""Strict task priority (core.priority): the named rows first, every guarantee kept."""

from dataclasses import replace

import numpy as np
import pytest
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limits import joint_box
from singular_filter.core.priority import largest_share, priority_rows, PrioritySolve
from singular_filter.core.solver import FORMULATIONS, Solver, SolverConfig
from singular_filter.core.task_space import TaskSpace

PUMA = ArmKinematics.from_builtin('puma560')
#: the demo's wrist crossing (tools.demo_scenario): its start pose and twist, the node's
#: bound and characteristic length for the PUMA (filter_config.build_config)
SIX = TaskSpace.parse('vx,vy,vz,wx,wy,wz', 0.93)
DEMO_START = np.array([0.0, -np.pi / 4, 3 * np.pi / 4, 0.0, np.pi / 6, 0.0])
DEMO_TWIST = (-0.05, -0.002, -0.05, 0.0, 0.0, 0.0)
#: joint 2 near its upper limit (0.785 rad)
NEAR_LIMIT = np.array([0.0, 0.7, 2.6, 0.0, 0.04, 0.0])


def _config(priority='none', **fields):
    return ControllerConfig(
        solver=SolverConfig(qdot_max=75.0), task=SIX, posture=False,
        task_priority=priority, **fields,
    )


def _crossing(ctrl, cycles=1000, period=0.004, q=DEMO_START, twist=DEMO_TWIST):
    """Drive closed loop through the wrist singularity; yield (q, J_task, x, output) per cycle."""
    q = q.copy()
    task = ctrl.config.task
    for _ in range(cycles):
        out = ctrl.update(q, twist, period=period)
        yield q, task.select(PUMA.jacobian(q)), out.task_command, out
        q = q + period * out.qdot


def test_none_is_the_plain_filter_exactly():
    """task_priority none: every cycle's speeds are one plain Solver step's, bit for bit."""
    ctrl = TeleopController(PUMA, _config('none'))
    plain = Solver(ctrl.config.solver)
    damped = compared = 0
    for q, J, x, out in _crossing(ctrl):
        step = plain.step(J, x)
        if out.velocity_scale == 1.0 and out.limit_damping == 0.0 and not out.blocked.any():
            assert np.array_equal(out.qdot, step.qdot)
            compared += 1
            damped += step.alpha > 0.0
    assert compared > 100
    assert damped > 10  # the run does cross the damping zone


def test_position_first_tracks_the_position_where_the_plain_filter_loses_it():
    """
    Through the wrist singularity: with position first, the linear rows are met to round-off.

    The position rows of a 6-joint arm are far from their own singularities there, so the first
    solve damps nothing and its null-space projector is exact: J_v q̇ = v whatever the wrist
    costs. The plain filter loses position there (its damped direction mixes both kinds).
    """
    errors = {}
    for priority in ('none', 'position'):
        ctrl = TeleopController(PUMA, _config(priority))
        errors[priority] = max(
            np.linalg.norm(x[:3] - J[:3] @ out.qdot) / np.linalg.norm(x)
            for q, J, x, out in _crossing(ctrl)
        )
    assert errors['none'] > 1e-3  # there is a position error to remove
    assert errors['position'] < 1e-9


def test_orientation_first_tracks_the_orientation_rows_the_same_way():
    """Orientation first on a pose whose angular rows are regular: J_ω q̇ = ω to round-off."""
    ctrl = TeleopController(PUMA, _config('orientation'))
    worst, checked = 0.0, 0
    for q, J, x, out in _crossing(ctrl, twist=(-0.05, 0.0, -0.05, 0.3, 0.0, 0.2)):
        if np.linalg.svd(J[3:], compute_uv=False)[-1] > 0.3:  # far from the wrist's own
            checked += 1
            worst = max(worst, np.linalg.norm(x[3:] - J[3:] @ out.qdot) / np.linalg.norm(x))
    assert checked > 100
    assert worst < 1e-9


@pytest.mark.parametrize('priority', ['position', 'orientation'])
@pytest.mark.parametrize('task,posture', [(SIX, False), (TaskSpace.parse('vx,vy,vz,wz'), True)])
def test_every_cycle_keeps_the_bound_and_the_box(priority, task, posture):
    """
    Random commands into the limits and singularities: bound, box and blocking hold.

    Also with the posture objective on a 4-axis task (2 spare joints), on top of the priority.
    """
    config = replace(_config(priority, velocity_limits=(1.0,) * 6, position_margin=0.05),
                     task=task, posture=posture)
    ctrl = TeleopController(PUMA, config)
    rng = np.random.default_rng(5)
    q = NEAR_LIMIT.copy()
    period = 0.01
    B = config.solver.qdot_max
    blocked = moved_posture = 0
    for k in range(900):
        if k % 20 == 0:
            twist = rng.normal(size=6) * rng.choice([0.05, 0.3, 1.0]) * np.r_[1, 1, 1, 3, 3, 3]
            if k % 220 == 0:
                twist[:] = 0.0
        out = ctrl.update(q, twist, period=period)
        xn = np.linalg.norm(out.task_command)
        assert np.isfinite(out.qdot).all()
        assert np.linalg.norm(out.qdot) <= B * xn * (1 + 1e-9) + 1e-300
        lo, hi = joint_box(ctrl.velocity_limits, q, PUMA.lower, PUMA.upper, 0.05, period,
                           PUMA.continuous)
        assert np.all(out.qdot <= hi) and np.all(out.qdot >= lo)
        assert np.all(out.qdot[out.blocked] == 0.0)
        blocked += bool(out.blocked.any())
        moved_posture += out.posture_speed > 0.0
        q = q + period * out.qdot
    assert blocked > 0  # the run reaches the position limits
    assert moved_posture > 0 or not posture


def test_the_second_task_gives_way_to_the_bound_first():
    """largest_share: the largest t in [0, 1] with ‖p + t s‖ ≤ B, 0 when p is at it."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        p, s = rng.normal(size=6), rng.normal(size=6) * rng.choice([0.1, 1, 10])
        B = np.linalg.norm(p) * rng.uniform(0.5, 3.0)
        t = largest_share(p, s, B)
        assert 0.0 <= t <= 1.0
        if np.linalg.norm(p) >= B:
            assert t == 0.0
            continue
        assert np.linalg.norm(p + t * s) <= B * (1 + 1e-12)
        if t < 1.0:  # the largest: a little more breaks the bound
            assert np.linalg.norm(p + (t + 1e-6) * s) > B


def test_the_rows_are_split_by_kind_and_a_one_kind_task_is_the_plain_filter():
    """Position rows are the task's linear ones; a position-only task has nothing to order."""
    first, rest = priority_rows(TaskSpace.parse('vx,vz,wy').rows, 'position')
    assert list(first) == [0, 1] and list(rest) == [2]
    assert not PrioritySolve(SolverConfig(), TaskSpace.parse('vx,vy,vz').rows, 'position').splits
    xyz = TaskSpace.parse('vx,vy,vz')
    ctrl = TeleopController(PUMA, replace(_config('position'), task=xyz))
    ref = TeleopController(PUMA, replace(_config('none'), task=xyz))
    q = DEMO_START.copy()
    for _ in range(50):
        out = ctrl.update(q, [0.05, 0.01, 0.0, 0, 0, 0], period=0.01)
        assert np.array_equal(out.qdot, ref.update(q, [0.05, 0.01, 0.0, 0, 0, 0]).qdot)
        q = q + 0.01 * out.qdot


def test_an_unknown_priority_is_refused_by_name():
    with pytest.raises(ConfigError, match='task_priority'):
        TeleopController(PUMA, _config('elbow'))


def test_the_node_parameter_reaches_the_core():
    """task_priority from the parameter table builds the core's strict priority."""
    from singular_filter.ros.filter_config import build_config

    config = build_config({'robot_model': 'puma560', 'task_priority': 'position'}, PUMA)
    assert config.task_priority == 'position'
    with pytest.raises(ConfigError, match='task_priority'):
        build_config({'robot_model': 'puma560', 'task_priority': 'sideways'}, PUMA)


@pytest.mark.parametrize('formulation', FORMULATIONS)
def test_every_formulation_gives_finite_speeds_in_the_box_with_a_priority(formulation):
    """Position first through the wrist crossing with each formulation: finite, in the box."""
    config = replace(_config('position', velocity_limits=(1.0,) * 6),
                     solver=SolverConfig(formulation=formulation, qdot_max=75.0))
    ctrl = TeleopController(PUMA, config)
    for q, J, x, out in _crossing(ctrl, cycles=600):
        assert np.isfinite(out.qdot).all()
        assert np.all(np.abs(out.qdot) <= ctrl.velocity_limits)
        if formulation != 'pseudoinverse':  # the baseline has no bound
            bound = config.solver.joint_speed_bound * np.linalg.norm(x)
            assert np.linalg.norm(out.qdot) <= bound * (1 + 1e-9)


def test_a_live_change_of_priority_takes_effect_at_the_next_cycle():
    """Reconfigured to position first, the next cycle is a fresh position-first controller's."""
    ctrl = TeleopController(PUMA, _config('none'))
    q = DEMO_START.copy()
    for _ in range(20):
        q = q + 0.004 * ctrl.update(q, DEMO_TWIST, period=0.004).qdot
    ctrl.reconfigure(_config('position'))
    fresh = TeleopController(PUMA, _config('position'))
    assert np.array_equal(ctrl.update(q, DEMO_TWIST, period=0.004).qdot,
                          fresh.update(q, DEMO_TWIST, period=0.004).qdot)
    ctrl.reconfigure(_config('none'))
    plain = Solver(ctrl.config.solver)
    J = SIX.select(PUMA.jacobian(q))
    out = ctrl.update(q, DEMO_TWIST, period=0.004)
    assert np.allclose(out.qdot, plain.step(J, out.task_command).qdot, rtol=1e-6, atol=1e-9)
