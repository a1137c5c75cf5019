"""
A driver's view of a command stream: velocity, acceleration and jerk judged on its own samples.

A real arm's driver reads the command at its own control rate (1 kHz for a Franka, 500 Hz for a
UR) and holds it in between (zero-order hold), so what it judges is the sequence of its samples,
k = 0, 1, ..., dt apart (dt = the driver's period):

    velocity      v_k = the held velocity command   (position commands: (p_k - p_{k-1}) / dt)
    acceleration  a_k = (v_k - v_{k-1}) / dt
    jerk          j_k = (a_k - a_{k-1}) / dt

starting from rest (v_{-1} = a_{-1} = 0, p_{-1} = the arm's position). A 250 Hz stream of steps
read at 1 kHz is thus a step every fourth sample: its acceleration is the step over 1 ms, four
times what differencing the 250 Hz stream suggests. A Franka aborts a stream above its limits
(a "reflex"); :class:`LimitJudge` reports the first sample that would make it do so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from singular_filter.core.driver_limits import DriverLimits, QUANTITIES
from singular_filter.core.errors import ConfigError

#: relative slack on every limit: a stream shaped to sit exactly on a limit is not a violation
#: because of the rounding of (v_k - v_{k-1}) / dt
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Violation:
    """
    A driver sample over a limit.

    ``sample`` index, ``joint`` index, ``quantity`` (one of QUANTITIES), the signed ``value``
    there and the ``limit`` it passed (units as DriverLimits).
    """

    sample: int
    joint: int
    quantity: str
    value: float
    limit: float

    def describe(self, joint_names=None) -> str:
        """Return a one-line description, naming the joint if ``joint_names`` is given."""
        name = joint_names[self.joint] if joint_names is not None else f'joint {self.joint}'
        unit = {'velocity': 'rad/s', 'acceleration': 'rad/s^2', 'jerk': 'rad/s^3'}
        return (
            f'{name} {self.quantity} {self.value:.6g} {unit[self.quantity]} over its limit '
            f'{self.limit:.6g} at driver sample {self.sample}'
        )


class LimitJudge:
    """
    Judge a command stream, one driver sample at a time, against :class:`DriverLimits`.

    Feed it the held velocity command (:meth:`judge_velocity`) or the held position command
    (:meth:`judge_position`) of each sample; each call returns the sample's violation (the
    first quantity over its limit, the joint furthest over it) or None, and advances the
    judge's state either way.
    """

    def __init__(self, limits: DriverLimits, dt: float, position) -> None:
        if not (np.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'driver period must be a finite number > 0 s, got {dt!r}')
        self.limits, self.dt = limits, float(dt)
        self.samples = 0
        self.restart(position)

    def restart(self, position, velocity=None, acceleration=None) -> None:
        """Take the arm's state at the previous sample (at rest unless given)."""
        n = self.limits.n
        self._p = np.array(position, dtype=float).reshape(n)
        self._v = np.zeros(n) if velocity is None else np.array(velocity, dtype=float)
        self._a = np.zeros(n) if acceleration is None else np.array(acceleration, dtype=float)

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (position, velocity, acceleration) of the last judged sample (copies)."""
        return self._p.copy(), self._v.copy(), self._a.copy()

    def judge_position(self, p) -> Violation | None:
        """Judge the held position command ``p`` (n,) of the next sample."""
        p = np.array(p, dtype=float)
        v = (p - self._p) / self.dt
        found = self._judge(v)
        self._p = p
        return found

    def judge_velocity(self, v) -> Violation | None:
        """Judge the held velocity command ``v`` (n,) of the next sample."""
        v = np.array(v, dtype=float)
        found = self._judge(v)
        self._p = self._p + v * self.dt
        return found

    def _judge(self, v: np.ndarray) -> Violation | None:
        a = (v - self._v) / self.dt
        j = (a - self._a) / self.dt
        self._v, self._a = v, a
        sample, self.samples = self.samples, self.samples + 1
        for quantity, value in zip(QUANTITIES, (v, a, j)):
            limit = getattr(self.limits, quantity)
            ratio = np.abs(value) / limit
            worst = int(np.argmax(ratio))
            if ratio[worst] > 1.0 + TOLERANCE:
                return Violation(sample, worst, quantity, float(value[worst]),
                                 float(limit[worst]))  # fmt: skip
        return None
