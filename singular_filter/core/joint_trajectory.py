"""
The reference a joint_trajectory_controller follows, ROS-free: splines through received points.

As ros2_controllers' ``joint_trajectory_controller`` does, a received trajectory replaces the
previous one: the reference splines from its current state (position, velocity, acceleration
at the start sample) to the first point, then through the following points, then holds the
last point's position. The spline kind follows the points' fields: positions, velocities and
accelerations give quintic segments (continuous acceleration), positions and velocities
cubic ones, positions alone linear ones (a velocity jump at every point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from singular_filter.core.errors import InputError, ShapeError


@dataclass(frozen=True)
class TrajectoryPoints:
    """
    The points of one trajectory message, in the arm's joint order.

    ``times`` (m,) [s] are the points' time_from_start, > 0 and strictly increasing;
    ``positions`` (m, n); ``velocities`` and ``accelerations`` (m, n) or None (absent).
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float).reshape(-1)
        positions = np.array(self.positions, dtype=float)
        if times.size == 0 or positions.ndim != 2 or positions.shape[0] != times.size:
            raise ShapeError(
                f'a trajectory needs m >= 1 points with one time each: got times of shape '
                f'{times.shape} and positions of shape {positions.shape} (expected (m, n))'
            )
        if not (np.all(np.isfinite(times)) and times[0] > 0.0 and np.all(np.diff(times) > 0)):
            raise InputError(
                f'trajectory times_from_start must be finite, > 0 and strictly increasing, got '
                f'{times.tolist()}'
            )
        fields = {'positions': positions}
        for name in ('velocities', 'accelerations'):
            value = getattr(self, name)
            if value is not None:
                fields[name] = np.array(value, dtype=float)
                if fields[name].shape != positions.shape:
                    raise ShapeError(
                        f'trajectory {name} must have the shape of positions '
                        f'{positions.shape}, got {fields[name].shape}'
                    )
        if self.accelerations is not None and self.velocities is None:
            raise InputError('trajectory points with accelerations need velocities too')
        for name, value in fields.items():
            if not np.all(np.isfinite(value)):
                raise InputError(f'trajectory {name} must be finite, got {value.tolist()}')
            object.__setattr__(self, name, value)
        object.__setattr__(self, 'times', times)

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self.positions.shape[1]


def _segment(duration: float, start, end, order: int) -> np.ndarray:
    """
    Return the coefficients (6, n) of p(tau) = sum_i c_i tau^i from ``start`` to ``end``.

    ``start``/``end`` = (position, velocity, acceleration) at tau = 0 and tau = ``duration``;
    ``order`` 5 (quintic: all three met), 3 (cubic: positions and velocities) or 1 (linear).
    """
    T = duration
    (p0, v0, a0), (p1, v1, a1) = start, end
    c = np.zeros((6, np.shape(p0)[0]))
    c[0] = p0
    if order == 1:
        c[1] = (p1 - p0) / T
    elif order == 3:
        c[1] = v0
        c[2] = (3.0 * (p1 - p0) - (2.0 * v0 + v1) * T) / T**2
        c[3] = (2.0 * (p0 - p1) + (v0 + v1) * T) / T**3
    else:
        c[1], c[2] = v0, a0 / 2.0
        c[3] = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T**2) / (
            2.0 * T**3
        )
        c[4] = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T**2) / (
            2.0 * T**4
        )
        c[5] = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * T - (a0 - a1) * T**2) / (2.0 * T**5)
    return c


def _evaluate(c: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (position, velocity, acceleration) of the polynomial ``c`` (6, n) at ``tau``."""
    powers = tau ** np.arange(6)
    return (powers @ c, (np.arange(1, 6) * powers[:5]) @ c[1:],
            (np.arange(2, 6) * np.arange(1, 5) * powers[:4]) @ c[2:])  # fmt: skip


class SplineReference:
    """
    The controller's reference after a trajectory is received.

    ``t0`` [s]: the start sample's time, where the reference is in state ``p0``, ``v0``,
    ``a0`` (n,); ``origin`` [s]: the time the points' time_from_start counts from (the
    receipt time for header.stamp = 0); points at or before ``t0`` are skipped, as the
    controller skips points already in the past. InputError if none is left.
    """

    def __init__(self, t0: float, p0, v0, a0, origin: float, points: TrajectoryPoints) -> None:
        times = origin + points.times
        keep = times > t0
        if not np.any(keep):
            raise InputError(
                f'every trajectory point lies in the past (last at {times[-1]:.6g} s, now '
                f'{t0:.6g} s); it was ignored'
            )
        n = points.n
        zeros = np.zeros((points.times.size, n))
        order = 1 if points.velocities is None else 3 if points.accelerations is None else 5
        vel = points.velocities if points.velocities is not None else zeros
        acc = points.accelerations if points.accelerations is not None else zeros
        state = (np.asarray(p0, dtype=float), np.asarray(v0, dtype=float),
                 np.asarray(a0, dtype=float))  # fmt: skip
        self._starts = [float(t0)]
        self._coeffs = []
        for i in np.flatnonzero(keep):
            target = (points.positions[i], vel[i], acc[i])
            self._coeffs.append(_segment(times[i] - self._starts[-1], state, target, order))
            self._starts.append(float(times[i]))
            state = target
        self._end = points.positions[-1].copy()

    @property
    def end_time(self) -> float:
        """Return the time of the last point [s]; the reference holds from there."""
        return self._starts[-1]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (position, velocity, acceleration) (n,) of the reference at time ``t``."""
        if t >= self._starts[-1]:
            zero = np.zeros_like(self._end)
            return self._end.copy(), zero, zero.copy()
        i = max(0, int(np.searchsorted(self._starts, t, side='right')) - 1)
        return _evaluate(self._coeffs[i], t - self._starts[i])


def state_at(points, tau: float, start=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (position, velocity, acceleration) (n,) of a controller following ``points``.

    ``points`` has ``times`` (m,) (time_from_start, increasing), ``positions``,
    ``velocities`` and ``accelerations`` (m, n); ``tau`` [s] counts from the message's
    origin. From the first point on the reference is the quintic between the two points
    around ``tau``; before it, the quintic from ``start`` = (p, v, a), the controller's
    state at the origin (None: unknown, the first point is returned); after the last, the
    last position at rest.
    """
    times = points.times
    if tau >= times[-1]:
        rest = np.zeros(points.positions.shape[1])
        return points.positions[-1].copy(), rest, rest.copy()
    i = int(np.searchsorted(times, tau, side='right')) - 1
    first = (points.positions[0], points.velocities[0], points.accelerations[0])
    if i < 0 and start is None:
        return tuple(x.copy() for x in first)
    if i < 0:  # on the controller's spline from where it was to the first point
        return _evaluate(_segment(times[0], start, first, 5), max(tau, 0.0))
    ends = [(points.positions[j], points.velocities[j], points.accelerations[j])
            for j in (i, i + 1)]  # fmt: skip
    return _evaluate(_segment(times[i + 1] - times[i], *ends, 5), tau - times[i])
