"""Tests of singular_filter.core.posture: the secondary objective in the task's null space."""

from dataclasses import replace
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import reference_controller
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError, InputError, ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limits import joint_box
from singular_filter.core.posture import (
    fit_posture,
    limit_push,
    limit_zones,
    project,
    sigma_gradient,
    without_directions,
)
from singular_filter.core.solver import SolverConfig
from singular_filter.core.task_space import TaskSpace

PUMA = ArmKinematics.from_builtin('puma560')
XYZ = TaskSpace(('vx', 'vy', 'vz'), 0.2)
PUMA_HOME = np.array([0.0, -0.6, 2.6, 0.0, 0.5, 0.0])


def _panda():
    try:
        import robots

        return robots.load('panda'), robots.home('panda')
    except (ImportError, ModelError):
        pytest.skip('example-robot-data (the Panda URDF) is not installed')


def _task_jacobian(kin, q, task):
    return task.select(kin.jacobian(q))


def _smallest_sigma(kin, q, task):
    return np.linalg.svd(_task_jacobian(kin, q, task), compute_uv=False)[-1]


@pytest.mark.parametrize('axes', [('vx', 'vy', 'vz'), ('vx', 'vy', 'vz', 'wx', 'wy', 'wz')])
@pytest.mark.parametrize('seed', range(4))
def test_sigma_gradient_matches_central_differences(axes, seed):
    """The analytic ∂σ_min/∂q agrees with central differences of the exact SVD."""
    kin = PUMA
    task = TaskSpace(axes, 0.3)
    rng = np.random.default_rng(seed)
    q = PUMA_HOME + 0.4 * rng.standard_normal(kin.n)
    J = _task_jacobian(kin, q, task)
    U, s, Vt = np.linalg.svd(J)
    m = J.shape[0]
    u6 = np.zeros(6)
    u6[task.rows] = U[:, m - 1] * task.twist_to_task(np.ones(3), np.ones(3))
    grad = sigma_gradient(kin.jacobian(q), u6, Vt[m - 1], kin.chain_order)
    h = 1e-6
    fd = np.array(
        [
            (_smallest_sigma(kin, q + h * e, task) - _smallest_sigma(kin, q - h * e, task))
            / (2 * h)
            for e in np.eye(kin.n)
        ]
    )
    assert np.max(np.abs(grad - fd)) < 1e-7 * max(1.0, np.max(np.abs(fd)))


def test_sigma_gradient_on_a_seven_joint_urdf_arm():
    """Same check on the Panda (a URDF chain, 7 joints, chain order from the model)."""
    kin, home = _panda()
    task = TaskSpace(('vx', 'vy', 'vz', 'wx', 'wy', 'wz'), 0.3)
    q = home + 0.2
    J = _task_jacobian(kin, q, task)
    U, s, Vt = np.linalg.svd(J)
    u6 = U[:, -1] * task.twist_to_task(np.ones(3), np.ones(3))
    grad = sigma_gradient(kin.jacobian(q), u6, Vt[5], kin.chain_order)
    h = 1e-6
    fd = [
        (_smallest_sigma(kin, q + h * e, task) - _smallest_sigma(kin, q - h * e, task)) / (2 * h)
        for e in np.eye(kin.n)
    ]
    assert np.allclose(grad, fd, atol=1e-7)


def _built(seed, m, n, small):
    """J = U diag(s) Vᵀ (m < n) with the last singular value ``small``; its factors."""
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.sort(rng.uniform(0.3, 1.5, m))[::-1]
    s[-1] = small
    J = (U * s) @ V[:, :m].T
    return J, U, s, rng


@given(st.integers(0, 10_000), st.sampled_from([(3, 6), (6, 7), (2, 6)]))
@settings(max_examples=100, deadline=None)
def test_projection_moves_no_task_where_nothing_is_damped(seed, shape):
    """λ = α = 0: J (I − Jᵀ(JJᵀ)⁻¹J) g = 0 to round-off, whatever g."""
    m, n = shape
    J, U, s, rng = _built(seed, m, n, 0.3)
    g = rng.normal(size=n)
    qn = project(J, J @ J.T, g)
    assert np.linalg.norm(J @ qn) <= 1e-12 * s[0] * np.linalg.norm(g) * 10
    # and it is the null-space component of g: what is removed lies in J's row space
    assert np.allclose(J.T @ np.linalg.lstsq(J.T, g - qn, rcond=None)[0], g - qn, atol=1e-12)


@given(st.integers(0, 10_000), st.floats(1e-4, 0.05), st.floats(0.0, 0.05), st.floats(0.01, 0.3))
@settings(max_examples=150, deadline=None)
def test_damped_leak_is_within_the_stated_epsilon(seed, small, lam, alpha):
    """
    With damping, ‖J q̇ₙ‖ ≤ (λ/2)‖g‖ once the damped direction is removed (module docstring).

    And ûᵀ J q̇ₙ = 0 along the damped direction, where the damped projector alone lets the
    posture move the tip by up to √(λ² + α²)/2 ‖g‖ (the choice of item 2).
    """
    J, U, s, rng = _built(seed, 6, 7, small)
    g = rng.normal(size=7)
    u = U[:, -1]
    M = J @ J.T + lam * lam * np.eye(6) + alpha * alpha * np.outer(u, u)
    damped = project(J, M, g)
    kept = without_directions(damped, J, u[:, None])
    roundoff = 1e-14 * np.linalg.norm(g) / small  # the solve's error grows with cond(J)
    assert np.linalg.norm(J @ kept) <= (lam / 2) * np.linalg.norm(g) * (1 + 1e-9) + roundoff
    assert abs(u @ J @ kept) <= roundoff
    d = lam * lam + alpha * alpha
    leak_along_u = abs(u @ J @ damped)
    assert leak_along_u <= math.sqrt(d) / 2 * np.linalg.norm(g) * (1 + 1e-9) + roundoff


@pytest.mark.parametrize('seed', range(4))
def test_the_shortcut_of_the_fit_changes_nothing(seed):
    """
    fit_posture with ``room`` (no limit can bind below it) gives the very speeds without it.

    Without it every cycle takes the full fit; with it, the cycles that neither the bound nor
    the box can bind skip them. Boxes and bounds wide and tight against the speeds, so that
    the shortcut is taken and not taken; every answer is inside the box and the bound.
    """
    rng = np.random.default_rng(seed)
    for k in range(300):
        n = 7
        scale = rng.choice([0.1, 1.0, 5.0])
        lo, hi = -rng.uniform(0.05, 1.0, n) * scale, rng.uniform(0.05, 1.0, n) * scale
        qdot = rng.uniform(lo, hi) * rng.choice([0.0, 0.1, 0.9])
        qn = rng.normal(size=n) * rng.choice([0.01, 0.3])
        g_norm = np.linalg.norm(qn) * rng.uniform(1.0, 2.0)
        bound = np.linalg.norm(qdot) * rng.uniform(1.0, 3.0) + 1e-3
        room = min(hi.min(), -lo.min())
        plain = fit_posture(qdot, qn.copy(), g_norm, 0.4, bound, lo, hi)
        short = fit_posture(qdot, qn.copy(), g_norm, 0.4, bound, lo, hi, room)
        assert np.array_equal(short.qdot, plain.qdot) and short.scale == plain.scale
        assert short.speed == plain.speed
        assert np.all(short.qdot >= lo) and np.all(short.qdot <= hi)
        assert np.linalg.norm(short.qdot) <= bound * (1 + 1e-12)


def test_limit_push_is_the_activation_cost_gradient():
    """0 outside the zone, rising linearly to 1 at the margin band, away from the limit."""
    lower, upper = np.array([-1.0, -1.0, -np.inf]), np.array([1.0, 1.0, np.inf])
    zones = limit_zones(lower, upper, 0.1, 0.25, np.array([False, False, False]))
    width = 0.25 * 1.8
    q = np.array([0.0, 0.9 - width / 2, 5.0])
    push = limit_push(q, zones)
    assert push[0] == 0.0 and push[2] == 0.0
    assert push[1] == pytest.approx(-0.5)  # halfway into the zone, pushed down
    at_band = limit_push(np.array([-0.9, 0.9, 0.0]), zones)
    assert at_band[:2] == pytest.approx([1.0, -1.0])
    continuous = limit_zones(lower, upper, 0.1, 0.25, np.array([True, False, False]))
    assert limit_push(np.array([-0.95, 0.0, 0.0]), continuous)[0] == 0.0


def _on(task=XYZ, **fields):
    return ControllerConfig(
        solver=SolverConfig(qdot_max=20.0), task=task, velocity_limits=(2.0,) * 6, **fields
    )


def test_on_by_default_only_where_the_task_leaves_spare_joints():
    """posture=None: on for 3 axes on 6 joints, off for 6 on 6; True/False force it."""
    assert _on().posture_active(6)
    assert not _on(TaskSpace.parse('vx,vy,vz,wx,wy,wz')).posture_active(6)
    assert not _on(posture=False).posture_active(6)
    assert _on(TaskSpace.parse('vx,vy,vz,wx,wy,wz'), posture=True).posture_active(6)


@pytest.mark.parametrize(
    'field, value',
    [
        ('posture', 'yes'),
        ('posture_gain', -1.0),
        ('posture_gain', math.nan),
        ('posture_limit_gain', math.inf),
        ('posture_limit_zone', 0.0),
        ('posture_limit_zone', 0.7),
        ('posture_singularity_gain', -0.1),
        ('posture_sigma_zone', 0.0),
        ('posture_max_speed', -1.0),
        ('posture_max_speed', math.inf),
        ('posture_nominal', (0.0,) * 5),
        ('posture_nominal', (0.0, 0.0, 0.0, 0.0, 0.0, math.nan)),
        ('posture_uses_damped', 'no'),
    ],
)
def test_bad_posture_settings_are_refused_by_name(field, value):
    """Every posture field out of its domain raises ConfigError naming it."""
    with pytest.raises(ConfigError, match=field):
        TeleopController(PUMA, _on(**{field: value}))


def test_off_is_bit_identical_to_the_frozen_cycle_without_it():
    """posture=False on a spare-joint task gives the frozen reference's speeds exactly; on not."""
    off = _on(posture=False)
    ref = reference_controller.TeleopController(PUMA, off)
    new = TeleopController(PUMA, off)
    on = TeleopController(PUMA, _on())
    rng = np.random.default_rng(3)
    q = PUMA_HOME.copy()
    differed = compared = 0
    for k in range(300):
        if k % 30 == 0:
            twist = np.r_[rng.normal(size=3) * 0.1, 0.0, 0.0, 0.0]
        out_ref = ref.update(q, twist, period=0.01)
        out_new = new.update(q, twist, period=0.01)
        if out_new.limit_damping == 0.0:  # issue 16's fit is a change of its own
            assert np.array_equal(out_new.qdot, out_ref.qdot), f'cycle {k}'
            compared += 1
        differed += not np.array_equal(on.update(q, twist, period=0.01).qdot, out_ref.qdot)
        q = q + 0.01 * out_ref.qdot
    assert compared > 250
    assert differed > 100  # the comparison would see the posture term


def _loop(ctrl, q, twists, period, twin=None):
    """Drive closed loop; yield (q, output, twin output at the same q) per cycle."""
    for twist in twists:
        out = ctrl.update(q, twist, period=period)
        plain = None if twin is None else twin.update(q, twist, period=period)
        yield q, out, plain
        q = q + period * out.qdot


def _square(speed, side, loops, rate):
    per_side = int(round(side / speed * rate))
    one = [np.tile([speed * a, speed * b, 0, 0, 0, 0], (per_side, 1))
           for a, b in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    return np.tile(np.concatenate(one), (loops, 1))


def test_every_cycle_keeps_the_bound_the_box_and_the_cap_and_moves_no_task():
    """
    Closed loop with random commands, into the position margins and the velocity limits.

    At every cycle: ‖q̇‖ ≤ θ̇_max‖x‖, q̇ inside the joint box, the posture speed within its
    cap, blocked joints at 0, the same velocity scale and limit damping as the cycle without
    the posture (it gives way first: the task is never scaled for it), and its task motion
    ‖J q̇ₙ‖ ≤ (ε + Σᵢ ‖rᵢ‖/‖vᵢ‖ · θ̇_max) ‖x‖ with ε = λθ̇_max/2, rᵢ = (I − ÛÛᵀ) J Jᵀ ûᵢ the
    estimate's Ritz residual and vᵢ = Jᵀûᵢ over the damped directions (module docstring); 0
    to round-off when nothing is damped.
    """
    config = _on(posture_gain=4.0, posture_max_speed=0.6, position_margin=0.05)
    ctrl = TeleopController(PUMA, config)
    twin = TeleopController(PUMA, replace(config, posture=False))
    rng = np.random.default_rng(7)
    period = 0.01
    twists = []
    for k in range(60):
        twist = np.r_[rng.normal(size=3) * rng.choice([0.02, 0.3, 1.0]), 0, 0, 0]
        if k % 11 == 0:
            twist[:] = 0.0
        twists += [twist] * 20
    B = config.solver.qdot_max
    active = 0
    for q, out, plain in _loop(ctrl, PUMA_HOME.copy(), twists, period, twin):
        x = out.task_command
        xn = np.linalg.norm(x)
        assert np.linalg.norm(out.qdot) <= B * xn * (1 + 1e-9)
        lo, hi = joint_box(ctrl.velocity_limits, q, PUMA.lower, PUMA.upper, 0.05, period,
                           PUMA.continuous)
        assert np.all(out.qdot <= hi) and np.all(out.qdot >= lo)
        assert out.posture_speed <= 0.6 * (1 + 1e-9)
        assert np.all(out.qdot[out.blocked] == 0.0)
        assert out.velocity_scale == plain.velocity_scale
        assert out.limit_damping == plain.limit_damping
        J = XYZ.select(PUMA.jacobian(q))
        qn = out.qdot - plain.qdot
        estimate = 0.0
        U = ctrl._solver.subspace
        for i in np.flatnonzero(out.step.alphas > 0.0):
            v = J.T @ U[:, i]
            r = J @ v - U @ (U.T @ (J @ v))
            estimate += np.linalg.norm(r) / np.linalg.norm(v) * B * xn
        leak = np.linalg.norm(J @ qn)
        bound = out.step.lam * B / 2 * xn + estimate
        assert leak <= bound * (1 + 1e-6) + 1e-10 * max(xn, 1e-300)
        active += out.posture_speed > 0.0
        if xn == 0.0:
            assert np.all(out.qdot == 0.0)  # no command, no posture motion
    assert active > 200


def test_posture_holds_round_the_square_with_no_more_tip_error():
    """Panda, position task: two loops drift < 1/10 of the drift without, tip error no larger."""
    kin, home = _panda()
    config = ControllerConfig(solver=SolverConfig(qdot_max=20.0), task=XYZ)
    twists = _square(0.05, 0.1, 2, 250.0)
    results = {}
    for label, cfg in (('off', replace(config, posture=False)), ('on', config)):
        ctrl = TeleopController(kin, cfg)
        q = q0 = home.copy()
        for q, out, _ in _loop(ctrl, q0, twists, 1 / 250.0):
            pass
        q = q + out.qdot / 250.0
        tip = np.linalg.norm(kin.forward(q)[1] - kin.forward(q0)[1])
        results[label] = (np.linalg.norm(q - q0), tip)
    assert results['off'][0] > 0.01  # there is a drift to remove
    assert results['on'][0] < 0.1 * results['off'][0]
    assert results['on'][1] <= results['off'][1] + 1e-5


def test_nominal_is_captured_when_motion_starts_and_forgotten_at_a_stop():
    """The first commanded cycle after a reset or a zero command sets the nominal posture."""
    ctrl = TeleopController(PUMA, _on())
    q1 = PUMA_HOME.copy()
    ctrl.update(q1, [0.05, 0, 0, 0, 0, 0], period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q1)
    q2 = q1 + 0.05
    ctrl.update(q2, [0.05, 0, 0, 0, 0, 0], period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q1)  # kept while moving
    ctrl.update(q2, [0, 0, 0, 0, 0, 0], period=0.01)  # a stop
    ctrl.update(q2, [0.05, 0, 0, 0, 0, 0], period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q2)
    ctrl.reset()
    q3 = q2 + 0.05
    ctrl.update(q3, [0.05, 0, 0, 0, 0, 0], period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q3)
    fixed = TeleopController(PUMA, _on(posture_nominal=tuple(PUMA_HOME)))
    fixed.update(q3, [0.05, 0, 0, 0, 0, 0], period=0.01)
    fixed.reset()
    assert np.array_equal(fixed._posture.nominal, PUMA_HOME)


def test_singularity_objective_raises_sigma_min_near_the_elbow():
    """Only the σ_min push on: near the Panda's straight elbow σ_min ends higher than without."""
    kin, home = _panda()
    config = ControllerConfig(
        solver=SolverConfig(qdot_max=20.0), task=XYZ, posture_gain=0.0, posture_limit_gain=0.0,
        posture_singularity_gain=0.5, posture_sigma_zone=0.3, posture_max_speed=0.5,
    )
    q0 = home.copy()
    q0[3] = -0.3  # the elbow nearly straight: σ_min of the position Jacobian about 0.1 m/rad
    twists = [np.array([0.0, 0.01, 0.0, 0, 0, 0])] * 200
    ends = {}
    for label, cfg in (('off', replace(config, posture=False)), ('on', config)):
        for q, _out, _ in _loop(TeleopController(kin, cfg), q0.copy(), twists, 0.01):
            pass
        ends[label] = _smallest_sigma(kin, q, XYZ)
    assert ends['on'] > ends['off'] + 2e-3


def test_the_node_parameters_reach_the_core():
    """The node parameters posture, posture_gain, posture_max_speed map onto ControllerConfig."""
    from singular_filter.ros import filter_config

    kin = ArmKinematics.from_builtin('puma560')
    auto = filter_config.build_config({'task_axes': 'vx,vy,vz'}, kin)
    assert auto.posture is None and auto.posture_active(kin.n)  # 3 axes, 6 joints: spare
    full = filter_config.build_config({}, kin)
    assert not full.posture_active(kin.n)  # 6 axes on 6 joints: nothing spare
    off = filter_config.build_config({'task_axes': 'vx,vy,vz', 'posture': 'off'}, kin)
    assert off.posture is False and not off.posture_active(kin.n)
    on = filter_config.build_config(
        {'posture': 'on', 'posture_gain': 3.0, 'posture_max_speed': 0.1}, kin
    )
    assert on.posture is True and on.posture_gain == 3.0 and on.posture_max_speed == 0.1


def test_a_joint_the_re_solve_pushed_into_its_limit_gets_no_posture_motion():
    """
    A joint blocked after the re-solve (not in its zeroed columns) is held at 0 by the posture.

    The fuzz test's case: PUMA, task vx,vy,vz (posture on), joint 1 blocked first and joint 5
    by the re-solve; the posture term moved joint 5 at 0.07 rad/s before the fix.
    """
    kin = ArmKinematics.from_builtin('puma560')
    ctl = TeleopController(kin, ControllerConfig(task=TaskSpace(('vx', 'vy', 'vz'), 0.2)))
    q = np.array([3.36768342, 2.5e-103, 2.2e-15, 7.5e-13, 2.56930012, 4.4e-54])
    twist = np.array([0.224513031, 0.357395802, -1.0, 0.483264829, 0.948184427, 1e-300])
    out = ctl.update(q, twist, 'tip')
    assert out.blocked[0] and out.blocked[4] and out.posture_speed > 0.0
    assert np.all(out.qdot[out.blocked] == 0.0)


def test_a_refused_input_or_a_hold_is_a_stop_for_the_posture():
    """
    A cycle that raises (the caller then sends zeros) and hold() forget the captured posture.

    The node sends zeros without a cycle when the ROS clock is unusable or the core failed,
    and calls hold(); a refused q or twist raises from update() itself.
    """
    ctrl = TeleopController(PUMA, _on())
    move = [0.05, 0, 0, 0, 0, 0]
    q1 = PUMA_HOME.copy()
    ctrl.update(q1, move, period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q1)
    bad_q = q1.copy()
    bad_q[2] = math.nan
    for refused in (lambda: ctrl.update(bad_q, move, period=0.01),
                    lambda: ctrl.update(q1, [50.0, 0, 0, 0, 0, 0], period=0.01)):
        with pytest.raises(InputError):
            refused()
        assert ctrl._posture.nominal is None
        q2 = q1 + 0.03
        ctrl.update(q2, move, period=0.01)
        assert np.array_equal(ctrl._posture.nominal, q2)
    ctrl.hold()
    ctrl.update(q1, move, period=0.01)
    assert np.array_equal(ctrl._posture.nominal, q1)
    solver_estimate = ctrl._solver.subspace
    ctrl.hold()
    assert np.array_equal(ctrl._solver.subspace, solver_estimate)  # the estimate is kept


def test_posture_share_is_the_terms_part_of_the_speed_sent():
    """posture_share = ‖q̇ − q̇_without‖/‖q̇‖ against a twin without the objective, 0 off."""
    config = _on(posture_gain=4.0)
    ctrl = TeleopController(PUMA, config)
    twin = TeleopController(PUMA, replace(config, posture=False))
    twists = [np.r_[0.05, 0.02, 0.0, 0, 0, 0]] * 100
    seen = 0
    for q, out, plain in _loop(ctrl, PUMA_HOME.copy(), twists, 0.01, twin):
        assert plain.posture_share == 0.0
        expected = np.linalg.norm(out.qdot - plain.qdot) / np.linalg.norm(out.qdot)
        assert out.posture_share == pytest.approx(expected, rel=1e-9, abs=1e-15)
        seen += out.posture_share > 1e-3
    assert seen > 50
    assert ctrl.update(PUMA_HOME, np.zeros(6), period=0.01).posture_share == 0.0  # at rest
