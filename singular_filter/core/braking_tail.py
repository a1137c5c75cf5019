"""
The braking tail of a trajectory message: from a joint state to rest within the limits.

A joint_trajectory_controller that stops hearing from us holds the last point of the last
message. If that point is a moving state it would stop dead; so every message ends with a
tail of points that brings the arm to rest within the acceleration and jerk limits.

The tail is a chain of constant-jerk pieces (positions cubic in time), given by their end
points with positions, velocities and accelerations: the quintic a controller fits between
two such points is that cubic itself (the quintic with those six end conditions is unique),
so the controller's reference is exactly the planned tail, whose jerk and acceleration are
within the limits by construction.

Two phases, from the state (p, v, a):

1. each joint ends its acceleration at its own jerk limit (joint i takes |a_i| / j_i):
   the motion the stream was in finishes as it started, and a joint's velocity grows by at
   most a_i² / (2 j_i), which a stream that can itself stop within the limits (every
   shaped stream) has room for;
2. all joints brake together, velocity = s(t)·v1 with one common factor s going from 1 to 0
   (so the direction of motion holds), s following the time-optimal jerk-limited profile
   for the tightest joint: |s'|·|v1_i| <= a_i, |s''|·|v1_i| <= j_i.

The jerk must be finite: without a jerk limit the caller passes a derived one (as
:mod:`.command_output` does), since a controller's quintic cannot follow a step of acceleration.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: shortest piece of a tail [s]: time_from_start has 1 ns steps, and a controller's quintic
#: over a much shorter piece is numerically meaningless; shorter ramps are lengthened (which
#: lowers their jerk) or merged into the next (a joint's velocity then grows by at most its
#: acceleration times this, 1e-5 rad/s at 20 rad/s^2)
MIN_PIECE = 1e-6


class Points(NamedTuple):
    """Trajectory points: ``times`` (m,) [s] after the first state; states (m, n)."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray


def _advance(p, v, a, jerk, dt):
    """Return the state after ``dt`` of constant ``jerk`` (exact: positions are cubic)."""
    return (
        p + v * dt + a * (dt * dt / 2.0) + jerk * (dt ** 3 / 6.0),
        v + a * dt + jerk * (dt * dt / 2.0),
        a + jerk * dt,
    )


def _scale_profile(inv_alpha: float, inv_gamma: float) -> list[tuple[float, float]]:
    """
    Pieces (duration, jerk of s) that take s from 1 to 0 and s' from 0 to 0, time-optimally.

    |s'| <= 1 / ``inv_alpha``, |s''| <= 1 / ``inv_gamma`` (reciprocals: finite for any
    speed). Ramps shorter than :data:`MIN_PIECE` are lengthened to it (lower jerk).
    """
    if inv_gamma >= inv_alpha * inv_alpha:  # the acceleration bound is never reached
        ramp = max(math.sqrt(inv_gamma), MIN_PIECE)
        return [(ramp, -1.0 / ramp ** 2), (ramp, 1.0 / ramp ** 2)]
    ramp = max(inv_gamma / inv_alpha, MIN_PIECE)
    cruise = inv_alpha - ramp  # at s' = -1 / inv_alpha
    if cruise < MIN_PIECE:  # the lengthened ramps leave no room: a triangle, slower
        ramp = max(inv_alpha, math.sqrt(inv_gamma), MIN_PIECE)
        return [(ramp, -1.0 / ramp ** 2), (ramp, 1.0 / ramp ** 2)]
    jerk = 1.0 / (inv_alpha * ramp)
    return [(ramp, -jerk), (cruise, 0.0), (ramp, jerk)]


def braking_tail(p, v, a, acceleration, jerk) -> Points:
    """
    Return the points after the state (p, v, a) that bring it to rest (module docstring).

    ``acceleration`` and ``jerk`` (n,) are the limits (finite, > 0). The last
    point is at rest exactly (velocity and acceleration 0); no points when already at rest.
    """
    p, v, a = (np.array(x, dtype=float) for x in (p, v, a))
    # phase 1: each joint's acceleration to zero at its own jerk limit
    ends = np.where(a != 0.0, np.maximum(np.abs(a) / jerk, MIN_PIECE), 0.0)
    bounds = []  # piece ends, at least MIN_PIECE apart; a ramp ends at the first after it
    for end in np.unique(ends[ends > 0.0]):
        if not bounds or end - bounds[-1] >= MIN_PIECE:
            bounds.append(end)
        else:
            bounds[-1] = end
    t = np.array(bounds).reshape(-1, 1)  # (B, 1): the states at every bound at once
    finish = np.array(bounds + [0.0])[np.searchsorted(bounds, ends)] if bounds else ends
    finish = np.where(ends > 0.0, finish, 0.0)
    jerks = np.where(finish > 0.0, -a / np.where(finish > 0.0, finish, 1.0), 0.0)
    ramp = np.minimum(t, finish)  # (B, n): time each joint has ramped by each bound
    v1 = v + a * ramp + jerks * (ramp * ramp / 2.0)
    # the cubic while ramping, then coasting at the velocity reached
    p1 = p + v * ramp + a * (ramp * ramp / 2.0) + jerks * (ramp ** 3 / 6.0) + v1 * (t - ramp)
    a1 = np.where(t >= finish, 0.0, a + jerks * ramp)  # exactly zero where a ramp ended
    times, positions, velocities, accelerations = [t[:, 0]], [p1], [v1], [a1]
    if bounds:
        p, v = p1[-1], v1[-1]
    # phase 2: brake along v with one common factor s
    speed = np.abs(v)
    if speed.any():
        pieces = _scale_profile(float(np.max(speed / acceleration)), float(np.max(speed / jerk)))
        scale = np.empty((len(pieces), 3))  # x = integral of s, s, s' at each piece's end
        x, s, ds, clock = 0.0, 1.0, 0.0, float(t[-1, 0]) if bounds else 0.0
        ends = np.empty(len(pieces))
        for k, (duration, dds) in enumerate(pieces):
            x, s, ds = _advance(x, s, ds, dds, duration)
            clock += duration
            scale[k], ends[k] = (x, s, ds), clock
        scale[-1, 1:] = 0.0  # the profile ends at s = 0, s' = 0 up to rounding: exactly
        times.append(ends)
        positions.append(p + scale[:, :1] * v)
        velocities.append(scale[:, 1:2] * v)
        accelerations.append(scale[:, 2:] * v)
    elif bounds:  # at rest once the accelerations ended (up to rounding): exactly
        velocities[-1][-1] = 0.0
    return Points(
        np.concatenate(times),
        np.vstack(positions),
        np.vstack(velocities),
        np.vstack(accelerations),
    )
