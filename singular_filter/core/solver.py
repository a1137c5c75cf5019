"""
Damped least-squares inverse kinematics with numerical filtering (Maciejewski & Klein 1988).

One `Solver` per arm is stepped once per control cycle with the task Jacobian J (m×n, m ≤ n)
and the commanded task velocity ẋ (m,), and returns the joint velocity θ̇ (n,) with its
diagnostics. The formulations, selected by name in `SolverConfig.formulation`:

``pseudoinverse``
    θ̇ = J⁺ẋ from an SVD (singular values below ``pinv_rcond·σ₁`` dropped, so an exact
    singularity gives a finite answer); the undamped baseline of every comparison.
``constant``
    Eq. 19-21: (J Jᵀ + λ²I) z = ẋ, θ̇ = Jᵀz through one Cholesky factor, λ = λ_max fixed.
``variable``
    The same, with λ set by a damping law (eq. 14, 16 or 18) from σ̂_min, capped by λ_max.
``filtered``
    Eq. 27: (J Jᵀ + α² û ûᵀ + λ²I) z = ẋ. α damps only the estimated singular direction û and
    comes from σ̂_min; λ comes from the effective singular value σ_eff of the command
    (eq. 29-35), so a command with no singular component is tracked with λ = 0.
``variable_exact``, ``filtered_exact``
    The two laws above with an exact SVD of the current J in place of the estimate: the
    reference for tests and benchmarks.

The minimum singular value is estimated as in eq. 22-26: the unit vector û is solved as an
extra right-hand side through the same Cholesky factor, û' = A⁻¹û; then
1/‖û'‖ ≈ σ_m² + α² + λ² (eq. 25) gives σ̂_min, and û is replaced by û'/‖û'‖, one step of
inverse iteration per cycle that keeps û on the rotating minimum singular vector (eq. 26).
û and σ̂ start from an exact SVD on the first step. λ and α of a cycle come from the previous
cycle's estimate, which is how the paper resolves its "circular dilemma".

Units: J maps joint rates (rad/s) to task rates; ẋ and the diagnostics use the same task units.
"""

from dataclasses import dataclass, replace
import math
from typing import Optional

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs
from singular_filter.core.damping import (
    check_law_settings,
    condition_lambda,
    joint_speed_lambda,
    lambda_max_from_qdot_max,
    residual_lambda,
)
from singular_filter.core.errors import ConfigError, InputError, ShapeError

FORMULATIONS = (
    'pseudoinverse',
    'constant',
    'variable',
    'filtered',
    'variable_exact',
    'filtered_exact',
)
ALPHA_LAWS = ('joint_speed', 'constant', 'command')
ESTIMATORS = ('norm', 'rayleigh')


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector; np.linalg.norm costs ~1.5 µs of dispatch per call here."""
    return math.sqrt(float(v @ v))


# Below this fraction of ‖ẋ‖ a component of the command is treated as absent: it keeps
# round-off in û ûᵀẋ from being read as a (tiny but singular) command component.
_NEGLIGIBLE = 1e-12


@dataclass(frozen=True)
class SolverConfig:
    """
    Settings of one solver; every field is checked by `validate`.

    formulation: one of `FORMULATIONS`.
    damping_law: "joint_speed" (eq. 14), "residual" (eq. 16) or "condition" (eq. 18).
    qdot_max: bound on ‖θ̇‖ per unit ‖ẋ‖ (rad per task unit) that eq. 10 and 14 enforce.
    lambda_max: cap on λ (task units); None means eq. 10's 1/(2·qdot_max). With the joint
        speed law the guaranteed bound is max(qdot_max, 1/(2·lambda_max)).
    alpha_law: "joint_speed" (α from eq. 14 at σ̂_min, as in the paper's 2-link case),
        "constant" (α = alpha_max whatever σ̂, as in its PUMA runs), or "command" (beyond the
        paper: eq. 14 at σ̂_min with the bound θ̇_max‖ẋ‖/‖ẋ_s‖, i.e. the singular component
        may use the whole joint-speed budget of the command; a command with a small singular
        part is then damped only as much as its own size requires).
    alpha_max: cap (or constant value) of α; None means the effective lambda_max.
    residual_max: ΔR_max of eq. 16, in (0, 1). kappa_max: κ_max of eq. 18, > 1.
    estimator: "norm" is eq. 25 (σ̂² = 1/‖û'‖ − α² − λ²); "rayleigh" uses the Rayleigh
        quotient ûᵀû'/‖û'‖² instead, never larger and so never less conservative.
    same_cycle_correction: beyond the paper. When the estimate made this cycle shows that the
        damping taken from the previous cycle was too small (σ_min fell faster than one cycle
        of lag allows), factor once more with the damping the new estimate requires, so the
        joint-speed bound holds in this very cycle. Off by default for a faithful reproduction.
    compute_reference: also take an exact SVD each step to report σ_min and the alignment
        |ûᵀu_m| (diagnostics only; costs one SVD).
    pinv_rcond: relative cut-off of the pseudoinverse.
    """

    formulation: str = 'filtered'
    damping_law: str = 'joint_speed'
    qdot_max: float = 1.0
    lambda_max: Optional[float] = None
    alpha_law: str = 'joint_speed'
    alpha_max: Optional[float] = None
    residual_max: float = 0.05
    kappa_max: float = 1.0e4
    estimator: str = 'norm'
    same_cycle_correction: bool = False
    compute_reference: bool = False
    pinv_rcond: float = 1.0e-10

    @property
    def lambda_cap(self) -> float:
        """λ_max in force: the given one, else eq. 10."""
        if self.lambda_max is None:
            return lambda_max_from_qdot_max(self.qdot_max)
        return float(self.lambda_max)

    @property
    def alpha_cap(self) -> float:
        """α_max in force: the given one, else the λ_max in force."""
        return self.lambda_cap if self.alpha_max is None else float(self.alpha_max)

    @property
    def joint_speed_bound(self) -> float:
        """‖θ̇‖ per unit ‖ẋ‖ guaranteed by the joint-speed law with exact σ (eq. 10, 14)."""
        return (
            max(self.qdot_max, 1.0 / (2.0 * self.lambda_cap)) if self.lambda_cap > 0 else math.inf
        )

    def validate(self) -> 'SolverConfig':
        """Raise ConfigError naming the field and value if anything is out of its domain."""
        if self.formulation not in FORMULATIONS:
            raise ConfigError(f'formulation={self.formulation!r} is not one of {FORMULATIONS}')
        if self.alpha_law not in ALPHA_LAWS:
            raise ConfigError(f'alpha_law={self.alpha_law!r} is not one of {ALPHA_LAWS}')
        if self.estimator not in ESTIMATORS:
            raise ConfigError(f'estimator={self.estimator!r} is not one of {ESTIMATORS}')
        check_law_settings(
            self.damping_law, self.qdot_max, self.lambda_cap, self.residual_max, self.kappa_max
        )
        if not (math.isfinite(self.alpha_cap) and self.alpha_cap >= 0.0):
            raise ConfigError(f'alpha_max={self.alpha_max!r} must be a finite number >= 0')
        if self.formulation == 'constant' and self.lambda_cap == 0.0:
            raise ConfigError(
                "formulation='constant' with lambda_max=0 is the undamped "
                "solution: set lambda_max > 0 or use 'pseudoinverse'"
            )
        if not 0.0 < self.pinv_rcond < 1.0:
            raise ConfigError(f'pinv_rcond={self.pinv_rcond!r} must lie in (0, 1)')
        return self


@dataclass(frozen=True)
class StepResult:
    """
    Outcome of one solver step.

    qdot: joint velocity (n,). sigma_min: σ̂_min after this step (exact for the pseudoinverse
    and *_exact). lam, alpha: the damping used this step. sigma_eff: the singular value the λ
    law was evaluated at (σ_eff of eq. 35 for filtering, σ̂_min for variable damping, nan
    where no law applies; inf for a command with nothing to damp). tracking_error: eq. 37,
    ‖ẋ − Jθ̇‖/‖ẋ‖ (0 for a zero command). qdot_norm: ‖θ̇‖. alignment: |ûᵀu_m| against the
    exact minimum singular vector, nan unless it was computed. sigma_min_exact: nan unless
    computed. fallback: the Cholesky factor failed (J Jᵀ singular with λ = α = 0) and the step
    was solved again with λ = λ_max.
    """

    qdot: np.ndarray
    sigma_min: float
    lam: float
    alpha: float
    sigma_eff: float
    tracking_error: float
    qdot_norm: float
    alignment: float = math.nan
    sigma_min_exact: float = math.nan
    fallback: bool = False


class Solver:
    """Stateful filtered damped least-squares solver; see the module docstring for the maths."""

    def __init__(self, config: SolverConfig = SolverConfig()) -> None:
        self._config = config.validate()
        self.reset()

    @property
    def config(self) -> SolverConfig:
        return self._config

    @property
    def u_hat(self) -> Optional[np.ndarray]:
        """Current estimate û of the minimum left singular vector (None before the first step)."""
        return None if self._u is None else self._u.copy()

    def reset(self) -> None:
        """Forget the estimate; the next step re-initialises it from an exact SVD."""
        self._u = None  # û, unit m-vector
        self._sigma = math.nan  # σ̂_min from the last step
        self._sigma_o = math.inf  # σ_o of eq. 34 from the last step
        self._v1 = None  # power-iteration vector for σ₁ (condition law only)
        self._sigma1 = math.nan

    def reconfigure(self, config: SolverConfig) -> None:
        """
        Replace the settings from the next step on, keeping the estimate of û and σ̂.

        A change of formulation resets the estimate instead: the pseudoinverse and the exact
        formulations do not maintain û, so after them it would be stale.
        """
        old = self._config.formulation
        self._config = config.validate()
        if config.formulation != old:
            self.reset()

    # -- public step -----------------------------------------------------------------------

    def step(self, J: np.ndarray, xdot: np.ndarray) -> StepResult:
        """Solve one cycle: joint velocity for task velocity `xdot` at Jacobian `J`."""
        J, xdot = self._check(J, xdot)
        cfg = self._config
        if cfg.formulation == 'pseudoinverse':
            return self._pseudoinverse(J, xdot)
        exact = cfg.formulation.endswith('_exact')
        svd = (
            np.linalg.svd(J, full_matrices=False)
            if (exact or cfg.compute_reference or self._u is None)
            else None
        )
        if self._u is None:
            self._init_from_svd(svd, xdot)
        if exact:
            U, s, _ = svd
            self._u, self._sigma, self._sigma1 = U[:, -1].copy(), float(s[-1]), float(s[0])
            self._sigma_o = _exact_sigma_o(svd, xdot)
        JJt = J @ J.T
        if cfg.damping_law == 'condition' and not exact:
            self._update_sigma1(JJt)
        result = self._damped(J, JJt, xdot, exact)
        if svd is not None and not exact:
            U, s, _ = svd
            result = replace(
                result, sigma_min_exact=float(s[-1]), alignment=abs(float(U[:, -1] @ self._u))
            )
        elif exact:
            result = replace(result, sigma_min_exact=result.sigma_min, alignment=1.0)
        return result

    # -- formulations ----------------------------------------------------------------------

    def _pseudoinverse(self, J, xdot) -> StepResult:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        keep = s > self._config.pinv_rcond * s[0] if s[0] > 0 else np.zeros_like(s, bool)
        inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
        qdot = Vt.T @ (inv * (U.T @ xdot))
        return _result(
            J,
            xdot,
            qdot,
            float(s[-1]),
            0.0,
            0.0,
            math.nan,
            sigma_min_exact=float(s[-1]),
            alignment=math.nan,
        )

    def _damped(self, J, JJt, xdot, exact) -> StepResult:
        cfg = self._config
        lam, alpha, sigma_law = self._choose_damping(xdot)
        u_used = self._u
        solved = _factor_solve(JJt, xdot, u_used, lam, alpha)
        fallback = solved is None
        if fallback:
            lam = _fallback_lambda(cfg, JJt)
            solved = _factor_solve(JJt, xdot, u_used, lam, alpha)
        z, u_prime = solved
        if not exact:
            self._update_estimate(u_prime, lam, alpha)
        self._update_sigma_o(xdot, z, u_used, u_prime, lam, alpha, exact)
        if cfg.same_cycle_correction and not fallback:
            lam2, alpha2, sigma_law2 = self._choose_damping(xdot)
            if lam2 > lam * (1 + 1e-9) or alpha2 > alpha * (1 + 1e-9):
                lam2, alpha2 = max(lam, lam2), max(alpha, alpha2)
                again = _factor_solve(JJt, xdot, self._u, lam2, alpha2)
                if again is not None:  # more damping cannot fail to factor, but never assume
                    (z, _), lam, alpha, sigma_law = again, lam2, alpha2, sigma_law2
        qdot = J.T @ z
        return _result(J, xdot, qdot, self._sigma, lam, alpha, sigma_law, fallback=fallback)

    # -- damping choice --------------------------------------------------------------------

    def _choose_damping(self, xdot):
        """λ, α and the σ the λ law saw, from the latest estimate (the previous cycle's)."""
        cfg = self._config
        form = cfg.formulation.replace('_exact', '')
        if form == 'constant':
            return cfg.lambda_cap, 0.0, math.nan
        if form == 'variable':
            return self._law(self._sigma), 0.0, self._sigma
        if cfg.alpha_law == 'constant':
            alpha = cfg.alpha_cap
        elif cfg.alpha_law == 'command':
            alpha = joint_speed_lambda(
                self._sigma, _singular_budget(xdot, self._u, cfg.qdot_max), cfg.alpha_cap
            )
        else:
            alpha = joint_speed_lambda(self._sigma, cfg.qdot_max, cfg.alpha_cap)
        sigma_eff = _effective_sigma(xdot, self._u, self._sigma, self._sigma_o)
        return self._law(sigma_eff), alpha, sigma_eff

    def _law(self, sigma: float) -> float:
        cfg = self._config
        if cfg.damping_law == 'joint_speed':
            return joint_speed_lambda(sigma, cfg.qdot_max, cfg.lambda_cap)
        if cfg.damping_law == 'residual':
            return residual_lambda(sigma, cfg.residual_max, cfg.lambda_cap)
        return condition_lambda(sigma, self._sigma1, cfg.kappa_max, cfg.lambda_cap)

    # -- estimation ------------------------------------------------------------------------

    def _init_from_svd(self, svd, xdot) -> None:
        U, s, _ = svd
        self._u = U[:, -1].copy()
        self._sigma = float(s[-1])
        self._v1, self._sigma1 = U[:, 0].copy(), float(s[0])
        self._sigma_o = _exact_sigma_o(svd, xdot)

    def _update_estimate(self, u_prime, lam, alpha) -> None:
        """Eq. 25 (or the Rayleigh quotient) for σ̂, then û ← û'/‖û'‖ (eq. 26)."""
        norm = _norm(u_prime)
        if self._config.estimator == 'rayleigh':
            mu = float(self._u @ u_prime) / (norm * norm)
        else:
            mu = 1.0 / norm
        # σ̂² can come out slightly negative from round-off or a poor û; σ ≥ 0 by definition.
        self._sigma = math.sqrt(max(mu - alpha * alpha - lam * lam, 0.0))
        self._u = u_prime / norm

    def _update_sigma_o(self, xdot, z, u_used, u_prime, lam, alpha, exact) -> None:
        """Eq. 32-34: σ_o from the part of z not due to the singular component of ẋ."""
        if exact:
            return
        x_norm = _norm(xdot)
        if x_norm == 0.0:
            return  # nothing to learn about σ_o from a zero command: keep the last value
        xs = u_used * float(u_used @ xdot)
        xo_norm = _norm(xdot - xs)
        if xo_norm <= _NEGLIGIBLE * x_norm:
            return
        # 1/(σ_m² + α² + λ²) of eq. 32 is what the estimator measured: ‖û'‖ (eq. 25).
        zo_norm = _norm(z - xs * _norm(u_prime))
        if zo_norm == 0.0:
            self._sigma_o = math.inf
            return
        sigma_o_sq = xo_norm / zo_norm - lam * lam
        # σ_o lives in the complement of the minimum direction, so it is at least σ̂_min; the
        # floor also absorbs a negative σ_o² from the one-dimensional model of eq. 33.
        self._sigma_o = max(math.sqrt(max(sigma_o_sq, 0.0)), self._sigma)

    def _update_sigma1(self, JJt) -> None:
        """One power-iteration step per cycle for σ₁ (needed by the condition law only)."""
        w = JJt @ self._v1
        norm = _norm(w)
        if norm > 0.0:
            self._v1 = w / norm
            self._sigma1 = math.sqrt(float(self._v1 @ JJt @ self._v1))

    # -- input checks ----------------------------------------------------------------------

    def _check(self, J, xdot):
        J = np.asarray(J, dtype=float)
        xdot = np.asarray(xdot, dtype=float)
        if J.ndim != 2:
            raise ShapeError(f'J must be a 2-D (m, n) array, got shape {J.shape}')
        m, n = J.shape
        if m == 0 or n == 0:
            raise ShapeError(f'J must have at least one row and one column, got shape {J.shape}')
        if m > n:
            raise ConfigError(
                f'J has m={m} task rows but only n={n} joints: the task is '
                f'over-determined; select at most {n} task axes'
            )
        if xdot.shape != (m,):
            raise ShapeError(f'xdot must have shape ({m},) to match J {J.shape}, got {xdot.shape}')
        if not (np.isfinite(J).all() and np.isfinite(xdot).all()):
            raise InputError('J and xdot must be finite; got a NaN or Inf entry')
        if self._u is not None and self._u.shape != (m,):
            self.reset()  # the task changed size: the old estimate means nothing now
        return J, xdot


# -- free helpers ----------------------------------------------------------------------------


def _factor_solve(JJt, xdot, u, lam, alpha):
    """
    Cholesky of J Jᵀ + α²ûûᵀ + λ²I and the two right-hand sides [ẋ, û] (eq. 22/27).

    Returns (z, û') or None when the matrix is not positive definite (λ = α = 0 at a
    singular J). LAPACK directly: no explicit inverse, and no per-call wrapper overhead.
    """
    m = JJt.shape[0]
    A = JJt.copy()
    A.flat[:: m + 1] += lam * lam
    if alpha > 0.0:
        A += (alpha * alpha) * np.outer(u, u)
    c, info = dpotrf(A, lower=0, clean=0, overwrite_a=1)
    if info != 0:
        return None
    rhs = np.empty((m, 2))
    rhs[:, 0], rhs[:, 1] = xdot, u
    Z, info = dpotrs(c, rhs, lower=0, overwrite_b=1)
    if info != 0 or not np.isfinite(Z).all():
        return None
    return Z[:, 0], Z[:, 1]


def _fallback_lambda(cfg: SolverConfig, JJt) -> float:
    """Damping for a failed factorisation: λ_max, or a round-off-sized λ if λ_max is 0."""
    tiny = math.sqrt(np.finfo(float).eps * max(float(np.trace(JJt)), 1.0))
    return max(cfg.lambda_cap, tiny)


def _effective_sigma(xdot, u, sigma_min, sigma_o) -> float:
    """Eq. 29, 30, 35: (‖ẋ‖/σ_eff)² = (‖ẋ_s‖/σ_m)² + (‖ẋ_o‖/σ_o)², inf for a zero command."""
    x_norm = _norm(xdot)
    if x_norm == 0.0:
        return math.inf
    xs_norm = abs(float(u @ xdot))
    xo_norm = math.sqrt(max(x_norm * x_norm - xs_norm * xs_norm, 0.0))
    inv_sq = 0.0
    for part, sigma in ((xs_norm, sigma_min), (xo_norm, sigma_o)):
        if part > _NEGLIGIBLE * x_norm:
            if sigma == 0.0:
                return 0.0
            inv_sq += (part / sigma) ** 2
    return math.inf if inv_sq == 0.0 else x_norm / math.sqrt(inv_sq)


def _singular_budget(xdot, u, qdot_max) -> float:
    """
    θ̇_max·‖ẋ‖/‖ẋ_s‖: the joint-speed bound per unit of the singular component alone.

    Beyond the paper (alpha_law="command"): eq. 14 applied to the singular component with
    the whole budget of the command, so a command with a small singular part is damped less.
    """
    x_norm = _norm(xdot)
    xs_norm = abs(float(u @ xdot))
    if xs_norm <= _NEGLIGIBLE * x_norm:
        return math.inf
    # ‖ẋ‖/‖ẋ_s‖ ≥ 1 in exact arithmetic; the floor also covers a ‖ẋ‖² that underflowed to 0
    # for a command of ~1e-160, which must not turn into a zero budget (infinite damping).
    return qdot_max * max(x_norm / xs_norm, 1.0)


def _exact_sigma_o(svd, xdot) -> float:
    """σ_o of the exact reference: ‖ẋ_o‖/‖J⁺ẋ_o‖ over the non-minimal singular directions."""
    U, s, _ = svd
    comps = U[:, :-1].T @ xdot
    xo_norm = _norm(comps)
    if xo_norm == 0.0:
        return math.inf
    if np.any(s[:-1] == 0.0):
        return 0.0
    return xo_norm / _norm(comps / s[:-1])


def _result(J, xdot, qdot, sigma_min, lam, alpha, sigma_eff, **extra) -> StepResult:
    x_norm = _norm(xdot)
    err = _norm(xdot - J @ qdot) / x_norm if x_norm > 0.0 else 0.0
    return StepResult(
        qdot=qdot,
        sigma_min=sigma_min,
        lam=lam,
        alpha=alpha,
        sigma_eff=sigma_eff,
        tracking_error=err,
        qdot_norm=_norm(qdot),
        **extra,
    )
