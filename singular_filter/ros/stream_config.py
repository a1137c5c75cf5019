"""
The command stream's limits in force, from the parameters, a joint_limits file and defaults.

Per joint and per quantity the tighter of the ``acceleration_limits`` / ``jerk_limits``
parameters and the ``joint_limits_file`` holds; where neither gives one, the default derived
from the velocity limit in force (core.command_stream.default_limits). A file's
``max_velocity`` tightens the velocity limits the same way (:func:`file_velocity_limits`).
The start-up line says which source each limit came from (:func:`describe`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from singular_filter.core.command_shaper import HOLD, INTERPOLATE
from singular_filter.core.command_stream import default_limits, StreamSettings
from singular_filter.core.errors import ConfigError
from singular_filter.core.joint_limits_file import FileLimits, read_joint_limits


@dataclass(frozen=True)
class LimitsInForce:
    """The acceleration and jerk limits in force (n,), and where each came from."""

    acceleration: np.ndarray
    jerk: np.ndarray  # inf where jerk limiting is off
    acceleration_source: tuple[str, ...]
    jerk_source: tuple[str, ...]
    # the jerk limits from their sources, also where limiting is off: what jerk_limits
    # declares, so a dump loads back the same limits whichever jerk_limiting it holds
    jerk_given: np.ndarray


def read_file(values: Mapping[str, Any], joint_names) -> FileLimits | None:
    """Return the joint_limits file's limits, None when no file is named (ConfigError)."""
    path = str(values.get('joint_limits_file', '')).strip()
    return read_joint_limits(path, joint_names) if path else None


def file_velocity_limits(rated, configured, file: FileLimits | None):
    """Return the velocity limits (n,) after the file's tighten them, or None if unchanged."""
    if file is None or np.isnan(file.velocity).all():
        return None
    base = np.asarray(configured if configured else rated, dtype=float)
    return np.fmin(base, file.velocity)


def _array(name: str, values: Mapping[str, Any], n: int) -> np.ndarray | None:
    given = [float(x) for x in values.get(name, [])]
    if not given:
        return None
    arr = np.asarray(given)
    if arr.shape != (n,):
        raise ConfigError(f'{name} has {arr.shape[0]} entries but the arm has {n} joints: give '
                          'one per joint in joint_names order, or none')
    if not (np.isfinite(arr) & (arr > 0.0)).all():
        raise ConfigError(f'{name} must all be finite and > 0, got {given}')
    return arr


def _tighter(param, file_values, default, file_name: str):
    n = default.shape[0]
    out, source = default.copy(), ['default'] * n
    for i in range(n):
        candidates = []
        if param is not None:
            candidates.append((param[i], 'parameter'))
        if file_values is not None and not np.isnan(file_values[i]):
            candidates.append((file_values[i], file_name))
        if candidates:
            out[i], source[i] = min(candidates)
    return out, tuple(source)


def limits_in_force(values: Mapping[str, Any], kinematics, velocity_limits,
                    file: FileLimits | None) -> LimitsInForce:
    """Return the acceleration and jerk limits in force (ConfigError on a bad set)."""
    n = kinematics.n
    acc_default, jerk_default = default_limits(velocity_limits)
    name = 'joint_limits_file'
    acc, acc_src = _tighter(_array('acceleration_limits', values, n),
                            None if file is None else file.acceleration, acc_default, name)
    given, jerk_src = _tighter(_array('jerk_limits', values, n),
                               None if file is None else file.jerk, jerk_default, name)
    jerk = given
    if not values.get('jerk_limiting', True):
        jerk, jerk_src = np.full(n, np.inf), ('off',) * n
    return LimitsInForce(acc, jerk, acc_src, jerk_src, given)


def sampling_of(interface: str) -> str:
    """Return how the driver of a command interface samples the stream."""
    return INTERPOLATE if interface == 'trajectory' else HOLD


def stream_settings(values: Mapping[str, Any], limits: LimitsInForce) -> StreamSettings:
    """Return the core's StreamSettings for a parameter set and its limits in force."""
    rate = float(values['rate_hz'])
    driver = float(values.get('driver_rate_hz', 0.0)) or rate
    interface = str(values.get('command_interface', 'velocity'))
    if interface == 'position' and driver > rate * (1.0 + 1e-9):
        raise ConfigError(
            f'command_interface position needs rate_hz = the driver rate ({driver:g} Hz): a '
            'position controller holding each message sees every step at once'
        )
    return StreamSettings(
        acceleration=tuple(limits.acceleration.tolist()),
        jerk=tuple(limits.jerk.tolist()),
        driver_period=1.0 / driver,
        sampling=sampling_of(interface),
        jitter_margin=float(values.get('driver_jitter_margin', 2.0)),
    )


def velocity_sources(rated, configured, file: FileLimits | None) -> tuple[str, ...]:
    """Return per joint where its velocity limit in force comes from (the tighter source)."""
    rated = np.asarray(rated, dtype=float)
    base = np.asarray(configured if configured else rated, dtype=float)
    out = []
    for i in range(rated.shape[0]):
        if file is not None and not np.isnan(file.velocity[i]) and file.velocity[i] < base[i]:
            out.append('joint_limits_file')
        else:
            out.append('URDF' if base[i] == rated[i] else 'velocity_limits')
    return tuple(out)


def describe(joint_names, limits: LimitsInForce, effective, velocity=None,
             velocity_source=None) -> str:
    """Return the start-up line: each joint's limits in force, their sources, what is used."""
    parts = []
    for i, name in enumerate(joint_names):
        jerk = 'off' if not np.isfinite(limits.jerk[i]) else f'{limits.jerk[i]:.4g}'
        speed = ('' if velocity is None else
                 f'{velocity[i]:.4g} rad/s ({velocity_source[i]}), ')
        parts.append(
            f'{name} {speed}{limits.acceleration[i]:.4g} rad/s^2 '
            f'({limits.acceleration_source[i]}), jerk {jerk} ({limits.jerk_source[i]}), '
            f'stream uses {effective[i]:.3g} rad/s^2'
        )
    return 'limits in force: ' + '; '.join(parts)
