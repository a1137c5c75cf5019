"""Tests of singular_filter.core.limit_fit: the joint limits inside the filter."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limit_fit import fit_to_box, inside, uniform_scale
from singular_filter.core.limits import joint_box
from singular_filter.core.presets import derive_arm_defaults


def _near_singular(seed: int, m: int = 6, n: int = 6, sigma: float = 1e-3):
    """J with its smallest singular value set to sigma, its SVD, and a command x."""
    rng = np.random.default_rng(seed)
    U, s, Vt = np.linalg.svd(rng.normal(size=(m, n)), full_matrices=False)
    s[-1] = sigma
    J = (U * s) @ Vt
    return J, U, rng.normal(size=m), rng


def _system(J, U, lam, alpha):
    M = J @ J.T + lam * lam * np.eye(J.shape[0])
    return M + alpha * alpha * np.outer(U[:, -1], U[:, -1])


seeds = st.integers(0, 10_000)


@given(seeds, st.floats(0.05, 50.0), st.floats(0.0, 0.05))
@settings(max_examples=200, deadline=None)
def test_result_lies_in_the_box(seed, limit, lam):
    """Every component of the fitted speeds lies within its joint's bounds."""
    J, U, x, rng = _near_singular(seed)
    lo = -limit * rng.uniform(0.2, 1.0, J.shape[1])
    hi = limit * rng.uniform(0.2, 1.0, J.shape[1])
    fit = fit_to_box(J, x, _system(J, U, lam, 0.0), U[:, ::-1][:, :2], lo, hi)
    assert np.isfinite(fit.qdot).all()
    assert np.all(fit.qdot <= hi * (1 + 1e-12)) and np.all(fit.qdot >= lo * (1 + 1e-12))


@given(seeds, st.floats(0.05, 5.0), st.integers(0, 5))
@settings(max_examples=200, deadline=None)
def test_a_joint_at_its_margin_is_never_turned_into_it(seed, limit, joint):
    """
    A joint with no room one way, moving the other, keeps the arm moving (scale > 0).

    Damping along û changes every joint's speed; were the stuck joint turned towards its
    zero bound, the only uniform factor left would be 0 and the arm would stop.
    """
    J, U, x, _ = _near_singular(seed)
    M = J @ J.T
    free = J.T @ np.linalg.solve(M, x)
    lo, hi = np.full(6, -limit), np.full(6, limit)
    if free[joint] > 0.0:
        lo[joint] = 0.0  # no room downwards; it moves up
    else:
        hi[joint] = 0.0
    fit = fit_to_box(J, x, M, U[:, ::-1][:, :2], lo, hi, free)
    assert fit.scale > 0.0 and np.any(fit.qdot != 0.0)
    assert np.all(fit.qdot <= hi) and np.all(fit.qdot >= lo)


@given(seeds, st.floats(0.0, 0.05), st.floats(0.0, 0.05))
@settings(max_examples=100, deadline=None)
def test_speeds_that_fit_are_the_solution_of_the_system(seed, lam, alpha):
    """Where the solution already fits, the output is J^T M^-1 x, untouched and unscaled."""
    J, U, x, _ = _near_singular(seed, sigma=0.3)
    M = _system(J, U, lam, alpha)
    qdot = J.T @ np.linalg.solve(M, x)
    big = np.full(J.shape[1], 10 * np.abs(qdot).max() + 1.0)
    fit = fit_to_box(J, x, M, U[:, -1:], -big, big)
    np.testing.assert_allclose(fit.qdot, qdot, rtol=1e-12, atol=1e-14)
    assert fit.scale == 1.0 and fit.removed[0] == 0.0


@given(seeds, st.floats(0.2, 0.9))
@settings(max_examples=150, deadline=None)
def test_fitted_speeds_solve_the_system_with_more_damping_along_u(seed, shrink):
    """The fit is J^T (M + delta u u^T)^-1 x for the delta its removed share stands for."""
    J, U, x, _ = _near_singular(seed)
    u = U[:, -1]
    M = _system(J, U, 0.0, 0.0)
    free = J.T @ np.linalg.solve(M, x)
    limit = shrink * np.abs(free).max()
    fit = fit_to_box(J, x, M, u[:, None], -np.full(6, limit), np.full(6, limit))
    if fit.scale < 1.0:
        return  # no damping fits alone: covered by the scaling tests
    w = np.linalg.solve(M, u)
    c = fit.removed[0] / float(u @ w)
    delta = c / (1.0 - c * float(u @ w))
    direct = J.T @ np.linalg.solve(M + delta * np.outer(u, u), x)
    np.testing.assert_allclose(fit.qdot, direct, rtol=1e-8, atol=1e-10 * np.abs(free).max())


@given(seeds, st.floats(0.1, 0.95))
@settings(max_examples=60, deadline=None)
def test_least_damping_that_fits_and_no_scaling_while_damping_can_fit(seed, shrink):
    """
    Against a dense grid of c: the fit takes the smallest feasible c; it scales only if none.

    Grid: c from 0 to c_max in 4001 steps, speeds a + c b evaluated directly from solves of
    M + delta u u^T (an independent reference for the closed form).
    """
    J, U, x, _ = _near_singular(seed)
    u = U[:, -1]
    M = _system(J, U, 0.0, 0.0)
    free = J.T @ np.linalg.solve(M, x)
    lim = np.full(6, shrink * np.abs(free).max())
    fit = fit_to_box(J, x, M, u[:, None], -lim, lim)
    w = np.linalg.solve(M, u)
    c_max = 1.0 / float(u @ w)
    grid = np.linspace(0.0, c_max, 4001)[:-1]
    deltas = grid / (1.0 - grid * float(u @ w))
    speeds = np.array([J.T @ np.linalg.solve(M + d * np.outer(u, u), x) for d in deltas])
    feasible = np.all(np.abs(speeds) <= lim * (1 + 1e-9), axis=1)
    if feasible.any():
        assert fit.scale == 1.0
        first = grid[np.argmax(feasible)]
        step = grid[1]
        assert fit.removed[0] * c_max <= first + step
    else:
        assert fit.scale < 1.0


def test_singular_part_gives_way_before_the_rest():
    """At a near-singular J, a command with a small singular part keeps the rest exactly."""
    J, U, x, _ = _near_singular(3, sigma=1e-4)
    u = U[:, -1]
    x = x - (u @ x) * u + 1e-3 * u  # a tiny singular component
    M = J @ J.T
    free = J.T @ np.linalg.solve(M, x)
    regular = J.T @ np.linalg.solve(M, x - (u @ x) * u)
    lim = np.full(6, 1.5 * np.abs(regular).max())
    assert not inside(free, -lim, lim)
    fit = fit_to_box(J, x, M, u[:, None], -lim, lim)
    assert fit.scale == 1.0
    achieved = J @ fit.qdot
    rest = x - (u @ x) * u
    np.testing.assert_allclose(achieved - (u @ achieved) * u, rest, atol=1e-9)


def test_uniform_scale_is_the_largest_that_fits():
    """Scaling by the returned factor touches a bound; any larger factor leaves the box."""
    qdot = np.array([2.0, -3.0, 0.5])
    lo, hi = np.array([-1.0, -1.5, -1.0]), np.array([1.0, 1.0, 1.0])
    s = uniform_scale(qdot, lo, hi)
    assert inside(s * qdot, lo, hi)
    assert not inside(s * (1 + 1e-9) * qdot, lo, hi)


def test_joint_box_caps_travel_towards_each_limit():
    """The box allows at most the distance to the margin band within the horizon, per side."""
    limits = np.array([2.0, 2.0, 2.0])
    q = np.array([0.9, -0.9, 0.0])
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)
    cont = np.array([False, False, True])
    lo, hi = joint_box(limits, q, lower, upper, 0.05, 0.1, cont)
    np.testing.assert_allclose(hi, [0.5, 2.0, 2.0])
    np.testing.assert_allclose(lo, [-2.0, -0.5, -2.0])


# ------------------------------------------------------------- in the controller, closed loop

_PUMA = ArmKinematics.from_builtin('puma560')
_DERIVED = derive_arm_defaults(_PUMA)
_TASK = _DERIVED.task(('vx', 'vy', 'vz', 'wx', 'wy', 'wz'))
_SINGULAR_POSES = [
    np.array([0.0, -0.8, 2.2, 0.3, 0.0, -0.2]),  # wrist: θ5 = 0
    np.array([0.2, -0.6, math.pi / 2, 0.1, 0.7, 0.0]),  # elbow stretched: θ3 = π/2
    np.array([0.0, -0.785, 2.356, 0.0, 0.524, 0.0]),  # the demo's start
]
_twists = arrays(float, 6, elements=st.floats(-0.3, 0.3))


@given(
    st.sampled_from(range(len(_SINGULAR_POSES))),
    st.lists(st.tuples(_twists, st.integers(1, 25)), min_size=1, max_size=6),
    st.floats(0.2, 1.0),
)
@settings(max_examples=40, deadline=None)
def test_every_limit_and_the_bound_hold_at_every_cycle(pose, segments, limit_scale):
    """
    Switching commands from singular poses: each cycle's speeds fit the box and the bound.

    The box is the velocity limits in force and the travel left to each position margin over
    the period; the bound is ‖θ̇‖ ≤ θ̇_max ‖x‖. The joints integrate what is sent.
    """
    period = 0.004
    cfg = ControllerConfig(
        solver=_DERIVED.solver_config(), task=_TASK, velocity_limit_scale=limit_scale
    )
    ctl = TeleopController(_PUMA, cfg)
    q = _SINGULAR_POSES[pose].copy()
    for twist, cycles in segments:
        for _ in range(cycles):
            out = ctl.update(q, twist, 'base', period)
            qdot = out.qdot
            assert np.isfinite(qdot).all()
            lo, hi = joint_box(
                ctl.velocity_limits, q, _PUMA.lower, _PUMA.upper, cfg.position_margin,
                period, _PUMA.continuous,
            )
            tol = 1e-12 * ctl.velocity_limits
            assert np.all(qdot <= hi + tol) and np.all(qdot >= lo - tol)
            assert np.all(np.abs(qdot) <= ctl.velocity_limits + tol)
            x_norm = np.linalg.norm(out.task_command)
            assert np.linalg.norm(qdot) <= cfg.solver.qdot_max * x_norm * (1 + 1e-9) + 1e-15
            q = q + period * qdot
