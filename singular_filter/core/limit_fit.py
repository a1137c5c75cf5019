"""
Joint limits inside the filter: damp the singular directions before slowing the whole command.

The filtered solution is θ̇ = Jᵀ z with M z = ẋ, M = J Jᵀ + λ² I + Σᵢ αᵢ² ûᵢ ûᵢᵀ (eq. 22/27).
When θ̇ leaves the per-joint box lo ≤ θ̇ ≤ hi (velocity limits, and the travel caps that keep a
joint out of its position margin), uniform scaling would slow every direction of the command to
save one. This module first raises the damping along the estimated singular directions, which
gives up only the singular part of the command, and scales uniformly only what is left over.

One direction (k = 1). Adding δ ≥ 0 to α² along û changes M to M + δ ûûᵀ; by the
Sherman-Morrison identity, with w = M⁻¹û (one more back-substitution through the same factor),

    (M + δ ûûᵀ)⁻¹ ẋ = z − c (ûᵀz) w,       c(δ) = δ / (1 + δ ûᵀw),

so the joint speeds are affine in c,

    θ̇(c) = a + c b,        a = Jᵀz,  b = −(ûᵀz) Jᵀw,        0 ≤ c < c_max = 1/(ûᵀw),

and c grows monotonically with δ (ûᵀw > 0 as M is positive definite): c → c_max removes the
command's component along û from the solved system entirely. Each joint's bound
lo_j ≤ a_j + c b_j ≤ hi_j is an interval of c (a ray or a segment, or all or nothing when
b_j = 0), so the feasible set is their intersection with [0, c_max], in closed form. |a_j + c b_j|
is not monotone in c, which is why the interval, not a one-sided test, is needed. The smallest
feasible c is taken: the least damping that fits.

Where no c fits, the c that needs the least uniform slow-down is taken: the scale the box
allows at c is 1/f(c), f(c) = max_j max((a_j + c b_j)/hi_j, (a_j + c b_j)/lo_j), a maximum of
affine functions of c and so convex and piecewise linear; its minimum over [0, c_max] lies at an
end or where two of the lines cross, and every candidate is evaluated.

k > 1 directions: the directions are taken one after another, most singular first, each with
the closed form above on the system the previous ones left (a rank-one update each, so still
no new factorisation). This greedy order is not the exact optimum over the k-dimensional
polytope of feasible damping increments; it is the order of what gives way that the project
sets: the most singular part first.

Order of what gives way (the project's one contract for every limit): the hard limits (the box)
hold; the non-singular part of the task is kept; the singular part is damped; a uniform
slow-down, which keeps the direction, comes last.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs


class LimitFit(NamedTuple):
    """
    Result of :func:`fit_to_box`.

    qdot: joint speeds (n,) within the box. removed: (k,) share c/c_max in [0, 1] of each
    direction's component taken out for the limits (0: untouched, 1: fully removed).
    scale: the uniform factor in (0, 1] applied after the damping (1: none).
    """

    qdot: np.ndarray
    removed: np.ndarray
    scale: float


def inside(qdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Return True when lo ≤ qdot ≤ hi element-wise."""
    return bool(np.all(qdot <= hi) and np.all(qdot >= lo))


def _feasible_c(a, b, lo, hi, c_max):
    """
    Return [c_lo, c_hi] ∩ [0, c_max] where lo ≤ a + c b ≤ hi, or None if empty.

    Python floats: for the 6-7 joints of an arm a loop is cheaper than a dozen numpy calls.
    """
    c_lo, c_hi = 0.0, c_max
    for aj, bj, lj, hj in zip(a.tolist(), b.tolist(), lo.tolist(), hi.tolist()):
        if bj > 0.0:
            c_hi = min(c_hi, (hj - aj) / bj)
            c_lo = max(c_lo, (lj - aj) / bj)
        elif bj < 0.0:
            c_hi = min(c_hi, (lj - aj) / bj)
            c_lo = max(c_lo, (hj - aj) / bj)
        elif aj > hj or aj < lj:
            return None
    return (c_lo, c_hi) if c_lo <= c_hi else None


def _overshoot_lines(a, b, lo, hi):
    """
    Affine pieces p + c s of f(c) = max_j max((a_j + c b_j)/hi_j, (a_j + c b_j)/lo_j).

    A zero bound (a joint at its margin) is taken as a tiny one of its sign, so that motion that
    way counts as an enormous, but finite, overshoot that the minimum avoids where it can.
    """
    bounds = np.abs(np.concatenate([lo, hi]))
    tiny = 1e-12 * max(float(np.max(bounds[np.isfinite(bounds)], initial=0.0)), 1.0)
    r = np.concatenate([1.0 / np.maximum(hi, tiny), 1.0 / np.minimum(lo, -tiny)])  # 1/inf = 0
    return np.concatenate([a, a]) * r, np.concatenate([b, b]) * r


def _least_overshoot(a, b, lo, hi, c_min, c_max, Ja, Jb, xdot) -> float:
    """
    Return the c in [c_min, c_max] whose uniformly scaled speeds track ẋ best (f's breakpoints).

    The scale the box allows at c is 1/f(c); f is convex and piecewise linear, so its
    breakpoints (the ends and where two lines cross) are the candidates at which the scale
    changes regime. The tracking error ‖ẋ − J θ̇(c)/f(c)‖ is evaluated at each.
    """
    p, s = _overshoot_lines(a, b, lo, hi)
    with np.errstate(divide='ignore', invalid='ignore'):
        cross = ((p[:, None] - p[None, :]) / (s[None, :] - s[:, None])).ravel()
    cross = cross[np.isfinite(cross) & (cross > c_min) & (cross < c_max)]
    c = np.concatenate([[c_min, c_max], cross])
    f = np.max(p[:, None] + s[:, None] * c[None, :], axis=0)
    scale = np.minimum(1.0, 1.0 / np.maximum(f, 1e-300))
    moved = (Ja[:, None] + Jb[:, None] * c[None, :]) * scale[None, :]
    err = np.linalg.norm(xdot[:, None] - moved, axis=0)
    return float(c[int(np.argmin(err))])


def uniform_scale(qdot: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest s in [0, 1] with lo ≤ s qdot ≤ hi (lo ≤ 0 ≤ hi)."""
    s = 1.0
    for v, lj, hj in zip(qdot.tolist(), lo.tolist(), hi.tolist()):
        if v > 0.0 and hj < s * v:
            s = hj / v
        elif v < 0.0 and lj > s * v:
            s = lj / v
    return max(s, 0.0)


def filtered_system(J: np.ndarray, lam: float, alphas, U) -> np.ndarray:
    """Return M = J Jᵀ + λ² I + Σᵢ αᵢ² ûᵢûᵢᵀ, the filter's system (U, alphas may be None)."""
    m = J.shape[0]
    M = J.dot(J.T)
    if lam != 0.0:
        M.flat[:: m + 1] += lam * lam
    if U is not None and alphas is not None and np.count_nonzero(alphas):  # + 0: no change
        Ua = U * alphas
        M += Ua.dot(Ua.T)
    return M


def fit_to_box(J, xdot, M, U, lo, hi, qdot=None) -> LimitFit:
    """
    Joint speeds within [lo, hi] from the filtered system M z = ẋ (see the module docstring).

    J (m, n), ẋ (m,), M (m, m) the positive definite system matrix the filter solved,
    U (m, k) the estimated singular directions, most singular first (k = 0: scaling only),
    lo ≤ 0 ≤ hi (n,). ``qdot``: the filter's own answer, the a of c = 0, when the caller has it
    (M rebuilt from a step's λ, α and its updated estimate reproduces it only approximately:
    the corrections c b then come from M, and c = 0 returns the filter's answer exactly);
    None takes Jᵀ M⁻¹ ẋ. Inputs are checked arrays; raises numpy.linalg.LinAlgError if M is
    not positive definite.
    """
    factor, info = dpotrf(M, lower=0, clean=0)
    if info != 0:
        raise np.linalg.LinAlgError(f'the filtered system is not positive definite (info {info})')
    k = U.shape[1]
    rhs = np.empty((M.shape[0], 1 + k))
    rhs[:, 0] = xdot
    rhs[:, 1:] = U
    Z, info = dpotrs(factor, rhs, lower=0)
    if info != 0:
        raise np.linalg.LinAlgError(f'back-substitution failed (info {info})')
    z, W = Z[:, 0].copy(), Z[:, 1:].copy()  # W[:, i] = M_i⁻¹ ûᵢ is kept current below
    removed = np.zeros(k)
    qdot = J.T @ z if qdot is None else np.array(qdot, dtype=float)
    # A joint with no room one way (at its margin) must not be turned that way by the damping:
    # no uniform factor could then bring it back but 0. Its bound is a hard window on c.
    stuck = (hi <= 0.0) | (lo >= 0.0)
    free_lo = np.where(stuck, lo, -np.inf)
    free_hi = np.where(stuck, hi, np.inf)
    for i in range(k):
        if inside(qdot, lo, hi):
            break
        u, w = U[:, i], W[:, i]
        uw = float(u @ w)
        if not uw > 0.0:
            continue
        c_max = 1.0 / uw
        b = -float(u @ z) * (J.T @ w)
        interval = _feasible_c(qdot, b, lo, hi, c_max)
        if interval is not None:
            # the least damping that fits; the clip only absorbs the round-off of a + c b
            removed[i] = interval[0] / c_max
            return LimitFit(np.clip(qdot + interval[0] * b, lo, hi), removed, 1.0)
        window = _feasible_c(qdot, b, free_lo, free_hi, c_max) if stuck.any() else (0.0, c_max)
        if window is None:
            continue  # the damping would turn a stuck joint into its limit: leave it
        c = _least_overshoot(qdot, b, lo, hi, window[0], window[1], J @ qdot, J @ b, xdot)
        if c <= 0.0:
            continue
        removed[i] = c / c_max
        qdot = qdot + c * b
        z = z - c * float(u @ z) * w
        # the later directions see M + δ ûûᵀ: the same rank-one update applied to their W
        for j in range(i + 1, k):
            W[:, j] = W[:, j] - c * float(u @ W[:, j]) * w
    if removed.any():  # a stuck joint at the edge of its window: round-off only
        qdot = np.where(stuck, np.clip(qdot, lo, hi), qdot)
    scale = uniform_scale(qdot, lo, hi)
    if scale < 1.0:
        qdot = np.clip(qdot * scale, lo, hi)
    return LimitFit(qdot=qdot, removed=removed, scale=scale)
