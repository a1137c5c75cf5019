"""The k-direction estimate: Rayleigh-Ritz subspace iteration, the k = 1 paper path, cost."""

import math

from jacobians import orthogonal
import numpy as np
import pytest
from singular_filter.core import solver as solver_module
from singular_filter.core.damping import joint_speed_lambda
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.core.subspace import ritz_update, subspace_alignment


def rotating(t, rate, s, U0, V0):
    """J(t) with its last two left singular vectors rotated by rate·t."""
    m = len(s)
    R = np.eye(m)
    c, sn = math.cos(rate * t), math.sin(rate * t)
    last2 = slice(m - 2, m)
    R[last2, last2] = [[c, -sn], [sn, c]]
    return (R @ U0) @ np.diag(s) @ V0[:, :m].T


class PaperReference:
    """
    The 1988 scheme written out from the equations, one direction, for comparison.

    Eq. 27 factor with α, λ from the last estimate; eq. 25/26 update of σ̂ and û; eq. 32-34
    for σ_o; eq. 35 for σ_eff; α from eq. 14 (or per command); optional same-cycle correction.
    """

    def __init__(self, qdot_max, alpha_law, correct):
        self.qm, self.law, self.correct = qdot_max, alpha_law, correct
        self.cap = 1.0 / (2.0 * qdot_max)
        self.u = None

    def damping(self, x):
        xs = abs(self.u @ x)
        xn = np.linalg.norm(x)
        xo = math.sqrt(max(xn * xn - xs * xs, 0.0))
        budget = self.qm if self.law == 'joint_speed' else self.qm * max(xn / xs, 1.0)
        alpha = joint_speed_lambda(self.sigma, budget, self.cap)
        inv = sum((p / s) ** 2 for p, s in ((xs, self.sigma), (xo, self.sigma_o)) if p > 1e-12)
        sigma_eff = xn / math.sqrt(inv) if inv > 0 else math.inf
        return joint_speed_lambda(sigma_eff, self.qm, self.cap), alpha

    def step(self, J, x):
        if self.u is None:
            U, s, _ = np.linalg.svd(J)
            self.u, self.sigma = U[:, -1], s[-1]
            c = U[:, :-1].T @ x
            self.sigma_o = np.linalg.norm(c) / np.linalg.norm(c / s[:-1])
        lam, alpha = self.damping(x)
        A = J @ J.T + lam**2 * np.eye(len(x)) + alpha**2 * np.outer(self.u, self.u)
        z, up = np.linalg.solve(A, np.column_stack([x, self.u])).T
        xs = self.u * (self.u @ x)
        self.sigma = math.sqrt(max(1 / np.linalg.norm(up) - alpha**2 - lam**2, 0.0))
        self.u = up / np.linalg.norm(up)
        zo = np.linalg.norm(z - xs * np.linalg.norm(up))
        so2 = np.linalg.norm(x - xs) / zo - lam**2
        self.sigma_o = max(math.sqrt(max(so2, 0.0)), self.sigma)
        if self.correct:
            lam2, alpha2 = self.damping(x)
            if lam2 > lam * (1 + 1e-9) or alpha2 > alpha * (1 + 1e-9):
                lam, alpha = max(lam, lam2), max(alpha, alpha2)
                A = J @ J.T + lam**2 * np.eye(len(x)) + alpha**2 * np.outer(self.u, self.u)
                z = np.linalg.solve(A, x)
        return J.T @ z


@pytest.mark.parametrize('alpha_law', ['joint_speed', 'command'])
@pytest.mark.parametrize('correct', [False, True])
def test_one_direction_paper_path_is_the_1988_scheme(alpha_law, correct):
    """K = 1 with eq. 25 (SolverConfig.paper) gives the scheme of the equations, step by step."""
    rng = np.random.default_rng(4)
    U0, V0 = orthogonal(rng, 5), orthogonal(rng, 6)
    qdot_max = 4.0
    ref = PaperReference(qdot_max, alpha_law, correct)
    solver = Solver(
        SolverConfig.paper(qdot_max=qdot_max, alpha_law=alpha_law, same_cycle_correction=correct)
    )
    for t in range(120):
        s = np.array([2.0, 1.5, 1.0, 0.5, 0.12 + 0.1 * math.sin(0.05 * t)])
        J = rotating(t, 0.01, s, U0, V0)
        x = rng.normal(size=5)
        got, want = solver.step(J, x).qdot, ref.step(J, x)
        assert np.allclose(got, want, rtol=1e-7, atol=1e-10 * np.linalg.norm(want)), t


def test_ritz_update_gives_orthonormal_vectors_that_diagonalise_jjt():
    """Ûᵀ Û = I and Ûᵀ J Jᵀ Û = diag(σ̂²), ascending: the Rayleigh-Ritz conditions."""
    rng = np.random.default_rng(6)
    for k in (1, 2, 3):
        J = rng.normal(size=(6, 7))
        JJt = J @ J.T
        U, sig = ritz_update(JJt, rng.normal(size=(6, k)))
        assert np.allclose(U.T @ U, np.eye(k), atol=1e-12)
        assert np.allclose(U.T @ JJt @ U, np.diag(sig**2), atol=1e-10 * np.trace(JJt))
        assert np.all(np.diff(sig) >= 0)


def test_full_subspace_gives_the_exact_singular_values():
    """With k = m the subspace is the whole space: σ̂ are the exact singular values of J."""
    rng = np.random.default_rng(9)
    solver = Solver(SolverConfig(directions=2, qdot_max=1.0))
    for _ in range(5):
        J = rng.normal(size=(2, 3))
        r = solver.step(J, rng.normal(size=2))
        assert np.allclose(r.sigma_hat, np.sort(np.linalg.svd(J, compute_uv=False)), rtol=1e-9)


def crossing_run(k):
    """Two small σ that cross twice far below λ; return the worst late alignment ‖Ûᵀu_m‖."""
    rng = np.random.default_rng(12)
    U0, V0 = orthogonal(rng, 6), orthogonal(rng, 6)
    solver = Solver(SolverConfig(qdot_max=6.25, directions=k, compute_reference=True))
    worst = 1.0
    for t in range(300):
        a = 0.005 + 0.003 * math.sin(0.02 * t)
        b = 0.005 - 0.003 * math.sin(0.02 * t)
        s = np.array([2.0, 1.5, 1.0, 0.7, max(a, b), min(a, b)])
        # swap which vector carries the minimum at each crossing: the hard case
        order = [0, 1, 2, 3, 4, 5] if a >= b else [0, 1, 2, 3, 5, 4]
        J = (U0[:, order] * s) @ V0.T
        r = solver.step(J, rng.normal(size=6))
        if t > 100:
            worst = min(worst, r.alignment)
    return worst


def test_two_directions_keep_the_minimum_through_crossings_where_one_loses_it():
    """K = 2 keeps ‖Ûᵀu_m‖ ≈ 1 while σ5 and σ6 cross far below the damping; k = 1 cannot."""
    assert crossing_run(2) >= 0.99
    assert crossing_run(1) < 0.9


def test_steady_state_takes_no_svd_and_one_factorisation(monkeypatch):
    """After the first step: no SVD, one Cholesky factorisation per cycle on a smooth path."""
    rng = np.random.default_rng(13)
    U0, V0 = orthogonal(rng, 6), orthogonal(rng, 6)
    solver = Solver(SolverConfig(qdot_max=6.25))
    s = np.array([2.0, 1.5, 1.0, 0.7, 0.5, 0.4])
    solver.step(rotating(0, 1e-3, s, U0, V0), rng.normal(size=6))
    calls = []
    real = solver_module.dpotrf

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    def no_svd(*args, **kwargs):
        raise AssertionError('SVD in the steady state')

    monkeypatch.setattr(solver_module, 'dpotrf', counting)
    monkeypatch.setattr(solver_module.np.linalg, 'svd', no_svd)
    for t in range(1, 50):
        r = solver.step(rotating(t, 1e-3, s, U0, V0), rng.normal(size=6))
        assert r.factorisations == 1
    assert len(calls) == 49 and solver.factorisations == 50


def test_alignment_is_the_part_of_u_min_inside_the_subspace():
    """‖Ûᵀu‖ is 1 inside the span, 0 orthogonal to it, |ûᵀu| for one column."""
    U = np.eye(4)[:, :2]
    assert subspace_alignment(U, np.array([0.6, 0.8, 0, 0])) == pytest.approx(1.0)
    assert subspace_alignment(U, np.array([0, 0, 1.0, 0])) == 0.0
    assert subspace_alignment(U[:, :1], np.array([0.6, 0.8, 0, 0])) == pytest.approx(0.6)
