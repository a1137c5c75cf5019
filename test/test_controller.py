"""Tests of singular_filter.core: controller (the composed cycle) and status."""

from dataclasses import replace
import math

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pytest
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.presets import derive_arm_defaults
from singular_filter.core.solver import SolverConfig, StepResult
from singular_filter.core.status import classify, describe, Status
from singular_filter.core.task_space import TaskSpace

PUMA = ArmKinematics.from_builtin('puma560')
PLANAR = ArmKinematics.from_builtin('planar_2link')
Q_GENERIC = np.array([0.3, -0.8, 2.2, 0.4, 0.9, -0.2])  # well away from singularities/limits
PINV = SolverConfig(formulation='pseudoinverse')


def fresh(config=None, kin=PUMA):
    return TeleopController(kin, ControllerConfig() if config is None else config)


def rot(R, twist):
    return np.concatenate((R @ twist[:3], R @ twist[3:]))


puma_q = arrays(float, 6, elements=st.floats(-1.5, 1.5)).map(
    lambda q: np.clip(q, PUMA.lower + 0.1, PUMA.upper - 0.1)
)
twists = arrays(float, 6, elements=st.floats(-0.5, 0.5))


# ---------------------------------------------------------------- frames


@settings(max_examples=40, deadline=None)
@given(puma_q, twists)
def test_tip_frame_twist_equals_the_twist_rotated_to_base(q, twist):
    """A twist in tip axes gives the same joint speeds as R times it in base axes."""
    R, _ = PUMA.forward(q)
    tip = fresh().update(q, twist, 'tip')
    base = fresh().update(q, rot(R, twist), 'base')
    np.testing.assert_allclose(tip.qdot, base.qdot, rtol=1e-9, atol=1e-12)


def test_tip_frame_command_moves_the_tip_along_its_own_axis():
    """A pure tip-z translation (undamped, generic pose) moves the tip origin along R[:, 2]."""
    out = fresh(ControllerConfig(solver=PINV)).update(Q_GENERIC, [0, 0, 0.05, 0, 0, 0], 'tip')
    R, _ = PUMA.forward(Q_GENERIC)
    achieved = PUMA.jacobian(Q_GENERIC) @ out.qdot
    np.testing.assert_allclose(achieved[:3], 0.05 * R[:, 2], atol=1e-9)
    np.testing.assert_allclose(achieved[3:], 0.0, atol=1e-9)


# ---------------------------------------------------------------- velocity limits


@settings(max_examples=40, deadline=None)
@given(
    puma_q,
    arrays(float, 6, elements=st.floats(-5.0, 5.0)),
    st.sampled_from(['pseudoinverse', 'constant', 'variable', 'filtered']),
)
def test_outputs_never_exceed_the_velocity_limits(q, twist, formulation):
    """Whatever the pose, command and formulation, |qdot_i| <= the limit in force."""
    twist = twist * np.array([1, 1, 1, 2, 2, 2]) / max(1.0, np.linalg.norm(twist[:3]))
    cfg = ControllerConfig(
        solver=SolverConfig(formulation=formulation),
        velocity_limits=(0.3, 0.3, 0.3, 0.5, 0.5, 0.5),
        velocity_limit_scale=0.8,
    )
    ctl = fresh(cfg)
    out = ctl.update(q, np.clip(twist, -3.0, 3.0))
    assert np.all(np.abs(out.qdot) <= ctl.velocity_limits)
    np.testing.assert_allclose(
        ctl.velocity_limits, 0.8 * np.minimum(PUMA.velocity_limits, [0.3, 0.3, 0.3, 0.5, 0.5, 0.5])
    )


DERIVED = derive_arm_defaults(PUMA)
DERIVED_TASK = DERIVED.task(('vx', 'vy', 'vz', 'wx', 'wy', 'wz'))


def test_velocity_scaling_keeps_the_solver_direction():
    """Outside the damping zone, tight limits give the solver's answer times a scale < 1."""
    twist = np.array([0.4, -0.3, 0.2, 0.5, 0.0, 0.3])
    base = ControllerConfig(solver=DERIVED.solver_config(), task=DERIVED_TASK)
    sigma = np.linalg.svd(DERIVED_TASK.select(PUMA.jacobian(Q_GENERIC)), compute_uv=False)
    assert sigma[-1] > DERIVED.zone_sigma  # the pose is outside the damping zone
    loose = fresh(base).update(Q_GENERIC, twist)
    tight = fresh(replace(base, velocity_limits=(0.05,) * 6)).update(Q_GENERIC, twist)
    assert tight.velocity_scale < 1.0
    np.testing.assert_allclose(tight.qdot, tight.velocity_scale * loose.step.qdot, rtol=1e-12)
    assert tight.status == Status.VELOCITY_LIMITED or tight.status in (
        Status.DECELERATE_FOR_APPROACHING_SINGULARITY,
        Status.DECELERATE_FOR_LEAVING_SINGULARITY,
    )


@pytest.mark.parametrize('frame', ['base', 'tip'])
def test_uniformly_scaled_speeds_report_eq_37_of_what_is_sent(frame):
    """
    tracking_error is ‖s x − J q̇‖/‖s x‖ of the speeds sent, also when they were scaled.

    Constant damping (λ = λ_max everywhere) makes the error non-zero at a generic pose, a
    bound θ̇_max high enough puts no estimated direction in the damping zone, and tight
    velocity limits then scale the speeds uniformly; the figure is recomputed from the
    output and an independent Jacobian.
    """
    twist = np.array([0.4, -0.3, 0.2, 0.5, 0.0, 0.3])
    config = ControllerConfig(
        solver=SolverConfig(formulation='constant', qdot_max=20.0, lambda_max=0.08),
        velocity_limits=(0.05,) * 6,
    )
    out = fresh(config).update(Q_GENERIC, twist, frame)
    assert 0.0 < out.velocity_scale < 1.0 and not out.blocked.any()
    assert out.step.sigma_hat[0] * 20.0 >= 1.0 and out.limit_damping == 0.0  # uniform scaling
    J = config.task.select(PUMA.jacobian(Q_GENERIC))
    target = out.velocity_scale * out.task_command
    expected = np.linalg.norm(target - J @ out.qdot) / np.linalg.norm(target)
    assert expected > 1e-3  # damping costs something here: the figure can be wrong
    assert out.tracking_error == pytest.approx(expected, rel=1e-9)


def test_inside_the_zone_the_singular_part_gives_way_before_uniform_scaling():
    """
    Near the wrist singularity a command with a small singular part keeps the rest at speed.

    The limits are set between what the command's regular part needs and what the unlimited
    filtered solution needs: damping the singular direction alone fits them, so nothing is
    scaled, and the achieved motion outside that direction is the command's.
    """
    q = np.array([0.0, -0.8, 2.2, 0.3, 1e-3, -0.2])  # theta5 ~ 0: joints 4 and 6 aligned
    base = ControllerConfig(solver=DERIVED.solver_config(), task=DERIVED_TASK)
    J = DERIVED_TASK.select(PUMA.jacobian(q))
    U, sigma, _ = np.linalg.svd(J)
    assert sigma[-1] < DERIVED.zone_sigma
    u = U[:, -1]
    x = np.array([0.02, -0.01, 0.015, 0.0, 0.0, 0.0])
    x = x - (u @ x) * u + 0.002 * u  # regular part plus a small singular part
    twist = np.concatenate([x[:3], x[3:] / DERIVED_TASK.characteristic_length])
    loose = fresh(base).update(q, twist)
    regular = np.linalg.pinv(J) @ (x - (u @ x) * u)
    limit = 0.5 * (np.abs(loose.qdot).max() + 2 * np.abs(regular).max())
    assert np.abs(loose.qdot).max() > limit > 2 * np.abs(regular).max()
    tight = fresh(replace(base, velocity_limits=(limit,) * 6)).update(q, twist)
    assert tight.velocity_scale == 1.0
    assert np.all(np.abs(tight.qdot) <= limit)
    achieved = J @ tight.qdot
    rest = x - (u @ x) * u
    np.testing.assert_allclose(achieved - (u @ achieved) * u, rest, atol=0.05 * np.linalg.norm(x))
    # the slowdown shows in the final tracking error: 1 - s along the solver's direction
    assert tight.tracking_error >= loose.tracking_error


def test_twist_scale_multiplies_the_command():
    """twist_scale_linear=2 doubles the joint speeds of a linear command (undamped solver)."""
    twist = [0.05, 0.02, -0.03, 0, 0, 0]
    one = fresh(ControllerConfig(solver=PINV)).update(Q_GENERIC, twist)
    two = fresh(ControllerConfig(solver=PINV, twist_scale_linear=2.0)).update(Q_GENERIC, twist)
    np.testing.assert_allclose(two.qdot, 2.0 * one.qdot, rtol=1e-12)


# ---------------------------------------------------------------- position limits


def _near_upper_limit_of_joint2():
    q = Q_GENERIC.copy()
    q[1] = PUMA.upper[1] - 0.01  # inside the 0.02 rad margin band of joint2
    return q


def _twist_that_drives(joint, q, sign=+1.0):
    """Return a tip twist whose undamped solution moves `joint` in direction `sign`: J e_joint."""
    e = np.zeros(6)
    e[joint] = sign
    return 0.1 * PUMA.jacobian(q) @ e + 0.05 * PUMA.jacobian(q) @ np.array([1, 0, 0, 1, 0, 1.0])


@pytest.mark.parametrize('formulation', ['pseudoinverse', 'filtered'])
def test_blocked_joint_stays_put_and_the_others_still_track(formulation):
    """Joint2 in its band is held (qdot 0) and the other joints still cut the task error."""
    q = _near_upper_limit_of_joint2()
    twist = _twist_that_drives(1, q)
    cfg = ControllerConfig(solver=SolverConfig(formulation=formulation))
    free = fresh(replace(cfg, position_margin=0.0)).update(q, twist)
    assert free.qdot[1] > 0.0  # without the guard, joint2 would move into its limit
    out = fresh(cfg).update(q, twist)
    assert out.blocked[1] and out.status == Status.JOINT_BOUND
    assert out.qdot[1] == 0.0
    assert out.tracking_error < 0.9  # the remaining five joints still do most of the work
    assert 'joint2' in out.message


def test_resolving_beats_zeroing_after_the_solve():
    """With the undamped solver the re-solve's task error is at most that of zeroing joint2."""
    q = _near_upper_limit_of_joint2()
    twist = _twist_that_drives(1, q)
    cfg = ControllerConfig(solver=PINV)
    free = fresh(replace(cfg, position_margin=0.0)).update(q, twist)
    zeroed = free.qdot.copy()
    zeroed[1] = 0.0
    x = free.task_command
    err_zeroed = np.linalg.norm(x - PUMA.jacobian(q) @ zeroed) / np.linalg.norm(x)
    out = fresh(cfg).update(q, twist)
    assert out.tracking_error <= err_zeroed + 1e-12
    assert out.tracking_error < err_zeroed  # strictly better for this command


def test_motion_out_of_a_limit_is_allowed():
    """A joint beyond its upper limit may be driven back (not blocked)."""
    q = Q_GENERIC.copy()
    q[1] = PUMA.upper[1] + 0.05
    out = fresh(ControllerConfig(solver=PINV)).update(q, _twist_that_drives(1, q, sign=-1.0))
    assert not out.blocked[1] and out.qdot[1] < 0.0


def test_simulated_push_into_a_limit_never_crosses_it():
    """Integrating 300 cycles of a command into joint2's limit, joint2 never passes it."""
    dt = 0.01  # one cycle at the 2 rad/s limit travels 0.02 rad < the 0.05 rad margin
    ctl = fresh(ControllerConfig(solver=PINV, position_margin=0.05))
    q = Q_GENERIC.copy()
    q[1] = PUMA.upper[1] - 0.3
    for _ in range(300):
        out = ctl.update(q, 0.5 * PUMA.jacobian(q)[:, 1])  # the twist of joint2 at 0.5 rad/s
        q = q + dt * out.qdot
        assert np.all(q <= PUMA.upper + 1e-12) and np.all(q >= PUMA.lower - 1e-12)
    assert q[1] > PUMA.upper[1] - 0.05 - 1e-9  # it did reach the band: the guard was exercised


# ---------------------------------------------------------------- reconfigure


@pytest.mark.parametrize(
    'bad',
    [
        ControllerConfig(velocity_limit_scale=2.0),
        ControllerConfig(velocity_limits=(1.0, 1.0)),
        ControllerConfig(velocity_limits=(1.0, 1.0, 1.0, 1.0, 1.0, 0.0)),
        ControllerConfig(position_margin=-0.1),
        ControllerConfig(max_linear_speed=0.0),
        ControllerConfig(twist_scale_angular=math.nan),
        ControllerConfig(solver=SolverConfig(qdot_max=-1.0)),
        ControllerConfig(solver=SolverConfig(formulation='magic')),
    ],
)
def test_bad_reconfigure_leaves_the_old_config_in_force(bad):
    """A rejected config raises ConfigError and the controller behaves exactly as before."""
    good = ControllerConfig(velocity_limits=(0.2,) * 6)
    ctl, ref = fresh(good), fresh(good)
    twist = np.array([0.2, 0.1, 0.0, 0.0, 0.3, 0.0])
    ctl.update(Q_GENERIC, twist)
    ref.update(Q_GENERIC, twist)
    with pytest.raises(ConfigError):
        ctl.reconfigure(bad)
    assert ctl.config is good
    a, b = ctl.update(Q_GENERIC, twist), ref.update(Q_GENERIC, twist)
    np.testing.assert_array_equal(a.qdot, b.qdot)
    np.testing.assert_array_equal(ctl.velocity_limits, ref.velocity_limits)


def test_good_reconfigure_takes_effect():
    """A valid config is used from the next cycle (here: a tighter limit)."""
    ctl = fresh()
    ctl.reconfigure(ControllerConfig(velocity_limits=(0.01,) * 6))
    out = ctl.update(Q_GENERIC, [0.3, 0, 0, 0, 0, 0])
    assert np.max(np.abs(out.qdot)) == pytest.approx(0.01)


def test_constructor_rejects_a_task_larger_than_the_arm():
    """Six task axes on a two-joint arm is a ConfigError at construction."""
    with pytest.raises(ConfigError):
        TeleopController(PLANAR, ControllerConfig())


# ---------------------------------------------------------------- bad inputs and failures


@pytest.mark.parametrize(
    'q, twist, frame, error',
    [
        (Q_GENERIC, [math.nan, 0, 0, 0, 0, 0], 'base', InputError),
        (Q_GENERIC, [0, 0, 0, 0, 0, math.inf], 'base', InputError),
        (Q_GENERIC, [100.0, 0, 0, 0, 0, 0], 'base', InputError),  # absurd: > 5 m/s
        (Q_GENERIC, [0, 0, 0], 'base', ShapeError),
        (Q_GENERIC, ['a'] * 6, 'base', InputError),
        (Q_GENERIC, [0] * 6, 'world', InputError),
        (np.full(6, math.nan), [0] * 6, 'base', InputError),
        (np.zeros(5), [0] * 6, 'base', ShapeError),
    ],
)
def test_bad_inputs_raise_the_documented_error(q, twist, frame, error):
    """Unusable q, twist or frame raise InputError / ShapeError (the node then sends zeros)."""
    with pytest.raises(error):
        fresh().update(q, twist, frame)


class _BrokenKinematics:
    """Wraps an arm model but returns a Jacobian full of NaN (a broken model or driver)."""

    def __init__(self, kin):
        self._kin = kin

    def __getattr__(self, name):
        return getattr(self._kin, name)

    def forward_and_jacobian(self, q, expressed_in='base'):
        R, p, J = self._kin.forward_and_jacobian(q, expressed_in)
        return R, p, np.full_like(J, math.nan)

    def jacobian(self, q, expressed_in='base'):
        # the cycle asks for the Jacobian alone when the twist is in base axes
        return self.forward_and_jacobian(q, expressed_in)[2]


def test_numerical_failure_gives_zeros_and_says_so():
    """A non-finite intermediate yields all-zero speeds and status NON_FINITE_OUTPUT."""
    out = TeleopController(_BrokenKinematics(PUMA), ControllerConfig()).update(
        Q_GENERIC, [0.1, 0, 0, 0, 0, 0]
    )
    np.testing.assert_array_equal(out.qdot, np.zeros(6))
    assert out.status == Status.NON_FINITE_OUTPUT and 'numerical failure' in out.message


def test_zero_command_gives_zero_speeds():
    """A zero twist gives exactly zero joint speeds and zero tracking error."""
    out = fresh().update(Q_GENERIC, np.zeros(6))
    np.testing.assert_array_equal(out.qdot, np.zeros(6))
    assert out.tracking_error == 0.0


def test_zero_output_is_zero_with_the_given_status():
    """zero_output() returns zeros, no solver step and the status asked for."""
    out = fresh().zero_output(Status.JOINT_STATE_STALE, 'no joint_states for 0.5 s')
    np.testing.assert_array_equal(out.qdot, np.zeros(6))
    assert out.step is None and out.status == Status.JOINT_STATE_STALE
    assert '0.5 s' in out.message


def test_planar_arm_with_a_two_axis_task():
    """The 2-link arm with task (vx, vy) tracks a generic command exactly (undamped)."""
    cfg = ControllerConfig(solver=PINV, task=TaskSpace(('vx', 'vy')))
    out = TeleopController(PLANAR, cfg).update([0.4, 1.1], [0.1, -0.05, 0, 0, 0, 0])
    np.testing.assert_allclose(
        PLANAR.jacobian([0.4, 1.1])[:2] @ out.qdot, [0.1, -0.05], atol=1e-12
    )
    assert out.tracking_error < 1e-12


# ---------------------------------------------------------------- status


def _step(sigma, lam=0.0, alpha=0.0, error=0.1):
    return StepResult(
        qdot=np.zeros(2),
        sigma_min=sigma,
        lam=lam,
        alpha=alpha,
        sigma_eff=sigma,
        tracking_error=error,
        qdot_norm=0.0,
    )


def test_damping_that_costs_no_tracking_is_not_reported_as_a_singularity():
    """Active α with the command tracked exactly (or none) is NO_WARNING, not 'decelerate'."""
    assert classify(_step(0.01, alpha=0.08, error=0.0), 0.02) is Status.NO_WARNING
    assert classify(_step(0.01, alpha=0.08, error=0.005), 0.02) is Status.NO_WARNING
    assert (
        classify(_step(0.01, alpha=0.08, error=0.05), 0.02)
        is Status.DECELERATE_FOR_APPROACHING_SINGULARITY
    )


def test_status_values_agree_with_moveit_servo():
    """Codes shared with MoveIt Servo keep Servo's numbers; own codes start at 10."""
    assert (
        Status.NO_WARNING,
        Status.DECELERATE_FOR_APPROACHING_SINGULARITY,
        Status.HALT_FOR_SINGULARITY,
        Status.DECELERATE_FOR_LEAVING_SINGULARITY,
        Status.JOINT_BOUND,
    ) == (0, 1, 2, 3, 6)
    assert all(
        s >= 10
        for s in Status
        if s.name
        not in (
            'NO_WARNING',
            'DECELERATE_FOR_APPROACHING_SINGULARITY',
            'HALT_FOR_SINGULARITY',
            'DECELERATE_FOR_LEAVING_SINGULARITY',
            'JOINT_BOUND',
        )
    )


def test_classify_direction_follows_sigma_while_damping():
    """Damped and sigma falling -> approaching, rising -> leaving; undamped -> no warning."""
    assert classify(_step(0.01, lam=0.1), 0.02) == Status.DECELERATE_FOR_APPROACHING_SINGULARITY
    assert classify(_step(0.03, alpha=0.1), 0.02) == Status.DECELERATE_FOR_LEAVING_SINGULARITY
    assert classify(_step(0.01), 0.02) == Status.NO_WARNING
    assert classify(_step(0.01, lam=0.1), None) == Status.DECELERATE_FOR_APPROACHING_SINGULARITY


def test_classify_keeps_direction_when_sigma_only_jitters():
    """A change within round-off keeps the previous direction instead of flickering."""
    leaving = Status.DECELERATE_FOR_LEAVING_SINGULARITY
    assert classify(_step(1e-9, lam=0.5), 0.0, previous=leaving) == leaving
    assert classify(_step(0.0, lam=0.5), 1e-9, previous=leaving) == leaving


def test_classify_priorities():
    """Joint bound beats singularity, which beats velocity limiting."""
    s = _step(0.01, lam=0.1)
    assert classify(s, 0.02, blocked_any=True, velocity_scale=0.5) == Status.JOINT_BOUND
    assert classify(s, 0.02, velocity_scale=0.5) == Status.DECELERATE_FOR_APPROACHING_SINGULARITY
    assert classify(_step(0.5), 0.5, velocity_scale=0.5) == Status.VELOCITY_LIMITED


def test_describe_is_readable():
    """describe() names the situation and prints sigma_min and the active damping."""
    text = describe(Status.DECELERATE_FOR_APPROACHING_SINGULARITY, _step(0.012, lam=0.06))
    assert text == 'near singularity (approaching), σ̂_min 0.012, damping λ 0.06'
    assert 'speed scale 0.5' in describe(Status.VELOCITY_LIMITED, _step(0.3), velocity_scale=0.5)


def test_controller_reports_approaching_then_leaving_the_wrist_singularity():
    """Sweeping theta5 towards 0 reads 'approaching', sweeping it back reads 'leaving'."""
    ctl = fresh()
    twist = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.1])
    seen = []
    for theta5 in list(np.linspace(0.3, 0.02, 15)) + list(np.linspace(0.02, 0.3, 15)):
        q = Q_GENERIC.copy()
        q[4] = theta5
        seen.append(ctl.update(q, twist).status)
    assert set(seen[2:14]) == {Status.DECELERATE_FOR_APPROACHING_SINGULARITY}
    assert set(seen[17:]) == {Status.DECELERATE_FOR_LEAVING_SINGULARITY}


@pytest.mark.parametrize(
    'rate_hz, delay_cycles', [(250, 0), (250, 2), (250, 5), (100, 2), (50, 0)]
)
def test_stale_joint_state_and_slow_loops_never_cross_a_limit(rate_hz, delay_cycles):
    """
    Check that joint 5, pushed at 5 rad/s, stays inside its hard limit.

    It does so even when the loop is slow or the controller sees q several cycles late (the
    commands in flight are accounted for).
    """
    kin = ArmKinematics.from_builtin('puma560')
    c = TeleopController(kin, ControllerConfig(position_margin=0.02))
    dt = 1.0 / rate_hz
    q = np.array([0.0, -0.8, 2.2, 0.0, kin.upper[4] - 0.1, 0.0])
    history = [q.copy()] * (delay_cycles + 1)
    worst = -math.inf
    for _ in range(300):
        seen = history[-(delay_cycles + 1)]
        out = c.update(
            seen, [0.0, 0.0, 0.0, 0.0, 5.0, 0.0], 'tip', period=dt, age=dt * delay_cycles
        )
        q = q + out.qdot * dt
        history.append(q.copy())
        worst = max(worst, q[4] - kin.upper[4])
    assert worst <= 0.0, f'joint5 crossed its limit by {worst:.4f} rad'


def test_joint_without_velocity_limit_is_refused():
    """A URDF velocity="0" (or no <limit>) must not mean 'unlimited': ConfigError names it."""
    from singular_filter.core.models import builtin_urdf_path

    xml = builtin_urdf_path('planar_2link').read_text()
    import re

    xml = re.sub(r'velocity="[^"]*"', 'velocity="0"', xml)
    kin = ArmKinematics.from_urdf_string(xml)
    cfg = ControllerConfig(task=TaskSpace.parse('vx,vy'))
    with pytest.raises(ConfigError, match='velocity_limits'):
        TeleopController(kin, cfg)
    TeleopController(kin, replace(cfg, velocity_limits=(1.0, 1.0)))  # explicit limits fix it


# ---------------------------------------------------------------- the trusted cycle


def test_a_cycle_far_from_every_limit_does_no_block_or_cap_work(monkeypatch):
    """
    With no joint near a position limit the cycle skips blocking and travel caps.

    Near one (the elbow at its margin) it still blocks: the skip is the headroom test's
    verdict, not a switch.
    """
    import singular_filter.core.controller as controller_module

    calls = []

    def spy(fn):
        def wrapped(*args):
            calls.append(fn.__name__)
            return fn(*args)

        return wrapped

    for name in ('blocked_checked', 'joint_box'):
        monkeypatch.setattr(controller_module, name, spy(getattr(controller_module, name)))
    ctl = fresh()
    for _ in range(5):
        out = ctl.update(Q_GENERIC, [0.05, 0.0, 0.02, 0.0, 0.1, 0.0], 'base', 0.004)
    assert calls == [] and not out.blocked.any()
    q = Q_GENERIC.copy()
    q[2] = PUMA.upper[2] - 0.01  # inside the 0.02 rad margin of the elbow's upper limit
    out = ctl.update(q, [0.05, 0.0, 0.02, 0.0, 0.1, 0.0], 'base', 0.004)
    assert 'blocked_checked' in calls and 'joint_box' in calls


@pytest.mark.parametrize('period', [0.0, -0.01, math.inf, math.nan])
def test_a_bad_period_is_refused_before_anything_runs(period):
    """A period that is not a finite time > 0 raises ConfigError naming it; the state is kept."""
    ctl = fresh()
    with pytest.raises(ConfigError, match='period'):
        ctl.update(Q_GENERIC, [0.05, 0, 0, 0, 0, 0], 'base', period)
    assert ctl._solver.steps == 0


class _FlakyKinematics(_BrokenKinematics):
    """An arm model whose Jacobian is NaN or Inf in one entry on the cycles listed."""

    def __init__(self, kin, bad_cycles):
        super().__init__(kin)
        self.bad, self.cycle = dict(bad_cycles), 0

    def forward_and_jacobian(self, q, expressed_in='base'):
        R, p, J = self._kin.forward_and_jacobian(q, expressed_in)
        self.cycle += 1
        if self.cycle in self.bad:
            J = J.copy()
            J[1, 2] = self.bad[self.cycle]
        return R, p, J


@pytest.mark.parametrize('formulation', ['filtered', 'pseudoinverse', 'constant'])
def test_a_transient_non_finite_jacobian_gives_zeros_then_the_cycle_recovers(formulation):
    """
    A Jacobian that turns NaN or Inf mid-run gives zeros, and the next good cycle tracks.

    On the trusted path the solver does not check J: the controller's one check after the
    solve catches it, and its estimate is restarted so the fault does not outlive its cycle.
    """
    kin = _FlakyKinematics(PUMA, {6: math.nan, 9: math.inf})
    config = ControllerConfig(solver=SolverConfig(formulation=formulation))
    ctl = TeleopController(kin, config)
    twist = [0.05, 0, 0.02, 0, 0, 0]
    after = []
    for cycle in range(1, 13):
        out = ctl.update(Q_GENERIC, twist, 'base', 0.004)
        if cycle in kin.bad:
            assert out.status == Status.NON_FINITE_OUTPUT and np.all(out.qdot == 0.0)
        else:
            assert np.all(np.isfinite(out.qdot)) and out.status != Status.NON_FINITE_OUTPUT
        if cycle > 9:
            after.append(out.qdot)
    # after the fault, the cycle is that of a controller started afresh at that moment
    twin = fresh(config)
    for qdot in after:
        np.testing.assert_array_equal(twin.update(Q_GENERIC, twist, 'base', 0.004).qdot, qdot)
