"""
Shape the filter's joint velocities into a stream a driver accepts.

The filter's solution θ̇* can jump from one cycle to the next (a key press, a stop, the
filtered direction turning near a singularity). A driver judges the stream on its own samples
(contract: ``docs/command_stream.md``): a JointGroupVelocityController holds each message
(zero-order hold, ZOH) and the arm reads it at the driver's rate; a
joint_trajectory_controller interpolates between points. :class:`StreamLimits` turns the
per-joint limits and that sampling into two bounds on the published stream v_k:

- a step box ``|v_k − v_{k−1}| ≤ B`` (the acceleration, as the driver sees it), and
- a step-change box ``|(v_k − v_{k−1}) − (v_{k−1} − v_{k−2})| ≤ C`` (the jerk), inf when
  jerk limiting is off or when the box B already implies it.

:class:`CommandShaper` moves v towards the target θ̇* inside both boxes, keeping the
direction: every step lies in the span of the previous step and of the remaining gap
e = θ̇* − v, so from rest (or towards rest) v stays on the line to the target and the tip on
the commanded line; when the target turns, v blends from the old motion to the new one (the
span of the two). The step along e follows a jerk-limited approach law (below) that never
overshoots a fixed target, then lands on it exactly: a stop ends in exact zeros.

Approach law, in units of the gap (e fixed; r = the previous step's share of e, c = the most
the share may change per step, c = min_i C_i / |e_i|): braking from share r to 0 at c per step
covers r + (r − c) + ... ≈ r (r + c) / (2c) of the gap, so the largest share that still stops
in the gap of 1 is r_max = (√(c² + 8c) − c) / 2, and the desired step is
s = min(1, min_i B_i / |e_i|, r_max) e. The jerk box is then met by blending from the previous
step towards it, Δ = Δ_prev + μ (s e − Δ_prev) with the largest μ ∈ [0, 1] inside C; B holds
by convexity (both ends are inside it).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from singular_filter.core.errors import ConfigError, InputError, ShapeError

#: how the driver samples the stream
HOLD = 'hold'  # zero-order hold of each message (JointGroupVelocity/PositionController)
INTERPOLATE = 'interpolate'  # splines between points (joint_trajectory_controller)

#: INTERPOLATE: the stream keeps 1/this of the limits, since the controller's quintic between
#: two states overshoots the stream's acceleration (12 random key sequences on the PUMA into
#: the strict driver at 1 kHz, python -m benchmarks.trajectory_margin --sequences-only:
#: faults in 12 at 1.0 and 3 at 1.05, up to 1.045x the limit; none at 1.1-1.2)
INTERPOLATION_MARGIN = 1.2


def _positive(name: str, values, n: int, allow_inf: bool = False) -> np.ndarray:
    arr = np.array(values, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ShapeError(f'{name} must have {n} entries, got {arr.shape[0]}')
    ok = (arr > 0.0) & (np.isfinite(arr) | (allow_inf & (arr == np.inf)))
    if not ok.all():
        raise ConfigError(f'{name} must be > 0{" (inf = none)" if allow_inf else ""} and '
                          f'finite, got {arr.tolist()}')
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class StreamLimits:
    """
    The limits the command stream must hold, and how the driver samples it.

    velocity, acceleration, jerk: (n,) per joint [rad/s, rad/s², rad/s³]; jerk inf = jerk
        limiting off for that joint (acceleration limiting cannot be switched off).
    period: the node's publishing period [s].
    driver_period: the driver's sampling period [s], ≤ period (a driver slower than the
        stream drops messages; nothing in the stream can make that safe).
    sampling: HOLD (the driver holds each message: every message's change may be seen within
        one driver sample) or INTERPOLATE (the driver splines between points at its rate).
    jitter_margin: HOLD only, ≥ 1: each message's change is at most 1/jitter_margin of what
        one driver sample allows, so that that many messages landing in one driver sample
        (transport jitter) still hold the limits.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    period: float
    driver_period: float
    sampling: str = HOLD
    jitter_margin: float = 2.0

    @classmethod
    def build(cls, velocity, acceleration, jerk, period: float, driver_period: float | None = None,
              sampling: str = HOLD, jitter_margin: float = 2.0) -> 'StreamLimits':
        """Return checked limits; driver_period None: the driver samples at the node's rate."""
        n = np.asarray(velocity, dtype=float).reshape(-1).shape[0]
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f'period must be a finite time > 0 s, got {period}')
        dp = period if driver_period is None else float(driver_period)
        if not (math.isfinite(dp) and 0.0 < dp <= period * (1.0 + 1e-9)):
            raise ConfigError(
                f'the driver period must be in (0, {period:g}] s (the node publishes every '
                f'{period:g} s; a driver sampling slower than that drops messages), got {dp}'
            )
        if sampling not in (HOLD, INTERPOLATE):
            raise ConfigError(f'sampling must be {HOLD!r} or {INTERPOLATE!r}, got {sampling!r}')
        if not (math.isfinite(jitter_margin) and jitter_margin >= 1.0):
            raise ConfigError(f'jitter_margin must be a finite value >= 1, got {jitter_margin}')
        return cls(
            velocity=_positive('velocity limits', velocity, n),
            acceleration=_positive('acceleration limits', acceleration, n),
            jerk=_positive('jerk limits', jerk, n, allow_inf=True),
            period=float(period),
            driver_period=min(dp, float(period)),
            sampling=sampling,
            jitter_margin=float(jitter_margin) if sampling == HOLD else 1.0,
        )

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return int(self.velocity.shape[0])

    def step_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Return (B, C): the per-message step box and step-change box [rad/s].

        INTERPOLATE: the controller's spline follows the points, so the limits apply to the
        stream itself, less the spline's overshoot: B = a T / M, C = j T² / M (T the node's
        period, M = INTERPOLATION_MARGIN).

        HOLD: the driver sees each message's change Δ within one of its samples (period t):
        an acceleration Δ/t during that sample, rising from and falling back to what it was,
        so B = min(a t, j t²) / m (m = jitter_margin: that many changes may land in one
        sample). When the driver samples at the node's rate and every message arrives in its
        own sample, it also sees the change of consecutive steps: C = j t²; 2B ≤ C makes that
        redundant (m ≥ 2), as does a driver faster than the stream (its samples between two
        messages see no motion change: acceleration back to 0 each time, covered by B).
        """
        a, j = self.acceleration, self.jerk
        if self.sampling == INTERPOLATE:
            T, m = self.period, INTERPOLATION_MARGIN
            return a * T / m, j * T * T / m
        t, m = self.driver_period, self.jitter_margin
        with np.errstate(invalid='ignore'):
            B = np.minimum(a * t, j * t * t) / m
        same_rate = t >= self.period * (1.0 - 1e-9)
        if same_rate and m < 2.0:
            C = j * t * t
        else:
            C = np.full(self.n, np.inf)
        return B, C

    def effective_acceleration(self) -> np.ndarray:
        """Return the per-joint acceleration [rad/s²] the stream may use: B / period."""
        return self.step_bounds()[0] / self.period

    def braking(self) -> tuple[np.ndarray, float]:
        """
        Return (deceleration (n,) [rad/s²], lag [s]) for braking-distance caps.

        A joint at speed v stops within v² / (2 A) + v L with A = B / T the deceleration the
        stream may use and L the time before it reaches A: the jerk ramp (A / j, or the
        C-limited ramp B / C periods) plus two periods for the discretisation and the state's
        age. Used by the controller's position-limit caps (core.limits.braking_speed).
        """
        B, C = self.step_bounds()
        T = self.period
        A = B / T
        with np.errstate(divide='ignore', invalid='ignore'):
            ramp = np.where(np.isfinite(C), B / C * T, 0.0)
        return A, float(np.max(ramp)) + 2.0 * T


def _inside(bounds):
    """Shrink the boxes by a relative 1e-9, so that round-off never lands a step outside."""
    return tuple(b * (1.0 - 1e-9) for b in bounds)


@dataclass(frozen=True)
class ShapedStep:
    """One step of the shaped stream."""

    qdot: np.ndarray  # v_k, the command to publish (n,)
    acceleration: np.ndarray  # (v_k − v_{k−1}) / period (n,)
    on_target: bool  # v_k equals the target exactly
    acceleration_ratio: float  # max_i |Δ_i| / B_i in [0, 1]: how much of the box is used


class CommandShaper:
    """
    Move the published command towards each cycle's target within :class:`StreamLimits`.

    ``step(target)`` returns the next command; ``stop_now()`` forgets the motion (an
    immediate stop, the one documented exception to the limits). The target must be within
    the velocity limits (the controller's output is); the shaper keeps a margin for the
    momentum of a jerk-limited step (see :meth:`_margin`) and clips to the limits as a last
    line of defence, counting each clip in :attr:`clips`.
    """

    __slots__ = ('limits', '_B', '_C', '_v', '_dv', '_cap', 'clips')

    def __init__(self, limits: StreamLimits) -> None:
        self.limits = limits
        self._B, self._C = _inside(limits.step_bounds())
        self._cap = limits.velocity - self._margin()
        n = limits.n
        self._v = np.zeros(n)
        self._dv = np.zeros(n)
        self.clips = 0

    def _margin(self) -> np.ndarray:
        """
        Return how far (n,) [rad/s] momentum may carry v past a target that jumps back.

        With a finite step-change box C, a step Δ cannot end at once: braking it at C per
        step overshoots by at most Δ (Δ + C) / (2C) ≤ B (B + C) / (2C); the target is clipped
        that far inside the velocity limits so the command never crosses them.
        """
        B, C = self._B, self._C
        with np.errstate(invalid='ignore', divide='ignore'):
            over = np.where(np.isfinite(C), B * (B + C) / (2.0 * C), 0.0)
        return np.minimum(over, 0.5 * self.limits.velocity)

    def reconfigure(self, limits: StreamLimits) -> None:
        """Use new limits from the next step on; the motion in progress is kept."""
        if limits.n != self.limits.n:
            raise ShapeError(f'limits for {limits.n} joints, the shaper has {self.limits.n}')
        self.limits = limits
        self._B, self._C = _inside(limits.step_bounds())
        self._cap = limits.velocity - self._margin()
        # a smaller box: the last step is scaled into it (one jerk the user's change causes)
        ratio = float(np.max(np.abs(self._dv) / self._B))
        if ratio > 1.0:
            self._dv = self._dv / ratio

    @property
    def boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the step box B and step-change box C in force (n,), as the shaper holds them."""
        return self._B, self._C

    @property
    def qdot(self) -> np.ndarray:
        """Return the last command (a copy)."""
        return self._v.copy()

    @property
    def at_rest(self) -> bool:
        """Return whether the last command was exactly zero with no motion change pending."""
        return not (self._v.any() or self._dv.any())

    def stop_now(self) -> None:
        """Forget the motion: the next step starts from rest (an immediate stop)."""
        self._v = np.zeros(self.limits.n)
        self._dv = np.zeros(self.limits.n)

    def resume(self, v, dv) -> None:
        """
        Go on from the command ``v`` whose last step was ``dv`` (n,) [rad/s], both finite.

        For a driver that did not follow the stream as sent (a trajectory controller in the
        braking tail of a late message): the next step is within the boxes of its motion.
        ``v`` is held within the velocity limits: a state the controller reaches within them
        can read above them as a sample (v = V + A dt / 2 while its acceleration still ends,
        at most a dt / 2 over with no jerk limit), and the next command averages with it.
        """
        v, dv = (np.array(x, dtype=float).reshape(-1) for x in (v, dv))
        if v.shape != (self.limits.n,) or dv.shape != v.shape:
            raise ShapeError(f'resume needs two arrays of {self.limits.n}, got {v.shape}, '
                             f'{dv.shape}')
        if not (np.isfinite(v).all() and np.isfinite(dv).all()):
            raise InputError(f'resume needs finite values, got {v.tolist()}, {dv.tolist()}')
        lim = self.limits.velocity
        self._v, self._dv = np.clip(v, -lim, lim), dv

    def step(self, target, box=None) -> ShapedStep:
        """
        Return the next command towards ``target`` (n,) [rad/s], within the limits.

        ``box`` = (lo, hi) (n,): per-joint speed caps that are hard limits (the braking
        speeds towards the position limits): a joint above its cap brakes towards it at the
        full step box, whatever the shared ramp of the others (hard limits before direction).
        """
        goal = np.clip(np.asarray(target, dtype=float), -self._cap, self._cap)
        v, prev, B, C = self._v, self._dv, self._B, self._C
        gap = goal - v
        mag = np.abs(gap)
        moving = mag > 0.0
        share = 1.0
        if moving.any():
            with np.errstate(divide='ignore', over='ignore'):  # a subnormal gap: share inf
                box_share = float(np.min(B[moving] / mag[moving]))
                c = float(np.min(C[moving] / mag[moving]))
            share = min(1.0, box_share)
            if math.isfinite(c):
                share = min(share, 0.5 * (math.sqrt(c * c + 8.0 * c) - c))
            want = share * gap
        else:
            want = gap  # zeros
        change = want - prev
        mu = 1.0
        if np.isfinite(C).any():
            big = np.abs(change) > C
            if big.any():
                mu = float(np.min(C[big] / np.abs(change[big])))
        if mu >= 1.0 and share >= 1.0:
            new = goal.copy()  # land exactly (a stop ends in exact zeros)
            dv = goal - v
        else:
            dv = prev + mu * change
            new = v + dv
        if box is not None:
            lo, hi = box
            held = np.clip(new, lo, hi)
            if not np.array_equal(held, new):
                new = np.clip(held, v - B, v + B)  # towards the cap as fast as allowed
                dv = new - v
        lim = self.limits.velocity
        if (np.abs(new) > lim).any():  # last line of defence, never expected
            self.clips += 1
            new = np.clip(new, -lim, lim)
            dv = new - v
        self._v, self._dv = new, dv
        ratio = float(np.max(np.abs(dv) / B))
        return ShapedStep(
            qdot=new.copy(),
            acceleration=dv / self.limits.period,
            on_target=bool(np.array_equal(new, goal) and np.array_equal(goal, target)),
            acceleration_ratio=min(ratio, 1.0),
        )
