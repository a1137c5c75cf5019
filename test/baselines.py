"""
Peer methods reimplemented with the `Solver.step(J, xdot) -> StepResult` protocol.

The benchmarks compare the filter against them (``benchmarks.solver_cost``,
``benchmarks.tracking``); ``test_baselines.py`` checks that they do what the peers do.

``MoveItServoStyle``: MoveIt Servo's singularity handling, from moveit2
``moveit_ros/moveit_servo/src/utils/common.cpp``, ``velocityScalingFactorForSingularity``
(read at commit 00081cb1012db1300a02533c85edfa3a988e9f7e), with its thresholds
``lower_singularity_threshold`` = 17, ``hard_stop_singularity_threshold`` = 30 and
``leaving_singularity_threshold_multiplier`` = 2 (the values of
``moveit_servo/config/panda_simulated_config.yaml``; the generated parameter file
``src/servo_parameters.yaml`` defaults the hard stop to 90). Per cycle:

1. SVD J = U S Vᵀ, condition number κ = σ₁/σ_m, u = U[:, m-1].
2. Direction test: step the joints by J⁺(u/100), take κ' at the new configuration; if
   κ' <= κ the sign of u is flipped, so that u points towards the singularity. The command
   approaches the singularity when u·ẋ > 0.
3. Upper threshold κ_u = κ_hard when approaching, else κ_low + m_leave (κ_hard − κ_low).
4. Scale s = 1 for κ <= κ_low; s = 1 − (κ − κ_low)/(κ_u − κ_low) for κ_low < κ < κ_hard;
   s = 0 (halt) for κ >= κ_hard, *whichever the direction* (as in the code: this is why a
   halted Servo cannot be driven out by Cartesian commands).
5. θ̇ = s · J⁺ẋ (Servo solves with the undamped pseudoinverse, then scales).

MoveIt then scales θ̇ uniformly so that no joint exceeds its URDF velocity limit
(``jointLimitVelocityScalingFactor``); here the optional ``speed_bound`` plays that part
with a bound on ‖θ̇‖ per unit ‖ẋ‖, the same bound the damped solvers guarantee, so that the
methods are compared at one joint-speed bound. Differences from Servo, on purpose: the
pseudoinverse drops singular values below ``rcond·σ₁`` (Servo inverts S outright and gets
Inf at an exact singularity), and m may be below 6 (Servo reads U.col(dims-1) of a 6-row
Jacobian; it reads out of bounds on arms with fewer than 6 joints).

``KdlWdls``: KDL's ``ChainIkSolverVel_wdls::CartToJnt`` (orocos_kinematics_dynamics,
``orocos_kdl/src/chainiksolvervel_wdls.cpp``, read at commit
202d0b746c9b63774ecf57f5e74880e8074d322f) with identity weights: a full SVD every cycle;
with σ_min the smallest of the m singular values,

    λ_s = λ·sqrt(1 − (σ_min/ε)²) if σ_min < ε, else 0,
    θ̇ = Σᵢ vᵢ gᵢ (uᵢᵀẋ),  gᵢ = σᵢ/(σᵢ² + λ_s²) if σᵢ < ε, else 1/σᵢ.

KDL's defaults are ε = 1e-5 and λ = 0 (no damping); the benchmarks use ε = 1/θ̇_max (where
an undamped direction reaches the joint-speed bound) and λ = 1/(2θ̇_max) (eq. 10).

Units: as for the Solver, J maps rad/s to task units/s; κ is dimensionless but mixes the
task's units (metres and radians unless a TaskSpace scales them).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Optional

import numpy as np
from singular_filter.core.errors import ConfigError, ShapeError
from singular_filter.core.solver import StepResult
from singular_filter.core.status import Status

JacobianAt = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ServoThresholds:
    """MoveIt Servo's singularity thresholds (condition numbers) and leaving multiplier."""

    lower: float = 17.0
    hard_stop: float = 30.0
    leaving_multiplier: float = 2.0

    def validate(self) -> 'ServoThresholds':
        """Raise ConfigError unless 0 < lower < hard_stop and the multiplier is > 0."""
        if not (0.0 < self.lower < self.hard_stop and math.isfinite(self.hard_stop)):
            raise ConfigError(
                f'thresholds lower={self.lower!r}, hard_stop={self.hard_stop!r}'
                ' must satisfy 0 < lower < hard_stop < inf'
            )
        if not (self.leaving_multiplier > 0.0 and math.isfinite(self.leaving_multiplier)):
            raise ConfigError(f'leaving_multiplier={self.leaving_multiplier!r} must be > 0')
        return self


def servo_singularity_scale(
    condition: float, approaching: bool, thresholds: ServoThresholds = ServoThresholds()
) -> tuple[float, Status]:
    """Servo's velocity scale in [0, 1] and status for condition number κ (steps 3-4 above)."""
    t = thresholds
    band = t.hard_stop - t.lower
    upper = t.hard_stop if approaching else t.lower + band * t.leaving_multiplier
    if condition >= t.hard_stop or math.isnan(condition):
        return 0.0, Status.HALT_FOR_SINGULARITY
    if condition > t.lower:
        status = (
            Status.DECELERATE_FOR_APPROACHING_SINGULARITY
            if approaching
            else Status.DECELERATE_FOR_LEAVING_SINGULARITY
        )
        return 1.0 - (condition - t.lower) / (upper - t.lower), status
    return 1.0, Status.NO_WARNING


@dataclass
class ServoStep(StepResult):
    """A StepResult with Servo's velocity scale and status of the cycle."""

    scale: float = 1.0
    status: Status = Status.NO_WARNING
    condition: float = math.nan


def _check(J, xdot) -> tuple[np.ndarray, np.ndarray]:
    J = np.asarray(J, dtype=float)
    xdot = np.asarray(xdot, dtype=float)
    if J.ndim != 2 or J.shape[0] > J.shape[1] or xdot.shape != (J.shape[0],):
        raise ShapeError(
            f'need J (m, n) with m <= n and xdot (m,); got J {J.shape}, xdot {xdot.shape}'
        )
    return J, xdot


def _pinv_apply(U, s, Vt, x, rcond) -> np.ndarray:
    keep = s > rcond * s[0] if s[0] > 0 else np.zeros_like(s, bool)
    inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)
    return Vt.T @ (inv * (U.T @ x))


def _condition(s) -> float:
    return math.inf if s[-1] == 0.0 else float(s[0] / s[-1])


def _step_result(J, xdot, qdot, sigma_min, lam, cls=StepResult, **extra) -> StepResult:
    x_norm = float(np.linalg.norm(xdot))
    err = float(np.linalg.norm(xdot - J @ qdot)) / x_norm if x_norm > 0.0 else 0.0
    return cls(
        qdot=qdot,
        sigma_min=sigma_min,
        lam=lam,
        alpha=0.0,
        sigma_eff=math.nan,
        tracking_error=err,
        qdot_norm=float(np.linalg.norm(qdot)),
        sigma_min_exact=sigma_min,
        **extra,
    )


class MoveItServoStyle:
    """
    MoveIt Servo's condition-number velocity scaling; see the module docstring.

    ``jacobian_at(q)`` returns the task Jacobian at configuration q; the direction test needs
    it together with the current configuration, given to `step` or beforehand through
    `observe(q)` (the tracking harness does that from its kinematics calls).
    """

    def __init__(
        self,
        jacobian_at: JacobianAt,
        thresholds: ServoThresholds = ServoThresholds(),
        speed_bound: Optional[float] = None,
        rcond: float = 1e-10,
    ) -> None:
        self._jacobian_at = jacobian_at
        self._thresholds = thresholds.validate()
        if speed_bound is not None and not speed_bound > 0.0:
            raise ConfigError(f'speed_bound={speed_bound!r} must be > 0 or None')
        self._speed_bound = speed_bound
        self._rcond = rcond
        self._q: Optional[np.ndarray] = None

    def observe(self, q) -> None:
        """Record the configuration whose Jacobian the next `step` receives."""
        self._q = np.array(q, dtype=float)

    def reset(self) -> None:
        self._q = None

    def approaching(self, J: np.ndarray, xdot: np.ndarray, svd) -> bool:
        """Return Servo's direction test (step 2): whether ẋ points towards the singularity."""
        if self._q is None:
            raise ConfigError(
                'MoveItServoStyle needs the configuration q for its direction '
                'test: pass q to step() or call observe(q) first'
            )
        U, s, Vt = svd
        u = U[:, -1].copy()
        q_next = self._q + _pinv_apply(U, s, Vt, u / 100.0, self._rcond)
        s_next = np.linalg.svd(self._jacobian_at(q_next), compute_uv=False)
        if _condition(s_next) <= _condition(s):
            u = -u
        return float(u @ xdot) > 0.0

    def step(self, J, xdot, q=None) -> ServoStep:
        J, xdot = _check(J, xdot)
        if q is not None:
            self.observe(q)
        svd = np.linalg.svd(J, full_matrices=False)
        U, s, Vt = svd
        kappa = _condition(s)
        scale, status = servo_singularity_scale(
            kappa, self.approaching(J, xdot, svd), self._thresholds
        )
        qdot = scale * _pinv_apply(U, s, Vt, xdot, self._rcond)
        if self._speed_bound is not None:
            limit = self._speed_bound * float(np.linalg.norm(xdot))
            norm = float(np.linalg.norm(qdot))
            if norm > limit:
                qdot = qdot * (limit / norm)
        return _step_result(
            J,
            xdot,
            qdot,
            float(s[-1]),
            0.0,
            cls=ServoStep,
            scale=scale,
            status=status,
            condition=kappa,
        )


@dataclass(frozen=True)
class WdlsConfig:
    """KDL wdls settings: ε (task units per rad) below which a direction is damped, λ cap."""

    eps: float
    lam: float

    @classmethod
    def from_qdot_max(cls, qdot_max: float) -> 'WdlsConfig':
        """ε = 1/θ̇_max, λ = 1/(2θ̇_max): damping starts where the bound would be reached."""
        if not qdot_max > 0.0:
            raise ConfigError(f'qdot_max={qdot_max!r} must be > 0')
        return cls(eps=1.0 / qdot_max, lam=0.5 / qdot_max)


def wdls_gains(s: np.ndarray, cfg: WdlsConfig) -> tuple[np.ndarray, float]:
    """Per-direction gains gᵢ and λ_s of KDL's wdls (module docstring), σ sorted descending."""
    sigma_min = float(s[-1])
    lam_s = cfg.lam * math.sqrt(1.0 - (sigma_min / cfg.eps) ** 2) if sigma_min < cfg.eps else 0.0
    small = s < cfg.eps
    den = np.where(small, s * s + lam_s * lam_s, s)
    num = np.where(small, s, 1.0)
    # KDL divides 0/0 for a zero σ with λ = 0; such a direction gets gain 0 here.
    return np.divide(num, den, out=np.zeros_like(s), where=den > 0.0), lam_s


class KdlWdls:
    """KDL ChainIkSolverVel_wdls with identity weights; see the module docstring."""

    def __init__(self, config: WdlsConfig) -> None:
        if not (config.eps > 0.0 and config.lam >= 0.0):
            raise ConfigError(
                f'WdlsConfig eps={config.eps!r} must be > 0, lam={config.lam!r} >= 0'
            )
        self._config = config

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def step(self, J, xdot) -> StepResult:
        J, xdot = _check(J, xdot)
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        gains, lam_s = wdls_gains(s, self._config)
        qdot = Vt.T @ (gains * (U.T @ xdot))
        return _step_result(J, xdot, qdot, float(s[-1]), lam_s)
