"""
Strict task priority: position before orientation (or the reverse) near a singularity.

The filter damps the task's singular directions, and a direction of the full 6-row task mixes
position and orientation rows: near the PUMA's wrist singularity it gives up some of both.
With a priority the named rows (``x₁``, ``J₁``: the linear or the angular task rows) are
solved first, by the filter itself, and the other rows (``x₂``, ``J₂``) only in what is left
(the singularity-robust task priority of Chiaverini, 1997, with the filter as both DLS):

1. θ̇₁ = filter(J₁, ẋ₁): a :class:`~singular_filter.core.solver.Solver` of the same settings
   on the priority rows only, so its estimate, damping, guard and bound
   ‖θ̇₁‖ ≤ θ̇_max ‖ẋ₁‖ are the filter's own;
2. the rest in the null space of the first, projected with the first step's own system
   M₁ = J₁J₁ᵀ + λ₁²I + Σ α₁ᵢ² û₁ᵢû₁ᵢᵀ (one Cholesky of an m₁×m₁ matrix, no SVD, as the
   posture does): Ĵ₂ = J₂ N₁, N₁ = I − J₁ᵀ M₁⁻¹ J₁, then θ̇₂ = filter(Ĵ₂, ẋ₂ − J₂ θ̇₁) by a
   second Solver (θ̇₂ = Ĵ₂ᵀ z₂ lies in the range of N₁). Directions the first step damps
   (α₁ᵢ > 0) are removed from Ĵ₂ as the posture removes them (vᵢ = J₁ᵀû₁ᵢ), so the second
   task cannot move the first along what the filter gave up there: û₁ᵢᵀ J₁ θ̇₂ = 0 exactly;
3. θ̇ = θ̇₁ + t θ̇₂ with the largest t ∈ [0, 1] inside the joint-speed bound θ̇_max ‖ẋ‖ (the
   full command's, the controller's bound): the second task gives way first.

What the first task gets. J₁ θ̇₂ = D₁ M₁⁻¹ J₁ Ĵ₂ᵀ z₂, D₁ = λ₁²I + Σ α₁ᵢ²û₁ᵢû₁ᵢᵀ: where the
first step damps nothing (λ₁ = α₁ = 0, the priority rows far from their own singularities,
which for the position rows of a 6-joint arm is everywhere but the shoulder and elbow
singularities) J₁ θ̇ = J₁ θ̇₁ = ẋ₁ to round-off, whatever the other rows cost. The velocity and
position limits come after, in the controller: the second task gives way before the first
is scaled (:func:`fit_split`).

Weighted priority (scaling the orientation rows by w < 1 before one solve) is not offered
here: it is the characteristic length L times w, which is already a parameter.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs
from singular_filter.core.limit_fit import filtered_system, inside, uniform_scale
from singular_filter.core.limits import VelocityScaling
from singular_filter.core.solver import Solver, SolverConfig

#: the values of ControllerConfig.task_priority
PRIORITIES = ('none', 'position', 'orientation')


class Split(NamedTuple):
    """One cycle's priority solve: θ̇ = primary + secondary, both (n,)."""

    qdot: np.ndarray
    primary: np.ndarray
    secondary: np.ndarray


def priority_rows(rows, priority: str) -> tuple[np.ndarray, np.ndarray]:
    """Return the task-vector indices of the priority rows and of the rest."""
    rows = np.asarray(rows)
    linear = rows < 3
    first = linear if priority == 'position' else ~linear
    return np.flatnonzero(first), np.flatnonzero(~first)


def _remove_rows_along(Jh: np.ndarray, J1: np.ndarray, U: np.ndarray) -> None:
    """Remove from each row of Jh its component along vᵢ = J₁ᵀûᵢ, in place (vᵢ orthogonal)."""
    for i in range(U.shape[1]):
        v = J1.T.dot(U[:, i])
        vv = v.dot(v)
        if vv > 0.0:
            Jh -= np.outer(Jh.dot(v) / vv, v)


def largest_share(primary, secondary, bound: float) -> float:
    """Largest t ∈ [0, 1] with ‖primary + t secondary‖ ≤ bound (0 if primary alone is at it)."""
    a = secondary.dot(secondary)
    if not (a > 0.0 and math.isfinite(a)):
        return 0.0
    c = primary.dot(primary) - bound * bound
    if c >= 0.0:
        return 0.0
    b = primary.dot(secondary)
    return min(1.0, (-b + math.sqrt(b * b - a * c)) / a)


def fit_split(split: Split, lo, hi) -> VelocityScaling:
    """
    Fit θ̇ = primary + secondary into [lo, hi], the secondary giving way first.

    The secondary is scaled by the largest factor that keeps the sum inside. Should the
    primary alone be outside, one of the two is scaled uniformly (direction kept), whichever
    keeps more of itself: the primary without the secondary, or the sum. The sum can be the
    better one: the position guard judged the sum, so a joint that the primary alone would
    drive further into its limit may be one the secondary holds back. ``scale`` is the
    uniform factor, 1 when only the secondary gave way.
    """
    p = split.primary
    if inside(p, lo, hi):
        t = uniform_scale(split.secondary, lo - p, hi - p)
        out = p + t * split.secondary
        return VelocityScaling(np.minimum(np.maximum(out, lo), hi), 1.0)
    s = uniform_scale(p, lo, hi)
    s_sum = uniform_scale(split.qdot, lo, hi)
    v = p
    if s_sum > s:
        s, v = s_sum, split.qdot
    return VelocityScaling(np.minimum(np.maximum(v * s, lo), hi), s)


class PrioritySolve:
    """The two solvers of a strict priority (module docstring) on one Jacobian family."""

    def __init__(self, config: SolverConfig, rows, priority: str) -> None:
        self._first, self._rest = priority_rows(rows, priority)
        self._primary = Solver(config)
        self._secondary = Solver(config)
        self._bound = float(config.qdot_max)

    @property
    def splits(self) -> bool:
        """Return whether the task has rows of both kinds (else there is nothing to order)."""
        return len(self._first) > 0 and len(self._rest) > 0

    def reset(self) -> None:
        """Forget both solvers' estimates."""
        self._primary.reset()
        self._secondary.reset()

    def solve(self, J: np.ndarray, x: np.ndarray) -> Split:
        """
        Return the strict-priority speeds for task Jacobian J (m, n) and command x (m,).

        J and x are checked and finite (the controller's cycle); raises
        numpy.linalg.LinAlgError only where the filter itself would (an overflow).
        """
        J1, x1 = J[self._first], x[self._first]
        J2, x2 = J[self._rest], x[self._rest]
        first = self._primary.step_trusted(J1, x1, math.sqrt(x1.dot(x1)))
        q1 = first.qdot
        U = self._primary.subspace
        factor, info = dpotrf(filtered_system(J1, first.lam, first.alphas, U), lower=0, clean=0)
        if info != 0:
            # J₁J₁ᵀ singular with nothing damped (the pseudoinverse baseline): no projector
            # to trust, so the first task alone
            return Split(q1, q1, np.zeros_like(q1))
        K, info = dpotrs(factor, J1, lower=0)  # M₁⁻¹ J₁
        Jh = J2 - J2.dot(J1.T).dot(K)  # J₂ N₁
        alphas = first.alphas
        if U is not None and alphas is not None and np.count_nonzero(alphas):
            _remove_rows_along(Jh, J1, U[:, alphas > 0.0])
        r2 = x2 - J2.dot(q1)
        second = self._secondary.step_trusted(Jh, r2, math.sqrt(r2.dot(r2)))
        q2 = second.qdot
        t = largest_share(q1, q2, self._bound * math.sqrt(x.dot(x)))
        q2 = q2 * t
        return Split(q1 + q2, q1, q2)
