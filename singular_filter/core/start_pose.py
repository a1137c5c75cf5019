"""
A non-singular start pose for an arm given only by its URDF (the simulator's default).

The middle of the joint ranges is the natural guess, and often exactly singular: the UR5's
mid-range is its zero pose, where σ_min = 0, so the first teleop command there swings the
wrist and is tracked badly. :func:`non_singular_start` keeps the middle when it lies outside
the damping zone and otherwise searches outwards from it: poses drawn (fixed seed, so the
result is reproducible) at growing distances from the middle, up to the whole range, the
first ring with a pose whose σ_min clears the zone edge by ``margin`` giving its pose of
largest σ_min. The zone edge is the library's default one
(:func:`~singular_filter.core.presets.derive_arm_defaults`): σ_min of the full 6-D task
Jacobian scaled by the arm's reach.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from singular_filter.core.presets import derive_arm_defaults, sigma_min_samples
from singular_filter.core.task_space import TaskSpace

#: how far outside the zone edge the start must be [1, times the edge]
MARGIN = 2.0
#: rings searched between the middle and the whole range, and poses drawn per ring
RINGS = 10
PER_RING = 50


class StartPose(NamedTuple):
    """The chosen pose [rad or m], its σ_min and the zone edge [m/rad], and how it was found."""

    q: np.ndarray
    sigma_min: float
    zone_sigma: float
    how: str


def middle(kin) -> np.ndarray:
    """Return the middle of each joint's range (0 for a continuous joint)."""
    lower = np.where(np.isfinite(kin.lower), kin.lower, 0.0)
    upper = np.where(np.isfinite(kin.upper), kin.upper, 0.0)
    return 0.5 * (lower + upper)


def non_singular_start(kin, margin: float = MARGIN, seed: int = 0) -> StartPose:
    """
    Return the pose nearest the middle of the ranges with σ_min ≥ ``margin`` × zone edge.

    An arm with fewer than 6 joints has σ_min = 0 for the full twist everywhere: it starts at
    the middle, said in ``how``. If no pose of the search clears the edge, the best found is
    returned and ``how`` says so.
    """
    mid = middle(kin)
    if kin.n < 6:
        return StartPose(mid, math.nan, math.nan, 'middle of the joint ranges (not judged: '
                         f'{kin.n} joints cannot follow a 6-D twist)')  # fmt: skip
    defaults = derive_arm_defaults(kin)
    task = TaskSpace(('vx', 'vy', 'vz', 'wx', 'wy', 'wz'), defaults.characteristic_length)
    edge = defaults.zone_sigma
    sigma = float(sigma_min_samples(kin, task, mid[None, :])[0])
    if sigma >= margin * edge:
        return StartPose(mid, sigma, edge, 'middle of the joint ranges')
    lower = np.where(np.isfinite(kin.lower), kin.lower, -math.pi)
    upper = np.where(np.isfinite(kin.upper), kin.upper, math.pi)
    rng = np.random.default_rng(seed)
    best = (sigma, mid)
    for ring in range(1, RINGS + 1):
        share = ring / RINGS  # of the way from the middle to the ends of the ranges
        poses = mid + share * rng.uniform(lower - mid, upper - mid, size=(PER_RING, kin.n))
        sigmas = sigma_min_samples(kin, task, poses)
        i = int(np.argmax(sigmas))
        if sigmas[i] > best[0]:
            best = (float(sigmas[i]), poses[i])
        if sigmas[i] >= margin * edge:
            return StartPose(
                poses[i], float(sigmas[i]), edge,
                f'searched from the middle of the joint ranges ({share:.0%} of the way out)',
            )  # fmt: skip
    return StartPose(best[1], best[0], edge, 'best pose of the search (still in the zone)')
