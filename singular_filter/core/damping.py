"""
Damping laws of section III: the damping factor λ as a function of a singular value.

Each law answers "how much damping does a singular value σ need so that a given bound
holds?", and every law is capped by λ_max. With the joint-speed law the cap is eq. 10's
λ_max = 1/(2 θ̇_max): the largest joint speed any damped component can produce for a unit
command is 1/(2λ) (reached at σ = λ), so that cap alone already bounds the joint speed.

Units: σ and λ carry the units of the task Jacobian (task units per radian); θ̇_max is a
joint-speed norm per unit task-speed norm (radians per task unit).
"""

import math

from singular_filter.core.errors import ConfigError

DAMPING_LAWS = ('joint_speed', 'residual', 'condition')


def lambda_max_from_qdot_max(qdot_max: float) -> float:
    """Eq. 10: the damping that bounds ‖θ̇‖ ≤ θ̇_max for every unit command and every σ."""
    return 1.0 / (2.0 * qdot_max)


def joint_speed_lambda(sigma: float, qdot_max: float, lambda_max: float) -> float:
    """
    Eq. 14 with the eq. 10 cap: smallest λ keeping ‖θ̇‖ ≤ θ̇_max along a direction of gain σ.

    λ = 0 for σ ≥ 1/θ̇_max (the undamped speed 1/σ is already within the bound);
    λ = sqrt(σ/θ̇_max − σ²) for 1/(2θ̇_max) ≤ σ < 1/θ̇_max (eq. 14, valid while σ ≥ λ);
    λ = 1/(2θ̇_max) below that, where eq. 14 no longer applies and eq. 10 takes over.
    The three pieces meet continuously; the result is finally capped by `lambda_max`.
    """
    # Compared as σ < 1/θ̇_max (not σ·θ̇_max < 1) so that σ = 1/θ̇_max computed the same way
    # gives exactly 0; also catches σ = inf and θ̇_max = inf (1/inf = 0): nothing to damp.
    if not sigma < 1.0 / qdot_max:
        return 0.0
    knee = 1.0 / (2.0 * qdot_max)
    lam = math.sqrt(max(sigma / qdot_max - sigma * sigma, 0.0)) if sigma >= knee else knee
    return min(lam, lambda_max)


def speed_gain(sigma: float, damping: float) -> float:
    """
    Joint speed per unit command along a direction of gain σ damped by d: σ/(σ² + d²).

    This is what a damped direction really produces (eq. 8 with d² = λ², eq. 28 with
    d² = α² + λ²); its maximum over σ is 1/(2d), at σ = d (eq. 10). inf σ gives 0.
    """
    if math.isinf(sigma):
        return 0.0
    den = sigma * sigma + damping * damping
    return sigma / den if den > 0.0 else (math.inf if sigma > 0.0 else 0.0)


def budget_damping(sigma: float, gain_bound: float, cap: float) -> float:
    """
    Smallest damping d with σ/(σ² + d²) ≤ gain_bound: eq. 14 for a bound other than θ̇_max.

    The budget laws give each damped direction its own joint-speed budget per unit of its
    own command component, which may be larger than θ̇_max; a bound of 0 (no budget left)
    returns the cap, an infinite one 0. Below the knee σ < 1/(2·gain_bound) the eq. 10 value
    1/(2·gain_bound) is kept, as in `joint_speed_lambda`: it bounds the gain for every σ,
    so an error in σ̂ cannot raise the speed above the budget.
    """
    if not gain_bound > 0.0:
        return cap
    return joint_speed_lambda(sigma, gain_bound, cap)


def residual_lambda(sigma: float, residual_max: float, lambda_max: float) -> float:
    """
    Eq. 16: the largest λ whose added relative tracking error ΔR stays ≤ ΔR_max, capped.

    λ = sqrt(σ² ΔR_max / (1 − ΔR_max)). It grows with σ and goes to 0 as σ → 0: this law
    bounds tracking error, not joint speed, and gives no damping at a singularity. Only the
    joint-speed law (eq. 14) bounds the joint speed.
    """
    if math.isinf(sigma):
        return 0.0
    return min(math.sqrt(sigma * sigma * residual_max / (1.0 - residual_max)), lambda_max)


def condition_lambda(
    sigma_min: float, sigma_max: float, kappa_max: float, lambda_max: float
) -> float:
    """Eq. 18 for the m×m matrix J Jᵀ + λ²I: smallest λ with (σ₁²+λ²)/(σ_m²+λ²) ≤ κ_max, capped."""
    num = sigma_max * sigma_max - kappa_max * sigma_min * sigma_min
    if not num > 0.0:
        return 0.0
    return min(math.sqrt(num / (kappa_max - 1.0)), lambda_max)


def check_law_settings(
    law: str, qdot_max: float, lambda_max: float, residual_max: float, kappa_max: float
) -> None:
    """Raise ConfigError naming the setting when a law's parameters are out of their domain."""
    if law not in DAMPING_LAWS:
        raise ConfigError(f'damping_law={law!r} is not one of {DAMPING_LAWS}')
    if not (math.isfinite(qdot_max) and qdot_max > 0.0):
        raise ConfigError(f'qdot_max={qdot_max!r} must be a finite number > 0')
    if not (lambda_max >= 0.0 and math.isfinite(lambda_max)):
        raise ConfigError(f'lambda_max={lambda_max!r} must be a finite number >= 0')
    if not 0.0 < residual_max < 1.0:
        raise ConfigError(f'residual_max={residual_max!r} must lie strictly between 0 and 1')
    if not (kappa_max > 1.0 and math.isfinite(kappa_max)):
        raise ConfigError(f'kappa_max={kappa_max!r} must be a finite number > 1')
