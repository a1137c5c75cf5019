"""
Baselines that take an exact SVD every step: the pseudoinverse and the exact twins.

They are not the product (the filter's point is to take no SVD in the steady state) but the
references of its tests and benchmarks, selected by `SolverConfig.formulation`:

``pseudoinverse``
    θ̇ = J⁺ẋ = V Σ⁺ Uᵀẋ, singular values below ``pinv_rcond·σ₁`` dropped, so an exact
    singularity gives a finite answer: the undamped baseline of every comparison.
``variable_exact``, ``filtered_exact``
    The damped step of ``variable`` and ``filtered`` with `ExactEstimator` in place of the
    iterative estimate: Û, σ̂ and σ_o are the exact ones of the current J, every step.
"""

import math

import numpy as np
from singular_filter.core.subspace import Estimate, norm


class ExactEstimator:
    """The exact SVD of this cycle's J as the estimate: Û, σ̂, σ₁ and σ_o, every step."""

    __slots__ = ('_k',)
    # the estimate does not change within the cycle: re-choosing the damping gives the same
    refines = False
    reference = True  # an SVD every step

    def __init__(self, k: int) -> None:
        self._k = k

    def begin(self, est: Estimate, J, xdot):
        """Take the SVD of J and set the estimate to it; return the SVD."""
        svd = np.linalg.svd(J, full_matrices=False)
        est.init_from_svd(svd, xdot, self._k)
        return svd

    @staticmethod
    def update(est, JJt, W, lam, alphas, z, s, x_norm, xo_norm) -> None:
        """Keep the exact estimate: nothing is learnt from the solve."""

    @staticmethod
    def report(result, est, svd) -> None:
        """Report σ_min as the exact one and the alignment as 1: the estimate is exact."""
        result.sigma_min_exact, result.alignment = result.sigma_min, 1.0


def pseudoinverse_step(J, xdot, x_norm, rcond, result_type):
    """
    Return θ̇ = J⁺ẋ from an SVD, singular values below rcond·σ₁ dropped, as `result_type`.

    λ = 0, no α (an empty array), σ_min and sigma_min_exact the exact smallest singular
    value, sigma_eff nan (no law applies), one SVD and no factorisation.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > rcond * s[0] if s[0] > 0 else np.zeros_like(s, bool)
    inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
    qdot = Vt.T @ (inv * (U.T @ xdot))
    error = norm(xdot - J @ qdot) / x_norm if x_norm > 0.0 else 0.0
    sigma_min = float(s[-1])
    return result_type(
        qdot, sigma_min, 0.0, 0.0, math.nan, error, norm(qdot), math.nan, sigma_min,
        alphas=np.zeros(0),
    )
