"""
Every tunable of the filter node, declared once: type, default, units, range, restart flag.

This module is the one source of truth for the node's parameters and never imports ROS:
``filter_node`` turns each :class:`ParamSpec` into a ``ParameterDescriptor``, ``param_docs``
turns the table into the README, and :func:`validate` / :func:`build_config` turn a set of
values into the core's :class:`~singular_filter.core.controller.ControllerConfig`.

Conventions. Lengths in m, angles in rad, times in s, rates in Hz. ``robot_description`` is
the URDF *text*, as ``robot_state_publisher`` and ros2_control expect it; ``robot_model`` is
a built-in model name or a URDF file path and is used only when ``robot_description`` is
empty. A value of ``0`` for ``lambda_max`` / ``alpha_max`` and an empty string or list for a
frame, ``joint_names`` or ``velocity_limits`` mean "derive it" (from eq. 10, from the URDF),
because ROS parameters have no ``None``.

Task units: the solver works on the scaled task vector of
:mod:`singular_filter.core.task_space` (angular rows times the characteristic length L), so
singular values and λ are in m/rad and ``qdot_max`` is in rad/m: the joint-speed norm
[rad/s] allowed per 1 m/s of commanded task speed.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, NamedTuple

from singular_filter.core.controller import ControllerConfig
from singular_filter.core.damping import DAMPING_LAWS, lambda_max_from_qdot_max
from singular_filter.core.errors import ConfigError
from singular_filter.core.solver import ALPHA_LAWS, ESTIMATORS, FORMULATIONS, SolverConfig
from singular_filter.core.task_space import AXES, TaskSpace

# Parameter types, named after rcl_interfaces/ParameterType.
BOOL = 'bool'
EXECUTORS = ('events', 'single_threaded')
INTEGER = 'integer'
DOUBLE = 'double'
STRING = 'string'
DOUBLE_ARRAY = 'double_array'
STRING_ARRAY = 'string_array'


class ParamRange(NamedTuple):
    """Inclusive range ``[min, max]``; ``step`` 0 means continuous (ROS descriptor semantics)."""

    min: float
    max: float
    step: float = 0.0


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: name, type (one of the constants above), default, description with
    units and the reason for the default, inclusive range, restart flag, allowed strings.
    """

    name: str
    type: str
    default: Any
    description: str
    range: ParamRange | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None


_SOLVER_DEFAULTS = SolverConfig()  # the solver's defaults are the node's: one source

#: The table. Order is the README order: model, task, solver, loop, input, limits, output.
SPECS: tuple[ParamSpec, ...] = (
    # --- robot model (read-only: the model, frames and joint order need a restart) ---
    ParamSpec(
        'robot_description',
        STRING,
        '',
        'URDF XML of the robot (the ROS convention; pass the same text as to '
        'robot_state_publisher). Empty: use robot_model.',
        read_only=True,
    ),
    ParamSpec(
        'robot_model',
        STRING,
        'puma560',
        'Built-in model name (puma560, planar_2link) or a URDF file path; used only when '
        "robot_description is empty. Default puma560: the paper's arm, so the node runs "
        'out of the box.',
        read_only=True,
    ),
    ParamSpec(
        'base_frame',
        STRING,
        '',
        'Link the twist is expressed in when frame_id is empty or names it. Empty: the '
        'URDF root link (base_link for the built-in models).',
        read_only=True,
    ),
    ParamSpec(
        'tip_frame',
        STRING,
        '',
        'Link whose origin follows the twist. Empty: the deepest link (tool for the '
        'built-in models).',
        read_only=True,
    ),
    ParamSpec(
        'joint_names',
        STRING_ARRAY,
        [],
        'Joints to control, in the order of the commands output (must match the '
        "velocity controller's joints parameter). Empty: every joint of the chain "
        'base_frame->tip_frame in chain order. Chain joints not listed are held at 0.',
        read_only=True,
    ),
    # --- task space ---
    ParamSpec(
        'task_axes',
        STRING,
        'vx,vy,vz,wx,wy,wz',
        'Commanded twist components, comma separated, among ' + ','.join(AXES) + '; at '
        'most as many as joints (e.g. vx,vy for a planar arm). Other components of the '
        'command are ignored. Default: the full 6-D twist.',
    ),
    ParamSpec(
        'characteristic_length',
        DOUBLE,
        1.0,
        'L [m]: one radian of tool rotation counts like L metres of travel, so singular '
        "values of the scaled Jacobian are in m/rad. Default 1.0 reproduces the paper's "
        'unscaled Jacobian; the tool length (0.1-0.3 m) protects orientation less.',
        ParamRange(1e-3, 100.0),
    ),
    # --- solver (Maciejewski & Klein 1988) ---
    ParamSpec(
        'formulation',
        STRING,
        'filtered',
        'Solver: filtered = numerical filtering, eq. 27 (damps only the estimated '
        'singular direction); variable = damped least squares with a damping law; '
        'constant = fixed lambda_max; pseudoinverse = undamped baseline; *_exact = the '
        'same with an exact SVD (reference, slower).',
        choices=FORMULATIONS,
    ),
    ParamSpec(
        'damping_law',
        STRING,
        'joint_speed',
        'How lambda follows the singular value: joint_speed = eq. 14 (bounds the '
        'joint-speed norm by qdot_max), residual = eq. 16 (bounds the added tracking '
        'error by residual_max), condition = eq. 18 (bounds the condition number by '
        'kappa_max). Always capped by lambda_max. Only joint_speed bounds the joint speed: '
        'residual and condition give little or no damping at a singularity.',
        choices=DAMPING_LAWS,
    ),
    ParamSpec(
        'qdot_max',
        DOUBLE,
        6.25,
        'Bound on the joint-speed norm per unit task speed [rad/m, i.e. rad/s per m/s] '
        'that eqs. 10 and 14 enforce. Default 6.25 gives lambda_max = 1/(2*6.25) = 0.08 '
        "m/rad from eq. 10, the paper's PUMA value; damping starts below sigma = "
        '1/qdot_max = 0.16 m/rad.',
        ParamRange(1e-2, 1e4),
    ),
    ParamSpec(
        'lambda_max',
        DOUBLE,
        0.0,
        'Cap on the damping factor lambda [m/rad]. 0: derive from eq. 10, 1/(2*qdot_max), '
        'which alone bounds the joint-speed norm by qdot_max per unit command.',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'alpha_law',
        STRING,
        _SOLVER_DEFAULTS.alpha_law,
        'Filter gain alpha of eq. 27: budget = beyond the paper, alpha and lambda from the '
        'joint speed the filtered solution really produces (sigma/(sigma^2+alpha^2) per unit '
        'of the singular component, not 1/sigma as eq. 35 counts it), so the bound holds '
        "with the least damping; joint_speed = eq. 14 at the estimated sigma (the paper's "
        '2-link runs); constant = alpha_max always (its PUMA runs); command = eq. 14 with '
        'the budget of the whole command given to its singular component. Default budget: '
        'docs/reproduction.md.',
        choices=ALPHA_LAWS,
    ),
    ParamSpec(
        'alpha_max',
        DOUBLE,
        0.0,
        'Cap (or constant value) of the filter gain alpha [m/rad]. 0: equal to the '
        'lambda_max in force. Used by the filtered formulations only.',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'same_cycle_correction',
        BOOL,
        _SOLVER_DEFAULTS.same_cycle_correction,
        "Beyond the paper: when this cycle's estimate of sigma_min needs more damping than "
        "the previous cycle's estimate gave, factor once more with it. The bound guard of "
        'the solver (always on in the node) already re-factors whenever the joint-speed '
        'bound would fail, so this only trades a second Cholesky for damping earlier.',
    ),
    ParamSpec(
        'estimator',
        STRING,
        _SOLVER_DEFAULTS.estimator,
        'Estimate of the smallest singular values: ritz = Rayleigh-Ritz on J J^T over the '
        "subspace of inverse iteration (any number of directions); norm = the paper's eq. "
        "25 (1/||u'|| - alpha^2 - lambda^2, one direction); rayleigh = eq. 25 with "
        "u.u'/||u'||^2, never larger (one direction).",
        choices=ESTIMATORS,
    ),
    ParamSpec(
        'singular_directions',
        INTEGER,
        _SOLVER_DEFAULTS.directions,
        'k: how many of the smallest singular directions the filter estimates and damps '
        'each with its own alpha (subspace inverse iteration on the same Cholesky factor: k '
        'extra right-hand sides, no SVD). 1 is the paper; 2 follows two small singular '
        'values that cross (elbow plus wrist), where one direction loses the minimum.',
        ParamRange(1, 3, 1),
    ),
    ParamSpec(
        'residual_max',
        DOUBLE,
        0.05,
        'Delta R_max of eq. 16: largest relative tracking error the residual law may add '
        '[1]. Default 0.05 (5 %). Used by damping_law=residual only.',
        ParamRange(1e-3, 0.999),
    ),
    ParamSpec(
        'kappa_max',
        DOUBLE,
        1.0e4,
        'kappa_max of eq. 18: largest condition number of J J^T + lambda^2 I [1]. Default '
        '1e4 keeps about 12 significant digits of a double. Used by damping_law=condition '
        'only.',
        ParamRange(1.001, 1e12),
    ),
    # --- loop and timeouts ---
    ParamSpec(
        'executor',
        STRING,
        'single_threaded',
        'rclpy executor that runs the node (read at start-up by the filter_node '
        "executable): single_threaded = rclpy's SingleThreadedExecutor; events = "
        'rclpy.experimental.EventsExecutor, which costs less CPU per cycle (benchmarks: '
        'node loop table) but is experimental in Jazzy (its spin() fired no timers in our '
        'test; the node drives it with spin_once). Default single_threaded, the '
        'well-trodden path for a node that commands motors.',
        read_only=True,
        choices=EXECUTORS,
    ),
    ParamSpec(
        'rate_hz',
        DOUBLE,
        250.0,
        'Control loop rate [Hz]; commands and filter_state are published every cycle. '
        'Default 250: about ten times the teleop input rate (key repeat 11-33 Hz, '
        'teleop_twist_joy 20 Hz), so motion is smooth and a timeout is acted on within 4 '
        'ms; at or below common ros2_control update rates (100-1000 Hz; the velocity '
        'controller holds the last value in between); about 0.4 of a core in Python (a '
        'cycle costs about 0.2 ms, mostly the core). At 1000 Hz it measured 92-96 % of '
        'the rate at about 0.9 of a core on a 2-core machine shared with the simulator '
        '(README, Benchmarks).',
        ParamRange(1.0, 1000.0),
    ),
    ParamSpec(
        'command_timeout',
        DOUBLE,
        0.75,
        'A twist older than this [s, by arrival time] counts as released: the command '
        'becomes zero and the arm stops. Default 0.75: teleop_twist_keyboard publishes '
        'one message per character the terminal delivers, and while a key is held the '
        'longest gap is the key-repeat delay (X11 default 660 ms, console 250 ms, then '
        '25-33 Hz), so a shorter timeout would stutter after every key press. After '
        'releasing a key the arm coasts up to this long; any unbound key (e.g. k) stops '
        'it at once. Use 0.1-0.2 with a joystick (teleop_twist_joy repeats at 20 Hz).',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'joint_state_timeout',
        DOUBLE,
        0.1,
        'Joint state older than this [s, by arrival time] is stale: zero command and '
        'status JOINT_STATE_STALE. Default 0.1: 5-100 missed messages of a '
        'joint_state_broadcaster at 50-1000 Hz, while a Jacobian that old is off by at '
        'most 0.1 s of joint motion.',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'stamp_max_age',
        DOUBLE,
        0.5,
        'cmd_vel_stamped whose header stamp is older than this [s] is rejected; a zero '
        'stamp means unstamped and is accepted. Must not exceed command_timeout, or a '
        'command already older than the timeout could restart motion.',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'stamp_max_future',
        DOUBLE,
        0.05,
        'cmd_vel_stamped whose stamp lies further ahead than this [s] is rejected (clock '
        'mismatch, e.g. use_sim_time on one side only). Default 0.05 allows ordinary NTP '
        'offsets between machines.',
        ParamRange(0.0, 10.0),
    ),
    # --- input handling ---
    ParamSpec(
        'twist_scale_linear',
        DOUBLE,
        1.0,
        'Factor applied to the commanded linear velocity [1] (1 m/s in -> this many m/s).',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'twist_scale_angular',
        DOUBLE,
        1.0,
        'Factor applied to the commanded angular velocity [1].',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'max_linear_speed',
        DOUBLE,
        5.0,
        'Absurd-magnitude threshold on an incoming linear velocity norm [m/s]: larger '
        'commands are rejected (not scaled), since they are unit mix-ups or garbage. '
        "Default 5 m/s is ten times teleop_twist_keyboard's default speed.",
        ParamRange(1e-3, 1e3),
    ),
    ParamSpec(
        'max_angular_speed',
        DOUBLE,
        10.0,
        'Absurd-magnitude threshold on an incoming angular velocity norm [rad/s]. '
        "Default 10 rad/s is ten times teleop_twist_keyboard's default turn rate.",
        ParamRange(1e-3, 1e3),
    ),
    # --- joint limits ---
    ParamSpec(
        'velocity_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint speed limits [rad/s or m/s], in joint_names order; they can only '
        "tighten the URDF's limit velocity attribute (the smaller of the two is used). "
        "Empty: the URDF's. All joint speeds are scaled by one common factor to respect "
        'them, so the tool keeps its direction.',
    ),
    ParamSpec(
        'velocity_limit_scale',
        DOUBLE,
        1.0,
        'Fraction of the velocity limits actually used [1], e.g. 0.5 for a first test on '
        'hardware.',
        ParamRange(1e-3, 1.0),
    ),
    ParamSpec(
        'position_margin',
        DOUBLE,
        0.02,
        'Band inside each position limit [rad or m] in which a joint may only move away '
        'from the limit; approaching it, joints are slowed so that they cannot enter the '
        'band within one cycle, counting the commands sent since the joint state was '
        'measured. Default 0.02: more than one cycle of travel at 3 rad/s and 250 Hz '
        '(0.012 rad).',
        ParamRange(0.0, 1.0),
    ),
    # --- output ---
    ParamSpec(
        'diagnostics_period',
        DOUBLE,
        1.0,
        'Period of /diagnostics [s]. Default 1 s, the rate diagnostic_aggregator and '
        'rqt_robot_monitor expect; per-cycle numbers are on ~/filter_state.',
        ParamRange(0.01, 60.0),
    ),
)

SPEC_BY_NAME: dict[str, ParamSpec] = {s.name: s for s in SPECS}

#: parameters whose change needs a restart (the model and the joint order)
READ_ONLY: frozenset[str] = frozenset(s.name for s in SPECS if s.read_only)


def defaults() -> dict[str, Any]:
    """Name -> default value (a fresh copy: lists may be mutated by the caller)."""
    return {s.name: (list(s.default) if isinstance(s.default, list) else s.default) for s in SPECS}


# ------------------------------------------------------------------ per-field checks


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _type_reason(spec: ParamSpec, value) -> str | None:
    """Why ``value`` does not fit ``spec.type`` (an integer fits a double), else None."""
    ok = {
        BOOL: lambda v: isinstance(v, bool),
        INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
        DOUBLE: _is_number,
        STRING: lambda v: isinstance(v, str),
        DOUBLE_ARRAY: lambda v: isinstance(v, (list, tuple)) and all(_is_number(x) for x in v),
        STRING_ARRAY: lambda v: (
            isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v)
        ),
    }[spec.type](value)
    if ok:
        return None
    return f'{spec.name}={value!r} must be of type {spec.type}'


def _field_reasons(spec: ParamSpec, value) -> list[str]:
    reason = _type_reason(spec, value)
    if reason:
        return [reason]
    reasons = []
    if spec.type in (DOUBLE, INTEGER):
        v = float(value)
        if not math.isfinite(v):
            reasons.append(f'{spec.name}={value!r} must be finite')
        elif spec.range is not None and not spec.range.min <= v <= spec.range.max:
            reasons.append(
                f'{spec.name}={value!r} is outside [{spec.range.min:g}, {spec.range.max:g}]'
            )
    if spec.choices is not None and value not in spec.choices:
        reasons.append(f'{spec.name}={value!r} is not one of {", ".join(spec.choices)}')
    return reasons


# ------------------------------------------------------------------ the whole set


def _cross_field_reasons(v: Mapping[str, Any]) -> list[str]:
    """Rules that involve several parameters; ``v`` has passed the per-field checks."""
    reasons = []
    if not v['robot_description'].strip() and not v['robot_model'].strip():
        reasons.append(
            'robot_description and robot_model are both empty: give the URDF '
            'text in robot_description or a model name / URDF path in robot_model'
        )
    if v['base_frame'] and v['base_frame'] == v['tip_frame']:
        reasons.append(
            f'tip_frame={v["tip_frame"]!r} equals base_frame: choose a tip link '
            'further along the chain'
        )
    names = list(v['joint_names'])
    dups = sorted({nm for nm in names if names.count(nm) > 1})
    if dups:
        reasons.append(f'joint_names={names} repeat {dups}: list each joint once')
    if any(not nm.strip() for nm in names):
        reasons.append(f'joint_names={names} contains an empty name')
    try:
        TaskSpace.parse(v['task_axes'], float(v['characteristic_length']))
    except ConfigError as exc:
        reasons.append(f'task_axes={v["task_axes"]!r}: {exc}')
    bad_limits = [x for x in v['velocity_limits'] if not (float(x) > 0.0)]
    if bad_limits:
        reasons.append(
            f'velocity_limits={list(v["velocity_limits"])} must all be > 0 '
            f'(got {bad_limits}); leave it empty to use the URDF limits'
        )
    if (
        v['damping_law'] == 'joint_speed'
        and v['formulation'] not in ('pseudoinverse', 'constant')
        and v['lambda_max'] > 0.0
    ):
        needed = lambda_max_from_qdot_max(float(v['qdot_max']))
        if v['lambda_max'] < needed:
            reasons.append(
                f'lambda_max={v["lambda_max"]:g} is below 1/(2*qdot_max)={needed:g} (eq. 10): '
                f'the joint-speed bound qdot_max={v["qdot_max"]:g} would not hold near a '
                f'singularity; raise lambda_max to >= {needed:g} or set 0 to derive it'
            )
    if v['estimator'] != 'ritz' and v['singular_directions'] != 1:
        reasons.append(
            f"estimator={v['estimator']!r} (eq. 25) estimates one direction only, but "
            f"singular_directions={v['singular_directions']}: set singular_directions to 1 "
            "or estimator to ritz"
        )
    period = 1.0 / float(v['rate_hz'])
    for name in ('command_timeout', 'joint_state_timeout'):
        if v[name] <= period:
            reasons.append(
                f'{name}={v[name]:g} s must exceed one loop period 1/rate_hz='
                f'{period:g} s, or every input looks stale between two cycles; '
                f'raise {name} or rate_hz'
            )
    if v['stamp_max_age'] > v['command_timeout']:
        reasons.append(
            f'stamp_max_age={v["stamp_max_age"]:g} s exceeds command_timeout='
            f'{v["command_timeout"]:g} s: a command already older than the '
            'timeout would be accepted; lower stamp_max_age'
        )
    return reasons


def validate(values: Mapping[str, Any]) -> list[str]:
    """
    Reasons why ``values`` is not a usable parameter set (empty list: it is).

    Names absent from ``values`` take their default, so a partial update can be checked by
    passing the current set updated with the new values. Unknown names, wrong types, values
    outside their range or choices, and the cross-field rules each give one reason that
    names the parameter and its value.
    """
    reasons = [f'unknown parameter {name!r}' for name in values if name not in SPEC_BY_NAME]
    merged = {**defaults(), **{k: x for k, x in values.items() if k in SPEC_BY_NAME}}
    for spec in SPECS:
        reasons += _field_reasons(spec, merged[spec.name])
    if reasons:  # cross-field rules assume well-typed fields
        return reasons
    return _cross_field_reasons(merged)


def _complete(values: Mapping[str, Any]) -> dict[str, Any]:
    reasons = validate(values)
    if reasons:
        raise ConfigError('; '.join(reasons))
    return {**defaults(), **values}


def solver_config(values: Mapping[str, Any]) -> SolverConfig:
    """The :class:`SolverConfig` of a parameter set (0 -> None for the derived caps)."""
    v = _complete(values)
    return SolverConfig(
        formulation=v['formulation'],
        damping_law=v['damping_law'],
        qdot_max=float(v['qdot_max']),
        lambda_max=float(v['lambda_max']) or None,
        alpha_law=v['alpha_law'],
        alpha_max=float(v['alpha_max']) or None,
        residual_max=float(v['residual_max']),
        kappa_max=float(v['kappa_max']),
        estimator=v['estimator'],
        directions=int(v['singular_directions']),
        same_cycle_correction=bool(v['same_cycle_correction']),
    ).validate()


def build_config(values: Mapping[str, Any], n: int):
    """
    The core's :class:`ControllerConfig` for an arm of ``n`` joints.

    Raises ConfigError whose message lists every reason (the same reasons as
    :func:`validate`, plus those that need ``n``: more task axes than joints, a
    ``velocity_limits`` list of the wrong length, and any rule of ``ControllerConfig.validate``).
    """
    v = _complete(values)
    task = TaskSpace.parse(v['task_axes'], float(v['characteristic_length']))
    task.validate_for(n)
    limits = [float(x) for x in v['velocity_limits']]
    if limits and len(limits) != n:
        raise ConfigError(
            f'velocity_limits has {len(limits)} entries but the arm has {n} '
            'joints: give one limit per joint in joint_names order, or none'
        )
    config = ControllerConfig(
        solver=solver_config(v),
        task=task,
        twist_scale_linear=float(v['twist_scale_linear']),
        twist_scale_angular=float(v['twist_scale_angular']),
        velocity_limits=tuple(limits) if limits else None,
        velocity_limit_scale=float(v['velocity_limit_scale']),
        position_margin=float(v['position_margin']),
        max_linear_speed=float(v['max_linear_speed']),
        max_angular_speed=float(v['max_angular_speed']),
    )
    config.validate(n)
    return config


def model_source(values: Mapping[str, Any]) -> str:
    """What ``ArmKinematics.load`` reads: the URDF text if given, else robot_model."""
    v = {**defaults(), **values}
    return v['robot_description'] if v['robot_description'].strip() else v['robot_model']


def load_kinematics(values: Mapping[str, Any]):
    """
    The arm model named by a parameter set (empty frames / joint_names -> the URDF's).

    Raises ModelError (bad or missing URDF, unknown frame or joint) with a message that
    names the parameter to fix.
    """
    from singular_filter.core.errors import ModelError
    from singular_filter.core.kinematics import ArmKinematics

    v = {**defaults(), **values}
    source = model_source(v)
    origin = 'robot_description' if v['robot_description'].strip() else 'robot_model'
    try:
        return ArmKinematics.load(
            source,
            base_frame=v['base_frame'] or None,
            tip_frame=v['tip_frame'] or None,
            joint_names=list(v['joint_names']) or None,
        )
    except ModelError as exc:
        raise ModelError(f'{origin} / base_frame / tip_frame / joint_names: {exc}') from None


def coerce(spec: ParamSpec, value):
    """``value`` in the Python type the spec promises (int -> float for doubles)."""
    if spec.type == DOUBLE and _is_number(value):
        return float(value)
    if spec.type == DOUBLE_ARRAY:
        return [float(x) for x in value]
    if spec.type == STRING_ARRAY:
        return [str(x) for x in value]
    return value
