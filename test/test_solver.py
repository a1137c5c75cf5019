"""Properties of the filtered damped least-squares solver on Jacobians U diag(σ) Vᵀ."""

import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from jacobians import Built, jacobians, orthogonal, unit_vectors
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.solver import FORMULATIONS, Solver, SolverConfig

SETTINGS = {
    'max_examples': 150,
    'derandomize': True,
    'deadline': None,
    'suppress_health_check': [HealthCheck.too_slow],
}
qdot_maxes = st.floats(0.05, 20.0)


def dls_reference(b: Built, x, lam, alphas=()):
    """Eq. 8 / 28 from the exact SVD: gain σ/(σ²+λ²) per direction, +αᵢ² on the i-th last."""
    xi = b.U.T @ x
    damp = np.full(b.m, lam * lam)
    for i, alpha in enumerate(alphas):
        damp[b.m - 1 - i] += alpha * alpha
    gains = np.divide(b.s, b.s**2 + damp, out=np.zeros(b.m), where=(b.s**2 + damp) > 0)
    return b.V[:, : b.m] @ (gains * xi)


@settings(**SETTINGS)
@given(
    jacobians(), st.data(), qdot_maxes, st.sampled_from(['constant', 'variable', 'variable_exact'])
)
def test_dls_solution_satisfies_normal_equations(b, data, qdot_max, formulation):
    """(JᵀJ + λ²I) θ̇ = Jᵀẋ holds for the λ the solver reports (eq. 4)."""
    x = data.draw(unit_vectors(b.m))
    r = Solver(SolverConfig(formulation=formulation, qdot_max=qdot_max)).step(b.J, x)
    lhs = (b.J.T @ b.J + r.lam**2 * np.eye(b.n)) @ r.qdot
    scale = max(1.0, np.linalg.norm(b.J) ** 2) * max(1.0, np.linalg.norm(r.qdot))
    assert np.linalg.norm(lhs - b.J.T @ x) <= 1e-9 * scale


@settings(**SETTINGS)
@given(jacobians(allow_singular=False), st.data())
def test_undamped_full_rank_equals_least_squares(b, data):
    """With λ = 0 (σ_min ≥ 1/θ̇_max) and full rank, θ̇ is the minimum-norm least-squares one."""
    x = data.draw(unit_vectors(b.m))
    qdot_max = 2.0 / b.s[-1]
    for formulation in ('variable', 'filtered', 'variable_exact', 'filtered_exact'):
        r = Solver(SolverConfig(formulation=formulation, qdot_max=qdot_max)).step(b.J, x)
        assert r.lam == 0.0
        ref = np.linalg.lstsq(b.J, x, rcond=None)[0]
        # Forming J Jᵀ squares the condition number: the attainable accuracy is κ² ε.
        tol = 1e-14 * (b.s[0] / b.s[-1]) ** 2 + 1e-12
        assert np.linalg.norm(r.qdot - ref) <= tol * np.linalg.norm(ref)


@settings(**SETTINGS)
@given(
    jacobians(),
    st.data(),
    qdot_maxes,
    st.sampled_from(['constant', 'variable_exact', 'filtered_exact']),
)
def test_joint_speed_bound_holds_for_unit_commands(b, data, qdot_max, formulation):
    """‖θ̇‖ ≤ θ̇_max for every unit command with λ from eq. 10 (constant) or eq. 14 (exact σ)."""
    x = data.draw(unit_vectors(b.m))
    r = Solver(SolverConfig(formulation=formulation, qdot_max=qdot_max)).step(b.J, x)
    assert r.qdot_norm <= qdot_max * (1 + 1e-9)


@settings(**SETTINGS)
@given(jacobians(), st.data(), qdot_maxes)
def test_constant_damping_matches_svd_reference(b, data, qdot_max):
    """Cholesky eq. 19-21 gives the same θ̇ as the SVD form of eq. 8."""
    x = data.draw(unit_vectors(b.m))
    r = Solver(SolverConfig(formulation='constant', qdot_max=qdot_max)).step(b.J, x)
    assert np.allclose(r.qdot, dls_reference(b, x, r.lam), atol=1e-9 * max(1, r.qdot_norm))


@settings(**SETTINGS)
@given(jacobians(max_zeros=1), st.data(), qdot_maxes)
def test_exact_filtering_matches_eq28_and_damps_only_singular_direction(b, data, qdot_max):
    """With Û exact, filtering is eq. 28: each αᵢ changes θ̇ only along its vᵢ, the rest is DLS."""
    x = data.draw(unit_vectors(b.m))
    k = data.draw(st.integers(1, 3))
    cfg = SolverConfig(formulation='filtered_exact', qdot_max=qdot_max, directions=k)
    r = Solver(cfg).step(b.J, x)
    if r.guarded:
        return  # the guard added λ after the law: eq. 28 with the law's α no longer applies
    ref = dls_reference(b, x, r.lam, r.alphas)
    assert np.allclose(r.qdot, ref, atol=1e-8 * max(1, r.qdot_norm))
    plain = dls_reference(b, x, r.lam)
    first = max(b.m - k, 0)
    Vk = b.V[:, list(range(first, b.m))]
    diff = r.qdot - plain
    assert np.linalg.norm(diff - Vk @ (Vk.T @ diff)) <= 1e-8 * max(1, r.qdot_norm)


@settings(**SETTINGS)
@given(jacobians(min_m=2, allow_singular=False), st.data(), qdot_maxes)
def test_filtering_tracks_commands_orthogonal_to_u_exactly(b, data, qdot_max):
    """A command orthogonal to u_m, on a well-conditioned remainder, is tracked with λ = 0."""
    coeffs = np.array(data.draw(st.lists(st.floats(-1, 1), min_size=b.m - 1, max_size=b.m - 1)))
    if np.linalg.norm(coeffs) < 1e-3:
        coeffs[0] = 1.0
    x = b.U[:, :-1] @ coeffs
    x /= np.linalg.norm(x)
    qdot_max = max(qdot_max, 2.0 / b.s[-2])  # the non-singular directions need no damping
    r = Solver(SolverConfig(formulation='filtered_exact', qdot_max=qdot_max)).step(b.J, x)
    assert r.lam == 0.0
    assert r.tracking_error <= 1e-14 * (b.s[0] / b.s[-2]) ** 2 + 1e-12  # κ² ε of J Jᵀ


def rotating_jacobian(t, rate, s, U0, V0):
    """J(t) = R(t) U0 diag(s) V0ᵀ: the output singular vectors rotate at `rate` rad per step."""
    m = len(s)
    c, sn = math.cos(rate * t), math.sin(rate * t)
    R = np.eye(m)
    last2 = slice(m - 2, m)
    R[last2, last2] = [[c, -sn], [sn, c]]  # mixes u_{m-1} and u_m: the hardest rotation
    return Built(R @ U0, s, V0, len(V0))


@pytest.mark.parametrize('formulation', ['variable', 'filtered'])
@pytest.mark.parametrize('rate', [1e-3, 1e-2])
def test_estimate_tracks_slowly_rotating_minimum_singular_vector(formulation, rate):
    """σ̂ and û follow σ_min and u_m of a Jacobian whose singular vectors rotate slowly."""
    rng = np.random.default_rng(7)
    m = 6
    U0, V0 = orthogonal(rng, m), orthogonal(rng, m)
    qdot_max = 5.0
    solver = Solver(
        SolverConfig(formulation=formulation, qdot_max=qdot_max, compute_reference=True)
    )
    worst_align, worst_rel = 1.0, 0.0
    for t in range(400):
        sigma_min = 0.02 + 0.015 * math.sin(0.03 * t)  # σ_min itself moves too
        s = np.array([3.0, 2.0, 1.5, 1.0, 0.6, sigma_min])
        b = rotating_jacobian(t, rate, s, U0, V0)
        r = solver.step(b.J, rng.normal(size=m))
        if t >= 20:
            worst_align = min(worst_align, r.alignment)
            worst_rel = max(worst_rel, abs(r.sigma_min - b.s[-1]) / b.s[-1])
    assert worst_align > 0.999
    assert worst_rel < 0.05


def test_estimate_starts_from_exact_svd():
    """The first step initialises û from the exact SVD, so the first alignment is 1."""
    rng = np.random.default_rng(3)
    b = Built(orthogonal(rng, 4), np.array([2.0, 1.0, 0.5, 0.1]), orthogonal(rng, 5), 5)
    solver = Solver(SolverConfig(formulation='filtered', qdot_max=2.0, compute_reference=True))
    r = solver.step(b.J, rng.normal(size=4))
    assert r.alignment == pytest.approx(1.0, abs=1e-12)
    assert r.sigma_min == pytest.approx(0.1, rel=1e-9)


@settings(**SETTINGS)
@given(
    jacobians(max_m=6),
    st.data(),
    qdot_maxes,
    st.sampled_from(FORMULATIONS),
    st.booleans(),
    st.floats(1e-6, 1e3),
)
def test_no_finite_input_gives_non_finite_output(b, data, qdot_max, formulation, zero_cmd, scale):
    """Exactly singular J, zero commands and wide scales never give NaN or Inf, over many steps."""
    solver = Solver(
        SolverConfig(
            formulation=formulation,
            qdot_max=qdot_max,
            same_cycle_correction=data.draw(st.booleans()),
        )
    )
    J = b.J * scale
    for k in range(4):
        x = np.zeros(b.m) if (zero_cmd and k % 2 == 0) else data.draw(unit_vectors(b.m)) * scale
        r = solver.step(J, x)
        values = [r.sigma_min, r.lam, r.alpha, r.tracking_error, r.qdot_norm]
        assert np.all(np.isfinite(r.qdot)) and all(math.isfinite(v) for v in values)


def test_exact_singularity_with_no_damping_falls_back():
    """λ = α = 0 at an exactly singular J makes Cholesky fail; the step is re-solved with λ_max."""
    J = np.diag([1.0, 0.0])
    solver = Solver(SolverConfig(formulation='variable', qdot_max=0.5, lambda_max=0.0))
    r = solver.step(J, np.array([1.0, 1.0]))
    assert r.fallback and np.all(np.isfinite(r.qdot)) and r.lam > 0.0


def test_zero_jacobian_gives_zero_motion():
    """J = 0 (no joint moves the tip) gives θ̇ = 0 for every formulation."""
    for formulation in FORMULATIONS:
        r = Solver(SolverConfig(formulation=formulation)).step(np.zeros((3, 4)), np.ones(3))
        assert np.all(r.qdot == 0.0) and r.tracking_error == pytest.approx(1.0)


def test_same_cycle_correction_restores_bound_after_sudden_drop():
    """A σ_min that collapses between two cycles breaks the bound unless the step re-factors."""
    rng = np.random.default_rng(5)
    U, V = orthogonal(rng, 3), orthogonal(rng, 3)
    before = Built(U, np.array([2.0, 1.0, 1.0]), V, 3)
    after = Built(U, np.array([2.0, 1.0, 1e-3]), V, 3)
    x = U[:, -1]
    speeds = {}
    for correct, guard in ((False, False), (True, False), (False, True)):
        solver = Solver(
            SolverConfig(
                formulation='variable',
                qdot_max=1.0,
                same_cycle_correction=correct,
                bound_guard=guard,
            )
        )
        solver.step(before.J, x)
        speeds[correct, guard] = solver.step(after.J, x).qdot_norm
    assert speeds[False, False] > 1.0  # one cycle of lag: the paper's scheme overshoots
    assert speeds[True, False] <= 1.0 + 1e-9  # the correction keeps the bound
    assert speeds[False, True] <= 1.0 + 1e-9  # and so does the guard, the default


def test_redundant_arm_uses_m_by_m_form():
    """M < n works and satisfies the defining equation θ̇ = Jᵀ(JJᵀ+λ²I)⁻¹ẋ (eq. 19)."""
    rng = np.random.default_rng(11)
    J = rng.normal(size=(3, 7))
    x = rng.normal(size=3)
    r = Solver(SolverConfig(formulation='constant', qdot_max=1.0)).step(J, x)
    ref = J.T @ np.linalg.solve(J @ J.T + r.lam**2 * np.eye(3), x)
    assert np.allclose(r.qdot, ref)


def test_over_determined_task_is_refused_with_the_fix():
    """M > n raises ConfigError telling the user to select task axes."""
    with pytest.raises(ConfigError, match='select at most 2 task axes'):
        Solver().step(np.ones((3, 2)), np.ones(3))


@pytest.mark.parametrize(
    'J, x, err',
    [
        (np.ones(3), np.ones(3), ShapeError),
        (np.ones((2, 3)), np.ones(3), ShapeError),
        (np.full((2, 3), np.nan), np.ones(2), InputError),
        (np.ones((2, 3)), np.array([np.inf, 0.0]), InputError),
    ],
)
def test_bad_inputs_raise_specific_errors(J, x, err):
    """Wrong shapes raise ShapeError and non-finite entries InputError, never a NaN output."""
    with pytest.raises(err):
        Solver().step(J, x)


@pytest.mark.parametrize(
    'field, value',
    [
        ('formulation', 'svd'),
        ('alpha_law', 'x'),
        ('estimator', 'x'),
        ('qdot_max', -1.0),
        ('alpha_max', -1.0),
        ('pinv_rcond', 0.0),
    ],
)
def test_invalid_config_is_refused_by_name(field, value):
    """SolverConfig.validate names the offending field."""
    with pytest.raises(ConfigError, match=field):
        SolverConfig(**{field: value}).validate()


def test_rayleigh_estimate_is_never_above_norm_estimate():
    """The Rayleigh-quotient estimate of σ_min is ≤ the eq. 25 estimate (Cauchy-Schwarz)."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        b = Built(
            orthogonal(rng, 4), np.sort(rng.uniform(0.01, 2, 4))[::-1], orthogonal(rng, 4), 4
        )
        u0 = rng.normal(size=4)
        est = {}
        for estimator in ('norm', 'rayleigh'):
            solver = Solver(
                SolverConfig(
                    formulation='variable', qdot_max=1.0, estimator=estimator, directions=1
                )
            )
            solver.step(b.J, np.ones(4))
            solver._estimate.U = (u0 / np.linalg.norm(u0))[:, None]  # same imperfect û for both
            est[estimator] = solver.step(b.J, np.ones(4)).sigma_min
        assert est['rayleigh'] <= est['norm'] + 1e-12


@pytest.mark.parametrize('scale', [1e-170, 1e-160, 1e-300, 1e150])
@pytest.mark.parametrize('alpha_law', ['joint_speed', 'constant', 'command'])
def test_tiny_and_huge_commands_stay_finite(scale, alpha_law):
    """Commands whose squared norm under- or overflows never raise or give NaN (fuzzing found)."""
    rng = np.random.default_rng(4)
    b = Built(orthogonal(rng, 6), np.array([2.0, 1.5, 1.0, 0.5, 0.1, 0.01]), orthogonal(rng, 6), 6)
    solver = Solver(
        SolverConfig(
            formulation='filtered', qdot_max=6.25, alpha_law=alpha_law, same_cycle_correction=True
        )
    )
    for _ in range(3):
        r = solver.step(b.J, rng.normal(size=6) * scale)
        assert np.all(np.isfinite(r.qdot)) and math.isfinite(r.lam) and math.isfinite(r.alpha)


def test_switching_formulation_reinitialises_the_estimate():
    """
    Switching back to filtering after the pseudoinverse starts from an exact SVD.

    The estimate is not a stale û from another Jacobian, so the first filtered step keeps
    the bound.
    """
    rng = np.random.default_rng(8)
    a = Built(orthogonal(rng, 6), np.array([2.0, 1.5, 1.0, 0.8, 0.5, 0.4]), orthogonal(rng, 6), 6)
    b = Built(orthogonal(rng, 6), np.array([2.0, 1.5, 1.0, 0.8, 0.5, 1e-4]), orthogonal(rng, 6), 6)
    filtered = SolverConfig(formulation='filtered', qdot_max=1.0)
    solver = Solver(filtered)
    solver.step(a.J, rng.normal(size=6))
    solver.reconfigure(SolverConfig(formulation='pseudoinverse', qdot_max=1.0))
    solver.step(b.J, rng.normal(size=6))
    solver.reconfigure(filtered)
    x = b.U[:, -1]
    assert solver.step(b.J, x).qdot_norm <= 1.0 + 1e-9


def test_step_trusted_is_step_without_the_checks():
    """step_trusted(J, x, ‖x‖) returns what step(J, x) returns, for a twin solver."""
    rng = np.random.default_rng(12)
    checked, trusted = Solver(), Solver()
    b = Built(orthogonal(rng, 6), np.array([2.0, 1.5, 1.0, 0.5, 0.1, 1e-3]), orthogonal(rng, 6), 6)
    for _ in range(20):
        x = rng.normal(size=6)
        a = checked.step(b.J, x)
        t = trusted.step_trusted(b.J, x, float(np.linalg.norm(x)))
        np.testing.assert_array_equal(a.qdot, t.qdot)
        assert (a.lam, a.alpha, a.factorisations) == (t.lam, t.alpha, t.factorisations)


@pytest.mark.parametrize('formulation', FORMULATIONS)
@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_a_non_finite_jacobian_on_the_trusted_path_is_flagged(formulation, bad):
    """
    Unchecked NaN/Inf in J (a broken model) never passes as a finite answer.

    The trusted step raises LinAlgError or returns a non-finite ‖θ̇‖, the one flag the
    controller checks; after `reset` the next step is finite again.
    """
    rng = np.random.default_rng(13)
    b = Built(orthogonal(rng, 6), np.array([2.0, 1.5, 1.0, 0.5, 0.1, 1e-3]), orthogonal(rng, 6), 6)
    solver = Solver(SolverConfig(formulation=formulation))
    solver.step(b.J, np.ones(6))  # a warm estimate: the steady-state path
    J = b.J.copy()
    J[2, 3] = bad
    try:
        with np.errstate(all='ignore'):
            r = solver.step_trusted(J, np.ones(6), math.sqrt(6.0))
    except np.linalg.LinAlgError:
        pass
    else:
        assert not math.isfinite(r.qdot_norm)
    solver.reset()
    assert np.all(np.isfinite(solver.step(b.J, np.ones(6)).qdot))


def test_a_config_is_validated_once_however_many_layers_ask(monkeypatch):
    """The controller, its two solvers and a reconfigure check each new SolverConfig once."""
    import singular_filter.core.solver as solver_module
    from singular_filter.core.controller import ControllerConfig, TeleopController
    from singular_filter.core.kinematics import ArmKinematics

    checks = []
    real = solver_module.check_law_settings
    monkeypatch.setattr(
        solver_module, 'check_law_settings', lambda *a: checks.append(a) or real(*a)
    )
    ctl = TeleopController(
        ArmKinematics.from_builtin('puma560'), ControllerConfig(solver=SolverConfig(qdot_max=3.0))
    )
    assert len(checks) == 1
    ctl.reconfigure(ControllerConfig(solver=SolverConfig(qdot_max=4.0)))
    assert len(checks) == 2
    with pytest.raises(ConfigError):
        ctl.reconfigure(ControllerConfig(solver=SolverConfig(qdot_max=-1.0)))
    with pytest.raises(ConfigError):  # a refused config stays refused: never cached as valid
        SolverConfig(qdot_max=-1.0).validate()


def test_cholesky_solve_satisfies_eq27_with_its_buffers_reused_across_sizes():
    """
    [z, W] from the reused buffers solve A [z, W] = [ẋ, Û] (eq. 22, 27), size after size.

    The buffers are kept between calls and reallocated when m or k changes; the views
    returned by one call must hold the solution of that call, not of a previous one.
    """
    from singular_filter.core.damping_choice import Damping
    from singular_filter.core.solver import CholeskySolve

    rng = np.random.default_rng(21)
    chol = CholeskySolve()
    for m, k, lam, alphas in [
        (6, 2, 0.0, [0.0, 0.0]),
        (6, 2, 0.05, [0.3, 0.0]),
        (3, 1, 0.0, [0.2]),
        (6, 3, 0.01, [0.1, 0.2, 0.0]),
        (6, 3, 0.0, [0.0, 0.0, 0.0]),
    ]:
        J = rng.normal(size=(m, m + 1))
        x = rng.normal(size=m)
        U = np.linalg.qr(rng.normal(size=(m, k)))[0]
        a = np.array(alphas)
        A = J @ J.T + lam**2 * np.eye(m) + (U * a**2) @ U.T
        z, W = chol.solve(J @ J.T, x, U, Damping(lam, a, math.nan, bool(a.any())), True)
        np.testing.assert_allclose(A @ z, x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(A @ W, U, rtol=1e-10, atol=1e-12)
        z_only, none = chol.solve(J @ J.T, x, U, Damping(lam, a, math.nan, bool(a.any())), False)
        assert none is None
        np.testing.assert_allclose(A @ z_only, x, rtol=1e-10, atol=1e-12)


def test_system_solves_with_the_factor_of_the_steps_own_system():
    """
    `Solver.system` solves A z = b, A = J Jᵀ + λ²I + Σ αᵢ²ûᵢûᵢᵀ of the step just taken.

    λ, αᵢ as the step reports them, Û the estimate it damped (the one before its update; after
    it where the guard factored again); Jᵀ A⁻¹ ẋ is the step's own θ̇. A rotating Jacobian
    near a singularity, so that the estimate moves and the filter damps.
    """
    rng = np.random.default_rng(17)
    m = 6
    U0, V0 = orthogonal(rng, m), orthogonal(rng, 7)
    solver = Solver(SolverConfig(qdot_max=20.0))
    damped = 0
    for t in range(200):
        s = np.array([3.0, 2.0, 1.5, 1.0, 0.6, 0.002 + 0.03 * abs(math.sin(0.05 * t))])
        b = rotating_jacobian(t, 0.02, s, U0, V0)
        J = b.J
        x = rng.normal(size=m) * 0.1
        before = solver.subspace
        r = solver.step(J, x)
        system = solver.system
        assert system is not None and system.factored
        if before is None:
            continue  # the first step's estimate comes from the SVD it takes
        U = solver.subspace if r.guarded else before
        A = J @ J.T + r.lam**2 * np.eye(m) + (U * r.alphas**2) @ U.T
        rhs = rng.normal(size=m)
        z = system.again(rhs)
        # a backward-stable solve: the residual is round-off of ‖A‖‖z‖, whatever cond(A)
        assert np.linalg.norm(A @ z - rhs) <= 1e-13 * np.linalg.norm(A, 2) * np.linalg.norm(z)
        same = J.T @ system.again(x)
        assert np.linalg.norm(same - r.qdot) <= 1e-12 * np.linalg.norm(r.qdot)
        damped += bool(np.count_nonzero(r.alphas))
    assert damped > 20


def test_system_is_none_where_nothing_was_factored_and_the_fallbacks():
    """The pseudoinverse factors nothing; a factorisation that fell back keeps its λ."""
    pinv = Solver(SolverConfig(formulation='pseudoinverse'))
    pinv.step(np.eye(2), np.ones(2))
    assert pinv.system is None
    J = np.diag([1.0, 0.0])
    solver = Solver(SolverConfig(formulation='variable', qdot_max=0.5, lambda_max=0.0))
    assert solver.system is None  # no step yet
    r = solver.step(J, np.array([1.0, 1.0]))
    assert r.fallback
    A = J @ J.T + r.lam**2 * np.eye(2)
    np.testing.assert_allclose(A @ solver.system.again(np.array([0.3, -2.0])), [0.3, -2.0])
