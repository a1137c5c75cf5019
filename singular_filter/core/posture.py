"""
The spare joints' motion: a secondary objective in the null space of the filtered task.

Where the arm has more joints than task axes (n > m) the filter's minimum-norm answer leaves
the self-motion to chance and the posture drifts (issue 18). This module adds, on top of the
filtered solution θ̇_t, a joint velocity that serves a secondary objective and moves the tip as
little as the filter's own system allows:

    q̇ₙ = (I − Jᵀ M⁻¹ J) g,      M = J Jᵀ + λ² I + Σᵢ αᵢ² ûᵢ ûᵢᵀ,

with the step's λ and αᵢ, and no SVD. Where no αᵢ damps (the usual cycle) M = J Jᵀ + λ²I is
the very system the filter factored this cycle, whatever Û it was built with: its factor is
reused (`Solver.system`) and the posture takes no factorisation. Where an αᵢ damps, M is
rebuilt with the solver's estimate Û as this step updated it (one m×m Cholesky, as the limit
fit does): the filter factored it with the estimate before the update, whose directions are
an inverse iteration further from this J's, and removing those (below) lets the posture move
the tip far more (up to 3.4 ‖ẋ‖ against 2.3e-4 ‖ẋ‖ in test_posture's closed-loop PUMA run,
where the filter damps 81 of 1080 cycles). g [rad/s] is a gradient step of three costs, each
a gain [1/s] times a displacement [rad], or a speed [rad/s] times a share, so they add up:

- **nominal posture**: g_p = k_p (q_nom − q), the cost ½‖q − q_nom‖² (continuous joints by the
  wrapped difference). q_nom is the posture captured when motion starts (the q of the first
  cycle with a non-zero command after a reset or a stop), or a configured one;
- **joint limits**: g_l,j = k_l · (d_z − d_j)₊ / d_z, away from the nearer limit, d_j the
  joint's distance to its margin band, d_z the activation zone (a share of the joint's range).
  This is the quadratic penalty with an activation zone (the form of cob_twist_controller's
  joint-limit avoidance and of the inequality-task literature), not Liégeois' distance to
  mid-range: that one pulls every joint to mid-range everywhere and so fights the nominal
  posture, which is exactly the drift this module removes;
- **singularities**: g_s = k_s · (σ_z − σ̂)₊ / σ_z · ∇σ/‖∇σ‖, steepest ascent of the smallest
  singular value σ̂ of the task Jacobian, active below σ_z (twice the filter's damping-zone edge
  1/θ̇_max by default). σ_min rather than manipulability: σ_min is what the damping zone and
  the joint-speed bound depend on, its gradient needs only the filter's estimate û (no
  determinant, no inverse of J Jᵀ), and an activation zone keeps it out of the way elsewhere,
  whereas the manipulability gradient is non-zero everywhere and would again fight the
  nominal posture. ∇σ is analytic (:func:`sigma_gradient`), not n finite-difference Jacobians.

**What the posture may not do.** The task's output (already within the box and the bound) is
kept; the posture term is scaled by one factor t ∈ [0, 1] (:func:`fit_posture`) so that

1. ‖q̇ₙ‖ ≤ ``max_speed`` (its own cap: a bound of ~100 rad/m would otherwise let a nudge
   become rad/s of self-motion);
2. ‖θ̇_t + t q̇ₙ‖ ≤ θ̇_max ‖ẋ‖ (the filter's joint-speed bound). For ẋ = 0 the bound is 0:
   **no posture motion without a command** (a released key stops the arm);
3. lo ≤ θ̇_t + t q̇ₙ ≤ hi (the velocity and position-limit box): the posture gives way first,
   the task is never scaled for it.

**Task motion it adds.** J q̇ₙ = J g − J Jᵀ M⁻¹ J g = D M⁻¹ J g with D = M − J Jᵀ =
λ² I + Σ αᵢ² ûᵢûᵢᵀ: exactly 0 (to round-off) where λ = α = 0. Along a direction of J Jᵀ with
singular value σ and damping d the leak is σ d/(σ² + d) times g's component, at most √d / 2.
Along a damped direction (α > 0, σ̂ below the damping-zone edge) d/(σ² + d) is close to 1:
the damped projector lets the posture move the tip along the very direction the filter gave
up. By default the posture may not use it: q̇ₙ's component along v̂ᵢ = Jᵀûᵢ is removed for every
damped direction, which makes ûᵢᵀ J q̇ₙ = 0 exactly (``use_damped=True`` keeps it; the
benchmark measures both). What is left is the λ² part: ‖J q̇ₙ‖ ≤ (λ/2) ‖t g‖, and with
‖t g‖ ≤ θ̇_max ‖ẋ‖ (the scaling keeps the posture's own size within the bound), λ ≤ λ_max =
1/(2 θ̇_max) gives ε = λ θ̇_max / 2 ≤ 1/4 in ‖J q̇ₙ‖ ≤ ε ‖ẋ‖. Plus the estimate's error:
removing vᵢ moves the tip by J Jᵀûᵢ cᵢ, cᵢ = vᵢᵀq̇ₙ/‖vᵢ‖², whose part outside span(Û) is the
Ritz residual rᵢ = (I − ÛÛᵀ) J Jᵀ ûᵢ; with |cᵢ| ≤ ‖q̇ₙ‖/‖vᵢ‖ ≤ θ̇_max‖ẋ‖/‖vᵢ‖ this adds
Σᵢ (‖rᵢ‖/‖vᵢ‖) θ̇_max to ε: small where the estimate is good, which is where the filter
damps (test_posture checks this bound at every cycle; benchmarks/posture.py measures it).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dposv
from singular_filter.core.limit_fit import filtered_system

#: below this ‖∇σ‖ [m/rad²] σ_min cannot be raised by joint motion: no singularity term
_FLAT_GRADIENT = 1e-9


class PostureTerm(NamedTuple):
    """
    Result of :func:`fit_posture`.

    qdot: the task's speeds plus the scaled posture term, within the box and the bound.
    speed: ‖t q̇ₙ‖ [rad/s], the posture term actually sent. scale: t in [0, 1].
    """

    qdot: np.ndarray
    speed: float
    scale: float


def wrapped_offset(q: np.ndarray, q_nom: np.ndarray, continuous: np.ndarray) -> np.ndarray:
    """Return q − q_nom, continuous joints wrapped to [−π, π) (the short way round)."""
    d = q - q_nom
    if continuous.any():
        d[continuous] = (d[continuous] + math.pi) % (2.0 * math.pi) - math.pi
    return d


class LimitZones(NamedTuple):
    """
    Where each joint's limit push starts: the zone's inner edges and its width [rad or m].

    A joint without a limit on a side (continuous, or an infinite limit) has its edge at
    ±inf there, so the push on that side is exactly 0. ``ordered``: no joint's zones overlap
    (the margins leave a range, the share is at most 1/2 of it).
    """

    low_edge: np.ndarray
    high_edge: np.ndarray
    width: np.ndarray
    ordered: bool = True  # low_edge ≤ high_edge for every joint


def limit_zones(lower, upper, margin: float, share: float, continuous) -> LimitZones:
    """Return the zones of :func:`limit_push`: ``share`` of the range between the margin bands."""
    lower = np.where(continuous, -np.inf, lower)
    upper = np.where(continuous, np.inf, upper)
    with np.errstate(invalid='ignore'):
        span = (upper - margin) - (lower + margin)
    width = np.where(np.isfinite(span), np.maximum(share * span, 1e-9), 1.0)
    low = np.where(np.isfinite(lower), lower + margin + width, -np.inf)
    high = np.where(np.isfinite(upper), upper - margin - width, np.inf)
    return LimitZones(low, high, width, bool(np.all(low <= high)))


def limit_push(q: np.ndarray, zones: LimitZones, scale=None) -> np.ndarray:
    """
    Per joint (d_z − d)₊ / d_z [1], signed away from the nearer limit (0 outside the zone).

    d is the distance to the margin band (negative inside the band: the push is then above
    1), d_z the zone's width; continuous joints and infinite limits get 0. ``scale``: the
    gain over the width, (n,), when the caller has it (one division less per cycle).
    """
    if zones.ordered:
        # (low − q)₊ − (q − high)₊ = clamp(q, low, high) − q, the same float operations on
        # the side that is active, in three calls instead of five
        down = np.maximum(q, zones.low_edge)
        np.minimum(down, zones.high_edge, out=down)
        down -= q
    else:  # zones wider than half the range between the bands: both sides may push
        down = np.maximum(zones.low_edge - q, 0.0)
        down -= np.maximum(q - zones.high_edge, 0.0)
    if scale is None:
        return down / zones.width
    down *= scale
    return down


def sigma_gradient(J6: np.ndarray, u6: np.ndarray, v: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """
    ∂σ/∂q (n,) of the singular value σ = u6ᵀ J6 v, from the Jacobian alone (no model call).

    J6 (6, n): the geometric Jacobian [v; ω] of the tip origin in a fixed frame; u6 (6,) the
    left singular vector lifted to the 6 rows (task rows and their scales), v (n,) the right
    one; ``chain``: the public joint indices in kinematic order, base first. With zᵢ = ωᵢ
    (0 for a prismatic joint) and the linear columns jᵢ, the columns' derivatives are
    ∂jᵢ/∂q_k = z_k × jᵢ for k ≤ i and zᵢ × j_k for k > i, ∂zᵢ/∂q_k = z_k × zᵢ for k < i and
    0 otherwise (the manipulator Hessian of Haviland and Corke, 2020, which holds for revolute
    and prismatic joints alike). Then ∂σ/∂q_k = u6ᵀ (∂J6/∂q_k) v, summed over i in O(n):

        ∂σ/∂q_k = a · (z_k × Σ_{i≥k} vᵢ jᵢ + (Σ_{i<k} vᵢ zᵢ) × j_k) + b · (z_k × Σ_{i>k} vᵢ zᵢ)

    with u6 = [a; b]. Valid where σ is a simple singular value.
    """
    jl = J6[:3, chain].T * v[chain, None]  # vᵢ jᵢ in chain order
    zw = J6[3:, chain].T * v[chain, None]  # vᵢ zᵢ
    z = J6[3:, chain].T
    j = J6[:3, chain].T
    suffix_j = np.cumsum(jl[::-1], axis=0)[::-1]  # Σ_{i≥k}
    prefix_z = np.cumsum(zw, axis=0) - zw  # Σ_{i<k}
    suffix_z = np.cumsum(zw[::-1], axis=0)[::-1] - zw  # Σ_{i>k}
    lin = np.cross(z, suffix_j) + np.cross(prefix_z, j)
    grad_chain = lin.dot(u6[:3]) + np.cross(z, suffix_z).dot(u6[3:])
    grad = np.empty_like(grad_chain)
    grad[chain] = grad_chain
    return grad


def project(J: np.ndarray, M: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Return (I − Jᵀ M⁻¹ J) g with one Cholesky of the m×m system M (positive definite)."""
    # one LAPACK call factors and solves (dposv): a wrapper call less than dpotrf + dpotrs
    _factor, z, info = dposv(M, J.dot(g), lower=0)
    if info != 0:
        raise np.linalg.LinAlgError(f'the filtered system is not positive definite (info {info})')
    return g - J.T.dot(z)


def project_with(J: np.ndarray, system, g: np.ndarray) -> np.ndarray:
    """Return :func:`project` with the filter's own factor of M (`Solver.system`) for J."""
    return g - system.again(J.dot(g)).dot(J)  # Jᵀz as zᵀJ: the same BLAS call, no view of Jᵀ


def without_directions(qn: np.ndarray, J: np.ndarray, U: np.ndarray) -> np.ndarray:
    """
    Remove from q̇ₙ its component along vᵢ = Jᵀûᵢ for each column ûᵢ of U: ûᵢᵀ J q̇ₙ = 0.

    The vᵢ of Ritz vectors are mutually orthogonal (ûᵢᵀ J Jᵀ ûⱼ = 0 for i ≠ j), so one pass
    in turn removes each.
    """
    for i in range(U.shape[1]):
        v = J.T.dot(U[:, i])
        vv = v.dot(v)
        if vv > 0.0:
            qn = qn - v * (v.dot(qn) / vv)
    return qn


def _box_share(t: float, qdot, qn, lo, hi) -> float:
    """
    Largest s ≤ t with lo ≤ qdot + s qn ≤ hi (lo ≤ qdot ≤ hi), 0 at the least.

    ``limit_fit.uniform_scale(qn, lo - qdot, hi - qdot)`` times t, in one pass over Python
    floats: the two vector differences cost more than the loop for an arm's 6-7 joints.
    """
    for v, a, lj, hj in zip(qn.tolist(), qdot.tolist(), lo.tolist(), hi.tolist()):
        if v > 0.0:
            if hj - a < t * v:
                t = (hj - a) / v
        elif v < 0.0 and lj - a > t * v:
            t = (lj - a) / v
    return max(t, 0.0)


#: relative margin of the test that neither the bound nor a limit of the box can bind
_REACH_SLACK = 1e-12


def fit_posture(
    qdot, qn, g_norm: float, max_speed: float, bound: float, lo, hi, room: float = 0.0
) -> PostureTerm:
    """
    θ̇_t + t q̇ₙ with the largest t ∈ [0, 1] inside the cap, the bound and the box.

    ``qdot`` (the task's output) is taken as it is: inside [lo, hi]; ``bound`` = θ̇_max‖ẋ‖;
    ``g_norm`` = ‖g‖, the step before projection (‖q̇ₙ‖ ≤ ‖g‖: the projector is a
    contraction). t fits ‖t g‖ ≤ min(max_speed, bound), ‖θ̇_t + t q̇ₙ‖ ≤ bound (the larger root
    of a quadratic; 0 when θ̇_t alone is already at the bound) and lo ≤ θ̇_t + t q̇ₙ ≤ hi.
    ``room``: a speed every limit of the box leaves (min over j of hi_j and −lo_j, or less;
    0 when unknown). ‖θ̇_t‖ + t‖q̇ₙ‖ bounds ‖θ̇_t + t q̇ₙ‖ and every |θ̇_t,j + t q̇ₙ,j|: where
    it stays below the bound and the room, neither can bind and neither is visited (the t of
    the cap, as the full fit would find it).
    """
    a = qn.dot(qn)
    if not (a > 0.0 and math.isfinite(a) and bound > 0.0):  # nothing to add, or not finite
        return PostureTerm(qdot, 0.0, 0.0)
    t = min(1.0, min(max_speed, bound) / g_norm)
    task_sq = qdot.dot(qdot)
    c = task_sq - bound * bound
    if c >= 0.0:
        return PostureTerm(qdot, 0.0, 0.0)
    size = math.sqrt(a)
    reach = math.sqrt(task_sq) + t * size
    if reach < min(bound, room) * (1.0 - _REACH_SLACK):
        return PostureTerm(qdot + t * qn, t * size, t)
    b = qdot.dot(qn)
    t = min(t, (-b + math.sqrt(b * b - a * c)) / a)
    # a limit binds: the posture gives way (t shrinks), the task's qdot stays as it is
    t = _box_share(t, qdot, qn, lo, hi)
    out = qdot + t * qn
    np.minimum(np.maximum(out, lo, out=out), hi, out=out)  # the ratios' round-off
    if out.dot(out) > bound * bound:  # the root's round-off: keep the task alone
        return PostureTerm(qdot, 0.0, 0.0)
    return PostureTerm(out, t * size, t)


class PostureObjective:
    """
    The secondary objective of one arm and one configuration, and its nominal posture.

    Built by the controller from its config (gains, zones, cap) and the arm's constants;
    :meth:`apply` is the one call of the cycle. The nominal posture is the configured one, or
    the q of the first cycle with a non-zero command after :meth:`forget` (a reset, a stop).
    """

    def __init__(self, kin, settings: dict, rows, row_scale) -> None:
        self._continuous = np.array(kin.continuous, dtype=bool)
        self._wraps = bool(self._continuous.any())
        self._chain = np.asarray(kin.chain_order, dtype=np.intp)
        s = settings
        self.gain, self.limit_gain = s['gain'], s['limit_gain']
        self.singularity_gain, self.sigma_zone = s['singularity_gain'], s['sigma_zone']
        self.max_speed, self.margin, self.use_damped = s['max_speed'], s['margin'], s['use_damped']
        self._zones = limit_zones(
            np.array(kin.lower, dtype=float), np.array(kin.upper, dtype=float), s['margin'],
            s['limit_zone'], self._continuous,
        )
        self._push_gain = self.limit_gain / self._zones.width
        self._configured = None if s['nominal'] is None else np.array(s['nominal'], dtype=float)
        self.nominal = self._configured
        self._rows, self._row_scale = rows, row_scale

    def forget(self) -> None:
        """Motion stopped: the next cycle with a command captures the nominal posture again."""
        self.nominal = self._configured

    def step(self, q, J6, J, solver, sigma_hat) -> np.ndarray:
        """
        Return g (n,) [rad/s], the gradient step of the three costs (module docstring).

        ``solver``: the solver whose estimate ``sigma_hat`` is (its Û is read only when σ̂_min
        is in the singularity term's zone).
        """
        if self.nominal is None:
            self.nominal = q.copy()
        if self._wraps:
            g = wrapped_offset(self.nominal, q, self._continuous)
        else:
            g = self.nominal - q
        g *= self.gain
        if self.limit_gain > 0.0:
            g += limit_push(q, self._zones, self._push_gain)
        if self.singularity_gain > 0.0 and sigma_hat is not None:
            sigma = float(sigma_hat[0])
            U = solver.subspace if sigma < self.sigma_zone else None
            if U is not None:
                u = U[:, 0]
                v = J.T.dot(u)
                norm_v = math.sqrt(v.dot(v))
                if norm_v > 0.0:
                    u6 = np.zeros(6)
                    u6[self._rows] = u * self._row_scale
                    grad = sigma_gradient(J6, u6, v / norm_v, self._chain)
                    norm_g = math.sqrt(grad.dot(grad))
                    if norm_g > _FLAT_GRADIENT:
                        share = (self.sigma_zone - sigma) / self.sigma_zone
                        g += (self.singularity_gain * share / norm_g) * grad
        return g

    def apply(
        self, q, J6, J, main_solver, sigma_arm, qdot, J_used, solver, step, box, blocked, bound,
        room=0.0,
    ) -> PostureTerm:
        """
        Add the posture term to the task's output ``qdot`` (inside ``box`` and the bound).

        ``J``, ``main_solver``, ``sigma_arm``: the arm's task Jacobian, the solver of the
        cycle's main step and that step's σ̂ (for σ_min's gradient). ``J_used``, ``solver``,
        ``step``: the solve whose speeds ``qdot`` are. Where no αᵢ damps, g is projected with
        that solve's own factor (`Solver.system`: no second factorisation); else, or with
        joints ``blocked`` (their g is 0), with its system rebuilt from J_used (their
        columns zeroed, so that their q̇ₙ is exactly 0) and the updated estimate (module
        docstring). ``bound`` = θ̇_max‖ẋ‖; no command, no posture motion (the bound is 0).
        ``room``: see :func:`fit_posture`.
        """
        if not bound > 0.0:
            self.forget()
            return PostureTerm(qdot, 0.0, 0.0)
        g = self.step(q, J6, J, main_solver, sigma_arm)
        if blocked is not None:
            g[blocked] = 0.0
            # Every held joint's column must be zero in the projecting Jacobian for its q̇ₙ to
            # be exactly 0: the re-solve zeroed those it was given, not a joint the re-solve
            # itself then pushed into its limit (zeroed after it, in the controller).
            J_used = J_used.copy()
            J_used[:, blocked] = 0.0
        g_norm = math.sqrt(g.dot(g))
        if not g_norm > 0.0:
            return PostureTerm(qdot, 0.0, 0.0)
        alphas = step.alphas
        damped = alphas is not None and bool(np.count_nonzero(alphas))
        system = solver.system
        if system is not None and blocked is None and not damped:
            # M = J Jᵀ + λ²I whichever Û the solver built it with: its own factor serves
            qn = project_with(J_used, system, g)
            return fit_posture(qdot, qn, g_norm, self.max_speed, bound, box[0], box[1], room)
        # M rebuilt with the estimate as this step updated it: the Ritz vectors of this J Jᵀ,
        # whose damped directions the filter's own factor (built with the estimate before
        # the update) would let the posture move the tip along (the module docstring)
        U = solver.subspace
        try:
            qn = project(J_used, filtered_system(J_used, step.lam, alphas, U), g)
        except np.linalg.LinAlgError:
            # J Jᵀ singular with nothing damped (the pseudoinverse baseline): no projector
            # to trust, so no posture motion this cycle; the task's output stands
            return PostureTerm(qdot, 0.0, 0.0)
        if damped and not self.use_damped and U is not None:
            qn = without_directions(qn, J_used, U[:, alphas > 0.0])
        # a non-finite q̇ₙ (a broken model) adds nothing: fit_posture checks ‖q̇ₙ‖²
        return fit_posture(qdot, qn, g_norm, self.max_speed, bound, box[0], box[1], room)
