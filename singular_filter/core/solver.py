"""
Damped least-squares inverse kinematics with numerical filtering (Maciejewski & Klein 1988).

One `Solver` per arm is stepped once per control cycle with the task Jacobian J (m×n, m ≤ n)
and the commanded task velocity ẋ (m,), and returns the joint velocity θ̇ (n,) with its
diagnostics. The formulations, selected by name in `SolverConfig.formulation`:

``constant``
    Eq. 19-21: (J Jᵀ + λ²I) z = ẋ, θ̇ = Jᵀz through one Cholesky factor, λ = λ_max fixed.
``variable``
    The same, with λ set by a damping law (eq. 14, 16 or 18) from σ̂_min, capped by λ_max.
``filtered``
    Eq. 27 generalised to k estimated directions: (J Jᵀ + Σᵢ αᵢ² ûᵢûᵢᵀ + λ²I) z = ẋ. Each αᵢ
    damps only its own direction ûᵢ and comes from its own σ̂ᵢ; λ damps what is left.
``pseudoinverse``, ``variable_exact``, ``filtered_exact``
    Baselines with an exact SVD every step (`singular_filter.core.exact`): θ̇ = J⁺ẋ, and the
    two laws above with the exact SVD of the current J in place of the estimate.

A step is composed of pieces, chosen once when the configuration is set (`compose`):

1. the estimator (`singular_filter.core.subspace`): Û, σ̂ from the previous cycle; the
   first step starts them from an exact SVD (`RitzEstimator`, the default, Rayleigh-Ritz on
   k directions; `NormEstimator`, the paper's eq. 25-26; `ExactEstimator`, the SVD twin);
2. the damping choice (`singular_filter.core.damping_choice`): λ and αᵢ from the estimate
   and the command's components s = Ûᵀẋ (`BudgetGains`, the default, water-filled from the
   joint speed the filtered solution produces; `PaperGains`, section V's α laws and eq. 35;
   `VariableDamping`; `ConstantDamping`);
3. one Cholesky factor of A = J Jᵀ + Σᵢ αᵢ²ûᵢûᵢᵀ + λ²I solving [z, W] = A⁻¹[ẋ, Û] (eq. 22
   and 27), θ̇ = Jᵀz (eq. 21); should A not factor (λ = α = 0 at an exactly singular J), the
   fallback λ = λ_max;
4. the estimator's update from W (eq. 24-26, or Rayleigh-Ritz) and σ_o (eq. 32-34);
5. optionally the same-cycle correction (factor again when this cycle's estimate asks for
   more damping than the last one's) and the bound guard (below).

`SolverConfig()` composes RitzEstimator(k = 2) + BudgetGains + guard; `SolverConfig.paper()`
composes NormEstimator + PaperGains, no guard. The steady state takes no SVD and one
factorisation per cycle.

Guard (``bound_guard``, on by default): after the solve ‖θ̇‖ is known exactly, so the bound
B = `SolverConfig.joint_speed_bound` is checked on the result itself. If a stale estimate let
‖θ̇‖ exceed B‖ẋ‖, the step is factored again with the damping of this cycle's estimate, and if
that still exceeds it, with λ = 1/(2B), which bounds every direction (eq. 10) whatever the
estimate: with M = Σ αᵢ²ûᵢûᵢᵀ + λ²I ⪰ λ²I, ‖Jᵀ(J Jᵀ + M)⁻¹ẋ‖ ≤ ‖ẋ‖/(2λ)
(docs/reproduction.md, "The guard"). The bound therefore holds at every step;
`StepResult.factorisations` counts the cost.

Inputs are checked once, in `Solver.step`; `Solver.step_trusted` is the same step for a
caller that has checked them itself (the controller's cycle).

Units: J maps joint rates (rad/s) to task rates; ẋ and the diagnostics use the same task units.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs
from singular_filter.core.damping import check_law_settings, lambda_max_from_qdot_max
from singular_filter.core.damping_choice import (
    BudgetGains,
    ConstantDamping,
    Damping,
    lambda_law,
    PaperGains,
    VariableDamping,
)
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.exact import ExactEstimator, pseudoinverse_step
from singular_filter.core.subspace import Estimate, norm, NormEstimator, RitzEstimator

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

# Relative slack of the bound checks: round-off in ‖θ̇‖ is not a violation.
_SLACK = 1e-9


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
        """
        Raise ConfigError naming the field and value if anything is out of its domain.

        A config is frozen, so one that passed stays valid: it is checked once, however
        many layers (controller, solvers, node) ask.
        """
        if self.__dict__.get('_valid', False):
            return self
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
        object.__setattr__(self, '_valid', True)  # not a field: eq, hash and repr ignore it
        return self


@dataclass(slots=True)
class StepResult:
    """
    Outcome of one solver step.

    A record to read, not to change. It is not frozen because a frozen dataclass costs about
    2 µs more per step to build; slots make it cheap to build and to read.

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
        self._estimate = Estimate()
        self.factorisations = 0  # running total, for diagnostics and benchmarks
        self.steps = 0
        self._set_config(SolverConfig() if config is None else config)

    def _set_config(self, config: SolverConfig) -> None:
        """Validate and keep the settings, and compose the step they select."""
        self._config = config.validate()
        self._step = compose(config, self._estimate)
        self._system = getattr(self._step, 'system', None)  # the pseudoinverse factors nothing

    @property
    def config(self) -> SolverConfig:
        return self._config

    @property
    def u_hat(self) -> Optional[np.ndarray]:
        """Return the estimate û of the minimum left singular vector (None before a step)."""
        U = self._estimate.U
        return None if U is None else U[:, 0].copy()

    @property
    def subspace(self) -> Optional[np.ndarray]:
        """Return the estimate Û (m×k, orthonormal, column i for σ̂_i ascending), or None."""
        U = self._estimate.U
        return None if U is None else U.copy()

    @property
    def system(self) -> Optional['CholeskySolve']:
        """
        Return the last step's factored system A = J Jᵀ + Σ αᵢ²ûᵢûᵢᵀ + λ²I, or None.

        ``again(b)`` solves A z = b with its factor (`CholeskySolve`), A with the step's λ and
        αᵢ and the estimate Û the step damped: the one before the step's update (after it
        where the guard factored again), not `subspace`. None for the pseudoinverse, which
        factors nothing, and after a factorisation that failed. Valid until the next step.
        """
        system = self._system
        return system if system is not None and system.factored else None

    def reset(self) -> None:
        """Forget the estimate; the next step re-initialises it from an exact SVD."""
        self._estimate.clear()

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

    def step(self, J: np.ndarray, xdot: np.ndarray) -> StepResult:
        """Solve one cycle: joint velocity for task velocity `xdot` at Jacobian `J`."""
        J, xdot, x_norm = self._check(J, xdot)
        return self.step_trusted(J, xdot, x_norm)

    def step_trusted(self, J: np.ndarray, xdot: np.ndarray, x_norm: float) -> StepResult:
        """
        Return `step` for inputs the caller has checked as `step` would, with nothing re-checked.

        J: finite float (m, n), m ≤ n; xdot: finite float (m,); x_norm = ‖xdot‖; m the same
        as in the previous step (or `reset` called since). The controller's cycle checks q
        and the twist once, and its Jacobian and task vector follow from them.
        """
        self.steps += 1
        result = self._step(J, xdot, x_norm)
        self.factorisations += result.factorisations
        return result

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
        x_sq = float(xdot.dot(xdot))
        flat = J.reshape(-1)
        # A NaN or Inf entry makes these sums of squares non-finite; only an overflow of a
        # finite |entry| > 1e154 does too, so the exact (slower) check runs only then.
        if not math.isfinite(x_sq + float(flat.dot(flat))) and not (
            np.isfinite(J).all() and np.isfinite(xdot).all()
        ):
            raise InputError('J and xdot must be finite; got a NaN or Inf entry')
        U = self._estimate.U
        if U is not None and U.shape[0] != m:
            self.reset()  # the task changed size: the old estimate means nothing now
        return J, xdot, math.sqrt(x_sq)


def compose(config: SolverConfig, est: Estimate):
    """
    Return the step `config` selects: a callable (J, ẋ, ‖ẋ‖) -> StepResult on `est`.

    The pieces are chosen here, once, so that the step itself tests no setting.
    """
    if config.formulation == 'pseudoinverse':
        rcond = config.pinv_rcond
        return lambda J, xdot, x_norm: pseudoinverse_step(J, xdot, x_norm, rcond, StepResult)
    k = config.directions
    if config.formulation.endswith('_exact'):
        estimator = ExactEstimator(k)
    elif config.estimator == 'ritz':
        estimator = RitzEstimator(k, config.compute_reference)
    else:
        estimator = NormEstimator(config.compute_reference, config.estimator == 'rayleigh')
    law = lambda_law(config)
    form = config.formulation.replace('_exact', '')
    if form == 'constant':
        damping = ConstantDamping(config.lambda_cap)
    elif form == 'variable':
        damping = VariableDamping(law)
    elif config.alpha_law == 'budget':
        damping = BudgetGains(config, law)
    else:
        damping = PaperGains(law, config.alpha_law, float(config.qdot_max), config.alpha_cap)
    bound = config.joint_speed_bound
    return FilteredStep(
        est,
        estimator,
        damping,
        guard_bound=bound if (config.bound_guard and bound < math.inf) else math.inf,
        correct=config.same_cycle_correction and estimator.refines,
        track_sigma1=config.damping_law == 'condition' and estimator.refines,
        fallback_cap=config.lambda_cap,
    )


class _Solution:
    """The damping in force this step, its solution z, θ̇, ‖θ̇‖ and factorisations so far."""

    __slots__ = ('damping', 'z', 'qdot', 'q_norm', 'factorisations')

    def __init__(self, damping: Damping, z, qdot, q_norm: float, factorisations: int) -> None:
        self.damping, self.z, self.qdot, self.q_norm = damping, z, qdot, q_norm
        self.factorisations = factorisations


class FilteredStep:
    """
    One damped step composed of an estimator and a damping choice (module docstring, 1-5).

    guard_bound: B of the bound guard (inf: no guard). correct: the same-cycle correction.
    track_sigma1: one power-iteration step for σ₁ per cycle (the condition law).
    fallback_cap: λ_max, the damping of a factorisation that failed undamped.
    """

    __slots__ = (
        '_est',
        '_estimator',
        '_damping',
        '_bound',
        '_correct',
        '_sigma1',
        '_cap',
        '_chol',
        '_svd_always',
    )

    def __init__(
        self, est, estimator, damping, guard_bound, correct, track_sigma1, fallback_cap
    ) -> None:
        self._est, self._estimator, self._damping = est, estimator, damping
        self._bound, self._correct = guard_bound, correct
        self._sigma1, self._cap = track_sigma1, fallback_cap
        self._chol = CholeskySolve()
        # an SVD every step (exact estimate or diagnostics), else only to start the estimate
        self._svd_always = not estimator.refines or estimator.reference

    @property
    def system(self) -> 'CholeskySolve':
        """Return the factored system of the last step (`Solver.system`)."""
        return self._chol

    def __call__(self, J, xdot, x_norm) -> StepResult:
        est, estimator = self._est, self._estimator
        svd = estimator.begin(est, J, xdot) if (self._svd_always or est.U is None) else None
        JJt = J.dot(J.T)
        if self._sigma1:
            est.update_sigma1(JJt)
        U_used = est.U
        s = xdot.dot(U_used)  # the estimated components of the command, Ûᵀẋ
        xo_norm = norm(xdot - U_used.dot(s))  # and the size of the rest
        d = self._damping.choose(est, x_norm, s, xo_norm)
        solve = self._chol.solve
        solved = solve(JJt, xdot, U_used, d, True)
        count = 1
        fallback = solved is None
        if fallback:
            d = Damping(fallback_lambda(self._cap, JJt), d.alphas, d.sigma_law, d.filtered)
            solved = solve(JJt, xdot, U_used, d, True)
            count = 2
            if solved is None:  # λ > 0 makes A positive definite: only an overflow gets here
                raise np.linalg.LinAlgError('J Jᵀ + λ²I did not factor even with λ = λ_max')
        z, W = solved
        estimator.update(est, JJt, W, d.lam, d.alphas, z, s, x_norm, xo_norm)
        qdot = z.dot(J)  # Jᵀz
        q_norm = norm(qdot)
        guarded = False
        if (self._correct and not fallback) or q_norm > self._bound * x_norm * (1 + _SLACK):
            sol = _Solution(d, z, qdot, q_norm, count)
            guarded = self._correct_and_guard(J, JJt, xdot, x_norm, fallback, sol)
            d, qdot, q_norm, count = sol.damping, sol.qdot, sol.q_norm, sol.factorisations
        alphas = d.alphas
        result = StepResult(
            qdot,
            float(est.sig[0]),
            d.lam,
            float(alphas[0]) if len(alphas) else 0.0,
            d.sigma_law,
            norm(xdot - J.dot(qdot)) / x_norm if x_norm > 0.0 else 0.0,
            q_norm,
            math.nan,
            math.nan,
            fallback,
            count,
            guarded,
            alphas,
            est.sig,  # replaced, never changed in place, by the next estimate
        )
        if svd is not None:
            estimator.report(result, est, svd)
        return result

    def _correct_and_guard(self, J, JJt, xdot, x_norm, fallback, sol: _Solution) -> bool:
        """
        Apply the same-cycle correction and the bound guard to `sol`; return True if guarded.

        The correction (when on, and the step did not fall back) re-chooses the damping from
        this cycle's estimate. The guard, if ‖θ̇‖ > B‖ẋ‖ still, does the same (unless the
        correction just did) and, if that is not enough, damps every direction by 1/(2B).
        """
        rechosen = self._correct and not fallback
        if rechosen:
            self._rechoose(J, JJt, xdot, x_norm, sol)
        bound = self._bound
        if not sol.q_norm > bound * x_norm * (1 + _SLACK):
            return False
        if not rechosen and self._estimator.refines:
            self._rechoose(J, JJt, xdot, x_norm, sol)
        if sol.q_norm > bound * x_norm * (1 + _SLACK):
            self._damp_everything(J, JJt, xdot, bound, sol)
        return True

    def _rechoose(self, J, JJt, xdot, x_norm, sol: _Solution) -> None:
        """Factor again with the damping this cycle's estimate asks for, if it asks for more."""
        est = self._est
        U = est.U
        s = U.T @ xdot
        now = self._damping.choose(est, x_norm, s, norm(xdot - U @ s))
        old = sol.damping
        lam, alphas = max(old.lam, now.lam), np.maximum(old.alphas, now.alphas)
        if lam > old.lam * (1 + _SLACK) or np.any(alphas > old.alphas * (1 + _SLACK)):
            more = Damping(lam, alphas, now.sigma_law, bool(alphas.any()))
            again = self._chol.solve(JJt, xdot, U, more, False)
            sol.factorisations += 1
            if again is not None:  # more damping cannot fail to factor, but never assume
                sol.damping = more
                sol.z = again[0]
                sol.qdot = J.T @ sol.z
                sol.q_norm = norm(sol.qdot)

    def _damp_everything(self, J, JJt, xdot, bound, sol: _Solution) -> None:
        """λ = 1/(2B) bounds σ/(σ² + d²) ≤ B for every σ and any α ≥ 0 (eq. 10)."""
        old = sol.damping
        more = Damping(max(old.lam, 0.5 / bound), old.alphas, old.sigma_law, old.filtered)
        again = self._chol.solve(JJt, xdot, self._est.U, more, False)
        sol.factorisations += 1
        if again is None:  # λ > 0 makes A positive definite: only an overflow gets here
            raise np.linalg.LinAlgError('J Jᵀ + λ²I did not factor with λ = 1/(2B)')
        sol.damping = more
        sol.z = again[0]
        sol.qdot = J.T @ sol.z
        sol.q_norm = norm(sol.qdot)


class CholeskySolve:
    """
    Eq. 22 and 27: one Cholesky factor of A = J Jᵀ + Σ αᵢ²ûᵢûᵢᵀ + λ²I, solving [ẋ, Û].

    LAPACK directly (dpotrf, dpotrs): no explicit inverse, no wrapper overhead. A and the
    right-hand sides live in Fortran-ordered buffers kept from cycle to cycle, so LAPACK
    works in place and no copy is made; what `solve` returns are views of them, valid until
    the next `solve` (the step consumes them before that).

    The factor of the last successful `solve` stays in its buffer until the next one: `again`
    solves A z = b with it (the posture objective's projection, core.posture, takes no second
    factorisation); `factored` says whether there is one (not before the first `solve`, nor
    after one that failed).
    """

    __slots__ = ('_A', '_diag', '_rhs', '_factor')

    def __init__(self) -> None:
        self._A = self._diag = self._rhs = np.empty((0, 0))
        self._factor = None

    @property
    def factored(self) -> bool:
        """Return True if the last `solve` succeeded: `again` solves with its A."""
        return self._factor is not None

    def _allocate(self, m: int, k: int) -> None:
        self._A = np.empty((m, m), order='F')
        self._diag = self._A.T.reshape(-1)[:: m + 1]  # a view of A's diagonal
        self._rhs = np.empty((m, 1 + k), order='F')

    def solve(self, JJt, xdot, U, d: Damping, with_u: bool):
        """
        Return (z, W = A⁻¹Û or None), or None when A is not positive definite.

        A fails to factor at λ = α = 0 and a singular J; a Z that is not finite (an
        overflow, which more damping also cures) is reported the same way.
        """
        m, k = U.shape
        self._factor = None  # A is overwritten below: no factor is kept unless this succeeds
        A, rhs = self._A, self._rhs
        if A.shape[0] != m or rhs.shape[1] != 1 + k:
            self._allocate(m, k)
            A, rhs = self._A, self._rhs
        A[...] = JJt
        lam = d.lam
        if lam > 0.0:  # λ = 0 is the budget law's usual case away from singularities
            self._diag += lam * lam
        if d.filtered:
            Ua = U * d.alphas
            A += Ua @ Ua.T
        c, info = dpotrf(A, lower=0, clean=0, overwrite_a=1)
        if info != 0:
            return None
        rhs[:, 0] = xdot
        if with_u:
            rhs[:, 1:] = U
        else:
            rhs = rhs[:, :1]
        Z, info = dpotrs(c, rhs, lower=0, overwrite_b=1)
        # a sum that is not finite: a NaN or Inf in Z (or an overflow, which damping also cures);
        # summed as a list of Z's entries (Zᵀ is C-ordered: a view), about half of Z.sum()'s cost
        if info != 0 or not math.isfinite(sum(Z.T.reshape(-1).tolist())):
            return None
        self._factor = c
        return Z[:, 0], (Z[:, 1:] if with_u else None)

    def again(self, b: np.ndarray) -> np.ndarray:
        """Return A⁻¹b (m,) with the factor of the last `solve` (`factored` must be True)."""
        return dpotrs(self._factor, b, lower=0)[0]


def fallback_lambda(lambda_cap: float, JJt) -> float:
    """Damping for a failed factorisation: λ_max, or a round-off-sized λ if λ_max is 0."""
    tiny = math.sqrt(np.finfo(float).eps * max(float(np.trace(JJt)), 1.0))
    return max(lambda_cap, tiny)
