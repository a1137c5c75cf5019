"""
The joint-speed bound ‖θ̇‖ ≤ joint_speed_bound·‖ẋ‖ at every step, at default settings.

Multi-step runs: J = U diag(σ) Vᵀ with 0 to 3 small or exactly zero singular values, held
fixed or rotating slowly, while the command switches among random, singular and dominant
directions with magnitudes from 1e-3 to 1e1. A single-step test cannot catch what breaks the
paper's scheme: damping chosen from the previous cycle's estimate and the previous command.
"""

import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from jacobians import jacobians, orthogonal, unit_vectors
import numpy as np
import pytest
from singular_filter.core.solver import FORMULATIONS, Solver, SolverConfig

DAMPED = [f for f in FORMULATIONS if f != 'pseudoinverse']
SHAPES = [(6, 6), (6, 7), (2, 2)]
SETTINGS = {
    'max_examples': 25,
    'deadline': None,
    'suppress_health_check': [HealthCheck.too_slow],
}


@st.composite
def scenarios(draw, m, n):
    """Draw a seed, the small singular values, a rotation rate, the step count and the bound."""
    seed = draw(st.integers(0, 2**32 - 1))
    small = draw(st.integers(0, min(3, m)))
    kinds = draw(
        st.lists(st.sampled_from(['zero', 'tiny', 'small']), min_size=small, max_size=small)
    )
    rate = draw(st.sampled_from([0.0, 1e-3, 1e-2, 3e-2]))
    steps = draw(st.integers(30, 45))
    qdot_max = draw(st.sampled_from([1.0, 6.25, 0.2]))
    return seed, kinds, rate, steps, qdot_max


def run_and_check(config: SolverConfig, m, n, scenario) -> float:
    """Step the solver through the scenario; return the worst ‖θ̇‖/(bound·‖ẋ‖)."""
    seed, kinds, rate, steps, _ = scenario
    rng = np.random.default_rng(seed)
    s = np.sort(rng.uniform(0.3, 3.0, m))[::-1]
    for i, kind in enumerate(kinds):
        s[m - 1 - i] = {
            'zero': 0.0,
            'tiny': 10.0 ** rng.uniform(-9, -5),
            'small': 10.0 ** rng.uniform(-4, -1),
        }[kind]
    order = np.argsort(s)[::-1]
    s = s[order]
    U0, V = orthogonal(rng, m), orthogonal(rng, n)
    a, b = rng.choice(m, 2, replace=False) if m > 1 else (0, 0)
    solver = Solver(config)
    bound = config.joint_speed_bound
    worst = 0.0
    for t in range(steps):
        c, sn = math.cos(rate * t), math.sin(rate * t)
        R = np.eye(m)
        if a != b:
            R[[a, a, b, b], [a, b, a, b]] = [c, -sn, sn, c]
        U = R @ U0
        J = U @ np.diag(s) @ V[:, :m].T
        kind = rng.choice(['random', 'singular', 'dominant'])
        if kind == 'random':
            x = rng.normal(size=m)
        elif kind == 'singular':
            x = U[:, -1 - rng.integers(0, max(len(kinds), 1))] + 1e-3 * rng.normal(size=m)
        else:
            x = U[:, 0].copy()
        x *= 10.0 ** rng.uniform(-3, 1) / np.linalg.norm(x)
        r = solver.step(J, x)
        ratio = r.qdot_norm / (bound * np.linalg.norm(x))
        assert ratio <= 1.0 + 1e-9, f'step {t}: ‖θ̇‖ = {ratio:.3g} × bound ({kind} command)'
        worst = max(worst, ratio)
    return worst


@pytest.mark.parametrize('formulation', DAMPED)
@pytest.mark.parametrize('shape', SHAPES, ids=lambda s: f'{s[0]}x{s[1]}')
def test_bound_holds_at_every_step_with_default_settings(formulation, shape):
    """Every damped formulation at default settings keeps the bound at every step."""
    m, n = shape

    @settings(**SETTINGS)
    @given(scenarios(m, n))
    def check(scenario):
        config = SolverConfig(formulation=formulation, qdot_max=scenario[4])
        run_and_check(config, m, n, scenario)

    check()


def test_paper_scheme_breaks_the_bound_that_the_defaults_keep():
    """The issue's case: two small σ, switching commands; the paper's scheme exceeds the bound."""
    m = 6
    rng = np.random.default_rng(1)
    U, V = orthogonal(rng, m), orthogonal(rng, m)
    s = np.array([2.0, 1.5, 1.0, 0.8, 1e-3, 2e-4])
    J = U @ np.diag(s) @ V.T
    commands = [rng.normal(size=m), U[:, -1], U[:, -2], U[:, 0], U[:, -1] + U[:, -2]] * 6
    worst = {}
    for name, config in (
        ('paper', SolverConfig.paper(qdot_max=6.25)),
        ('default', SolverConfig(qdot_max=6.25)),
    ):
        solver = Solver(config)
        worst[name] = max(
            solver.step(J, x).qdot_norm / (config.joint_speed_bound * np.linalg.norm(x))
            for x in commands
        )
    assert worst['paper'] > 2.0  # the test has teeth: the unguarded scheme breaks it
    assert worst['default'] <= 1.0 + 1e-9


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(jacobians(max_m=6, max_zeros=3), st.data(), st.floats(0.05, 20.0), st.integers(1, 3))
def test_budget_law_keeps_the_bound_by_itself_with_exact_sigma(b, data, qdot_max, k):
    """
    With exact σ the budget law alone holds ‖θ̇‖ ≤ θ̇_max‖ẋ‖: the derivation, not the guard.

    filtered_exact feeds the law the exact SVD; the guard is off, so a law that mis-counted
    the filtered joint speed σ/(σ² + d²) would show here.
    """
    x = data.draw(unit_vectors(b.m)) * 10.0 ** data.draw(st.floats(-3, 1))
    config = SolverConfig(
        formulation='filtered_exact', qdot_max=qdot_max, directions=k, bound_guard=False
    )
    r = Solver(config).step(b.J, x)
    assert r.qdot_norm <= config.joint_speed_bound * np.linalg.norm(x) * (1 + 1e-9)
    assert r.factorisations == 1
