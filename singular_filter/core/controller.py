"""
The ROS-free teleoperation cycle: twist in, safe joint speeds out.

:class:`TeleopController` composes the core once per control tick:

1. check the twist (finite, below the absurd-magnitude thresholds) and apply the twist scales;
2. forward kinematics and the base-axes Jacobian at ``q`` (the kinematics' ``jacobian``, or
   ``forward_and_jacobian`` when the tip's rotation R is needed): a twist given in the tip
   frame is rotated into base axes, ``v_b = R v_t``, ``w_b = R w_t`` (both are vectors of the
   tip origin's motion, so only their axes change);
3. task selection ``x = S W [v; w]``, ``J_task = S W J6`` (:mod:`singular_filter.core.task_space`);
4. one solver step (Maciejewski & Klein filtering, :mod:`singular_filter.core.solver`);
4b. with a task priority (``task_priority``), the strict-priority solve of
   :mod:`singular_filter.core.priority` gives the speeds instead; the step of 4 still gives
   the status, σ_min and the reported damping (it is the arm's configuration);
5. position guard: joints in the margin band that would move further into a limit are
   blocked and the task is solved once more without their Jacobian columns, so the other
   joints make up for them as well as they can (:func:`~singular_filter.core.limits.
   guard_position_limits`). A joint that the re-solve itself pushes into a limit is stopped
   outright (last resort, reported as blocked as well). When no joint can reach its margin
   band within the period (:class:`~singular_filter.core.limits.Headroom`, one cheap
   test) neither this step nor the travel caps can change anything, and both are skipped;
6. uniform velocity scaling to the joint velocity limits (direction kept);
6b. where the task leaves spare joints, the posture objective's null-space term
   (:mod:`singular_filter.core.posture`), scaled to fit what the task left of the box and
   the bound: it gives way first, the task is never scaled for it;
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
from dataclasses import dataclass, field
import math

import numpy as np
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.limit_fit import (
    filtered_system,
    fit_to_box,
    inside,
    uniform_scale,
)
from singular_filter.core.limits import (
    blocked_checked,
    guard_position_limits,
    Headroom,
    joint_box,
    tightened_velocity_limits,
    VelocityScaling,
)
from singular_filter.core.posture import PostureObjective
from singular_filter.core.priority import fit_split, PRIORITIES, PrioritySolve
from singular_filter.core.solver import Solver, SolverConfig, StepResult
from singular_filter.core.status import classify, describe, Status
from singular_filter.core.task_space import TaskSpace
from singular_filter.core.validation import check_twist

FRAMES = ('base', 'tip')


@dataclass(frozen=True)
class ControllerConfig:
    """
    Everything the cycle needs besides the arm model.

    solver: settings of the filter (task units: m/s, see task_space).
    task: selected twist axes and characteristic length L [m].
    twist_scale_linear, twist_scale_angular: factors [1] applied to the incoming twist
        (0 disables that part), after the absurd-magnitude check.
    velocity_limits: per-joint limits [rad/s or m/s] in joint order; None takes the URDF's.
        Explicit limits can only tighten the URDF's: one above it raises ConfigError when the
        controller is built or reconfigured (the URDF states what the hardware is rated for).
    velocity_limit_scale: fraction (0, 1] of the limits actually used.
    position_margin: band [rad or m] inside each position limit where a joint may only move
        away from the limit.
    max_linear_speed [m/s], max_angular_speed [rad/s]: absurd-magnitude thresholds on the raw
        twist norms; larger commands raise InputError instead of being executed.
    posture: the secondary objective in the task's null space (core.posture): None (default)
        turns it on where the task leaves spare joints (n > m), True / False force it.
        Off, the output is exactly that of the cycle without it.
    posture_gain [1/s]: pull towards the nominal posture, g = k (q_nom − q).
    posture_nominal: the nominal posture [rad or m] in joint order; None captures the q of
        the first cycle with a command after a reset or a stop.
    posture_limit_gain [rad/s], posture_limit_zone [1]: the push away from a joint limit at the
        margin band, active within that share of the joint's range from the band.
    posture_singularity_gain [rad/s], posture_sigma_zone [m/rad]: the push up the gradient of
        σ_min, active below the zone (None: twice the damping-zone edge, 2/qdot_max).
    posture_max_speed [rad/s]: cap on the posture term's speed; None: 0.2 × the smallest
        velocity limit in force.
    posture_uses_damped: let the posture move along the filter's damped directions (they are
        removed from it by default: it would move the tip along what the filter gave up).
    braking_deceleration [rad/s² or m/s²], braking_lag [s]: None (default) caps a joint's
        speed towards a position limit by its travel within one period; given (per joint, in
        joint order), by the speed that can still brake to rest before the margin band with
        that deceleration after that lag (core.limits.braking_speed): the command stream's
        acceleration limits (core.command_shaper.StreamLimits.braking).
    task_priority: "none" (default: one solve of the whole task), "position" or
        "orientation": those task rows first, the rest in their null space, a strict priority
        (core.priority). A task without rows of both kinds has nothing to order: "none".
    """

    solver: SolverConfig = field(default_factory=SolverConfig)
    task: TaskSpace = field(default_factory=TaskSpace)
    twist_scale_linear: float = 1.0
    twist_scale_angular: float = 1.0
    velocity_limits: tuple[float, ...] | None = None
    velocity_limit_scale: float = 1.0
    position_margin: float = 0.02
    max_linear_speed: float = 5.0
    max_angular_speed: float = 10.0
    posture: bool | None = None
    posture_gain: float = 2.0
    posture_nominal: tuple[float, ...] | None = None
    posture_limit_gain: float = 0.5
    posture_limit_zone: float = 0.1
    posture_singularity_gain: float = 0.5
    posture_sigma_zone: float | None = None
    posture_max_speed: float | None = None
    posture_uses_damped: bool = False
    braking_deceleration: tuple[float, ...] | None = None
    braking_lag: float = 0.0
    task_priority: str = 'none'

    def posture_active(self, n: int) -> bool:
        """Return whether the secondary objective runs on an n-joint arm."""
        return self.task.m < n if self.posture is None else bool(self.posture)

    def validate(self, n: int) -> 'ControllerConfig':
        """Raise ConfigError naming the field and value unless the config suits an n-joint arm."""
        if not isinstance(self.solver, SolverConfig):
            raise ConfigError(f'solver must be a SolverConfig, got {type(self.solver).__name__}')
        if not isinstance(self.task, TaskSpace):
            raise ConfigError(f'task must be a TaskSpace, got {type(self.task).__name__}')
        self.solver.validate()
        self.task.validate_for(n)
        for name in ('twist_scale_linear', 'twist_scale_angular'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f'{name}={value!r} must be a finite factor >= 0')
        if not 0.0 < self.velocity_limit_scale <= 1.0:
            raise ConfigError(
                f'velocity_limit_scale={self.velocity_limit_scale!r} must lie in (0, 1]'
            )
        if not (math.isfinite(self.position_margin) and self.position_margin >= 0.0):
            raise ConfigError(
                f'position_margin={self.position_margin!r} must be finite and >= 0 (rad or m)'
            )
        for name in ('max_linear_speed', 'max_angular_speed'):
            value = getattr(self, name)
            if not value > 0.0:
                raise ConfigError(f'{name}={value!r} must be > 0')
        if self.velocity_limits is not None:
            limits = tuple(self.velocity_limits)
            if len(limits) != n:
                raise ConfigError(
                    f'velocity_limits has {len(limits)} entries but the arm has {n} joints: '
                    "give one limit per joint, or None for the URDF's"
                )
            bad = [x for x in limits if not x > 0.0]
            if bad:
                raise ConfigError(f'velocity_limits must all be > 0 (inf allowed), got {limits}')
        if self.braking_deceleration is not None:
            decel = np.asarray(self.braking_deceleration, dtype=float)
            if decel.shape != (n,) or not (np.isfinite(decel) & (decel > 0.0)).all():
                raise ConfigError(f'braking_deceleration must be {n} finite values > 0, got '
                                  f'{list(self.braking_deceleration)}')
            if not (math.isfinite(self.braking_lag) and self.braking_lag >= 0.0):
                raise ConfigError(f'braking_lag={self.braking_lag!r} must be finite and >= 0 s')
        if self.task_priority not in PRIORITIES:
            raise ConfigError(
                f'task_priority={self.task_priority!r} must be one of {", ".join(PRIORITIES)}'
            )
        self._validate_posture(n)
        return self

    def _validate_posture(self, n: int) -> None:
        if self.posture not in (None, True, False):
            raise ConfigError(f'posture={self.posture!r} must be None (auto), True or False')
        if self.posture_uses_damped not in (True, False):
            raise ConfigError(f'posture_uses_damped={self.posture_uses_damped!r} must be a bool')
        for name in ('posture_gain', 'posture_limit_gain', 'posture_singularity_gain'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f'{name}={value!r} must be a finite gain >= 0')
        if not (isinstance(self.posture_limit_zone, (int, float)) and
                0.0 < self.posture_limit_zone <= 0.5):
            raise ConfigError(
                f'posture_limit_zone={self.posture_limit_zone!r} must lie in (0, 0.5] '
                '(a share of the joint range)'
            )
        for name in ('posture_sigma_zone', 'posture_max_speed'):
            value = getattr(self, name)
            if value is not None and not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0
            ):
                raise ConfigError(f'{name}={value!r} must be None or finite and > 0')
        if self.posture_nominal is not None:
            nominal = tuple(self.posture_nominal)
            if len(nominal) != n or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in nominal
            ):
                raise ConfigError(
                    f'posture_nominal={nominal!r} must be {n} finite joint positions, or None '
                    'to capture the posture when motion starts'
                )


@dataclass(slots=True)
class ControlOutput:
    """
    Result of one cycle.

    A record to read, not to change: not frozen, because a frozen dataclass of these twelve
    fields costs about 0.8 µs more to build each cycle (as for the solver's StepResult).

    qdot: joint speeds to send (n,) [rad/s or m/s], always finite and within the limits.
    step: the solver result whose speeds were used (the re-solve when joints were blocked);
        None for :meth:`TeleopController.zero_output`. With a task priority the speeds are
        the priority solve's, and ``step`` is the whole task's solve (its damping reported).
    velocity_scale: uniform factor in [0, 1] applied for the velocity limits (see VelocityScaling).
    blocked: (n,) bool, joints held at a position limit.
    status, message: the :class:`~singular_filter.core.status.Status` and a readable line
        (built when read, from the fields: a cycle whose text nobody reads builds none).
    tracking_error: the direction and shape error [1] of what is sent: eq. 37 against the
        command scaled as the speeds were, ``||s x - J_task qdot|| / ||s x||`` with x the task
        command and s = velocity_scale (0 for a zero command). Uniform scaling keeps the
        direction, so it does not change this figure (velocity_scale reports it); blocking
        does. NaN for :meth:`TeleopController.zero_output` (nothing was solved).
    task_command: the task vector x (m,) [m/s] the solver was asked for.
    sigma_min: σ̂_min [m/rad] of the arm's task Jacobian J_task (angular rows times the
        characteristic length L), the main solver's estimate, also when joints were blocked
        and ``step`` is the re-solve on fewer columns (whose own σ̂_min is 0); NaN for
        :meth:`TeleopController.zero_output`.
    limit_damping: the largest share in [0, 1] of a singular direction's command component
        that the joint limits took out (core.limit_fit: the singular part gives way before
        uniform scaling); 0 when the limits did not reach into the singular part.
    blocked_names, detail: the blocked joints' names and any extra text, for the message.
    posture_speed: ‖q̇ₙ‖ [rad/s] of the posture term in ``qdot`` (core.posture), 0 when off;
        :attr:`posture_share` is its share of the joint speed sent.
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
    sigma_min: float = math.nan
    limit_damping: float = 0.0
    posture_speed: float = 0.0

    @property
    def posture_share(self) -> float:
        """
        Return ‖q̇ₙ‖/‖q̇‖ [1], the posture term's share of the joint speed sent (0 at rest).

        Computed when read (the node reads it once per /diagnostics period). The term lies
        in the task's null space, nearly orthogonal to the task's speeds, so the share is
        at most 1 up to the damped projector's leak.
        """
        norm = math.sqrt(float(self.qdot.dot(self.qdot)))
        return self.posture_speed / norm if norm > 0.0 else 0.0

    @property
    def message(self) -> str:
        """Return the readable line of :func:`~singular_filter.core.status.describe`."""
        return describe(
            self.status,
            self.step,
            sigma_min=self.sigma_min,
            velocity_scale=self.velocity_scale,
            blocked_names=self.blocked_names,
            detail=self.detail,
        )


def _direction_error(x: np.ndarray, J: np.ndarray, qdot: np.ndarray, scale: float) -> float:
    """
    Eq. 37 of ``qdot`` against the command scaled as the speeds were, ``‖s x − J θ̇‖/‖s x‖``.

    Uniform scaling keeps the direction and so does not count (velocity_scale reports it); a
    zero command, or one scaled to nothing, has no direction to miss: 0. Dot products, not
    np.linalg.norm: a third of its cost on vectors this small.
    """
    target = scale * x
    norm2 = target.dot(target)
    if not norm2 > 0.0:
        return 0.0
    e = target - J.dot(qdot)
    return math.sqrt(e.dot(e) / norm2)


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

    def replace_last(self, v: np.ndarray) -> None:
        """Replace the last vector appended (none appended: nothing to replace)."""
        if len(self):
            self._sums[-1] = self._sums[-2] + v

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
        self._posture: PostureObjective | None = None
        self._priority: PrioritySolve | None = None
        self._set_constants(config, self._limits)
        # speeds sent recently, for the joint travel still in flight when q arrives late:
        # running sums of the commands sent, so that the last n of them sum in O(1)
        self._sent = _RecentSums(kinematics.n, _IN_FLIGHT_HISTORY)
        self._solver = Solver(config.solver)
        self._reduced = Solver(config.solver)
        self._reduced_mask: np.ndarray | None = None
        self._reduced_J: np.ndarray | None = None  # the re-solve's Jacobian, for the limit fit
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
        limits = tightened_velocity_limits(
            self._kin.velocity_limits, config.velocity_limits, self._kin.joint_names
        )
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
        self._set_constants(config, limits)

    def _set_constants(self, config: ControllerConfig, limits: np.ndarray) -> None:
        """Build what every cycle reuses: the headroom test, the task maps, a no-block mask."""
        kin = self._kin
        self._braking = None
        if config.braking_deceleration is not None:
            self._braking = (np.asarray(config.braking_deceleration, dtype=float),
                             float(config.braking_lag))
        self._headroom = Headroom(
            self._lower, self._upper, config.position_margin, self._continuous, limits,
            self._braking,
        )
        self._no_block = np.zeros(kin.n, dtype=bool)
        self._no_block.flags.writeable = False  # shared by every cycle's output
        self._velocity_box = (-limits, limits)
        self._velocity_room = float(limits.min())  # every joint may move this fast (posture)
        task = config.task
        # x = S W [a v; b w] (task_space) as one gather: the twist scales a, b per twist
        # component first, exactly as the step-by-step form multiplies them; None when both
        # are 1 (the default), a product that changes nothing
        scales = (config.twist_scale_linear, config.twist_scale_angular)
        self._twist_scales = None if scales == (1.0, 1.0) else np.repeat(scales, 3)
        self._rows = task.rows
        # the same rows as a slice when they are consecutive (all six, the linear or the
        # angular three): a view instead of a gathered copy
        first, last = int(self._rows[0]), int(self._rows[-1])
        consecutive = last - first + 1 == len(self._rows)
        self._gather = slice(first, last + 1) if consecutive else self._rows
        self._row_scale = task.twist_to_task(np.ones(3), np.ones(3))  # W's diagonal on S's rows
        self._row_scale_col = self._row_scale[:, None]
        old, self._posture = self._posture, None
        if config.posture_active(kin.n):
            settings = self._posture_settings(config, limits)
            self._posture = PostureObjective(kin, settings, self._rows, self._row_scale)
            if old is not None and config.posture_nominal is None:
                self._posture.nominal = old.nominal  # a live retune keeps the captured posture
        self._priority = self._reduced_priority = None
        if config.task_priority != 'none':
            split = PrioritySolve(config.solver, self._rows, config.task_priority)
            if split.splits:
                self._priority = split
                self._reduced_priority = PrioritySolve(
                    config.solver, self._rows, config.task_priority
                )

    @staticmethod
    def _posture_settings(config: ControllerConfig, limits: np.ndarray) -> dict:
        """Return the posture settings, with the defaults that depend on the arm resolved."""
        max_speed = config.posture_max_speed
        if max_speed is None:
            max_speed = 0.2 * float(np.min(limits))
        sigma_zone = config.posture_sigma_zone
        if sigma_zone is None:
            sigma_zone = 2.0 / config.solver.qdot_max
        return {
            'gain': float(config.posture_gain),
            'limit_gain': float(config.posture_limit_gain),
            'limit_zone': float(config.posture_limit_zone),
            'singularity_gain': float(config.posture_singularity_gain),
            'sigma_zone': float(sigma_zone),
            'max_speed': float(max_speed),
            'margin': float(config.position_margin),
            'use_damped': bool(config.posture_uses_damped),
            'nominal': config.posture_nominal,
        }

    def speed_box(self, q: np.ndarray, period: float):
        """
        Return the per-joint speed interval (lo, hi) at ``q`` (velocity and braking caps).

        None when no joint can reach its margin band within the period (limits.Headroom):
        the velocity limits are then the whole box. The command shaper holds it per joint,
        since a ramp shared by all joints must not delay one joint's braking.
        """
        if self._headroom.clear(q, period):
            return None
        return joint_box(self._limits, q, self._lower, self._upper,
                         self._config.position_margin, period, self._continuous, self._braking)

    def sent_instead(self, qdot: np.ndarray) -> None:
        """
        Record that ``qdot`` was sent instead of the last :meth:`update`'s speeds.

        The command shaper publishes a ramp towards the solution: the joint travel in flight
        (for the position limits of a late joint state) is what was published.
        """
        self._sent.replace_last(qdot)

    def reset(self) -> None:
        """Forget the solver estimates and the status history (e.g. after a long pause)."""
        self._sent.clear()
        self._solver.reset()
        self._reduced.reset()
        self._reduced_mask = None
        self._prev_sigma = None
        self._prev_status = None
        if self._posture is not None:
            self._posture.forget()
        if self._priority is not None:
            self._priority.reset()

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
            tracking_error=math.nan,  # nothing was solved: no error to report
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
        the stored twist when the thresholds change). A refused input is a stop: the caller
        holds still, so the posture objective captures a new nominal posture when motion
        resumes (:meth:`hold`).
        """
        try:
            return self._update(q, twist6, frame, period, age, twist_checked)
        except (InputError, ShapeError, ConfigError):
            self.hold()
            raise

    def hold(self) -> None:
        """
        Take note that zeros are sent without a cycle (stale or refused input): a stop.

        The next commanded cycle captures the nominal posture again, as after a zero command
        (which the cycle itself notices); the solver estimates are kept (the arm has not
        moved; :meth:`reset` is for when it may have).
        """
        if self._posture is not None:
            self._posture.forget()

    def _update(self, q, twist6, frame, period, age, twist_checked) -> ControlOutput:
        """Run :meth:`update`'s cycle; its exceptions are the caller's (see there)."""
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
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f'period must be a finite time > 0 s, got {period}')
        q = np.asarray(q, dtype=float)
        # one forward pass either way; both check q (ShapeError/InputError)
        if frame == 'tip':
            R, _p, J6 = self._kin.forward_and_jacobian(q, 'base')
            v = cfg.twist_scale_linear * twist[:3]
            w = cfg.twist_scale_angular * twist[3:]
            x = cfg.task.twist_to_task(R @ v, R @ w)
        else:
            J6 = self._kin.jacobian(q, 'base')  # a base-frame twist needs no tip pose
            scaled = twist if self._twist_scales is None else twist * self._twist_scales
            x = scaled[self._gather] * self._row_scale
        J = J6[self._gather] * self._row_scale_col  # = task.select(J6), without its checks
        try:
            with np.errstate(all='ignore'):  # non-finite results are caught below, by value
                return self._solve(q, J6, J, x, period, self._in_flight(period, age))
        except (np.linalg.LinAlgError, FloatingPointError, InputError) as exc:
            # InputError here can only come from the solver or the limits rejecting a
            # non-finite intermediate: the inputs were checked above.
            return self._failed(f'numerical failure: {exc}')

    def _failed(self, detail: str) -> ControlOutput:
        """
        Zeros with status NON_FINITE_OUTPUT, and the solver estimates forgotten.

        The solver trusts its inputs (they were checked here), so a non-finite intermediate
        may have reached its estimate; the next cycle starts it again from an exact SVD.
        """
        self._solver.reset()
        self._reduced.reset()
        self._reduced_mask = None
        if self._posture is not None:
            self._posture.forget()  # zeros were sent: motion starts again from here
        if self._priority is not None:
            self._priority.reset()
        return self.zero_output(Status.NON_FINITE_OUTPUT, detail)

    def _in_flight(self, period: float, age: float) -> np.ndarray | None:
        """Joint travel commanded since the joint state was measured (``age`` ago), or None."""
        if age <= 0.0:
            return None  # the usual case: nothing in flight
        n = int(math.ceil(age / period - 1e-9))
        if n <= 0 or not len(self._sent):
            return None  # a fresh joint state: nothing in flight
        return period * self._sent.last(n)

    def _solve(
        self, q: np.ndarray, J6, J: np.ndarray, x: np.ndarray, period: float, in_flight
    ) -> ControlOutput:
        kin = self._kin
        # J and x follow from the checked q and twist: the solver checks nothing again
        x_norm = math.sqrt(x.dot(x))
        main = self._solver.step_trusted(J, x, x_norm)
        step = main
        qdot = main.qdot
        # ‖θ̇‖ is finite exactly when every entry is, barring an overflow of the square sum
        if not math.isfinite(main.qdot_norm) and not np.isfinite(qdot).all():
            return self._failed('solver returned non-finite speeds')
        split = None
        if self._priority is not None:
            split = self._priority.solve(J, x)
            qdot = split.qdot
            if not np.isfinite(qdot).all():
                return self._failed('priority solve returned non-finite speeds')
        q_lim = q if in_flight is None else q + in_flight  # where the joints are when it acts
        if self._headroom.clear(q_lim, period):
            # no joint can block or be capped (limits.Headroom): velocity scaling only
            self._reduced_mask = None
            blocked = self._no_block
            lo, hi = self._velocity_box
            scale = uniform_scale(qdot, lo, hi)  # 1 exactly when no joint is over its limit
            kept, removed = scale == 1.0, 0.0
            if kept:
                scaling = VelocityScaling(qdot.copy(), 1.0)  # nothing to scale
            elif split is not None:
                scaling = fit_split(split, lo, hi)
            else:
                scaling, removed, kept = self._fit(self._solver, main, qdot, J, x, lo, hi, scale)
        else:
            blocked, step, scaling, kept, removed = self._limit(
                q_lim, J, x, main, period, split
            )
            if scaling is None:
                return self._failed('re-solve returned non-finite speeds')
        qdot = scaling.qdot
        posture_speed = 0.0
        if self._posture is not None:
            qdot, posture_speed = self._add_posture(q, q_lim, J6, J, x_norm, qdot, main, step,
                                                    blocked, period)
        if step is main and kept and split is None and (
            posture_speed == 0.0 or (main.lam == 0.0 and not np.count_nonzero(main.alphas))
        ):
            # the solver's own answer, scaled uniformly: s x − J s θ̇ = s (x − J θ̇), the
            # solver's error (to round-off; the clip moves a joint at its limit by an ulp at
            # most); a posture term adds J q̇ₙ = D M⁻¹ J g, D = λ²I + Σ αᵢ²ûᵢûᵢᵀ (core.posture),
            # exactly 0 where nothing is damped: the error is still the task's
            error = main.tracking_error
        else:
            error = _direction_error(x, J, qdot, scaling.scale)
        # qdot is finite here by construction (checked above, scaled by s ≤ 1 and clipped);
        # a non-finite error is the last sign of a numerical failure
        if not math.isfinite(error):
            return self._failed('non-finite result')
        any_blocked = blocked is not self._no_block and bool(blocked.any())
        status = classify(
            main,
            self._prev_sigma,
            blocked_any=any_blocked,
            velocity_scale=scaling.scale,
            previous=self._prev_status,
        )
        if math.isfinite(main.sigma_min):
            self._prev_sigma = float(main.sigma_min)
        self._prev_status = status
        names = tuple(kin.joint_names[i] for i in np.flatnonzero(blocked)) if any_blocked else ()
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
            sigma_min=float(main.sigma_min),
            limit_damping=removed,
            posture_speed=posture_speed,
        )

    def _add_posture(self, q, q_lim, J6, J, x_norm, qdot, main, step, blocked, period):
        """
        Return the task's speeds plus the posture term (core.posture), and the term's speed.

        The box is the one the task was fitted into: the velocity limits when no joint can
        reach its margin band, else the margin box at ``q_lim``; blocked joints keep 0.
        """
        room = 0.0
        if blocked is self._no_block:
            box, room = self._velocity_box, self._velocity_room
            solver, J_used, held = self._solver, J, None
        else:
            box = joint_box(self._limits, q_lim, self._lower, self._upper,
                            self._config.position_margin, period, self._continuous,
                            self._braking)
            held = blocked if blocked.any() else None
            if step is main:
                solver, J_used = self._solver, J
            else:
                solver, J_used = self._reduced, self._reduced_J
        bound = self._config.solver.qdot_max * x_norm
        term = self._posture.apply(
            q, J6, J, self._solver, main.sigma_hat, qdot, J_used, solver, step, box, held,
            bound, room,
        )
        return term.qdot, term.speed

    def _limit(self, q_lim, J, x, main: StepResult, period, split=None):
        """
        Block, re-solve, then fit the speeds into the box near the position limits.

        ``split``: the priority solve of the cycle (core.priority), or None; with it the
        re-solve is a priority solve too and its second task gives way first in the box.

        Returns (blocked mask, the step whose speeds are used, VelocityScaling or None when the
        re-solve gave non-finite speeds, whether the speeds are that step's own, scaled
        uniformly, the largest share of a singular direction's component removed).
        """
        lo, hi, cont = self._lower, self._upper, self._continuous
        margin = self._config.position_margin
        step, qdot = main, (main.qdot if split is None else split.qdot)
        blocked = blocked_checked(q_lim, qdot, lo, hi, margin, cont)
        if blocked.any():
            step, qdot = self._resolve_without(J, x, blocked)
            if split is not None:
                split = self._reduced_priority.solve(self._reduced_J, x)
                qdot = split.qdot.copy()
            if not np.isfinite(qdot).all():
                return blocked, step, None, False, 0.0
            # The re-solve may push another joint into its limit: stop that one outright.
            again = blocked_checked(q_lim, qdot, lo, hi, margin, cont)
            blocked = blocked | again
            qdot[blocked] = 0.0
            if split is not None:  # the box fit below starts from these: held joints 0 too
                for part in split:
                    part[blocked] = 0.0
        else:
            self._reduced_mask = None
        box_lo, box_hi = joint_box(self._limits, q_lim, lo, hi, margin, period, cont,
                                   self._braking)
        if inside(qdot, box_lo, box_hi):
            return blocked, step, VelocityScaling(qdot, 1.0), True, 0.0
        if split is not None:
            return blocked, step, fit_split(split, box_lo, box_hi), False, 0.0
        solver, J_used = (self._solver, J) if step is main else (self._reduced, self._reduced_J)
        # a joint the re-solve pushed into its limit was zeroed above: its box holds it at 0
        scaling, removed, kept = self._fit(solver, step, qdot, J_used, x, box_lo, box_hi)
        return blocked, step, scaling, kept, removed

    def _fit(self, solver: Solver, step: StepResult, qdot, J, x, box_lo, box_hi, scale=None):
        """
        Fit the speeds into the box, the singular directions' damping first (core.limit_fit).

        Only directions inside the damping zone (σ̂ < 1/θ̇_max) are singular parts that may
        give way; with none (or a formulation without estimated directions) the step's own
        speeds are scaled uniformly, direction kept. Otherwise the system is rebuilt from the
        step's λ and α and the solver's direction estimate, J Jᵀ + λ²I + Σ αᵢ² ûᵢûᵢᵀ, and the
        joint-speed bound is checked again on the result, as the solver checks its own: a
        uniform factor restores it should the fit have raised ‖θ̇‖.

        ``scale``: uniform_scale(qdot, box_lo, box_hi) when the caller has it already.

        Returns (VelocityScaling, the largest share of a direction's component removed,
        whether the speeds are ``qdot`` scaled uniformly).
        """
        qdot_max = solver.config.qdot_max
        sig = step.sigma_hat
        # the estimate (a copy) is taken only when some direction lies in the damping zone:
        # σ̂ ascends, so when the smallest does
        U = None
        if step.alphas is not None and sig is not None and sig[0] * qdot_max < 1.0:
            U = solver.subspace
        if U is None:
            s = uniform_scale(qdot, box_lo, box_hi) if scale is None else scale
            # in-place maximum/minimum: np.clip's result, without its Python wrapper's cost
            out = qdot * s
            np.maximum(out, box_lo, out=out)
            np.minimum(out, box_hi, out=out)
            return VelocityScaling(out, s), 0.0, True
        singular = sig * qdot_max < 1.0
        M = filtered_system(J, step.lam, step.alphas, U)
        fit = fit_to_box(J, x, M, U[:, singular], box_lo, box_hi, qdot)
        removed = float(fit.removed.max())
        bound = solver.config.qdot_max * math.sqrt(x.dot(x))
        norm = math.sqrt(fit.qdot.dot(fit.qdot))
        if norm > bound:
            scaling = VelocityScaling(fit.qdot * (bound / norm), fit.scale * (bound / norm))
            return scaling, removed, False
        return VelocityScaling(fit.qdot, fit.scale), removed, False

    def _resolve_without(self, J: np.ndarray, x: np.ndarray, blocked: np.ndarray):
        """Solve again with the blocked joints' columns of J zeroed (they get exactly 0)."""
        if self._reduced_mask is None or not np.array_equal(self._reduced_mask, blocked):
            self._reduced.reset()  # another reduced Jacobian: the old estimate is meaningless
            if self._reduced_priority is not None:
                self._reduced_priority.reset()
            self._reduced_mask = blocked.copy()
        J_red = J.copy()
        J_red[:, blocked] = 0.0
        self._reduced_J = J_red
        step = self._reduced.step_trusted(J_red, x, math.sqrt(x.dot(x)))  # checked upstream
        qdot = np.array(step.qdot, dtype=float)
        # J_red^T z is exactly 0 there for the damped forms; the SVD-based pseudoinverse
        # leaves round-off, which must not nudge a joint into its limit.
        qdot[blocked] = 0.0
        return step, qdot
