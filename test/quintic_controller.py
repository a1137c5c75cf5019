"""
An independent stand-in for a joint_trajectory_controller, and a stream of shaped commands.

:class:`QuinticController` does what the contract says the controller does, and nothing of
the package: on receipt of a message it splines, with quintics solved here from their six
end conditions, from its reference state at the receipt time to points[0], then through the
following points, then holds the last one. :func:`shaped_stream` makes velocity streams
within velocity, acceleration and jerk limits that can always stop within them, as the
shaper's output is required to.
"""

from __future__ import annotations

import math

import numpy as np


def quintic(p0, v0, a0, p1, v1, a1, duration):
    """Coefficients (6, n), lowest power first, of the quintic with those end states."""
    t = duration
    m = np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [1, t, t ** 2, t ** 3, t ** 4, t ** 5],
            [0, 1, 2 * t, 3 * t ** 2, 4 * t ** 3, 5 * t ** 4],
            [0, 0, 2, 6 * t, 12 * t ** 2, 20 * t ** 3],
        ]
    )
    # relative to p0, so the solve does not mix radians with their millionths
    rhs = np.vstack((np.zeros_like(p0), v0, a0, p1 - p0, v1, a1))
    coeffs = np.linalg.solve(m, rhs)
    coeffs[0] += p0
    return coeffs


def _evaluate(coeffs, t):
    powers = np.array([t ** k for k in range(6)])
    d1 = np.array([k * t ** (k - 1) if k else 0.0 for k in range(6)])
    d2 = np.array([k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 for k in range(6)])
    return powers @ coeffs, d1 @ coeffs, d2 @ coeffs


class QuinticController:
    """The reference of a joint_trajectory_controller fed JointTrajectory points."""

    def __init__(self, q0) -> None:
        self.hold = np.array(q0, dtype=float)
        self.segments: list[tuple[float, float, np.ndarray]] = []  # (start, duration, coeffs)

    def state(self, t: float):
        """Return the reference (position, velocity, acceleration) at time ``t``."""
        for start, duration, coeffs in self.segments:
            if start <= t <= start + duration:
                return _evaluate(coeffs, t - start)
        zero = np.zeros_like(self.hold)
        return self.hold.copy(), zero, zero.copy()

    def receive(
        self, t: float, times, positions, velocities, accelerations, stamp: float = 0.0
    ) -> None:
        """
        Replace the trajectory at time ``t``.

        ``stamp`` 0: the points' times count from the receipt; else from ``stamp``, and
        points already past are skipped (the spline runs to the first one ahead).
        """
        p, v, a = self.state(t)
        positions, velocities, accelerations = (
            np.array(x, dtype=float) for x in (positions, velocities, accelerations)
        )
        origin = stamp if stamp else t
        self.segments = []
        start = t
        for k in range(len(times)):
            end = origin + times[k]
            if end <= t:
                continue
            self.segments.append(
                (
                    start,
                    end - start,
                    quintic(p, v, a, positions[k], velocities[k], accelerations[k], end - start),
                )
            )
            start, p, v, a = end, positions[k], velocities[k], accelerations[k]
        self.hold = np.array(positions[-1], dtype=float)


def driver_view(velocities, dt):
    """Return the largest |v|, |dv/dt| and |d2v/dt2| per joint of samples (m, n) at ``dt``."""
    v = np.asarray(velocities)
    acc = np.diff(v, axis=0) / dt
    jerk = np.diff(acc, axis=0) / dt
    return np.abs(v).max(axis=0), np.abs(acc).max(axis=0), np.abs(jerk).max(axis=0)


def _stops_within(v, a, vmax, jerk):
    """Whether ending acceleration ``a`` at the jerk limit keeps |v| <= vmax (per joint)."""
    reach = v + a * np.abs(a) / (2.0 * jerk)
    return (np.abs(v) <= vmax) & (np.abs(reach) <= vmax)


def draw_limits(draw, st, n: int, amin: float, jmin: float):
    """
    Draw per-joint (velocity, acceleration, jerk) limits (n,) for a shaped stream.

    ``draw`` and ``st`` are hypothesis's; velocity 0.5-3, acceleration ``amin``-20, jerk
    ``jmin``-10000, or no jerk limit (inf) on every joint, drawn once.
    """
    unit = st.floats(0.0, 1.0)
    vmax = np.array([0.5 + 2.5 * draw(unit) for _ in range(n)])
    amax = np.array([amin + (20.0 - amin) * draw(unit) for _ in range(n)])
    jerk_off = draw(st.booleans())
    jmax = np.array([math.inf if jerk_off else jmin + (10000.0 - jmin) * draw(unit)
                     for _ in range(n)])  # fmt: skip
    return vmax, amax, jmax


def shaped_stream(wishes, vmax, amax, jmax, dt):
    """
    Return velocities (K, n) from wished accelerations (K, n), within the limits.

    Each cycle the wish is clipped to what the acceleration and jerk limits allow, then
    moved towards the reachable bound that slows the joint until the stream could still
    stop within the velocity limit (v + a|a| / 2j within it). The stream starts at rest.
    """
    n = len(vmax)
    jerk = np.where(np.isfinite(jmax), jmax, math.inf)
    v, a = np.zeros(n), np.zeros(n)
    out = []
    for wish in wishes:
        lo = np.maximum(a - jerk * dt, -amax)
        hi = np.minimum(a + jerk * dt, amax)
        cand = np.clip(wish, lo, hi)
        for i in range(n):
            fallback = lo[i] if v[i] + cand[i] * dt > 0 else hi[i]
            for share in np.linspace(0.0, 1.0, 33):
                trial = cand[i] + share * (fallback - cand[i])
                if _stops_within(v[i] + trial * dt, trial, vmax[i], jerk[i]):
                    cand[i] = trial
                    break
            else:
                cand[i] = fallback
        v = v + cand * dt
        a = cand
        out.append(v.copy())
    return np.array(out)
