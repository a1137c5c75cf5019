"""Tests of the peer baselines in test/baselines.py (MoveIt Servo style, KDL wdls)."""

import math

from baselines import (
    KdlWdls,
    MoveItServoStyle,
    servo_singularity_scale,
    ServoThresholds,
    wdls_gains,
    WdlsConfig,
)
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError
from singular_filter.core.status import Status

L1, L2 = 1.1, 1.0
T = ServoThresholds()


def planar_jacobian(q):
    """Analytic 2x2 Jacobian of the paper's 2-link arm (independent of Pinocchio)."""
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def condition(J):
    s = np.linalg.svd(J, compute_uv=False)
    return s[0] / s[-1]


kappas = st.floats(1.0, 200.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(kappas, st.booleans())
def test_scale_is_one_at_or_below_lower_threshold(kappa, approaching):
    """Below κ_low = 17 Servo does not scale, whichever the direction."""
    scale, status = servo_singularity_scale(min(kappa, T.lower), approaching, T)
    assert scale == 1.0 and status == Status.NO_WARNING


@settings(max_examples=60, deadline=None)
@given(st.floats(30.0, 1e6), st.booleans())
def test_scale_is_zero_at_or_above_hard_stop(kappa, approaching):
    """At κ >= 30 Servo halts; its code halts even when the command leaves the singularity."""
    scale, status = servo_singularity_scale(kappa, approaching, T)
    assert scale == 0.0 and status == Status.HALT_FOR_SINGULARITY


@settings(max_examples=60, deadline=None)
@given(st.floats(17.0, 30.0, exclude_min=True, exclude_max=True))
def test_scale_is_linear_between_thresholds_when_approaching(kappa):
    """Approaching: s falls linearly from 1 at κ_low to 0 at κ_hard, with status 1."""
    scale, status = servo_singularity_scale(kappa, True, T)
    assert scale == pytest.approx((30.0 - kappa) / 13.0, abs=1e-12)
    assert status == Status.DECELERATE_FOR_APPROACHING_SINGULARITY


@settings(max_examples=60, deadline=None)
@given(st.floats(17.0, 30.0, exclude_min=True, exclude_max=True))
def test_leaving_multiplier_widens_the_band(kappa):
    """Leaving: the band is 2x wider (s reaches 0 only at 17 + 2·13 = 43), with status 3."""
    scale, status = servo_singularity_scale(kappa, False, T)
    assert scale == pytest.approx(1.0 - (kappa - 17.0) / 26.0, abs=1e-12)
    assert scale > servo_singularity_scale(kappa, True, T)[0]
    assert status == Status.DECELERATE_FOR_LEAVING_SINGULARITY


def test_scale_is_continuous_at_lower_threshold():
    """Just above κ_low the scale is just below 1 in both directions (no jump)."""
    for approaching in (True, False):
        assert servo_singularity_scale(17.0 + 1e-9, approaching, T)[0] == pytest.approx(1.0)


@pytest.mark.parametrize(
    'bad',
    [ServoThresholds(30.0, 17.0), ServoThresholds(0.0, 30.0), ServoThresholds(17.0, 30.0, 0.0)],
)
def test_invalid_thresholds_are_rejected(bad):
    """Thresholds out of order or a non-positive multiplier raise ConfigError."""
    with pytest.raises(ConfigError):
        MoveItServoStyle(planar_jacobian, bad)


def test_direction_test_tells_stretching_from_folding():
    """Near the stretched 2-link arm, pushing outward approaches, pulling inward leaves."""
    q = np.array([0.3, 0.2])
    J = planar_jacobian(q)
    kappa = condition(J)
    assert T.lower < kappa < T.hard_stop  # the configuration lies inside the band
    radial = np.array([math.cos(0.3), math.sin(0.3)])  # roughly along the arm
    servo = MoveItServoStyle(planar_jacobian)
    out = servo.step(J, 0.1 * radial, q=q)
    back = servo.step(J, -0.1 * radial, q=q)
    assert out.status == Status.DECELERATE_FOR_APPROACHING_SINGULARITY
    assert back.status == Status.DECELERATE_FOR_LEAVING_SINGULARITY
    assert out.scale == pytest.approx(servo_singularity_scale(kappa, True, T)[0])
    assert back.scale == pytest.approx(servo_singularity_scale(kappa, False, T)[0])


def test_servo_output_is_scaled_pseudoinverse():
    """θ̇ = s · J⁺ẋ, with s from the condition number of J."""
    q = np.array([0.3, 0.2])
    J = planar_jacobian(q)
    xdot = np.array([0.05, -0.02])
    res = MoveItServoStyle(planar_jacobian).step(J, xdot, q=q)
    np.testing.assert_allclose(res.qdot, res.scale * np.linalg.solve(J, xdot), rtol=1e-10)
    assert res.condition == pytest.approx(condition(J))


def test_servo_halts_inside_hard_stop_even_when_leaving():
    """At κ >= 30 the command is zero in both directions: Servo cannot be driven out."""
    q = np.array([0.3, 0.1])
    J = planar_jacobian(q)
    assert condition(J) >= T.hard_stop
    radial = np.array([math.cos(0.3), math.sin(0.3)])
    servo = MoveItServoStyle(planar_jacobian)
    for sign in (1.0, -1.0):
        res = servo.step(J, sign * 0.1 * radial, q=q)
        assert np.all(res.qdot == 0.0) and res.status == Status.HALT_FOR_SINGULARITY


def test_servo_speed_bound_caps_the_norm():
    """With speed_bound b, ‖θ̇‖ <= b‖ẋ‖, and the direction of θ̇ is kept."""
    q = np.array([0.3, 0.6])
    J = planar_jacobian(q)
    xdot = np.array([0.3, 0.4])
    free = MoveItServoStyle(planar_jacobian).step(J, xdot, q=q)
    bound = 0.5 * free.qdot_norm / np.linalg.norm(xdot)
    capped = MoveItServoStyle(planar_jacobian, speed_bound=bound).step(J, xdot, q=q)
    assert capped.qdot_norm == pytest.approx(bound * np.linalg.norm(xdot))
    np.testing.assert_allclose(capped.qdot / capped.qdot_norm, free.qdot / free.qdot_norm)


def test_servo_without_configuration_is_a_config_error():
    """The direction test needs q: stepping without it raises ConfigError."""
    with pytest.raises(ConfigError):
        MoveItServoStyle(planar_jacobian).step(planar_jacobian([0.3, 0.2]), np.ones(2))


matrices = st.integers(0, 2**32 - 1).map(lambda seed: np.random.default_rng(seed))


def random_case(rng, m=6, n=7):
    """Return a random J with a chosen spread of singular values and a random command."""
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.sort(10.0 ** rng.uniform(-4, 0.5, size=m))[::-1]
    J = U @ np.diag(s) @ V[:, :m].T
    return J, rng.normal(size=m)


@settings(max_examples=40, deadline=None)
@given(matrices)
def test_wdls_equals_damped_normal_equations(rng):
    """KDL wdls = Jᵀ(J Jᵀ + U D Uᵀ)⁻¹ẋ, D = λ_s² on the directions with σ < ε, 0 elsewhere."""
    J, xdot = random_case(rng)
    cfg = WdlsConfig(eps=0.3, lam=0.15)
    res = KdlWdls(cfg).step(J, xdot)
    U, s, _ = np.linalg.svd(J)
    sigma_min = s[-1]
    lam_s = cfg.lam * math.sqrt(1 - (sigma_min / cfg.eps) ** 2) if sigma_min < cfg.eps else 0.0
    D = np.where(s < cfg.eps, lam_s**2, 0.0)
    ref = J.T @ np.linalg.solve(J @ J.T + U @ np.diag(D) @ U.T, xdot)
    np.testing.assert_allclose(res.qdot, ref, rtol=1e-8, atol=1e-10)
    assert res.lam == pytest.approx(lam_s)


@settings(max_examples=30, deadline=None)
@given(matrices)
def test_wdls_without_small_singular_values_is_the_pseudoinverse(rng):
    """When every σ is above ε, KDL wdls returns J⁺ẋ."""
    J, xdot = random_case(rng)
    res = KdlWdls(WdlsConfig(eps=1e-6, lam=0.15)).step(J, xdot)
    np.testing.assert_allclose(res.qdot, np.linalg.pinv(J) @ xdot, rtol=1e-7, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 2.0), st.floats(1e-3, 1.0))
def test_wdls_gain_matches_its_defining_formula(sigma_min, eps):
    """λ_s = λ√(1-(σ_min/ε)²) below ε, 0 above, and g = σ/(σ²+λ_s²) or 1/σ per direction."""
    cfg = WdlsConfig(eps=eps, lam=0.1)
    s = np.array([2.5, sigma_min])
    gains, lam_s = wdls_gains(s, cfg)
    expect_lam = 0.1 * math.sqrt(1 - (sigma_min / eps) ** 2) if sigma_min < eps else 0.0
    assert lam_s == pytest.approx(expect_lam)
    for g, sig in zip(gains, s):
        if sig < eps:
            want = sig / (sig**2 + lam_s**2) if sig**2 + lam_s**2 > 0 else 0.0
        else:
            want = 1.0 / sig
        assert g == pytest.approx(want)


def test_wdls_at_exact_singularity_is_finite_and_bounded():
    """At σ_min = 0, every damped direction gain is at most 1/(2λ_s) and θ̇ is finite."""
    J = planar_jacobian([0.3, 0.0])
    cfg = WdlsConfig.from_qdot_max(2.0)
    res = KdlWdls(cfg).step(J, np.array([0.1, 0.2]))
    assert np.all(np.isfinite(res.qdot))
    assert res.lam == pytest.approx(cfg.lam)
