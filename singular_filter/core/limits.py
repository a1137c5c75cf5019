"""
Joint limits: uniform velocity scaling and the position-limit guard.

Both are pure functions on numpy arrays; the controller composes them after the solver.

Velocity limits (rad/s, or m/s for prismatic joints) are enforced by one uniform factor

    s = min(1, min_i  limit_i / |qdot_i|),        qdot_out = s * qdot,

so the joint-speed vector keeps its direction and therefore the tool keeps moving along the
commanded task direction, only slower. Clipping each joint separately would bend the tool
path: the tip would move in a direction nobody asked for, which is the one thing a teleop
filter must not do.

Position limits are handled *before* the velocity scaling, by blocking joints: see
:func:`guard_position_limits`.

Most cycles no joint is anywhere near a position limit, and then neither the blocking nor the
travel caps can change anything: :class:`Headroom` tells so with one cheap test on q,
and the cycle goes straight to the velocity scaling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.validation import float_vector as _vector


@dataclass(frozen=True, slots=True)
class VelocityScaling:
    """
    Result of :func:`scale_to_velocity_limits`.

    ``qdot``: scaled joint speeds, same units as the input; ``scale``: the factor s in [0, 1]
    that was applied (1 means no joint was over its limit). s is > 0 for any sane ratio; it
    underflows to 0 only when limit/speed is below the smallest float (say 1e300 rad/s
    against a 1e-24 rad/s limit), and the output is then zero, which is still the right answer.
    """

    qdot: np.ndarray
    scale: float


@dataclass(frozen=True, slots=True)
class PositionGuard:
    """
    Result of :func:`guard_position_limits`.

    ``blocked[i]`` is True when joint i sits within the margin of (or beyond) a position limit
    and the proposed speed would drive it further into that limit.
    """

    blocked: np.ndarray

    @property
    def any_blocked(self) -> bool:
        """Return True when at least one joint is blocked."""
        return bool(self.blocked.any())


def scale_to_velocity_limits(qdot, limits) -> VelocityScaling:
    """
    Scale ``qdot`` uniformly so that ``|qdot_i| <= limits_i`` for every joint.

    ``s = min(1, min_i limits_i / |qdot_i|)`` over joints with ``qdot_i != 0``; the output is
    ``s * qdot``. ``limits`` may contain ``inf`` (no limit on that joint) but every entry must be
    strictly positive: a zero limit would freeze the whole arm and is treated as a
    configuration error rather than silently stopping.

    Rounding can leave ``s * |qdot_i|`` one ulp above ``limits_i``; the result is therefore
    clipped to ``[-limits, limits]`` as well, which changes the direction by at most one ulp
    and makes the bound exact.

    Raises ShapeError on mismatched lengths, ConfigError on non-positive or NaN limits and
    InputError on non-finite speeds (the caller must not scale garbage into something that
    looks valid).
    """
    q = _vector('qdot', qdot)
    lim = _vector('velocity limits', limits, q.shape[0])
    if np.isnan(lim).any() or (lim <= 0.0).any():
        raise ConfigError(
            f'velocity limits must be > 0 (inf allowed), got {lim.tolist()}; '
            'fix the URDF <limit velocity=...> or the velocity_limits parameter'
        )
    if not np.isfinite(q).all():
        raise InputError(f'qdot must be finite before velocity scaling, got {q.tolist()}')
    return scale_checked(q, lim)


def scale_checked(q: np.ndarray, lim: np.ndarray) -> VelocityScaling:
    """
    Compute :func:`scale_to_velocity_limits` on arrays the caller has already checked.

    ``q`` finite float (n,), ``lim`` float (n,) > 0: the per-cycle path of the controller,
    whose limits are checked once at configuration time.
    """
    speed = np.abs(q)
    moving = speed > 0.0
    scale = 1.0
    if moving.any():
        # errstate: a subnormal speed can overflow the ratio to inf, which is harmless here.
        with np.errstate(over='ignore'):
            scale = float(min(1.0, np.min(lim[moving] / speed[moving])))
    out = np.clip(q * scale, -lim, lim)
    return VelocityScaling(qdot=out, scale=scale)


def travel_speed_caps(
    q, qdot, lower, upper, margin: float, horizon: float, continuous=None
) -> np.ndarray:
    """
    Per-joint speed caps that keep each joint out of its margin band over ``horizon`` [s].

    A joint moving towards a limit may cover at most the distance left to the band,
    ``upper_i - margin - q_i`` (or ``q_i - lower_i - margin``), before the next command can
    stop it; ``horizon`` is that delay: one control period plus the age of the joint state
    the command is computed from. The cap is that distance / horizon (0 when already in the
    band); joints moving away, continuous joints and infinite limits get inf. The caps join
    the velocity limits in the uniform scaling, so the arm decelerates into the band edge,
    where :func:`guard_position_limits` then blocks the joint and the others carry on.
    """
    qv = np.asarray(q, dtype=float)
    v = np.asarray(qdot, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    cont = np.zeros(qv.shape, dtype=bool) if continuous is None else np.asarray(continuous, bool)
    if not (np.isfinite(horizon) and horizon > 0.0):
        raise ConfigError(f'horizon must be a finite time > 0 s, got {horizon}')
    return caps_checked(qv, v, lo, hi, margin, horizon, cont)


def caps_checked(qv, v, lo, hi, margin: float, horizon: float, cont) -> np.ndarray:
    """Compute :func:`travel_speed_caps` on float / bool (n,) arrays already checked."""
    down, up = joint_box(np.full(qv.shape, np.inf), qv, lo, hi, margin, horizon, cont)
    return np.where(v > 0.0, up, np.where(v < 0.0, -down, np.inf))


def joint_box(limits, q, lower, upper, margin: float, horizon: float, continuous,
              braking=None):
    """
    Per-joint speed interval (lo, hi), lo ≤ 0 ≤ hi, for the velocity limits and margin caps.

    A joint may cover at most its distance to the margin band within ``horizon`` [s] (see
    :func:`travel_speed_caps`): towards the upper limit
    (upper − margin − q)/horizon, towards the lower one (q − lower − margin)/horizon, 0 inside
    the band; continuous joints and infinite limits have no cap. With ``braking`` =
    (deceleration (n,), lag) the cap is also the speed that can still stop before the band
    (:func:`braking_speed`), so a joint brakes into the band edge within its acceleration
    limit instead of being stopped there. Inputs are checked arrays.
    """
    up = np.array(limits, dtype=float)
    down = up.copy()
    with np.errstate(invalid='ignore'):
        room_up = np.maximum(upper - margin - q, 0.0)
        room_down = np.maximum(q - lower - margin, 0.0)
    if braking is None:
        room_up, room_down = room_up / horizon, room_down / horizon
    else:
        decel, lag = braking
        lag = max(float(lag), horizon)
        room_up = braking_speed(room_up, decel, lag)
        room_down = braking_speed(room_down, decel, lag)
    capped_up = np.isfinite(upper) & ~continuous
    capped_down = np.isfinite(lower) & ~continuous
    up[capped_up] = np.minimum(up[capped_up], room_up[capped_up])
    down[capped_down] = np.minimum(down[capped_down], room_down[capped_down])
    return -down, up


def braking_speed(distance, deceleration, lag: float):
    """
    Return the largest speed that stops within ``distance`` (≥ 0) [rad or m].

    Stopping from speed v takes v L (the lag L [s] before full deceleration) plus
    v² / (2 A) (deceleration A), so v ≤ A (√(L² + 2 d / A) − L); for small d this is d / L, the
    travel cap with horizon L. inf distance gives inf.
    """
    d = np.asarray(distance, dtype=float)
    A = np.asarray(deceleration, dtype=float)
    with np.errstate(invalid='ignore', over='ignore'):
        v = np.maximum(A * (np.sqrt(lag * lag + 2.0 * d / A) - lag), 0.0)  # round-off at d = 0
    return np.where(np.isinf(d), np.inf, v)


def braking_reach(speed, deceleration, lag: float):
    """Return the distance a joint at ``speed`` covers before it stops (:func:`braking_speed`)."""
    v = np.abs(np.asarray(speed, dtype=float))
    return v * lag + v * v / (2.0 * np.asarray(deceleration, dtype=float))


class Headroom:
    """
    Whether every joint is far enough from its position limits for the limits to be inert.

    Built once per configuration (and per control period) from the limits, the margin and
    the velocity limits; :meth:`clear` is two comparisons per joint per cycle. A joint i is
    clear when

        lower_i + margin + T·v_i  <  q_i  <  upper_i − margin − T·v_i,

    with T the period and v_i its velocity limit, both widened by a relative 1e-6 and
    1e-9 rad against round-off. Then, for any speed within the velocity limit (and a faster
    one is scaled down to it anyway), the joint is outside the margin band, so
    :func:`guard_position_limits` cannot block it, and its travel cap
    (upper − margin − q)/T (or the lower one) is at least v_i, so :func:`travel_speed_caps`
    cannot tighten its limit: min(limit, cap) = limit exactly. With ``braking`` (see
    :func:`joint_box`) the band is widened by the braking reach from the velocity limit
    (:func:`braking_reach`), for the same reason. Continuous joints and infinite
    limits are always clear. A joint that is not clear only means the full block/cap/scale
    work runs; it says nothing about whether that work will change the command.
    """

    __slots__ = ('_upper', '_lower', '_reach', '_period', '_bounds', '_braking')

    def __init__(self, lower, upper, margin: float, continuous, velocity_limits,
                 braking=None) -> None:
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        free = np.asarray(continuous, dtype=bool)
        with np.errstate(invalid='ignore'):  # inf - margin: masked by `free` / stays inf
            self._upper = np.where(free | ~np.isfinite(hi), np.inf, hi - margin)
            self._lower = np.where(free | ~np.isfinite(lo), -np.inf, lo + margin)
        self._reach = np.asarray(velocity_limits, dtype=float) * (1.0 + 1e-6)
        self._braking = braking
        self._period = None
        self._bounds = []

    def clear(self, q: np.ndarray, period: float) -> bool:
        """Return True when no joint at ``q`` [rad or m] can meet a limit within ``period`` [s]."""
        if period != self._period:
            travel = self._reach * period + 1e-9
            if self._braking is not None:  # and what it takes to brake from the limit
                decel, lag = self._braking
                travel = travel + braking_reach(self._reach, decel, max(lag, period))
            lo, hi = self._lower + travel, self._upper - travel
            self._bounds = list(zip(lo.tolist(), hi.tolist()))
            self._period = period
        # a loop over n Python floats costs a quarter of what the three ufuncs and the any() of
        # (q >= hi) | (q <= lo) do on a vector this short; the test is the same
        for value, (low, high) in zip(q.tolist(), self._bounds):
            if value >= high or value <= low:
                return False
        return True


def guard_position_limits(q, qdot, lower, upper, margin: float, continuous=None) -> PositionGuard:
    """
    Find the joints that must not move because they would go further into a limit.

    Joint i is blocked when

        (q_i >= upper_i - margin and qdot_i > 0)  or  (q_i <= lower_i + margin and qdot_i < 0),

    i.e. it is inside the margin band (or already beyond the limit) and its proposed speed
    points further in. Motion out of the limit is always allowed, so an arm that starts beyond
    a limit can be driven back. Continuous joints and infinite limits are never blocked.
    ``margin`` is in the joint's position units (rad or m) and must be >= 0.

    The controller does not zero a blocked joint's speed after the solve: that would leave the
    other joints moving as if the blocked one still contributed, so the tip would move in some
    unrequested direction. Instead it re-solves with the blocked joints' Jacobian columns set
    to zero. The damped least-squares solution ``J^T (J J^T + lambda^2 I)^-1 xdot`` then gives
    exactly zero speed to those joints and the remaining joints produce the best
    (damped) approximation of the commanded twist that they can reach on their own.

    Raises ShapeError on mismatched lengths, ConfigError on a negative/NaN margin or on
    ``lower > upper``, InputError on non-finite ``q`` or ``qdot``.
    """
    qv = _vector('q', q)
    n = qv.shape[0]
    v = _vector('qdot', qdot, n)
    lo = _vector('lower position limits', lower, n)
    hi = _vector('upper position limits', upper, n)
    cont = np.zeros(n, dtype=bool) if continuous is None else np.asarray(continuous, dtype=bool)
    if cont.shape != (n,):
        raise ShapeError(f'continuous must have shape ({n},), got shape {cont.shape}')
    if not (np.isfinite(margin) and margin >= 0.0):
        raise ConfigError(f'position margin must be a finite value >= 0 (rad or m), got {margin}')
    if np.isnan(lo).any() or np.isnan(hi).any() or (lo > hi).any():
        raise ConfigError(
            f'position limits must satisfy lower <= upper, got lower={lo.tolist()}, '
            f'upper={hi.tolist()}'
        )
    if not (np.isfinite(qv).all() and np.isfinite(v).all()):
        raise InputError(f'q and qdot must be finite, got q={qv.tolist()}, qdot={v.tolist()}')
    return PositionGuard(blocked=blocked_checked(qv, v, lo, hi, margin, cont))


def blocked_checked(qv, v, lo, hi, margin: float, cont) -> np.ndarray:
    """Compute :func:`guard_position_limits`'s mask on finite (n,) arrays already checked."""
    # inf - margin stays inf, so a joint without a finite limit never enters the band.
    into_upper = (qv >= hi - margin) & (v > 0.0)
    into_lower = (qv <= lo + margin) & (v < 0.0)
    return (into_upper | into_lower) & ~cont


def tightened_velocity_limits(rated, configured, joint_names) -> np.ndarray:
    """
    Return the velocity limits in force (n,): ``configured`` if given, else ``rated``.

    ``rated`` are the model's limits (URDF ``<limit velocity>``; inf where it gives none);
    ``configured`` (None or (n,)) may only tighten them: the URDF states what the hardware is
    rated for, and a higher figure would be shown as configured yet never used. A configured
    limit above the rated one therefore raises ConfigError naming the joints, both figures
    and what to do, instead of being silently replaced by the rated one.
    """
    rated = np.asarray(rated, dtype=float)
    if configured is None:
        return rated.copy()
    configured = np.asarray(configured, dtype=float)
    above = [
        f'{name} {want:g} > {cap:g}'
        for name, want, cap in zip(joint_names, configured, rated)
        if want > cap
    ]
    if above:
        raise ConfigError(
            f'velocity_limits above the URDF limit velocity [rad/s or m/s] for '
            f'{", ".join(above)}: velocity_limits can only tighten the URDF\'s limits; give at '
            'most the URDF figure (or fix the URDF if the hardware is rated higher)'
        )
    return configured.copy()


def never_scaled_task_speed(velocity_limits, solver_config) -> float:
    """
    Return the task speed ‖ẋ‖ [m/s] up to which velocity scaling never slows a command.

    A solver whose bound guard holds ‖θ̇‖ ≤ B‖ẋ‖ (B = ``solver_config.joint_speed_bound``
    [rad/m]; every formulation but the pseudoinverse, see
    :class:`~singular_filter.core.solver.SolverConfig`) gives every joint |θ̇_i| ≤ ‖θ̇‖ ≤ B‖ẋ‖,
    so no joint exceeds the smallest limit while ‖ẋ‖ ≤ min(limit)/B, whatever the pose (the
    guard's round-off slack, 1e-9 relative, is taken off). It is a guarantee, not the speed at
    which scaling starts: at most poses much faster commands run unscaled. 0 where there is
    no bound (pseudoinverse, or the guard off).
    """
    bound = float(solver_config.joint_speed_bound)
    guarded = solver_config.bound_guard and solver_config.formulation != 'pseudoinverse'
    if not (guarded and 0.0 < bound < np.inf):
        return 0.0
    return float(np.min(np.asarray(velocity_limits, dtype=float))) / (bound * (1.0 + 1e-9))
