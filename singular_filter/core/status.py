"""
Status codes of the filter and their human-readable description.

Codes 0-6 keep the meaning and value of MoveIt Servo's ``StatusCode`` so that tools and people
who know Servo read them correctly; codes from 10 up are this package's own. Servo's 4/5
(collision) are not defined because this package does no collision checking.
"""

from __future__ import annotations

from enum import IntEnum
import math
from typing import Sequence, TYPE_CHECKING

if TYPE_CHECKING:  # only for annotations: status must stay importable on its own
    from singular_filter.core.solver import StepResult


class Status(IntEnum):
    """One code per control cycle (meanings: STATUS_TABLE); see :func:`classify`."""

    NO_WARNING = 0
    DECELERATE_FOR_APPROACHING_SINGULARITY = 1
    HALT_FOR_SINGULARITY = 2
    DECELERATE_FOR_LEAVING_SINGULARITY = 3
    JOINT_BOUND = 6
    VELOCITY_LIMITED = 10
    COMMAND_STALE = 11
    JOINT_STATE_STALE = 12
    INPUT_REJECTED = 13
    NON_FINITE_OUTPUT = 14
    WAITING_FOR_JOINT_STATE = 15
    ACCELERATION_LIMITED = 16
    SLOWED_FOR_SINGULARITY = 17
    PAUSED = 18
    WAITING_FOR_DRIVER = 19


#: the level of each status on /diagnostics (a diagnostic_msgs/DiagnosticStatus level name)
#: and what it means: the one source of those levels and of the README's status table. An
#: idle operator (COMMAND_STALE) is normal operation, damping near a singularity is worth a
#: look, losing the joint state is an error.
STATUS_TABLE: dict[Status, tuple[str, str]] = {
    Status.NO_WARNING: ('OK', 'the command is tracked as given'),
    Status.DECELERATE_FOR_APPROACHING_SINGULARITY: (
        'WARN',
        "the tip is slowed near a singularity (MoveIt Servo's meaning): damping along the "
        'singular direction takes more than 1 % of the command, and the estimated sigma_min '
        'fell since the last cycle',
    ),
    Status.HALT_FOR_SINGULARITY: (
        'WARN',
        'kept for MoveIt Servo compatibility; never emitted (the filter damps through '
        'singularities)',
    ),
    Status.DECELERATE_FOR_LEAVING_SINGULARITY: (
        'WARN',
        'as code 1, but the estimated sigma_min rose since the last cycle',
    ),
    Status.JOINT_BOUND: (
        'WARN',
        'at least one joint is held at a position limit; the others make up for it as well '
        'as they can',
    ),
    Status.VELOCITY_LIMITED: (
        'OK',
        'joint speeds scaled down by one common factor to respect the velocity limits '
        '(direction kept)',
    ),
    Status.COMMAND_STALE: (
        'OK', 'no command for command_timeout: the arm brakes to rest within the acceleration '
        'limits, then zeros',
    ),
    Status.JOINT_STATE_STALE: (
        'ERROR', 'no usable joint state for joint_state_timeout: braking to rest (or zeros at '
        'once, stale_state_stop immediate)',
    ),
    Status.INPUT_REJECTED: (
        'WARN', 'the last command was rejected, reason in the message: braking to rest, then '
        'zeros',
    ),
    Status.NON_FINITE_OUTPUT: (
        'ERROR', 'the computation gave a non-finite value: braking to rest from the last '
        'command, then zeros',
    ),
    Status.WAITING_FOR_JOINT_STATE: ('WARN', 'no joint state received yet: zero output'),
    Status.ACCELERATION_LIMITED: (
        'OK', "the command is ramping towards the filter's solution within the acceleration "
        '(and jerk) limits: starting, stopping or changing speed, direction kept; or, away '
        'from a singularity, the tip is slowed uniformly because the solution turns faster '
        'than the limits allow (speed_scale on ~/filter_state)',
    ),
    Status.SLOWED_FOR_SINGULARITY: (
        'WARN', 'near a singularity (the filter damps) the filtered joint speeds turn '
        'faster than the acceleration limits allow: the tip is slowed uniformly (speed_scale '
        'on ~/filter_state), path and direction kept',
    ),
    Status.PAUSED: ('OK', 'paused by ~/pause: braking to rest, then zeros until resumed'),
    Status.WAITING_FOR_DRIVER: (
        'WARN', 'the command topic has no subscriber, or one that has not yet acknowledged '
        'the stream (still joining; a join at rest counts, a join while moving does not): '
        'held at rest (braking to rest first), since a joining driver is sent the messages '
        'it missed all at once; then a command sent after that moves the arm',
    ),
}


#: relative rounding noise of the sigma_min estimate (about 7 sqrt(eps)), see classify
_NOISE = 1e-7

#: statuses that mean the commanded motion is being damped near a singularity
SINGULARITY_STATUSES = frozenset(
    {
        Status.DECELERATE_FOR_APPROACHING_SINGULARITY,
        Status.DECELERATE_FOR_LEAVING_SINGULARITY,
    }
)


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


_HEADLINES = {
    Status.NO_WARNING: 'ok',
    Status.DECELERATE_FOR_APPROACHING_SINGULARITY: 'near singularity (approaching)',
    Status.HALT_FOR_SINGULARITY: 'halted at singularity',
    Status.DECELERATE_FOR_LEAVING_SINGULARITY: 'near singularity (leaving)',
    Status.JOINT_BOUND: 'joint at position limit',
    Status.VELOCITY_LIMITED: 'joint speeds scaled to velocity limits',
    Status.COMMAND_STALE: 'command stale, holding still',
    Status.JOINT_STATE_STALE: 'joint state stale, holding still',
    Status.INPUT_REJECTED: 'input rejected, holding still',
    Status.NON_FINITE_OUTPUT: 'non-finite result, holding still',
    Status.WAITING_FOR_JOINT_STATE: 'waiting for joint state',
    Status.ACCELERATION_LIMITED: 'ramping within the acceleration limits',
    Status.SLOWED_FOR_SINGULARITY: 'near singularity, tip slowed (acceleration limits)',
    Status.PAUSED: 'paused',
    Status.WAITING_FOR_DRIVER: 'waiting for the driver to take the stream',
}


def describe(
    status: Status,
    step: 'StepResult | None' = None,
    *,
    sigma_min: float | None = None,
    velocity_scale: float | None = None,
    blocked_names: Sequence[str] = (),
    detail: str = '',
) -> str:
    """
    Return a one-line text a person can read.

    For example ``"near singularity (approaching), σ̂_min 0.012, damping λ 0.06"``.

    Solver figures are appended when ``step`` is given: sigma_min always (``sigma_min`` if
    given and finite, else the step's: the arm's estimate when the step is a re-solve with
    blocked joints), lambda and alpha when non-zero. ``velocity_scale`` < 1,
    ``blocked_names`` and ``detail`` (e.g. the text of a rejected input) are appended when
    present.
    """
    parts = [_HEADLINES.get(Status(status), Status(status).name.lower())]
    if blocked_names:
        parts.append('blocked ' + ', '.join(blocked_names))
    if step is not None:
        sigma = sigma_min if sigma_min is not None and math.isfinite(sigma_min) else step.sigma_min
        parts.append(f'σ̂_min {sigma:.3g}')
        damping = []
        if step.lam > 0.0:
            damping.append(f'λ {step.lam:.3g}')
        if step.alpha > 0.0:
            damping.append(f'α {step.alpha:.3g}')
        if damping:
            parts.append('damping ' + ' '.join(damping))
    if velocity_scale is not None and velocity_scale < 1.0:
        parts.append(f'speed scale {velocity_scale:.3g}')
    if detail:
        parts.append(detail)
    return ', '.join(parts)


#: the fields of the filter node's ~/filter_state, in order: the solver's numbers of a cycle,
#: then its status code (NaN where the cycle solved nothing: no or stale joint state)
FILTER_STATE_FIELDS = (
    'sigma_min',
    'lambda',
    'alpha',
    'sigma_eff',
    'tracking_error',
    'qdot_norm',
    'velocity_scale',
    'limit_damping',
    'speed_scale',
    'acceleration_ratio',
    'status_code',
)

#: units (and what the figure is of) of each field, shown in the label after its name. The
#: singular values and damping are those of the scaled task Jacobian J_task = S W J, whose
#: angular rows are multiplied by the characteristic length L (task_space), hence m/rad.
FILTER_STATE_UNITS = {
    'sigma_min': 'm/rad; of J_task: angular rows x L',
    'lambda': 'm/rad',
    'alpha': 'm/rad',
    'sigma_eff': 'm/rad',
    'tracking_error': '1; eq. 37 of the sent speeds against the scaled command',
    'qdot_norm': 'rad/s',
    'velocity_scale': '1; uniform factor applied for the limits',
    'limit_damping': '1; share of a singular component the limits took',
    'speed_scale': '1; time scaling of the twist for the acceleration limits',
    'acceleration_ratio': '1; largest share of a joint acceleration limit used',
    'status_code': 'singular_filter Status; MoveIt Servo codes 0-6 keep their meaning',
}

#: the ``layout.dim[0].label`` of ~/filter_state: ``name[units]`` per field, comma separated
FILTER_STATE_LABEL = ','.join(f'{n}[{FILTER_STATE_UNITS[n]}]' for n in FILTER_STATE_FIELDS)


def field_names(label: str) -> list[str]:
    """Return the field names of a ~/filter_state label (the units in brackets dropped)."""
    return [part.split('[', 1)[0].strip() for part in label.split(',')]
