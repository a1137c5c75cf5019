"""
The teleop cycle as the driver sees it: the filter, the speed governor and the shaper.

:class:`CommandStream` composes, once per control period,

1. :class:`~singular_filter.core.speed_governor.SpeedGovernor`: the operator's twist times
   the time-scaling factor s (uniform slow-down where the pose makes the solution change
   faster than the stream may follow);
2. :class:`~singular_filter.core.controller.TeleopController`: the filtered, limited joint
   speeds θ̇* for that twist, with position-limit caps that brake within the stream's
   deceleration (``StreamLimits.braking``);
3. :class:`~singular_filter.core.command_shaper.CommandShaper`: the published command v,
   moving towards θ̇* within the acceleration and jerk limits as the driver samples them.

Ramps along one command are time scaling: the twist the filter solves is the held command
times r, and the target is r θ̇*(command), so from rest to speed and back to rest the tip moves
along the filter's own direction at every instant while r follows a jerk-limited approach
(:func:`approach`) at the most the stream's boxes allow. A zero twist (key ``k``) and the
stops that still have a joint state (no command, a rejected input, a pause) ramp r down the
same way (:meth:`update` with a zero twist). A new command while moving is blended by the
shaper in joint space (the span of the old and the new motion). The stops without a usable
joint state or solution (a stale state, an unusable clock, a core failure, shutdown) are
:meth:`brake`: the shaper ramps the last command to exact zeros without running the filter.
:meth:`stop_now` is the immediate stop, the documented exception (a stale joint state, on
request).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
from singular_filter.core.command_shaper import CommandShaper, HOLD, ShapedStep, StreamLimits
from singular_filter.core.controller import ControllerConfig, ControlOutput, TeleopController
from singular_filter.core.driver_limits import ACCELERATION_PER_VELOCITY, JERK_PER_VELOCITY
from singular_filter.core.errors import ConfigError
from singular_filter.core.speed_governor import SpeedGovernor


def default_limits(velocity_limits) -> tuple[np.ndarray, np.ndarray]:
    """Return the default (acceleration, jerk) limits derived from the velocity limits."""
    v = np.asarray(velocity_limits, dtype=float)  # the convention of core.driver_limits
    if not np.isfinite(v).all():
        raise ConfigError(
            'a joint without a velocity limit needs explicit acceleration and jerk limits '
            f'(no default can be derived), velocity limits {v.tolist()}'
        )
    return ACCELERATION_PER_VELOCITY * v, JERK_PER_VELOCITY * v


def approach(x: float, rate: float, goal: float, rate_max: float,
             change_max: float) -> tuple[float, float]:
    """
    Return the next (x, rate) of a scalar moving to ``goal`` and landing on it exactly.

    Per step x changes by ``rate``, |rate| ≤ rate_max, and rate by at most change_max (inf:
    unbounded). Braking the rate at change_max per step covers rate (rate + c) / (2c), so the
    largest rate that still stops within the distance d left is (√(c² + 8 c d) − c) / 2; the
    last step lands on the goal when it is within reach and its rate can be taken back to 0.
    """
    d = goal - x
    if d == 0.0 and rate == 0.0:
        return goal, 0.0
    c = change_max
    reach = min(rate_max, abs(d))
    if math.isfinite(c):
        reach = min(reach, 0.5 * (math.sqrt(c * c + 8.0 * c * abs(d)) - c))
    wanted = math.copysign(reach, d)
    new = min(max(wanted, rate - c), rate + c)
    if abs(d) <= rate_max and abs(d - rate) <= c and abs(d) <= c:
        return goal, d  # lands: the next step's rate 0 is within reach
    return x + new, new


class _Blend:
    """
    A change of command while moving, made in task space: c = c₀ + p (w − c₀), p: 0 → 1.

    The filter solves c each cycle, so the tip moves in the span of the old and new command.
    p follows :func:`approach` with its rate bounded by the step boxes over the joints'
    sensitivity |∂θ̇*/∂p|: estimated at the start from the command's own gain (|v| per unit
    of twist, times the change of twist), then by the finite difference of the solutions of
    consecutive cycles. The shaper's boxes hold whatever the estimate.
    """

    __slots__ = ('start', 'p', 'rate', 'gain', '_last')

    def __init__(self, start: np.ndarray, qdot: np.ndarray, goal: np.ndarray) -> None:
        self.start = start
        self.p = 0.0
        self.rate = 0.0
        norm = float(np.linalg.norm(start))
        change = float(np.linalg.norm(goal - start))
        self.gain = np.abs(qdot) * (change / norm if norm > 0.0 else 1.0)
        self._last = None

    def twist(self, goal: np.ndarray) -> np.ndarray:
        """Return the twist the blend has reached towards ``goal``."""
        return self.start + self.p * (goal - self.start)

    def begin(self, B: np.ndarray, C: np.ndarray) -> bool:
        """
        Take the first step of p from the start gain, before the first solve; True if p = 1.

        So the cycle that receives the new command already moves towards it: solving c₀
        first would add one cycle of latency to every change (benchmarks.node_loop measured
        it). The finite differences start from this cycle's solution, at the new p.
        """
        return self._step(B, C)

    def advance(self, full: np.ndarray, B: np.ndarray, C: np.ndarray) -> bool:
        """Take this cycle's solution; advance p for the next cycle; True once p = 1."""
        if self._last is not None:
            last_full, last_p = self._last
            if self.p > last_p:
                self.gain = np.abs(full - last_full) / (self.p - last_p)
        self._last = (full, self.p)
        return self._step(B, C)

    def _step(self, B: np.ndarray, C: np.ndarray) -> bool:
        """Advance p by the approach law within B and C over the gain; True once p = 1."""
        big = self.gain > 0.0
        if not big.any():
            self.p = 1.0
            return True
        with np.errstate(over='ignore'):
            rate_max = float(np.min(B[big] / self.gain[big]))
            change_max = float(np.min(C[big] / self.gain[big]))
        self.p, self.rate = approach(self.p, self.rate, 1.0, rate_max, change_max)
        return self.p >= 1.0


@dataclass(frozen=True)
class StreamSettings:
    """
    The stream's limits and sampling (core.command_shaper.StreamLimits less the velocity).

    acceleration, jerk: (n,) per joint; jerk inf = jerk limiting off for that joint.
    driver_period: the driver's sampling period [s]; None = the node's period.
    sampling, jitter_margin: see StreamLimits.
    governor_share: the share of the step box the speed governor leaves to the pose's
        change of the solution (the rest is for ramps); governor_recovery: its recovery
        factor per cycle.
    """

    acceleration: tuple[float, ...]
    jerk: tuple[float, ...]
    driver_period: float | None = None
    sampling: str = HOLD
    jitter_margin: float = 2.0
    governor_share: float = 0.5
    governor_recovery: float = 0.02


@dataclass(frozen=True)
class StreamStep:
    """One cycle's published command and what made it."""

    qdot: np.ndarray  # the command to publish (n,)
    acceleration: np.ndarray  # its change per second (n,)
    target: np.ndarray  # the filter's solution it moves towards (zeros when braking)
    control: ControlOutput | None  # the filter's cycle; None when braking or stopped
    speed_scale: float  # the governor's factor on the twist, in (0, 1]
    ramp: float  # the ramp r along the command, in [0, 1] (1: at the commanded speed)
    on_target: bool  # the command equals the filter's solution
    acceleration_ratio: float  # share of the step box used, [0, 1]


class CommandStream:
    """One arm's cycle from twist to published command (module docstring)."""

    def __init__(self, kinematics, config: ControllerConfig, settings: StreamSettings,
                 period: float) -> None:
        self.controller = TeleopController(kinematics, config)
        self.limits = self._limits(settings, period)
        self.controller.reconfigure(self._with_braking(config))
        self.shaper = CommandShaper(self.limits)
        self.governor = self._governor(settings)
        self.settings = settings
        self._q = None  # the joints where the last command takes them (for brake)
        self._forget_command()

    def _limits(self, settings: StreamSettings, period: float) -> StreamLimits:
        return StreamLimits.build(
            self.controller.velocity_limits, settings.acceleration, settings.jerk, period,
            settings.driver_period, settings.sampling, settings.jitter_margin,
        )

    def _with_braking(self, config: ControllerConfig) -> ControllerConfig:
        decel, lag = self.limits.braking()
        return replace(config, braking_deceleration=tuple(decel.tolist()), braking_lag=lag)

    def _governor(self, settings: StreamSettings) -> SpeedGovernor:
        return SpeedGovernor(self.limits.step_bounds()[0], settings.governor_share,
                             settings.governor_recovery)

    def reconfigure(self, config: ControllerConfig, settings: StreamSettings,
                    period: float) -> None:
        """Apply new settings (ConfigError leaves the old ones in force)."""
        old_limits = self.limits
        self.controller.reconfigure(config)  # validates; the velocity limits may change
        try:
            limits = self._limits(settings, period)
        except ConfigError:
            self.limits = old_limits
            raise
        self.limits = limits
        self.controller.reconfigure(self._with_braking(config))
        self.shaper.reconfigure(limits)
        scale = self.governor.scale
        self.governor = self._governor(settings)
        self.governor.scale = scale
        self.settings = settings

    @property
    def at_rest(self) -> bool:
        """Return whether the last command was exact zeros."""
        return self.shaper.at_rest

    def update(self, q, twist, frame: str = 'base', age: float = 0.0,
               twist_checked: bool = False) -> StreamStep:
        """
        Return the cycle's command for the operator's twist at ``q``.

        A zero twist ramps the held command down; a new command while moving is blended in
        task space (module docstring). ``twist`` is checked by the controller (InputError)
        unless ``twist_checked``.
        """
        twist = np.asarray(twist, dtype=float)
        moving = bool(twist.any())
        same = True
        if moving and (self._goal is None or self.shaper.at_rest):
            self._forget_command()
            self._goal, self._frame = twist, frame  # from rest: r from 0
            same = False
        elif moving and not (np.array_equal(twist, self._goal) and frame == self._frame):
            if frame == self._frame:  # from the command in force to the new one
                self._blend = _Blend(self._effective(), self.shaper.qdot, twist)
                if self._blend.begin(*self.shaper.boxes):
                    self._blend = None  # within one step: the new command at once
            else:  # twists in different frames do not blend: the shaper blends the joints
                self._blend = None
            self._goal, self._frame = twist, frame
            same = False
        elif not moving and self._blend is not None:  # a stop during a blend: from where it is
            self._goal, self._blend = self._effective(), None
        same = same and self._blend is None
        command = self._effective() if self._goal is not None else twist
        s = self.governor.scale
        out = self.controller.update(
            q, command if s == 1.0 else s * command, self._frame, self.limits.period, age,
            twist_checked=twist_checked,
        )
        full = out.qdot
        target = self._advance_ramp(full, 1.0 if moving else 0.0)
        if self._blend is not None:
            if self._blend.advance(full, *self.shaper.boxes):
                self._blend = None
        q = np.asarray(q, dtype=float)
        box = self.controller.speed_box(q, self.limits.period)
        step = self.shaper.step(target, box)
        self._q = q + step.qdot * self.limits.period  # where this command takes the joints
        if out.step is not None:
            self.controller.sent_instead(step.qdot)
        if command.any():
            self.governor.observe(full, same)
        if not moving and self._ramp == 0.0 and step.on_target:
            self._forget_command()  # at rest: the next command starts a new ramp
        return self._result(step, target, out, s, self._ramp)

    def _effective(self) -> np.ndarray:
        """Return the twist in force: the goal, or the point a blend has reached."""
        return self._goal if self._blend is None else self._blend.twist(self._goal)

    def _advance_ramp(self, full: np.ndarray, goal: float) -> np.ndarray:
        """Advance the ramp r towards ``goal`` within the boxes; return r θ̇*."""
        B, C = self.shaper.boxes
        mag = np.abs(full)
        big = mag > 0.0
        if not big.any():
            self._ramp, self._rate = goal, 0.0
            return full * goal
        with np.errstate(over='ignore'):
            rate_max = float(np.min(B[big] / mag[big]))
            change_max = float(np.min(C[big] / mag[big]))
        self._ramp, self._rate = approach(self._ramp, self._rate, goal, rate_max, change_max)
        return full if self._ramp == 1.0 else self._ramp * full

    def brake(self) -> StreamStep:
        """
        Return the next command of a stop: a ramp to exact zeros within the limits.

        No joint state is used: the positions are the last measured one carried forward by
        the commands since, and the braking caps towards the position limits hold there per
        joint (a ramp shared by all joints must not delay one joint's braking).
        """
        self._forget_command()
        box = None
        if self._q is not None:
            box = self.controller.speed_box(self._q, self.limits.period)
        step = self.shaper.step(np.zeros(self.limits.n), box)
        if self._q is not None:
            self._q = self._q + step.qdot * self.limits.period
        return self._result(step, np.zeros(self.limits.n), None, 1.0, 0.0)

    def stop_now(self) -> None:
        """Forget the motion: the next command starts from rest (an immediate stop)."""
        self._forget_command()
        self.shaper.stop_now()

    def resume(self, qdot, step) -> np.ndarray:
        """
        Go on from the command ``qdot`` after a last step ``step`` (n,), not the one sent.

        The command in force and its ramp are kept: the shaper approaches them from there.
        Return the command gone on from, as the shaper holds it (within the velocity limits).
        """
        self.shaper.resume(qdot, step)
        return self.shaper.qdot

    def _forget_command(self) -> None:
        self._goal, self._frame, self._ramp, self._rate = None, 'base', 0.0, 0.0
        self._blend = None
        self.governor.reset()

    def stopping_time(self) -> float:
        """Return an upper bound [s] on how long :meth:`brake` takes from the current command."""
        B, _ = self.limits.step_bounds()
        steps = float(np.max(np.abs(self.shaper.qdot) / B)) if self.limits.n else 0.0
        _, lag = self.limits.braking()
        return (math.ceil(steps) + 1) * self.limits.period + lag

    @staticmethod
    def _result(step: ShapedStep, target, out, scale: float, ramp: float) -> StreamStep:
        return StreamStep(
            ramp=ramp,
            qdot=step.qdot,
            acceleration=step.acceleration,
            target=target,
            control=out,
            speed_scale=scale,
            on_target=step.on_target,
            acceleration_ratio=step.acceleration_ratio,
        )
