"""
A simulated arm that behaves like its driver: the ROS-free core of ``simulator_node``.

The driver runs at its own control rate (period ``dt``): at each sample t_k = t_0 + k dt it
reads the last command received (zero-order hold), judges it
(:class:`~singular_filter.core.limit_judge.LimitJudge`) and moves the arm. Per command
interface:

- ``velocity`` (a JointGroupVelocityController): the held speeds; the reference position
  integrates them. A real controller holds the last command forever; this simulator stops
  when no command arrived for ``command_timeout``, and that stop is itself a ramp within the
  acceleration and jerk limits (:func:`brake_step`), never judged as a fault.
- ``position`` (a JointGroupPositionController): the held positions; no timeout (the arm holds
  the last position, as the real controller does).
- ``trajectory`` (a joint_trajectory_controller): a received trajectory replaces the previous
  one and is sampled (:class:`~singular_filter.core.joint_trajectory.SplineReference`); after
  its last point the reference holds there.

Modes: ``strict`` (as a Franka): the arm follows the command exactly; the first sample over a
velocity, acceleration or jerk limit faults it: it stops where it is (speed 0), ignores
commands until :meth:`DriverModel.reset_fault`, and the violation is kept and counted.
``driver``: the arm follows the command as its own tracking would, with its acceleration and
velocity limits (clipped; a position step is approached along a braking curve); violations of
the command are counted, never faulted.

Position limits clamp the reference (the joint stops on its limit, speed 0, counted in
``clamp_events``). ``position_lag`` tau [s] > 0 adds a first-order position loop: the measured
position follows the reference, q_k = q_{k-1} + (1 - exp(-dt/tau)) (r_k - q_{k-1}), as a
lagging arm does; the published speed is then (q_k - q_{k-1}) / dt.

Times [s] are on any monotonic clock of the caller's; the first :meth:`DriverModel.advance`
sets t_0. A command takes effect at the first sample at or after its arrival.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
import math

import numpy as np
from singular_filter.core.driver_limits import DriverLimits
from singular_filter.core.errors import ConfigError, InputError
from singular_filter.core.joint_trajectory import SplineReference, TrajectoryPoints
from singular_filter.core.limit_judge import LimitJudge, Violation
from singular_filter.core.validation import float_vector

INTERFACES = ('velocity', 'position', 'trajectory')
MODES = ('strict', 'driver')


@dataclass(frozen=True)
class DriverSample:
    """
    The arm after one driver sample.

    ``q``: measured positions; ``qdot``: measured speeds; ``clamped``: joints held on a
    position limit; ``violation``: this sample's violation, or None; ``faulted``: the arm is
    faulted (stopped, ignoring commands) after this sample.
    """

    q: np.ndarray
    qdot: np.ndarray
    clamped: np.ndarray
    violation: Violation | None
    faulted: bool


def brake_step(v, a, limits: DriverLimits, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the next (velocity, acceleration) (n,) of a stop from ``v``, ``a`` within limits.

    Per joint, the acceleration moves by at most J dt towards -sign(v) min(A, a_b), where
    a_b = sqrt((J dt / 2)^2 + 2 J |v|) - J dt / 2 is the largest deceleration from which the
    jerk-limited ramp of the acceleration back to 0 ends at v = 0 on the sampled grid (the
    discrete form of a^2 / (2 J) = |v|). When one sample can end the stop (v to 0 with a
    reachable acceleration that the next sample can take back to 0), it does, so the stop
    ends on exact zeros. An acceleration that still points away from rest is first taken back
    at J, so the speed may grow by up to a^2 / (2 J) before it falls (0.01 rad/s for a Franka's
    10 rad/s^2 and 5000 rad/s^3).
    """
    A, J = limits.acceleration, limits.jerk
    v, a = np.asarray(v, dtype=float), np.asarray(a, dtype=float)
    jdt = J * dt
    finish = -v / dt
    can_finish = (np.abs(finish) <= A) & (np.abs(finish - a) <= jdt) & (np.abs(finish) <= jdt)
    with np.errstate(invalid='ignore'):  # inf jerk: inf - inf where the jerk is not limited
        a_b = np.where(np.isinf(J), A, np.sqrt((jdt / 2.0) ** 2 + 2.0 * J * np.abs(v)) - jdt / 2.0)
    target = -np.sign(v) * np.minimum(A, a_b)
    a_new = np.clip(np.clip(target, a - jdt, a + jdt), -A, A)
    a_new = np.where(can_finish, finish, a_new)
    v_new = np.where(can_finish, 0.0, v + a_new * dt)
    return v_new, a_new


def _braking_speed(error: np.ndarray, A: np.ndarray, dt: float) -> np.ndarray:
    """Return the largest speed from which decelerating at A on the grid stops within error."""
    return np.sqrt((A * dt / 2.0) ** 2 + 2.0 * A * np.abs(error)) - A * dt / 2.0


class DriverModel:
    """
    The driver and arm; see the module docstring for the sampling, modes and interfaces.

    ``lower``/``upper``: position limits (n,), +-inf for unlimited joints; ``q0``: start
    positions within them; ``limits``: what the driver judges and follows; ``rate_hz``: its
    control rate; ``command_timeout`` [s] > 0 (velocity interface only).
    """

    def __init__(
        self,
        lower,
        upper,
        q0,
        limits: DriverLimits,
        rate_hz: float,
        interface: str = 'velocity',
        mode: str = 'strict',
        position_lag: float = 0.0,
        command_timeout: float = 0.1,
    ) -> None:
        n = limits.n
        self._lower = float_vector('lower limits', lower, n).copy()
        self._upper = float_vector('upper limits', upper, n).copy()
        q = float_vector('initial positions', q0, n).copy()
        if np.any(~np.isfinite(q) | (q < self._lower) | (q > self._upper)):
            raise ConfigError(
                f'initial positions {q.tolist()} are outside the limits (or non-finite): '
                f'lower={self._lower.tolist()}, upper={self._upper.tolist()}'
            )
        if interface not in INTERFACES:
            raise ConfigError(f'command interface must be one of {INTERFACES}, got {interface!r}')
        if mode not in MODES:
            raise ConfigError(f'driver mode must be one of {MODES}, got {mode!r}')
        checks = {
            'rate_hz': (rate_hz, rate_hz > 0 and math.isfinite(rate_hz)),
            'position_lag': (position_lag, position_lag >= 0 and math.isfinite(position_lag)),
            'command_timeout': (command_timeout,
                                command_timeout > 0 and math.isfinite(command_timeout)),
        }  # fmt: skip
        for name, (value, ok) in checks.items():
            if not ok:
                raise ConfigError(f'{name} must be a finite number (> 0; lag >= 0), got {value!r}')
        self.limits, self.interface, self.mode = limits, interface, mode
        self.dt = 1.0 / float(rate_hz)
        self._timeout = float(command_timeout)
        self._alpha = 1.0 if position_lag == 0 else 1.0 - math.exp(-self.dt / position_lag)
        self._lagging = position_lag > 0
        self._judge = LimitJudge(limits, self.dt, q)
        self._pending: deque = deque()
        self._t0: float | None = None
        self.samples = 0  # driver samples run
        self.faults = 0  # strict: faults; each also counts as a violation
        self.violations = 0  # samples whose command was over a limit
        self.clamp_events = 0
        self.ignored_while_faulted = 0
        self.past_trajectories = 0  # trajectories whose every point was past on taking effect
        self.fault: Violation | None = None  # the violation the arm is faulted on
        self.first_violation: Violation | None = None
        self._hold(q)
        self._qdot = np.zeros(n)

    # ----------------------------------------------------------------- state
    def _hold(self, q: np.ndarray) -> None:
        """Set everything to rest at ``q``: reference, measured arm, commands, judge."""
        n = self.limits.n
        self._q = q.copy()
        self._r, self._w, self._w_acc = q.copy(), np.zeros(n), np.zeros(n)
        self._v_cmd, self._cmd_time = np.zeros(n), -math.inf
        self._p_cmd = q.copy()
        self._spline: SplineReference | None = None
        self._judge.restart(q)

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self.limits.n

    @property
    def q(self) -> np.ndarray:
        """Return the measured positions (a copy)."""
        return self._q.copy()

    @property
    def qdot(self) -> np.ndarray:
        """Return the measured speeds of the last sample (a copy)."""
        return self._qdot.copy()

    @property
    def time(self) -> float | None:
        """Return the last sample's time [s] (None before the first advance)."""
        return self.sample_time(self.samples - 1)

    def sample_time(self, sample: int) -> float | None:
        """Return the time [s] of driver sample ``sample`` (a Violation's; None before any)."""
        return None if self._t0 is None else self._t0 + sample * self.dt

    @property
    def faulted(self) -> bool:
        """Return whether the arm is faulted: strict mode, until reset_fault."""
        return self.fault is not None

    def reset_fault(self) -> bool:
        """
        Clear a fault, as an operator's error recovery does; return whether there was one.

        The arm is at rest where it stopped; commands received before the reset are dropped,
        so moving again needs a fresh one.
        """
        if self.fault is None:
            return False
        self.fault = None
        self._pending.clear()
        self._hold(self._q)
        return True

    # -------------------------------------------------------------- commands
    def _expect(self, interface: str) -> None:
        if interface != self.interface:
            raise InputError(
                f'a {interface} command was given to a driver with the {self.interface} '
                'interface; it was ignored'
            )

    def set_velocity(self, qdot, t: float) -> None:
        """Receive joint speeds ``qdot`` (n,) at ``t``; InputError/ShapeError if unusable."""
        self._expect('velocity')
        self._pending.append((float(t), self._finite('joint speed command', qdot)))

    def set_position(self, q, t: float) -> None:
        """Receive joint positions ``q`` (n,) at ``t``; InputError/ShapeError if unusable."""
        self._expect('position')
        self._pending.append((float(t), self._finite('joint position command', q)))

    def set_trajectory(self, points: TrajectoryPoints, t: float, origin: float | None = None):
        """
        Receive a trajectory at ``t``; its times count from ``origin`` (default ``t``).

        InputError for the wrong number of joints; points already past are skipped when the
        trajectory takes effect (and a trajectory wholly past is then ignored).
        """
        self._expect('trajectory')
        if points.n != self.n:
            raise InputError(
                f'trajectory has {points.n} joints, the arm {self.n}; it was ignored'
            )
        self._pending.append((float(t), (points, float(t if origin is None else origin))))

    def _finite(self, name: str, value) -> np.ndarray:
        arr = float_vector(name, value, self.n).copy()  # kept: the caller's array may change
        if not np.all(np.isfinite(arr)):
            raise InputError(f'{name} must be finite, got {arr.tolist()}; it was ignored')
        return arr

    # ------------------------------------------------------------- sampling
    def advance(self, t: float) -> DriverSample | None:
        """
        Run every driver sample up to time ``t`` [s]; return the last one (None if none ran).

        The first call sets t_0 and runs sample 0 there.
        """
        t = float(t)
        if self._t0 is None:
            self._t0 = t
        last = None
        while self._t0 + self.samples * self.dt <= t + 1e-12:
            last = self._sample(self._t0 + self.samples * self.dt)
        return last

    def _take_commands(self, t: float) -> None:
        """Apply the commands that arrived by ``t`` (all dropped while faulted)."""
        while self._pending and self._pending[0][0] <= t:
            arrival, payload = self._pending.popleft()
            if self.faulted:
                self.ignored_while_faulted += 1
            elif self.interface == 'velocity':
                self._v_cmd, self._cmd_time = payload, arrival
            elif self.interface == 'position':
                self._p_cmd = payload
            else:
                self._start_spline(t - self.dt, *payload)

    def _start_spline(self, t_prev: float, points: TrajectoryPoints, origin: float) -> None:
        """Replace the reference by a spline from its state at the previous sample."""
        if self._spline is not None:
            state = self._spline.sample(t_prev)
        else:
            state = (self._judge.state[0], np.zeros(self.n), np.zeros(self.n))
        try:
            self._spline = SplineReference(t_prev, *state, origin, points)
        except InputError:  # every point already past: the controller ignores it too
            self.past_trajectories += 1

    def _sample(self, t: float) -> DriverSample:
        self.samples += 1
        self._take_commands(t)
        if self.faulted:
            self._qdot = np.zeros(self.n)
            return DriverSample(self.q, self.qdot, np.zeros(self.n, bool), None, True)
        violation, target = self._command(t)
        if violation is not None:
            violation = replace(violation, sample=self.samples - 1)  # the driver's count
            self.violations += 1
            self.first_violation = self.first_violation or violation
            if self.mode == 'strict':
                self.faults += 1
                self.fault = violation
                self._qdot = np.zeros(self.n)
                return DriverSample(self.q, self.qdot, np.zeros(self.n, bool), violation, True)
        return self._move(target, violation)

    def _command(self, t: float) -> tuple[Violation | None, tuple]:
        """
        Judge this sample's command; return (violation, what the arm is to follow).

        What to follow: ('speed', u) for speeds, ('position', p, u) for positions, u = their
        sampled speed; ('stop', None) for the simulator's own timeout stop (not judged).
        """
        if self.interface == 'velocity':
            if t >= self._cmd_time + self._timeout:
                return None, ('stop', None)
            return self._judge.judge_velocity(self._v_cmd), ('speed', self._v_cmd)
        if self.interface == 'position':
            p = self._p_cmd
        elif self._spline is not None:
            p = self._spline.sample(t)[0]
        else:
            p = self._judge.state[0]
        u = (p - self._judge.state[0]) / self.dt
        return self._judge.judge_position(p), ('position', p, u)

    def _move(self, target: tuple, violation: Violation | None) -> DriverSample:
        """Move the reference by ``target`` (see _command), clamp, lag; return the sample."""
        A, V, dt = self.limits.acceleration, self.limits.velocity, self.dt
        kind = target[0]
        if kind == 'stop':
            w, _ = brake_step(self._w, self._w_acc, self.limits, dt)
        elif self.mode == 'strict':
            w = target[1] if kind == 'speed' else (target[1] - self._r) / dt
        else:  # driver: its own tracking, within its acceleration and velocity limits
            if kind == 'speed':
                wanted = target[1]
            else:
                p, u = target[1], target[2]
                rest = p - u * dt - self._r  # how far the arm is behind the command
                wanted = u + np.sign(rest) * np.minimum(np.abs(rest) / dt,
                                                        _braking_speed(rest, A, dt))  # fmt: skip
            w = np.clip(np.clip(wanted, self._w - A * dt, self._w + A * dt), -V, V)
        r_free = self._r + w * dt
        if kind == 'position' and self.mode == 'strict':
            r_free = target[1].copy()  # exactly the command, without rounding through w
        r = np.clip(r_free, self._lower, self._upper)
        clamped = (
            (r != r_free)
            | ((w > 0) & (self._r >= self._upper))
            | ((w < 0) & (self._r <= self._lower))
        )
        w = np.where(clamped, 0.0, w)
        if np.any(clamped):
            self.clamp_events += 1
        self._w_acc = (w - self._w) / dt
        self._r, self._w = r, w
        if kind == 'stop':
            # the judge's previous sample is what the arm did, so a command after the stop is
            # judged from there
            self._judge.restart(r, w, self._w_acc)
        q_prev = self._q
        self._q = r.copy() if not self._lagging else q_prev + self._alpha * (r - q_prev)
        self._qdot = w.copy() if not self._lagging else (self._q - q_prev) / dt
        return DriverSample(self.q, self.qdot, clamped, violation, False)
