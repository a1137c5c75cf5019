"""
Frozen copy of core/solver.py (with the damping and subspace functions it calls) as of 548e7f4.

The reference that `test_solver_reference.py` compares the restructured solver against:
θ̇ and every StepResult field must agree to 1e-12 relative. Do not edit it to make a test
pass; it is the behaviour the restructuring must keep. benchmarks/solver_cost.py loads it by
path as the "before" of its before/after cost ratios.

The original module docstring follows.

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
    Eq. 27 generalised to k estimated directions: (J Jᵀ + Σᵢ αᵢ² ûᵢûᵢᵀ + λ²I) z = ẋ. Each αᵢ
    damps only its own direction ûᵢ and comes from its own σ̂ᵢ; λ damps what is left.
``variable_exact``, ``filtered_exact``
    The two laws above with an exact SVD of the current J in place of the estimate: the
    reference for tests and benchmarks.

Estimate (`subspace`): the k columns of Û are solved as extra right-hand sides through the
same Cholesky factor, W = A⁻¹Û (eq. 22-26), then re-orthonormalised with a Rayleigh-Ritz step
on J Jᵀ (``estimator="ritz"``). With k = 1, ``estimator="norm"`` is the paper's eq. 25,
σ̂² = 1/‖û'‖ − α² − λ². Û and σ̂ start from an exact SVD on the first step; afterwards the
steady state takes no SVD and one factorisation per cycle.

Laws: ``alpha_law="budget"`` (the default) derives α and λ from the joint speed the filtered
solution really produces: a direction of gain σ damped by d² = α² + λ² moves the joints at
σ/(σ² + d²) per unit of its command component, not 1/σ as eq. 35 counts it. The bound B‖ẋ‖
is water-filled over the estimated components and the complement of Û: parts whose undamped
speed fits the common gain β keep d = 0, the others get eq. 14 at their own σ with the bound
β; λ is the complement's d (see `Solver._budget_damping`; docs/reproduction.md derives it).

Guard (``bound_guard``, on by default): after the solve ‖θ̇‖ is known exactly, so the bound
B = `SolverConfig.joint_speed_bound` is checked on the result itself. If a stale estimate let
‖θ̇‖ exceed B‖ẋ‖, the step is factored again with the damping of this cycle's estimate, and if
that still exceeds it, with λ = 1/(2B), which bounds every direction (eq. 10) whatever the
estimate. The bound therefore holds at every step; `StepResult.factorisations` counts the cost.

Units: J maps joint rates (rad/s) to task rates; ẋ and the diagnostics use the same task units.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs, dsygv
from singular_filter.core.errors import ConfigError, InputError, ShapeError

FORMULATIONS = (
    'pseudoinverse',
    'constant',
    'variable',
    'filtered',
    'variable_exact',
    'filtered_exact',
)
ALPHA_LAWS = ('budget', 'joint_speed', 'constant', 'command')
ESTIMATORS = ('ritz', 'norm', 'rayleigh')
MAX_DIRECTIONS = 3


def _norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D vector; np.linalg.norm costs ~1.5 µs of dispatch per call here."""
    return math.sqrt(float(v @ v))


# Below this fraction of ‖ẋ‖ a component of the command is treated as absent: it keeps
# round-off in û ûᵀẋ from being read as a (tiny but singular) command component.
_NEGLIGIBLE = 1e-12
# Relative slack of the bound checks: round-off in ‖θ̇‖ is not a violation.
_SLACK = 1e-9
# Share of the bound the budget law plans to use: the rest absorbs one cycle of estimate lag.
# On the paper's PUMA A, 100 % re-factored in 19 % of cycles, 99 % in 1.5 %, at one point of
# peak error (docs/reproduction.md).
_BUDGET_SHARE = 0.99


@dataclass(frozen=True)
class SolverConfig:
    """
    Settings of one solver; every field is checked by `validate`.

    The defaults are the safe configuration: the budget laws, the Rayleigh-Ritz estimate of
    `directions` directions, and the bound guard, so that ‖θ̇‖ ≤ joint_speed_bound·‖ẋ‖ holds
    at every step for every formulation but the pseudoinverse. `SolverConfig.paper` is the
    paper's scheme as written (no guard, eq. 25, one direction).

    formulation: one of `FORMULATIONS`.
    damping_law: "joint_speed" (eq. 14), "residual" (eq. 16) or "condition" (eq. 18).
    qdot_max: bound on ‖θ̇‖ per unit ‖ẋ‖ (rad per task unit) that eq. 10 and 14 enforce.
    lambda_max: cap on λ (task units); None means eq. 10's 1/(2·qdot_max). With the joint
        speed law the guaranteed bound is max(qdot_max, 1/(2·lambda_max)).
    alpha_law: "budget" (default, beyond the paper: α and λ from the filtered solution's
        joint speed, see the module docstring), "joint_speed" (α from eq. 14 at σ̂, as in the
        paper's 2-link case), "constant" (α = alpha_max whatever σ̂, as in its PUMA runs), or
        "command" (eq. 14 at σ̂ with the bound θ̇_max‖ẋ‖/‖ẋ_s‖). The last three take λ from
        σ_eff of eq. 35, generalised to k directions.
    alpha_max: cap (or constant value) of α; None means the effective lambda_max.
    residual_max: ΔR_max of eq. 16, in (0, 1). kappa_max: κ_max of eq. 18, > 1.
    directions: k, how many of the smallest singular directions are estimated and filtered
        (1 to 3; at most m is used).
    estimator: "ritz" (default) is the Rayleigh-Ritz value of J Jᵀ on the iterated subspace;
        "norm" is eq. 25 (σ̂² = 1/‖û'‖ − α² − λ²); "rayleigh" uses ûᵀû'/‖û'‖² in eq. 25
        instead. "norm" and "rayleigh" need directions = 1.
    same_cycle_correction: beyond the paper. When the estimate made this cycle shows that the
        damping taken from the previous cycle was too small, factor once more with the
        damping the new estimate requires.
    bound_guard: check ‖θ̇‖ ≤ joint_speed_bound·‖ẋ‖ on the result and re-factor with more
        damping when it fails (see the module docstring). Default on.
    compute_reference: also take an exact SVD each step to report σ_min and the alignment
        ‖Ûᵀu_m‖ (diagnostics only; costs one SVD).
    pinv_rcond: relative cut-off of the pseudoinverse.
    """

    formulation: str = 'filtered'
    damping_law: str = 'joint_speed'
    qdot_max: float = 1.0
    lambda_max: Optional[float] = None
    alpha_law: str = 'budget'
    alpha_max: Optional[float] = None
    residual_max: float = 0.05
    kappa_max: float = 1.0e4
    directions: int = 2
    estimator: str = 'ritz'
    same_cycle_correction: bool = False
    bound_guard: bool = True
    compute_reference: bool = False
    pinv_rcond: float = 1.0e-10

    @classmethod
    def paper(cls, **fields) -> 'SolverConfig':
        """
        Return the paper's scheme as written: eq. 25, one direction, eq. 35, no guard.

        α from eq. 14 at σ̂ (its 2-link rule; pass alpha_law="constant" and alpha_max for
        its PUMA rule); any other field may be overridden by keyword.
        """
        base = {
            'formulation': 'filtered',
            'alpha_law': 'joint_speed',
            'directions': 1,
            'estimator': 'norm',
            'same_cycle_correction': False,
            'bound_guard': False,
        }
        base.update(fields)
        return cls(**base)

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
        if (
            isinstance(self.directions, bool)
            or not isinstance(self.directions, (int, np.integer))
            or not 1 <= self.directions <= MAX_DIRECTIONS
        ):
            raise ConfigError(
                f'directions={self.directions!r} must be an integer from 1 to {MAX_DIRECTIONS}'
            )
        if self.estimator != 'ritz' and self.directions != 1:
            raise ConfigError(
                f'estimator={self.estimator!r} (eq. 25) estimates one direction only: use '
                f"directions=1 or estimator='ritz' (got directions={self.directions})"
            )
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


@dataclass
class StepResult:
    """
    Outcome of one solver step.

    A record to read, not to change. It is not frozen because a frozen dataclass costs about
    2 µs more per step to build, a tenth of the step.

    qdot: joint velocity (n,). sigma_min: σ̂_min after this step (exact for the pseudoinverse
    and *_exact). lam: the λ used this step. alpha: α of the smallest estimated direction;
    alphas: α of every estimated direction (k,), ascending σ̂. sigma_hat: σ̂ of every
    estimated direction (k,). sigma_eff: the singular value the λ law was evaluated at (σ_eff
    of eq. 35, σ_o of the complement for the budget law, σ̂_min for variable damping, nan where
    no law applies; inf for a command with nothing to damp). tracking_error: eq. 37,
    ‖ẋ − Jθ̇‖/‖ẋ‖ (0 for a zero command). qdot_norm: ‖θ̇‖. alignment: ‖Ûᵀu_m‖ against the
    exact minimum singular vector (|ûᵀu_m| for k = 1), nan unless it was computed.
    sigma_min_exact: nan unless computed. fallback: the Cholesky factor failed (J Jᵀ singular
    with λ = α = 0) and the step was solved again with λ = λ_max. factorisations: Cholesky
    factorisations this step took (1 in the steady state; 0 for the pseudoinverse, which
    takes an SVD). guarded: the bound guard re-factored this step.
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
    factorisations: int = 0
    guarded: bool = False
    alphas: Optional[np.ndarray] = None
    sigma_hat: Optional[np.ndarray] = None


class Solver:
    """Stateful filtered damped least-squares solver; see the module docstring for the maths."""

    def __init__(self, config: Optional[SolverConfig] = None) -> None:
        self._set_config(SolverConfig() if config is None else config)
        self.factorisations = 0  # running total, for diagnostics and benchmarks
        self.steps = 0
        self.reset()

    def _set_config(self, config: SolverConfig) -> None:
        """Validate and keep the settings, with the derived figures each step needs."""
        self._config = config.validate()
        self._form = config.formulation.replace('_exact', '')
        self._exact = config.formulation.endswith('_exact')
        self._qdot_max = float(config.qdot_max)
        self._lambda_cap = config.lambda_cap
        self._alpha_cap = config.alpha_cap
        bound = config.joint_speed_bound
        self._guard_bound = bound if (config.bound_guard and bound < math.inf) else math.inf

    @property
    def config(self) -> SolverConfig:
        return self._config

    @property
    def u_hat(self) -> Optional[np.ndarray]:
        """Return the estimate û of the minimum left singular vector (None before a step)."""
        return None if self._U is None else self._U[:, 0].copy()

    @property
    def subspace(self) -> Optional[np.ndarray]:
        """Return the estimate Û (m×k, orthonormal, column i for σ̂_i ascending), or None."""
        return None if self._U is None else self._U.copy()

    def reset(self) -> None:
        """Forget the estimate; the next step re-initialises it from an exact SVD."""
        self._U = None  # Û, m×k with orthonormal columns, smallest σ̂ first
        self._sig = None  # σ̂ (k,) from the last step, ascending
        self._sigma_o = math.inf  # σ_o of eq. 34 (the complement of Û) from the last step
        self._v1 = None  # power-iteration vector for σ₁ (condition law only)
        self._sigma1 = math.nan

    def reconfigure(self, config: SolverConfig) -> None:
        """
        Replace the settings from the next step on, keeping the estimate of Û and σ̂.

        A change of formulation, estimator or number of directions resets the estimate
        instead: the pseudoinverse and the exact formulations do not maintain Û, and a
        different k needs a different subspace.
        """
        old = self._config
        self._set_config(config)
        if (config.formulation, config.directions, config.estimator) != (
            old.formulation,
            old.directions,
            old.estimator,
        ):
            self.reset()

    # -- public step -----------------------------------------------------------------------

    def step(self, J: np.ndarray, xdot: np.ndarray) -> StepResult:
        """Solve one cycle: joint velocity for task velocity `xdot` at Jacobian `J`."""
        J, xdot, x_norm = self._check(J, xdot)
        cfg = self._config
        self.steps += 1
        if cfg.formulation == 'pseudoinverse':
            return self._pseudoinverse(J, xdot, x_norm)
        exact = self._exact
        svd = (
            np.linalg.svd(J, full_matrices=False)
            if (exact or cfg.compute_reference or self._U is None)
            else None
        )
        if self._U is None or exact:
            self._init_from_svd(svd, xdot)
        JJt = J @ J.T
        if cfg.damping_law == 'condition' and not exact:
            self._update_sigma1(JJt)
        result = self._damped(J, JJt, xdot, x_norm, exact)
        self.factorisations += result.factorisations
        if svd is not None and not exact:
            U, s, _ = svd
            result.sigma_min_exact = float(s[-1])
            result.alignment = subspace_alignment(self._U, U[:, -1])
        elif exact:
            result.sigma_min_exact, result.alignment = result.sigma_min, 1.0
        return result

    # -- formulations ----------------------------------------------------------------------

    def _pseudoinverse(self, J, xdot, x_norm) -> StepResult:
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        keep = s > self._config.pinv_rcond * s[0] if s[0] > 0 else np.zeros_like(s, bool)
        inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
        qdot = Vt.T @ (inv * (U.T @ xdot))
        return _result(
            J,
            xdot,
            x_norm,
            qdot,
            _norm(qdot),
            float(s[-1]),
            0.0,
            np.zeros(0),
            math.nan,
            sigma_min_exact=float(s[-1]),
            alignment=math.nan,
        )

    def _damped(self, J, JJt, xdot, x_norm, exact) -> StepResult:
        cfg = self._config
        U_used = self._U
        s = U_used.T @ xdot  # the estimated components of the command
        xo = xdot - U_used @ s  # and the rest
        lam, alphas, sigma_law = self._choose_damping(xdot, x_norm, s, xo)
        solved = _factor_solve(JJt, xdot, U_used, lam, alphas, with_u=True)
        count = 1
        fallback = solved is None
        if fallback:
            lam = _fallback_lambda(cfg, JJt)
            solved = _factor_solve(JJt, xdot, U_used, lam, alphas, with_u=True)
            count += 1
        z, W = solved
        if not exact:
            self._update_estimate(JJt, W, lam, alphas)
        self._update_sigma_o(x_norm, s, xo, z, U_used, W, lam, exact)
        qdot = J.T @ z
        q_norm = _norm(qdot)
        rechosen = False
        if cfg.same_cycle_correction and not fallback and not exact:
            rechosen = True
            lam, alphas, sigma_law, z, qdot, q_norm, count = self._redo(
                J, JJt, xdot, x_norm, lam, alphas, sigma_law, z, qdot, q_norm, count
            )
        guarded = False
        bound = self._guard_bound
        if q_norm > bound * x_norm * (1 + _SLACK):
            guarded = True
            if not rechosen and not exact:
                lam, alphas, sigma_law, z, qdot, q_norm, count = self._redo(
                    J, JJt, xdot, x_norm, lam, alphas, sigma_law, z, qdot, q_norm, count
                )
            if q_norm > bound * x_norm * (1 + _SLACK):
                # λ = 1/(2B) bounds σ/(σ² + d²) ≤ B for every σ and any α ≥ 0 (eq. 10).
                lam = max(lam, 0.5 / bound)
                again = _factor_solve(JJt, xdot, self._U, lam, alphas, with_u=False)
                count += 1
                z = again[0]
                qdot = J.T @ z
                q_norm = _norm(qdot)
        return _result(
            J,
            xdot,
            x_norm,
            qdot,
            q_norm,
            float(self._sig[0]),
            lam,
            alphas,
            sigma_law,
            fallback=fallback,
            factorisations=count,
            guarded=guarded,
            sigma_hat=self._sig,  # replaced, never changed in place, by the next estimate
        )

    def _redo(self, J, JJt, xdot, x_norm, lam, alphas, sigma_law, z, qdot, q_norm, count):
        """Factor again with the damping this cycle's estimate asks for, if it asks for more."""
        U = self._U
        s = U.T @ xdot
        lam2, alphas2, sigma_law2 = self._choose_damping(xdot, x_norm, s, xdot - U @ s)
        lam2, alphas2 = max(lam, lam2), np.maximum(alphas, alphas2)
        if lam2 > lam * (1 + _SLACK) or np.any(alphas2 > alphas * (1 + _SLACK)):
            again = _factor_solve(JJt, xdot, U, lam2, alphas2, with_u=False)
            count += 1
            if again is not None:  # more damping cannot fail to factor, but never assume
                z, lam, alphas, sigma_law = again[0], lam2, alphas2, sigma_law2
                qdot = J.T @ z
                q_norm = _norm(qdot)
        return lam, alphas, sigma_law, z, qdot, q_norm, count

    # -- damping choice --------------------------------------------------------------------

    def _choose_damping(self, xdot, x_norm, s, xo):
        """λ, α per direction and the σ the λ law saw, from the latest estimate."""
        cfg = self._config
        form = self._form
        k = self._U.shape[1]
        if form == 'constant':
            return self._lambda_cap, np.zeros(k), math.nan
        if form == 'variable':
            return self._law(float(self._sig[0])), np.zeros(k), float(self._sig[0])
        if cfg.alpha_law == 'budget':
            return self._budget_damping(x_norm, s, _norm(xo))
        alphas = np.empty(k)
        for i in range(k):
            if cfg.alpha_law == 'constant':
                alphas[i] = self._alpha_cap
            elif cfg.alpha_law == 'command':
                alphas[i] = joint_speed_lambda(
                    float(self._sig[i]),
                    _singular_budget(x_norm, abs(float(s[i])), self._qdot_max),
                    self._alpha_cap,
                )
            else:
                alphas[i] = joint_speed_lambda(
                    float(self._sig[i]), self._qdot_max, self._alpha_cap
                )
        sigma_eff = _effective_sigma(x_norm, s, self._sig, self._sigma_o)
        return self._law(sigma_eff), alphas, sigma_eff

    def _budget_damping(self, x_norm, s, xo_norm):
        """
        λ and αᵢ from the joint speed of the filtered solution (alpha_law="budget").

        The command splits into the estimated components sᵢ = ûᵢᵀẋ (gains σ̂ᵢ) and the
        complement ẋ_o (gain σ_o). A part of size p along gain σ damped by d moves the joints
        at p·σ/(σ² + d²) (eq. 28), and the parts are orthogonal, so the bound is
        Σ pⱼ² σⱼ²/(σⱼ² + dⱼ²)² ≤ B²‖ẋ‖². The budget is water-filled: every part whose
        undamped speed pⱼ/σⱼ fits the common gain β = √(budget left / Σ p² of the rest) keeps
        d = 0 and pays pⱼ²/σⱼ²; the others get dⱼ from eq. 14 at their own σ with the bound β
        (`budget_damping`), which keeps their gain ≤ β. λ is the complement's d, αᵢ² =
        dᵢ² − λ². With exact σ this holds the bound; the guard covers the estimate's error.
        """
        k = len(s)
        if x_norm == 0.0:
            return 0.0, np.zeros(k), math.inf
        negligible = _NEGLIGIBLE * x_norm
        sizes = [abs(v) for v in s.tolist()]
        sigmas = self._sig.tolist()
        sizes.append(xo_norm)
        sigmas.append(self._sigma_o)
        budget_sq = (_BUDGET_SHARE * self._qdot_max * x_norm) ** 2
        # With a law other than eq. 14, λ comes from that law, and only α fills the budget.
        lam_law = None if self._config.damping_law == 'joint_speed' else self._law(sigmas[k])
        if lam_law is not None:
            budget_sq -= (xo_norm * speed_gain(sigmas[k], lam_law)) ** 2
            sizes[k] = 0.0
        open_ = [j for j in range(k + 1) if sizes[j] > negligible]
        beta = math.inf
        while open_:
            rest = 0.0
            for j in open_:
                rest += sizes[j] * sizes[j]
            beta = math.sqrt(max(budget_sq, 0.0) / rest)
            fits = [j for j in open_ if beta * sigmas[j] >= 1.0]
            if not fits:
                break
            for j in fits:  # undamped speed p/σ within p·β: no damping needed
                budget_sq -= (sizes[j] / sigmas[j]) ** 2
                open_.remove(j)
        damp = [0.0] * (k + 1)
        alpha_cap, lambda_cap = self._alpha_cap, self._lambda_cap
        for j in open_:
            cap = lambda_cap if j == k else max(alpha_cap, lambda_cap)
            damp[j] = budget_damping(sigmas[j], beta, cap)
        lam = damp[k] if lam_law is None else lam_law
        lam_sq = lam * lam
        alphas = np.array(
            [min(math.sqrt(max(damp[i] * damp[i] - lam_sq, 0.0)), alpha_cap) for i in range(k)]
        )
        return lam, alphas, sigmas[k]

    def _law(self, sigma: float) -> float:
        cfg = self._config
        if cfg.damping_law == 'joint_speed':
            return joint_speed_lambda(sigma, self._qdot_max, self._lambda_cap)
        if cfg.damping_law == 'residual':
            return residual_lambda(sigma, cfg.residual_max, self._lambda_cap)
        return condition_lambda(sigma, self._sigma1, cfg.kappa_max, self._lambda_cap)

    # -- estimation ------------------------------------------------------------------------

    def _init_from_svd(self, svd, xdot) -> None:
        U, s, _ = svd
        k = min(self._config.directions, len(s))
        self._U = U[:, ::-1][:, :k].copy()
        self._sig = s[::-1][:k].astype(float)
        self._v1, self._sigma1 = U[:, 0].copy(), float(s[0])
        self._sigma_o = _exact_sigma_o(svd, xdot, k)

    def _update_estimate(self, JJt, W, lam, alphas) -> None:
        """Ritz update of Û and σ̂, or eq. 25 (or its Rayleigh quotient) and eq. 26 for k = 1."""
        est = self._config.estimator
        if est == 'ritz':
            self._U, self._sig = ritz_update(JJt, W)
            return
        u_prime = W[:, 0]
        norm = _norm(u_prime)
        if est == 'rayleigh':
            mu = float(self._U[:, 0] @ u_prime) / (norm * norm)
        else:
            mu = 1.0 / norm
        alpha = float(alphas[0])
        # σ̂² can come out slightly negative from round-off or a poor û; σ ≥ 0 by definition.
        self._sig = np.array([math.sqrt(max(mu - alpha * alpha - lam * lam, 0.0))])
        self._U = (u_prime / norm)[:, None]

    def _update_sigma_o(self, x_norm, s, xo, z, U_used, W, lam, exact) -> None:
        """Eq. 32-34: σ_o from the part of z not due to the estimated components of ẋ."""
        if exact or x_norm == 0.0:
            return  # a zero command tells nothing about σ_o: keep the last value
        xo_norm = _norm(xo)
        if xo_norm <= _NEGLIGIBLE * x_norm:
            return
        if self._config.estimator == 'ritz':
            # A⁻¹Û was solved anyway: its part of z is W s exactly, no model needed.
            zo = z - W @ s
        else:
            # The paper's eq. 32: 1/(σ_m² + α² + λ²) is what eq. 25 measured, ‖û'‖.
            zo = z - U_used[:, 0] * (float(s[0]) * _norm(W[:, 0]))
        zo_norm = _norm(zo)
        if zo_norm == 0.0:
            self._sigma_o = math.inf
            return
        sigma_o_sq = xo_norm / zo_norm - lam * lam
        # σ_o lives in the complement of the estimated directions, so it is at least the
        # largest σ̂; the floor also absorbs a negative σ_o² from the model of eq. 33.
        self._sigma_o = max(math.sqrt(max(sigma_o_sq, 0.0)), float(self._sig[-1]))

    def _update_sigma1(self, JJt) -> None:
        """One power-iteration step per cycle for σ₁ (needed by the condition law only)."""
        w = JJt @ self._v1
        norm = _norm(w)
        if norm > 0.0:
            self._v1 = w / norm
            self._sigma1 = math.sqrt(float(self._v1 @ JJt @ self._v1))

    # -- input checks ----------------------------------------------------------------------

    def _check(self, J, xdot):
        """Return J, ẋ as float arrays and ‖ẋ‖, or raise naming the problem."""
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
        x_sq = float(xdot @ xdot)
        flat = J.reshape(-1)
        # A NaN or Inf entry makes these sums of squares non-finite; only an overflow of a
        # finite |entry| > 1e154 does too, so the exact (slower) check runs only then.
        if not math.isfinite(x_sq + float(flat @ flat)) and not (
            np.isfinite(J).all() and np.isfinite(xdot).all()
        ):
            raise InputError('J and xdot must be finite; got a NaN or Inf entry')
        if self._U is not None and self._U.shape[0] != m:
            self.reset()  # the task changed size: the old estimate means nothing now
        return J, xdot, math.sqrt(x_sq)


# -- free helpers ----------------------------------------------------------------------------


def _factor_solve(JJt, xdot, U, lam, alphas, with_u):
    """
    Cholesky of J Jᵀ + Σ αᵢ²ûᵢûᵢᵀ + λ²I and the right-hand sides [ẋ, Û] (eq. 22/27).

    Returns (z, W = A⁻¹Û or None) or None when the matrix is not positive definite
    (λ = α = 0 at a singular J). LAPACK directly: no explicit inverse, no wrapper overhead.
    """
    m = JJt.shape[0]
    A = JJt.copy()
    if lam > 0.0:  # λ = 0 is the budget law's usual case away from singularities
        A.flat[:: m + 1] += lam * lam
    if alphas.any():
        Ua = U * alphas
        A += Ua @ Ua.T
    c, info = dpotrf(A, lower=0, clean=0, overwrite_a=1)
    if info != 0:
        return None
    k = U.shape[1] if with_u else 0
    rhs = np.empty((m, 1 + k))
    rhs[:, 0] = xdot
    if with_u:
        rhs[:, 1:] = U
    Z, info = dpotrs(c, rhs, lower=0, overwrite_b=1)
    # a sum that is not finite: a NaN or Inf in Z (or an overflow, which damping also cures)
    if info != 0 or not math.isfinite(float(Z.sum())):
        return None
    return Z[:, 0], (Z[:, 1:] if with_u else None)


def _fallback_lambda(cfg: SolverConfig, JJt) -> float:
    """Damping for a failed factorisation: λ_max, or a round-off-sized λ if λ_max is 0."""
    tiny = math.sqrt(np.finfo(float).eps * max(float(np.trace(JJt)), 1.0))
    return max(cfg.lambda_cap, tiny)


def _effective_sigma(x_norm, s, sigmas, sigma_o) -> float:
    """
    Eq. 29, 30, 35 for k directions, inf for a zero command.

    (‖ẋ‖/σ_eff)² = Σᵢ (sᵢ/σ̂ᵢ)² + (‖ẋ_o‖/σ_o)², sᵢ = ûᵢᵀẋ.
    """
    if x_norm == 0.0:
        return math.inf
    xs_sq = float(s @ s)
    xo_norm = math.sqrt(max(x_norm * x_norm - xs_sq, 0.0))
    inv_sq = 0.0
    parts = [(abs(float(si)), float(sg)) for si, sg in zip(s, sigmas)] + [(xo_norm, sigma_o)]
    for part, sigma in parts:
        if part > _NEGLIGIBLE * x_norm:
            if sigma == 0.0:
                return 0.0
            inv_sq += (part / sigma) ** 2
    return math.inf if inv_sq == 0.0 else x_norm / math.sqrt(inv_sq)


def _singular_budget(x_norm, xs_norm, qdot_max) -> float:
    """
    θ̇_max·‖ẋ‖/‖ẋ_s‖: the joint-speed bound per unit of the singular component alone.

    Beyond the paper (alpha_law="command"): eq. 14 applied to the singular component with
    the whole budget of the command, so a command with a small singular part is damped less.
    """
    if xs_norm <= _NEGLIGIBLE * x_norm:
        return math.inf
    # ‖ẋ‖/‖ẋ_s‖ ≥ 1 in exact arithmetic; the floor also covers a ‖ẋ‖² that underflowed to 0
    # for a command of ~1e-160, which must not turn into a zero budget (infinite damping).
    return qdot_max * max(x_norm / xs_norm, 1.0)


def _exact_sigma_o(svd, xdot, k=1) -> float:
    """σ_o of the exact reference: ‖ẋ_o‖/‖J⁺ẋ_o‖ over all but the k smallest directions."""
    U, s, _ = svd
    if len(s) <= k:
        return math.inf
    comps = U[:, :-k].T @ xdot
    xo_norm = _norm(comps)
    if xo_norm == 0.0:
        return math.inf
    if np.any(s[:-k] == 0.0):
        return 0.0
    return xo_norm / _norm(comps / s[:-k])


def _result(
    J, xdot, x_norm, qdot, q_norm, sigma_min, lam, alphas, sigma_eff, **extra
) -> StepResult:
    err = _norm(xdot - J @ qdot) / x_norm if x_norm > 0.0 else 0.0
    return StepResult(
        qdot=qdot,
        sigma_min=sigma_min,
        lam=lam,
        alpha=float(alphas[0]) if len(alphas) else 0.0,
        sigma_eff=sigma_eff,
        tracking_error=err,
        qdot_norm=q_norm,
        alphas=alphas,
        **extra,
    )


# -- frozen copy of core/damping.py --------------------------------------------------------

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


# -- frozen copy of core/subspace.py -------------------------------------------------------

def ritz_update(JJt: np.ndarray, W: np.ndarray):
    """
    Return (Û, σ̂): orthonormal Ritz vectors of J Jᵀ over span W and their σ, ascending.

    W is m×k with k ≥ 1, the inverse-iteration images A⁻¹Û of the previous estimate.
    Û (m×k) has orthonormal columns, column i the direction of σ̂_i; σ̂ ≥ 0.
    """
    k = W.shape[1]
    if k == 1:
        w = W[:, 0]
        u = w / math.sqrt(float(w @ w))
        return u[:, None], np.array([math.sqrt(max(float(u @ JJt @ u), 0.0))])
    if k == 2:
        two = _ritz2(JJt, W)
        if two is not None:
            return two
    return _ritz_general(JJt, W)


def _ritz2(JJt: np.ndarray, W: np.ndarray):
    """
    Return k = 2 in closed form: Gram-Schmidt in scalars, a 2×2 Jacobi rotation, one product.

    The same Rayleigh-Ritz step as `_ritz_general` at a third of its Python overhead; None
    when the two columns are (numerically) parallel, which the general path handles.
    """
    (g11, g12), (_, g22) = (W.T @ W).tolist()
    (h11, h12), (h21, h22) = (W.T @ (JJt @ W)).tolist()
    if not g11 > 0.0:
        return None
    n1 = math.sqrt(g11)
    r = g12 / n1
    n2_sq = g22 - r * r
    if not n2_sq > 1e-10 * g22:
        return None
    n2 = math.sqrt(n2_sq)
    # Q = W R⁻¹ with R⁻¹ = [[a, b], [0, d]]; the projected matrix is R⁻ᵀ (Wᵀ JJᵀ W) R⁻¹.
    a, b, d = 1.0 / n1, -r / (n1 * n2), 1.0 / n2
    h = 0.5 * (h12 + h21)
    p11 = a * a * h11
    p12 = a * (b * h11 + d * h)
    p22 = b * b * h11 + 2.0 * b * d * h + d * d * h22
    mean, rad = 0.5 * (p11 + p22), math.hypot(0.5 * (p11 - p22), p12)
    theta = 0.5 * math.atan2(2.0 * p12, p11 - p22)  # (cos, sin): the larger eigenvector
    c, s = math.cos(theta), math.sin(theta)
    T = np.array([[b * c - a * s, a * c + b * s], [d * c, d * s]])
    sig = np.array([math.sqrt(max(mean - rad, 0.0)), math.sqrt(max(mean + rad, 0.0))])
    return W @ T, sig


def _ritz_general(JJt: np.ndarray, W: np.ndarray):
    """Return any k: Cholesky-QR and Rayleigh-Ritz in one LAPACK call (dsygv), QR fallback."""
    # Columns scaled to unit length first: inverse iteration stretches them by up to
    # (σ_k² + d²)/(σ_1² + d²), and the Gram matrix would square that spread.
    Wn = W / np.sqrt(np.einsum('ij,ij->j', W, W))
    gram = Wn.T @ Wn
    proj = Wn.T @ (JJt @ Wn)
    # Generalised symmetric eigenproblem Wᵀ JJᵀ W y = μ WᵀW y: the Cholesky-QR of W and the
    # Rayleigh-Ritz step in one LAPACK call; Û = W y comes out orthonormal.
    mu, y, info = dsygv(proj, gram, itype=1, jobz='V', uplo='L')
    if info != 0:  # columns (numerically) dependent: fall back to Householder QR
        Q, _ = np.linalg.qr(Wn)
        mu, y = np.linalg.eigh(Q.T @ JJt @ Q)
        return Q @ y, np.sqrt(np.maximum(mu, 0.0))
    U = Wn @ y
    return U, np.sqrt(np.maximum(mu, 0.0))


def subspace_alignment(U_hat: np.ndarray, u_min: np.ndarray) -> float:
    """‖Ûᵀu_m‖: the part of the exact minimum singular vector inside the estimated span."""
    c = U_hat.T @ u_min
    return min(math.sqrt(float(c @ c)), 1.0)
