"""Properties of the damping laws of section III (eq. 10, 14, 16, 18)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.damping import (
    check_law_settings,
    condition_lambda,
    joint_speed_lambda,
    lambda_max_from_qdot_max,
    residual_lambda,
)
from singular_filter.core.errors import ConfigError

qdot_maxes = st.floats(1e-3, 1e3)
sigmas = st.floats(0.0, 1e4)


def component_speed(sigma, lam):
    """Eq. 8 gain of one damped component: σ/(σ²+λ²)."""
    return 0.0 if sigma == 0.0 else sigma / (sigma * sigma + lam * lam)


@settings(max_examples=300, derandomize=True)
@given(qdot_maxes, sigmas)
def test_joint_speed_law_keeps_every_component_within_bound(qdot_max, sigma):
    """With λ(σ_min) from eq. 14/10, every component σ ≥ σ_min has gain σ/(σ²+λ²) ≤ θ̇_max."""
    lam_max = lambda_max_from_qdot_max(qdot_max)
    lam = joint_speed_lambda(sigma, qdot_max, lam_max)
    for s in (sigma, sigma * 1.01, sigma * 3.0, sigma + 1.0 / qdot_max):
        assert component_speed(s, lam) <= qdot_max * (1 + 1e-12)


@settings(max_examples=300, derandomize=True)
@given(qdot_maxes, st.floats(1.0, 1e3))
def test_joint_speed_law_is_zero_above_inverse_bound(qdot_max, factor):
    """λ = 0 whenever σ ≥ 1/θ̇_max: the undamped solution already meets the bound."""
    assert (
        joint_speed_lambda(factor / qdot_max, qdot_max, lambda_max_from_qdot_max(qdot_max)) == 0.0
    )


@settings(max_examples=100, derandomize=True)
@given(qdot_maxes)
def test_joint_speed_law_is_continuous_and_monotone(qdot_max):
    """On a fine grid λ(σ) never increases with σ and its jumps shrink with the grid step."""
    lam_max = lambda_max_from_qdot_max(qdot_max)
    top = 1.5 / qdot_max
    for points in (2_000, 20_000):
        grid = np.linspace(0.0, top, points)
        lam = np.array([joint_speed_lambda(s, qdot_max, lam_max) for s in grid])
        assert np.all(np.diff(lam) <= 1e-12 * lam_max)
        step = top / (points - 1)
        # eq. 14 behaves like sqrt near its zero at σ = 1/θ̇_max: jumps are O(sqrt(step)).
        assert np.max(np.abs(np.diff(lam))) <= 2.0 * math.sqrt(step / qdot_max) + 1e-12
    assert lam[0] == pytest.approx(lam_max)


def test_joint_speed_law_meets_eq10_at_the_knee():
    """At σ = 1/(2θ̇_max) eq. 14 gives λ = σ = λ_max of eq. 10, joining the cap."""
    qdot_max = 0.02  # the paper's 2-link value, λ_max = 25
    assert lambda_max_from_qdot_max(qdot_max) == pytest.approx(25.0)
    assert joint_speed_lambda(25.0, qdot_max, 25.0) == pytest.approx(25.0)
    assert joint_speed_lambda(25.0 * (1 + 1e-9), qdot_max, 25.0) == pytest.approx(25.0)


@settings(max_examples=200, derandomize=True)
@given(st.floats(1e-4, 1e3), st.floats(0.01, 0.9))
def test_residual_law_bounds_added_error(sigma, residual_max):
    """Eq. 16: the damping-induced relative error λ²/(σ²+λ²) equals ΔR_max when uncapped."""
    lam = residual_lambda(sigma, residual_max, math.inf)
    assert lam * lam / (sigma * sigma + lam * lam) == pytest.approx(residual_max, rel=1e-9)


@settings(max_examples=200, derandomize=True)
@given(st.floats(1e-3, 10.0), st.floats(1.0, 100.0), st.floats(2.0, 1e4))
def test_condition_law_bounds_condition_number(sigma_min, ratio, kappa_max):
    """Eq. 18: with λ from the law, (σ₁²+λ²)/(σ_m²+λ²) ≤ κ_max, with equality when damping."""
    sigma_max = sigma_min * ratio
    lam = condition_lambda(sigma_min, sigma_max, kappa_max, math.inf)
    kappa = (sigma_max**2 + lam**2) / (sigma_min**2 + lam**2)
    assert kappa <= kappa_max * (1 + 1e-9)
    if lam > 0:
        assert kappa == pytest.approx(kappa_max, rel=1e-9)


@pytest.mark.parametrize(
    'kwargs, name',
    [
        ({'law': 'bogus'}, 'damping_law'),
        ({'qdot_max': 0.0}, 'qdot_max'),
        ({'qdot_max': math.nan}, 'qdot_max'),
        ({'lambda_max': -1.0}, 'lambda_max'),
        ({'residual_max': 1.0}, 'residual_max'),
        ({'kappa_max': 1.0}, 'kappa_max'),
    ],
)
def test_bad_law_settings_are_refused_by_name(kwargs, name):
    """Each out-of-domain setting raises ConfigError naming that setting."""
    args = {
        'law': 'joint_speed',
        'qdot_max': 1.0,
        'lambda_max': 0.5,
        'residual_max': 0.1,
        'kappa_max': 100.0,
    }
    args.update(kwargs)
    with pytest.raises(ConfigError, match=name):
        check_law_settings(**args)
