"""
Frozen copy of core/controller.py's cycle (and the limit and status functions it calls).

Copied at 548e7f4, before issue 15's hot-path work. `TeleopController` here steps the frozen
`reference_solver.Solver`; only `ControllerConfig` is the library's. The reference of
`test_solver_reference.py`'s controller comparison and the "before" of the cycle cost in
benchmarks/solver_cost.py. Do not edit it to make a test pass.

The original module docstring follows.

The ROS-free teleoperation cycle: twist in, safe joint speeds out.

:class:`TeleopController` composes the core once per control tick:

1. check the twist (finite, below the absurd-magnitude thresholds) and apply the twist scales;
2. forward kinematics and the base-axes Jacobian at ``q``; a twist given in the tip frame is
   rotated into base axes, ``v_b = R v_t``, ``w_b = R w_t`` (both are vectors of the tip
   origin's motion, so only their axes change);
3. task selection ``x = S W [v; w]``, ``J_task = S W J6`` (:mod:`singular_filter.core.task_space`);
4. one solver step (Maciejewski & Klein filtering, :mod:`singular_filter.core.solver`);
5. position guard: joints in the margin band that would move further into a limit are
   blocked and the task is solved once more without their Jacobian columns, so the other
   joints make up for them as well as they can (:func:`~singular_filter.core.limits.
   guard_position_limits`). A joint that the re-solve itself pushes into a limit is stopped
   outright (last resort, reported as blocked as well);
6. uniform velocity scaling to the joint velocity limits (direction kept);
7. status and message; and a final check that everything sent is finite, else zeros with
   status NON_FINITE_OUTPUT.

Solver state. The solver carries the estimate of the minimum singular vector from cycle to
cycle (eq. 26), so it must see one Jacobian family. The main solver therefore always steps
on the full task Jacobian, once per tick; the re-solve with blocked columns uses a second
solver whose estimate tracks the reduced Jacobian and is reset whenever the blocked set
changes. The status (approaching / leaving a singularity) follows the main solver's estimate,
i.e. the configuration of the arm.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

import numpy as np
from reference_solver import Solver, StepResult  # the frozen solver, next to this file
from singular_filter.core.controller import ControllerConfig
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.limits import guard_position_limits, VelocityScaling
from singular_filter.core.status import describe, SINGULARITY_STATUSES, Status
from singular_filter.core.validation import check_twist

FRAMES = ('base', 'tip')


@dataclass(frozen=True)
class ControlOutput:
    """
    Result of one cycle.

    qdot: joint speeds to send (n,) [rad/s or m/s], always finite and within the limits.
    step: the solver result whose speeds were used (the re-solve when joints were blocked);
        None for :meth:`TeleopController.zero_output`.
    velocity_scale: uniform factor in [0, 1] applied for the velocity limits (see VelocityScaling).
    blocked: (n,) bool, joints held at a position limit.
    status, message: the :class:`~singular_filter.core.status.Status` and a readable line
        (built when read, from the fields: a cycle whose text nobody reads builds none).
    tracking_error: eq. 37 for what is actually sent, ``||x - J_task qdot|| / ||x||`` with x
        the task command (0 for a zero command); it includes the effect of blocking and of
        velocity scaling, unlike ``step.tracking_error``.
    task_command: the task vector x (m,) [m/s] the solver was asked for.
    blocked_names, detail: the blocked joints' names and any extra text, for the message.
    """

    qdot: np.ndarray
    step: StepResult | None
    velocity_scale: float
    blocked: np.ndarray
    status: Status
    tracking_error: float
    task_command: np.ndarray
    blocked_names: tuple[str, ...] = ()
    detail: str = ''

    @property
    def message(self) -> str:
        """Return the readable line of :func:`~singular_filter.core.status.describe`."""
        return describe(
            self.status,
            self.step,
            velocity_scale=self.velocity_scale,
            blocked_names=self.blocked_names,
            detail=self.detail,
        )


#: commands kept for the in-flight travel: 256 periods, 1 s at 250 Hz
_IN_FLIGHT_HISTORY = 256


class _RecentSums:
    """
    The last ``size`` vectors appended, kept as running sums: the sum of the last n is O(1).

    ``sums[k]`` is the sum of everything appended before the k-th kept entry, so the sum of
    the last n is ``sums[-1] - sums[-1 - n]``. The sums are re-based every ``size`` appends
    so that they stay of the size of the window and the difference loses no precision.
    """

    def __init__(self, n: int, size: int) -> None:
        self._size = size
        self._sums: deque = deque([np.zeros(n)], maxlen=size + 1)
        self._appended = 0

    def __len__(self) -> int:
        return len(self._sums) - 1

    def append(self, v: np.ndarray) -> None:
        self._sums.append(self._sums[-1] + v)
        self._appended += 1
        if self._appended % self._size == 0:
            base = self._sums[0]
            self._sums = deque((x - base for x in self._sums), maxlen=self._size + 1)

    def last(self, n: int) -> np.ndarray:
        """Return the sum of the last ``min(n, len)`` vectors (zeros for none)."""
        n = min(max(n, 0), len(self))
        return self._sums[-1] - self._sums[-1 - n]

    def clear(self) -> None:
        self._sums = deque([np.zeros_like(self._sums[0])], maxlen=self._size + 1)
        self._appended = 0


class TeleopController:
    """One arm, one configuration, one call of :meth:`update` per control tick."""

    def __init__(self, kinematics, config: ControllerConfig) -> None:
        self._kin = kinematics
        self._config = config.validate(kinematics.n)
        self._limits = self._effective_limits(config)
        # the model's constant arrays, checked once here instead of in every cycle
        guard_position_limits(
            np.zeros(kinematics.n),
            np.zeros(kinematics.n),
            kinematics.lower,
            kinematics.upper,
            config.position_margin,
            kinematics.continuous,
        )
        self._lower = np.array(kinematics.lower, dtype=float)
        self._upper = np.array(kinematics.upper, dtype=float)
        self._continuous = np.array(kinematics.continuous, dtype=bool)
        # speeds sent recently, for the joint travel still in flight when q arrives late:
        # running sums of the commands sent, so that the last n of them sum in O(1)
        self._sent = _RecentSums(kinematics.n, _IN_FLIGHT_HISTORY)
        self._solver = Solver(config.solver)
        self._reduced = Solver(config.solver)
        self._reduced_mask: np.ndarray | None = None
        self._prev_sigma: float | None = None
        self._prev_status: Status | None = None

    # ------------------------------------------------------------------ configuration
    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def kinematics(self):
        return self._kin

    @property
    def velocity_limits(self) -> np.ndarray:
        """Limits in force (n,): URDF or configured, times velocity_limit_scale."""
        return self._limits.copy()

    def _effective_limits(self, config: ControllerConfig) -> np.ndarray:
        limits = np.asarray(self._kin.velocity_limits, dtype=float).copy()
        if config.velocity_limits is not None:
            limits = np.minimum(limits, np.asarray(config.velocity_limits, dtype=float))
        unlimited = [
            name for name, lim in zip(self._kin.joint_names, limits) if not np.isfinite(lim)
        ]
        if unlimited:
            # A URDF velocity="0" or a missing <limit> would otherwise mean "no limit at all".
            raise ConfigError(
                f'joints {unlimited} have no velocity limit (URDF <limit velocity> missing or '
                f'0): set the velocity_limits parameter [rad/s or m/s] for every joint'
            )
        return limits * config.velocity_limit_scale

    def reconfigure(self, config: ControllerConfig) -> None:
        """
        Switch to ``config`` from the next cycle on; ConfigError leaves the old one in force.

        The singular-vector estimate survives a solver change; a change of task space (other
        axes or characteristic length) changes the Jacobian and resets it.
        """
        config.validate(self._kin.n)
        limits = self._effective_limits(config)
        # Nothing below can fail: the config has been validated.
        if config.task != self._config.task:
            self._solver.reset()
            self._prev_sigma = None
            self._prev_status = None
        self._solver.reconfigure(config.solver)
        self._reduced = Solver(config.solver)
        self._reduced_mask = None
        self._limits = limits
        self._config = config

    def reset(self) -> None:
        """Forget the solver estimates and the status history (e.g. after a long pause)."""
        self._sent.clear()
        self._solver.reset()
        self._reduced.reset()
        self._reduced_mask = None
        self._prev_sigma = None
        self._prev_status = None

    # ------------------------------------------------------------------ the cycle
    def zero_output(
        self, status: Status = Status.COMMAND_STALE, detail: str = ''
    ) -> ControlOutput:
        """All-zero joint speeds with the given status (nothing to execute or unsafe to)."""
        n = self._kin.n
        return ControlOutput(
            qdot=np.zeros(n),
            step=None,
            velocity_scale=1.0,
            blocked=np.zeros(n, dtype=bool),
            status=Status(status),
            tracking_error=0.0,
            task_command=np.zeros(self._config.task.m),
            detail=detail,
        )

    def update(
        self,
        q,
        twist6,
        frame: str = 'base',
        period: float = 0.01,
        age: float = 0.0,
        twist_checked: bool = False,
    ) -> ControlOutput:
        """
        Joint speeds for the commanded tip twist ``twist6 = [v; w]`` (m/s, rad/s).

        ``period`` [s]: how long these speeds act before the next command replaces them.
        ``age`` [s]: how old the joint state ``q`` is. For the position limits the joints are
        taken where ``q`` plus the commands sent since it was measured (the last
        ``age/period`` outputs of this controller) have put them, and each joint is slowed so
        that it cannot enter its margin band within ``period``.

        ``frame`` says which axes the twist is written in: "base" or "tip" (tip-frame twists
        are rotated into base axes). Raises InputError / ShapeError for an unusable ``q``,
        twist or frame (nothing is executed; the caller sends :meth:`zero_output`). A
        numerical failure inside the cycle does not raise: it returns zeros with status
        NON_FINITE_OUTPUT. ``twist_checked=True`` skips the twist's magnitude check: the
        caller has checked it with :func:`~singular_filter.core.validation.check_twist`
        against this configuration's thresholds (the node does so on arrival, and again for
        the stored twist when the thresholds change).
        """
        cfg = self._config
        try:
            twist = np.asarray(twist6, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f'twist must be numeric, got {twist6!r}') from exc
        if twist.shape != (6,):
            raise ShapeError(f'twist must have shape (6,) [vx vy vz wx wy wz], got {twist.shape}')
        if frame not in FRAMES:
            raise InputError(f'frame={frame!r}: the twist must be given in one of {FRAMES}')
        if not twist_checked:
            twist = check_twist(twist[:3], twist[3:], cfg.max_linear_speed, cfg.max_angular_speed)
        q = np.asarray(q, dtype=float)
        R, _p, J6 = self._kin.forward_and_jacobian(q, 'base')  # checks q: ShapeError/InputError
        v = cfg.twist_scale_linear * twist[:3]
        w = cfg.twist_scale_angular * twist[3:]
        if frame == 'tip':
            v, w = R @ v, R @ w
        x = cfg.task.twist_to_task(v, w)
        J = cfg.task.select(J6)
        try:
            with np.errstate(all='ignore'):  # non-finite results are caught below, by value
                return self._solve(q, J, x, period, self._in_flight(period, age))
        except (np.linalg.LinAlgError, FloatingPointError, InputError) as exc:
            # InputError here can only come from the solver or the limits rejecting a
            # non-finite intermediate: the inputs were checked above.
            return self.zero_output(Status.NON_FINITE_OUTPUT, f'numerical failure: {exc}')

    def _in_flight(self, period: float, age: float) -> np.ndarray:
        """Joint travel commanded since the joint state was measured (``age`` ago)."""
        n = int(math.ceil(max(age, 0.0) / period - 1e-9))
        return period * self._sent.last(n)

    def _solve(
        self, q: np.ndarray, J: np.ndarray, x: np.ndarray, period: float, in_flight: np.ndarray
    ) -> ControlOutput:
        kin, cfg = self._kin, self._config
        main = self._solver.step(J, x)
        step = main
        qdot = np.array(main.qdot, dtype=float)
        if not np.isfinite(qdot).all():
            return self.zero_output(Status.NON_FINITE_OUTPUT, 'solver returned non-finite speeds')
        q_lim = q + in_flight  # where the joints are by the time this command acts
        # q is checked by the kinematics, qdot just above, the limits at configuration time
        lo, hi, cont, margin = self._lower, self._upper, self._continuous, cfg.position_margin
        blocked = blocked_checked(q_lim, qdot, lo, hi, margin, cont)
        if blocked.any():
            step, qdot = self._resolve_without(J, x, blocked)
            if not np.isfinite(qdot).all():
                return self.zero_output(
                    Status.NON_FINITE_OUTPUT, 're-solve returned non-finite speeds'
                )
            # The re-solve may push another joint into its limit: stop that one outright.
            again = blocked_checked(q_lim, qdot, lo, hi, margin, cont)
            blocked = blocked | again
            qdot[blocked] = 0.0
        else:
            self._reduced_mask = None
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f'horizon must be a finite time > 0 s, got {period}')
        caps = caps_checked(q_lim, qdot, lo, hi, margin, period, cont)
        scaling = scale_checked(qdot, np.minimum(self._limits, caps))
        qdot = scaling.qdot
        if step is main and scaling.scale == 1.0:
            error = main.tracking_error  # what is sent is the solver's own answer
        else:
            x_norm = float(np.linalg.norm(x))
            error = float(np.linalg.norm(x - J @ qdot)) / x_norm if x_norm > 0.0 else 0.0
        if not (np.isfinite(qdot).all() and math.isfinite(error)):
            return self.zero_output(Status.NON_FINITE_OUTPUT, 'non-finite result')
        status = classify(
            main,
            self._prev_sigma,
            blocked_any=bool(blocked.any()),
            velocity_scale=scaling.scale,
            previous=self._prev_status,
        )
        if math.isfinite(main.sigma_min):
            self._prev_sigma = float(main.sigma_min)
        self._prev_status = status
        names = tuple(kin.joint_names[i] for i in np.flatnonzero(blocked)) if blocked.any() else ()
        self._sent.append(qdot)
        return ControlOutput(
            qdot=qdot,
            step=step,
            velocity_scale=scaling.scale,
            blocked=blocked,
            status=status,
            tracking_error=error,
            task_command=x,
            blocked_names=names,
        )

    def _resolve_without(self, J: np.ndarray, x: np.ndarray, blocked: np.ndarray):
        """Solve again with the blocked joints' columns of J zeroed (they get exactly 0)."""
        if self._reduced_mask is None or not np.array_equal(self._reduced_mask, blocked):
            self._reduced.reset()  # another reduced Jacobian: the old estimate is meaningless
            self._reduced_mask = blocked.copy()
        J_red = J.copy()
        J_red[:, blocked] = 0.0
        step = self._reduced.step(J_red, x)
        qdot = np.array(step.qdot, dtype=float)
        # J_red^T z is exactly 0 there for the damped forms; the SVD-based pseudoinverse
        # leaves round-off, which must not nudge a joint into its limit.
        qdot[blocked] = 0.0
        return step, qdot


# -- frozen copy of the limits' per-cycle functions ----------------------------------------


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


def caps_checked(qv, v, lo, hi, margin: float, horizon: float, cont) -> np.ndarray:
    """Compute :func:`travel_speed_caps` on float / bool (n,) arrays already checked."""
    caps = np.full(qv.shape, np.inf)
    with np.errstate(invalid='ignore'):  # inf - inf for unlimited joints: masked below
        up = (v > 0.0) & np.isfinite(hi) & ~cont
        down = (v < 0.0) & np.isfinite(lo) & ~cont
        caps[up] = np.maximum(hi[up] - margin - qv[up], 0.0) / horizon
        caps[down] = np.maximum(qv[down] - lo[down] - margin, 0.0) / horizon
    return caps


def blocked_checked(qv, v, lo, hi, margin: float, cont) -> np.ndarray:
    """Compute :func:`guard_position_limits`'s mask on finite (n,) arrays already checked."""
    # inf - margin stays inf, so a joint without a finite limit never enters the band.
    into_upper = (qv >= hi - margin) & (v > 0.0)
    into_lower = (qv <= lo + margin) & (v < 0.0)
    return (into_upper | into_lower) & ~cont


# -- frozen copy of status.classify --------------------------------------------------------

_NOISE = 1e-7


def damping_active(lam: float, alpha: float, threshold: float = 0.0) -> bool:
    """Return True when damping factor lambda or filter gain alpha exceeds ``threshold``."""
    return lam > threshold or alpha > threshold


def classify(
    step: 'StepResult',
    previous_sigma_min: float | None,
    *,
    blocked_any: bool = False,
    velocity_scale: float = 1.0,
    previous: Status | None = None,
    damping_threshold: float = 0.0,
    tolerance: float | None = None,
    error_threshold: float = 0.01,
) -> Status:
    """
    Choose the status of one cycle.

    Priority (first match wins): JOINT_BOUND, then the singularity codes, then
    VELOCITY_LIMITED, else NO_WARNING. Joint blocking deviates the motion most, so it is
    reported first; scaling near a singularity is the normal consequence of the singularity,
    so the singularity is the more informative message.

    Singularity: damping is active (``step.lam`` or ``step.alpha`` above
    ``damping_threshold``) and it costs the command something: the solver's tracking error
    (eq. 37) exceeds ``error_threshold`` (1 %). Near a singularity the filter's α is often
    non-zero while the command has no singular component (or is zero) and is tracked
    exactly; reporting "decelerate" then would be false, so it stays NO_WARNING. The direction
    comes from the estimate sigma_min of this cycle versus ``previous_sigma_min``: fell ->
    approaching, rose -> leaving. A change within
    ``tolerance`` keeps the direction of ``previous`` if that was a singularity status
    (holding still while leaving should not flicker to "approaching"); with no history the
    conservative answer is "approaching".

    Default tolerance: the estimate is sigma^2 = 1/||u'|| - alpha^2 - lambda^2 (eq. 25), whose
    rounding error is about eps (sigma^2 + alpha^2 + lambda^2); near sigma = 0 that makes
    sigma uncertain by about sqrt(eps) sqrt(sigma^2 + alpha^2 + lambda^2). The default is
    ``_NOISE`` (about 7 sqrt(eps)) times that root, so round-off at an exact singularity
    never reads as motion, while any real motion (a change of 1e-5 or more per cycle at
    teleop speeds) is far above it.
    """
    if blocked_any:
        return Status.JOINT_BOUND
    if (
        damping_active(step.lam, step.alpha, damping_threshold)
        and step.tracking_error > error_threshold
    ):
        sigma = float(step.sigma_min)
        if previous_sigma_min is None or not math.isfinite(previous_sigma_min):
            return Status.DECELERATE_FOR_APPROACHING_SINGULARITY
        if tolerance is None:
            tol = _NOISE * math.sqrt(sigma * sigma + step.alpha**2 + step.lam**2)
        else:
            tol = float(tolerance)
        if sigma < previous_sigma_min - tol:
            return Status.DECELERATE_FOR_APPROACHING_SINGULARITY
        if sigma > previous_sigma_min + tol:
            return Status.DECELERATE_FOR_LEAVING_SINGULARITY
        if previous in SINGULARITY_STATUSES:
            return previous
        return Status.DECELERATE_FOR_APPROACHING_SINGULARITY
    if velocity_scale < 1.0:
        return Status.VELOCITY_LIMITED
    return Status.NO_WARNING
