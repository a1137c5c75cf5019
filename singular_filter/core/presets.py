"""
Damping settings derived from the arm itself, so that damping acts only near singularities.

The joint-speed law damps where σ_min < 1/θ̇_max (eq. 14): that set of poses is the damping
zone. Carried over unchanged, the paper's PUMA value θ̇_max = 6.25 rad/m (λ_max = 0.08 m/rad)
puts 75-100 % of the poses of a UR5, a Panda or the PUMA itself in that zone, because it was
chosen in the paper's own units and scale, not from the arm.

`derive_arm_defaults` picks the settings from what the arm is:

- characteristic length L = the arm's reach, the largest base-to-tip distance over poses
  drawn uniformly within the joint limits: one radian of tool rotation then weighs like a
  tip travel across the workspace, and the PUMA gets L = 0.93 m, the paper's 1 m;
- the zone edge σ_z = the `zone_share` quantile of σ_min over those poses (task Jacobian
  scaled by L): the poses where σ_min is smallest, and only those, are damped;
- θ̇_max = 1/σ_z and λ_max = σ_z/2 (eq. 10), so the a-priori bound ‖θ̇‖ ≤ θ̇_max‖ẋ‖ still
  holds at every step (the solver's guard enforces it);
- with the joint velocity limits, the largest command the bound lets through without any
  joint reaching its limit, min(limits)/θ̇_max, is reported as `command_speed_at_limits`:
  above it the controller's common velocity scaling slows the tool (direction kept).

The sample is drawn from a fixed seed, so the result is reproducible; joints without position
limits (continuous) are drawn from [−π, π].
"""

from dataclasses import dataclass
import math

import numpy as np
from singular_filter.core.errors import ConfigError
from singular_filter.core.solver import SolverConfig
from singular_filter.core.task_space import TaskSpace

#: Share of the uniformly sampled poses inside the damping zone by construction; below the
#: 15 % that issue 8 allows, so that a fresh sample also stays under it.
ZONE_SHARE = 0.10
SAMPLES = 2000


@dataclass(frozen=True)
class ArmDefaults:
    """
    Damping settings derived from one arm; see the module docstring.

    characteristic_length [m], qdot_max [rad/m], lambda_max [m/rad], zone_sigma = 1/qdot_max
    [m/rad], zone_share: share of the sample with σ_min < zone_sigma, full_damping_share: share
    with σ_min < lambda_max (damped at λ_max by eq. 10), command_speed_at_limits [m/s],
    samples: poses drawn.
    """

    characteristic_length: float
    qdot_max: float
    lambda_max: float
    zone_sigma: float
    zone_share: float
    full_damping_share: float
    command_speed_at_limits: float
    samples: int

    def solver_config(self, **fields) -> SolverConfig:
        """Return `SolverConfig` with this θ̇_max and λ_max, other fields as given or default."""
        return SolverConfig(qdot_max=self.qdot_max, lambda_max=self.lambda_max, **fields)

    def task(self, axes) -> TaskSpace:
        """Return the task space of `axes` with this characteristic length."""
        return TaskSpace(tuple(axes), self.characteristic_length)


def sample_poses(kin, samples: int = SAMPLES, seed: int = 0) -> np.ndarray:
    """Return (samples, n) joint vectors drawn uniformly within the joint limits."""
    lower = np.where(np.isfinite(kin.lower), kin.lower, -math.pi)
    upper = np.where(np.isfinite(kin.upper), kin.upper, math.pi)
    return np.random.default_rng(seed).uniform(lower, upper, size=(samples, kin.n))


def sigma_min_samples(kin, task: TaskSpace, poses: np.ndarray) -> np.ndarray:
    """Return σ_min of the scaled task Jacobian at each pose (task units: m/rad)."""
    out = np.empty(len(poses))
    for i, q in enumerate(poses):
        J = task.select(kin.forward_and_jacobian(q)[2])
        out[i] = np.linalg.svd(J, compute_uv=False)[-1]
    return out


def arm_reach(kin, poses: np.ndarray) -> float:
    """Return the largest base-to-tip distance [m] over the poses."""
    return max(float(np.linalg.norm(kin.forward(q)[1])) for q in poses)


def derive_arm_defaults(
    kin,
    axes=('vx', 'vy', 'vz', 'wx', 'wy', 'wz'),
    zone_share: float = ZONE_SHARE,
    samples: int = SAMPLES,
    seed: int = 0,
    characteristic_length: float = None,
) -> ArmDefaults:
    """
    Return the damping settings of `kin` for the task `axes` (see the module docstring).

    characteristic_length: None derives it as the arm's reach; a value keeps it.
    """
    if not 0.0 < zone_share < 1.0:
        raise ConfigError(f'zone_share={zone_share!r} must lie strictly between 0 and 1')
    poses = sample_poses(kin, samples, seed)
    length = arm_reach(kin, poses) if characteristic_length is None else characteristic_length
    task = TaskSpace(tuple(axes), float(length))
    sigma = sigma_min_samples(kin, task, poses)
    zone = float(np.quantile(sigma, zone_share))
    if not zone > 0.0:
        raise ConfigError(
            f'{zone_share:.0%} of the sampled poses are exactly singular for task {axes}: '
            'the task asks for more axes than the arm can move; select fewer task_axes'
        )
    qdot_max = 1.0 / zone
    limits = np.asarray(kin.velocity_limits, float)
    slowest = float(np.min(limits)) if np.all(np.isfinite(limits)) else math.inf
    return ArmDefaults(
        characteristic_length=float(length),
        qdot_max=qdot_max,
        lambda_max=0.5 * zone,
        zone_sigma=zone,
        zone_share=float(np.mean(sigma < zone)),
        full_damping_share=float(np.mean(sigma < 0.5 * zone)),
        command_speed_at_limits=slowest / qdot_max,
        samples=samples,
    )


def zone_shares(kin, task: TaskSpace, qdot_max: float, poses: np.ndarray):
    """Return (share with σ_min < 1/qdot_max, share with σ_min < 1/(2 qdot_max)) over poses."""
    sigma = sigma_min_samples(kin, task, poses)
    return float(np.mean(sigma < 1.0 / qdot_max)), float(np.mean(sigma < 0.5 / qdot_max))
