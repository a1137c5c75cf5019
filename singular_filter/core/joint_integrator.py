"""
Joint-velocity integrator of the simulated arm: the ROS-free core of ``simulator_node``.

The simulated arm is an ideal velocity-controlled joint group, like a ros2_control
``JointGroupVelocityController`` on a perfect robot: between two calls of :meth:`step` each
joint moves at the last commanded speed, exactly,

    q(t1) = clip(q(t0) + qdot_cmd * T_active, lower, upper),

where ``T_active`` is the part of [t0, t1] during which the command was fresh (received less
than ``command_timeout`` seconds before). Piecewise-constant commands are therefore integrated
without discretisation error, whatever the step rate. Positions in rad (m for prismatic
joints), speeds in rad/s (m/s), times in seconds on any monotonic clock the caller chooses.

Unlike ros2_control's controller, which holds the last command forever, the simulator stops a
joint when commands stop: a teleop pipeline that falls silent must not leave the arm running.

Position limits: a joint that would pass a limit stops on it; that joint is reported as
*clamped* with speed 0 for the step, and the counter ``clamp_events`` counts such steps.
Continuous joints have infinite limits and are never clamped (nor wrapped).

Invalid commands (wrong length, non-finite entries) raise and are never integrated: the
previous command stays in force until its timeout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from singular_filter.core.errors import ConfigError, InputError, ShapeError


@dataclass(frozen=True)
class IntegratorStep:
    """
    Result of one :meth:`JointIntegrator.step`.

    ``q``: positions after the step; ``qdot``: speed each joint actually had over the step
    (the fresh command, or 0 where the command timed out or the joint is clamped);
    ``clamped``: mask of joints held on a position limit during the step;
    ``command_fresh``: whether a non-expired command was in force at the start of the step.
    """

    q: np.ndarray
    qdot: np.ndarray
    clamped: np.ndarray
    command_fresh: bool


def _vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a float (n,) array; ShapeError names the expected and actual shapes."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f'{name} must be numeric, got {value!r}') from exc
    if arr.shape != (n,):
        raise ShapeError(f'{name} must have shape ({n},) (one entry per joint), got {arr.shape}')
    return arr


class JointIntegrator:
    """
    Exact integration of piecewise-constant joint-speed commands with a timeout.

    ``lower``/``upper``: position limits (n,), -inf/+inf for unlimited joints;
    ``q0``: initial positions (n,), must lie within the limits;
    ``command_timeout`` [s] > 0: a command older than this is treated as zero.
    """

    def __init__(self, lower, upper, q0, command_timeout: float) -> None:
        lo = np.array(lower, dtype=float)
        n = lo.shape[0] if lo.ndim == 1 else -1
        if n < 1:
            raise ShapeError(f'lower limits must be a non-empty 1-D array, got shape {lo.shape}')
        hi = _vector('upper limits', upper, n)
        q = _vector('initial positions', q0, n)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ConfigError(
                f'position limits must satisfy lower <= upper, got lower={lo.tolist()}, '
                f'upper={hi.tolist()}; fix the URDF <limit lower/upper>'
            )
        outside = np.flatnonzero(~np.isfinite(q) | (q < lo) | (q > hi))
        if outside.size:
            raise ConfigError(
                f'initial positions {q.tolist()} are outside the limits (or non-finite) at '
                f'joints {outside.tolist()}: limits are lower={lo.tolist()}, '
                f'upper={hi.tolist()}; fix the initial_positions parameter'
            )
        if not (np.isfinite(command_timeout) and command_timeout > 0.0):
            raise ConfigError(
                f'command_timeout must be a finite number > 0 s, got {command_timeout!r}'
            )
        self._lower, self._upper = lo, hi
        self._q = q
        self._timeout = float(command_timeout)
        self._cmd = np.zeros(n)
        self._cmd_time = -np.inf
        self._last_time: float | None = None
        self.clamp_events = 0

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self._q.shape[0]

    @property
    def q(self) -> np.ndarray:
        """Return the current positions (a copy)."""
        return self._q.copy()

    def set_command(self, qdot, t: float) -> None:
        """
        Accept the speed command ``qdot`` (n,) received at time ``t`` [s].

        Raises ShapeError for a wrong length and InputError for non-finite entries; a rejected
        command changes nothing (the previous one stays in force until it times out).
        """
        cmd = _vector('joint speed command', qdot, self.n)
        if not np.all(np.isfinite(cmd)):
            raise InputError(
                f'joint speed command must be finite, got {cmd.tolist()}; it was ignored'
            )
        self._cmd = cmd
        self._cmd_time = float(t)

    def step(self, t: float) -> IntegratorStep:
        """
        Advance to time ``t`` [s] and return the new state.

        The first call only sets the clock. A ``t`` earlier than the previous one (a clock
        jump) integrates nothing. The command is in force over [t_prev, min(t, t_cmd+timeout)].
        """
        t = float(t)
        prev = t if self._last_time is None else self._last_time
        self._last_time = max(prev, t)
        expiry = self._cmd_time + self._timeout
        fresh = prev < expiry
        active = max(0.0, min(t, expiry) - prev)
        speed = self._cmd if fresh else np.zeros(self.n)
        target = self._q + speed * active
        q_new = np.clip(target, self._lower, self._upper)
        # Clamped: the joint would have crossed a limit this step, or sits on it pushing outward.
        clamped = (
            (q_new != target)
            | ((speed > 0) & (self._q >= self._upper))
            | ((speed < 0) & (self._q <= self._lower))
        )
        if np.any(clamped):
            self.clamp_events += 1
        self._q = q_new
        qdot = np.where(clamped, 0.0, speed)
        return IntegratorStep(q=q_new.copy(), qdot=qdot, clamped=clamped, command_fresh=fresh)
