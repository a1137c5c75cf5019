"""
Checking a set of filter-node parameter values, and turning it into the core's configuration.

:func:`validate` gives every reason a set is unusable (per-field and cross-field) in one
place, so a rejected ``ros2 param set`` names all of them and leaves the old set in force;
:func:`build_config` gives the :class:`~singular_filter.core.controller.ControllerConfig`
for an arm, after :func:`resolve` has replaced the "derive" zeros of
``max_joint_speed_ratio`` and ``characteristic_length`` by the values
:func:`~singular_filter.core.presets.derive_arm_defaults` computes from that arm.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Mapping, NamedTuple

import numpy as np
from singular_filter.core.command_stream import StreamSettings
from singular_filter.core.controller import ControllerConfig
from singular_filter.core.damping import lambda_max_from_qdot_max
from singular_filter.core.errors import ConfigError
from singular_filter.core.joint_limits_file import FileLimits
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limits import tightened_velocity_limits
from singular_filter.core.presets import ArmDefaults, derive_arm_defaults
from singular_filter.core.solver import SolverConfig
from singular_filter.core.task_space import TaskSpace
from singular_filter.ros import stream_config
from singular_filter.ros.filter_params import DERIVE, SPECS
from singular_filter.ros.param_schema import check_fields, defaults
from singular_filter.ros.robot_params import robot_reasons


def _lambda_reasons(v: Mapping[str, Any]) -> list[str]:
    """Eq. 10's rule: lambda_max, when given, must be enough for the bound in force."""
    if (
        v['damping_law'] != 'joint_speed'
        or v['formulation'] in ('pseudoinverse', 'constant')
        or not v['lambda_max'] > 0.0
    ):
        return []
    ratio = float(v['max_joint_speed_ratio'])
    needed = lambda_max_from_qdot_max(ratio)
    if v['lambda_max'] >= needed:
        return []
    return [
        f'lambda_max={v["lambda_max"]:g} is below 1/(2*max_joint_speed_ratio)='
        f'{needed:g} (eq. 10): the joint-speed bound max_joint_speed_ratio={ratio:g} '
        f'would not hold near a singularity; raise lambda_max to >= {needed:g} or '
        'set 0 to derive it'
    ]


def _own_rules(v: Mapping[str, Any]) -> list[str]:
    """Rules beyond the type and range that one parameter alone breaks, or read-only ones."""
    reasons = robot_reasons(v)
    for name, low in (('max_joint_speed_ratio', 1e-2), ('characteristic_length', 1e-3)):
        if v[name] != DERIVE and v[name] < low:
            reasons.append(f'{name}={v[name]:g} must be 0 (derive from the arm) or >= {low:g}')
    try:
        TaskSpace.parse(v['task_axes'], float(v['characteristic_length'] or 1.0))
    except ConfigError as exc:
        reasons.append(f'task_axes={v["task_axes"]!r}: {exc}')
    bad_limits = [x for x in v['velocity_limits'] if not (float(x) > 0.0)]
    if bad_limits:
        reasons.append(
            f'velocity_limits={list(v["velocity_limits"])} must all be > 0 '
            f"(got {bad_limits}); leave it out to use the URDF's limits"
        )
    return reasons


def order_dependent_reasons(values: Mapping[str, Any]) -> list[str]:
    """
    Give the reasons of the rules between parameters that may each be changed at runtime.

    A set that breaks only these can be a step on the way to a good one: ``ros2 param load``
    sets a dump's parameters one at a time, in the file's (alphabetical) order, so e.g.
    ``estimator: norm`` arrives while ``singular_directions`` is still 2. ``values`` must
    have passed the other checks of :func:`validate`.
    """
    v = {**defaults(SPECS), **values}
    reasons = []
    if v['max_joint_speed_ratio'] != DERIVE:
        reasons += _lambda_reasons(v)
    if v['estimator'] != 'ritz' and v['singular_directions'] != 1:
        reasons.append(
            f'estimator={v["estimator"]!r} (eq. 25) estimates one direction only, but '
            f'singular_directions={v["singular_directions"]}: set singular_directions to 1 '
            'or estimator to ritz'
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


def canonical_task_axes(text: str) -> str | None:
    """Return ``task_axes`` in its one spelling ("vx,wz": commas, base order), None if bad."""
    try:
        return ','.join(TaskSpace.parse(text, 1.0).axes)
    except ConfigError:
        return None


def validate(values: Mapping[str, Any]) -> list[str]:
    """
    Give the reasons why ``values`` is not a usable parameter set (empty list: it is).

    Names absent from ``values`` take their default, so a partial update can be checked by
    passing the current set updated with the new values. Unknown names, wrong types, values
    outside their range or choices, and the cross-field rules each give one reason that
    names the parameter and its value.
    """
    reasons = check_fields(SPECS, values)
    if reasons:  # cross-field rules assume well-typed fields
        return reasons
    v = {**defaults(SPECS), **values}
    return _own_rules(v) + order_dependent_reasons(v)


def arm_reasons(values: Mapping[str, Any], kinematics: ArmKinematics) -> list[str]:
    """
    Give the reasons why a set that passed :func:`validate` does not suit the arm.

    More task axes than joints, a ``velocity_limits`` list of the wrong length, or one above
    the URDF's limits.
    """
    v = {**defaults(SPECS), **values}
    n = kinematics.n
    reasons = []
    try:
        TaskSpace.parse(v['task_axes'], 1.0).validate_for(n)
    except ConfigError as exc:
        reasons.append(str(exc))
    limits = [float(x) for x in v['velocity_limits']]
    if limits and len(limits) != n:
        reasons.append(
            f'velocity_limits has {len(limits)} entries but the arm has {n} '
            'joints: give one limit per joint in joint_names order, or none'
        )
    elif limits:
        # refused here, in the on-set check, not later in the core where it could only raise
        try:
            tightened_velocity_limits(kinematics.velocity_limits, limits, kinematics.joint_names)
        except ConfigError as exc:
            reasons.append(str(exc))
    return reasons


def _complete(values: Mapping[str, Any]) -> dict[str, Any]:
    reasons = validate(values)
    if reasons:
        raise ConfigError('; '.join(reasons))
    return {**defaults(SPECS), **values}


@lru_cache(maxsize=16)
def _arm_defaults(
    kinematics: ArmKinematics, axes: tuple[str, ...], share: float, length: float | None
) -> ArmDefaults:
    # 2000 poses, 43-61 ms for the PUMA: cached, so a parameter change that keeps these is free
    return derive_arm_defaults(kinematics, axes, share, characteristic_length=length)


def arm_defaults(values: Mapping[str, Any], kinematics: ArmKinematics) -> ArmDefaults:
    """Return the settings derived from the arm for a parameter set (axes, zone share, L)."""
    v = {**defaults(SPECS), **values}
    axes = TaskSpace.parse(v['task_axes'], 1.0).axes
    length = float(v['characteristic_length']) or None
    return _arm_defaults(kinematics, axes, float(v['damping_zone_share']), length)


def resolve(values: Mapping[str, Any], kinematics: ArmKinematics) -> dict[str, Any]:
    """
    Return the values in force: 0 ("derive") replaced by what the arm gives.

    ``characteristic_length`` 0 becomes the arm's reach; ``max_joint_speed_ratio`` 0 becomes
    1/sigma_z, sigma_z the ``damping_zone_share`` quantile of sigma_min over poses drawn
    within the joint limits (with the given or derived L). Raises ConfigError from
    :func:`validate`, and for a given lambda_max too small for the derived bound.
    """
    v = _complete(values)
    if v['max_joint_speed_ratio'] == DERIVE or v['characteristic_length'] == DERIVE:
        derived = arm_defaults(v, kinematics)
        if v['characteristic_length'] == DERIVE:
            v['characteristic_length'] = derived.characteristic_length
        if v['max_joint_speed_ratio'] == DERIVE:
            v['max_joint_speed_ratio'] = derived.qdot_max
            reasons = _lambda_reasons(v)
            if reasons:
                raise ConfigError('; '.join(reasons) + ' (the bound derived from the arm)')
    return v


def solver_config(values: Mapping[str, Any]) -> SolverConfig:
    """
    Return the :class:`SolverConfig` of a resolved parameter set (0 -> None for the caps).

    ``max_joint_speed_ratio`` must be resolved (not 0): see :func:`resolve`.
    """
    v = _complete(values)
    if v['max_joint_speed_ratio'] == DERIVE:
        raise ConfigError('max_joint_speed_ratio=0 means "derive from the arm": resolve first')
    return _solver_config_of(v)


def _solver_config_of(v: Mapping[str, Any]) -> SolverConfig:
    """Return the SolverConfig of a complete, checked and resolved set (no second check)."""
    return SolverConfig(
        formulation=v['formulation'],
        damping_law=v['damping_law'],
        qdot_max=float(v['max_joint_speed_ratio']),
        lambda_max=float(v['lambda_max']) or None,
        alpha_law=v['alpha_law'],
        alpha_max=float(v['alpha_max']) or None,
        residual_max=float(v['residual_max']),
        kappa_max=float(v['kappa_max']),
        estimator=v['estimator'],
        directions=int(v['singular_directions']),
        same_cycle_correction=bool(v['same_cycle_correction']),
    ).validate()


def build_config(
    values: Mapping[str, Any], kinematics: ArmKinematics, file: FileLimits | None = None
) -> ControllerConfig:
    """
    Build the core's :class:`ControllerConfig` for an arm.

    Raises ConfigError whose message lists every reason (the same reasons as
    :func:`validate`, plus those that need the arm: more task axes than joints, a
    ``velocity_limits`` list of the wrong length or above the URDF's limits, and any rule of
    ``ControllerConfig.validate``). ``file``: the joint_limits file's limits, whose
    velocities tighten the others (ros.stream_config).
    """
    v = resolve(values, kinematics)
    n = kinematics.n
    reasons = arm_reasons(v, kinematics)
    if reasons:
        raise ConfigError('; '.join(reasons))
    task = TaskSpace.parse(v['task_axes'], float(v['characteristic_length']))
    limits = [float(x) for x in v['velocity_limits']]
    tightened = stream_config.file_velocity_limits(kinematics.velocity_limits, limits, file)
    if tightened is not None:  # the joint_limits file's velocities tighten the others
        limits = tightened.tolist()
    config = ControllerConfig(
        solver=_solver_config_of(v),
        task=task,
        twist_scale_linear=float(v['twist_scale_linear']),
        twist_scale_angular=float(v['twist_scale_angular']),
        velocity_limits=tuple(limits) if limits else None,
        velocity_limit_scale=float(v['velocity_limit_scale']),
        position_margin=float(v['position_margin']),
        max_linear_speed=float(v['linear_speed_reject_threshold']),
        max_angular_speed=float(v['angular_speed_reject_threshold']),
        posture={'auto': None, 'on': True, 'off': False}[v['posture']],
        posture_gain=float(v['posture_gain']),
        posture_max_speed=float(v['posture_max_speed']) or None,
        task_priority=v['task_priority'],
    )
    config.validate(n)
    return config


class Configs(NamedTuple):
    """Everything a parameter set configures: the filter, the command stream, their sources."""

    controller: ControllerConfig
    stream: StreamSettings
    limits: stream_config.LimitsInForce  # the acceleration and jerk limits in force
    file: FileLimits | None  # the joint_limits file's limits, None without one
    velocity: np.ndarray  # the velocity limits the default limits derive from (unscaled)


def build_configs(values: Mapping[str, Any], kinematics: ArmKinematics) -> Configs:
    """
    Build the controller's and the command stream's configuration (ConfigError: every reason).

    The joint_limits file is read once: its velocities tighten the controller's limits, its
    accelerations and jerks join the parameters' (ros.stream_config).
    """
    file = stream_config.read_file(values, kinematics.joint_names)
    config = build_config(values, kinematics, file)
    velocity = tightened_velocity_limits(
        kinematics.velocity_limits, config.velocity_limits, kinematics.joint_names
    )
    limits = stream_config.limits_in_force(values, kinematics, velocity, file)
    settings = stream_config.stream_settings(values, limits)
    return Configs(config, settings, limits, file, velocity)
