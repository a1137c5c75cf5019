"""
The limits a simulated driver enforces, per joint, and where each comes from.

Sources, per joint and quantity: the URDF (velocity), a ``joint_limits`` file
(:mod:`~singular_filter.core.joint_limits_file`) and the simulator's own parameters
(acceleration, jerk). Where two give a limit, the tighter holds. Where none gives an
acceleration or jerk limit, a conservative default derived from the velocity limit v:

    acceleration  ACCELERATION_PER_VELOCITY * v = 2 v per s     (0 to full speed in 0.5 s)
    jerk          JERK_PER_VELOCITY * v = 1000 v per s^2        (500 x the acceleration:
                  Franka's ratio of jerk to acceleration limit on every joint)

Conservative: below every arm this package knows (a Franka allows 3.4-7.7 v per s and
1700-3800 v per s^2; UR's own MoveIt config sets 1.6 v per s), so a stream that passes the
defaults passes those arms' limits too, and a teleop ramp of 0.5 s still feels immediate. A
lower jerk would make a zero-order-hold stream crawl: each message's change is bounded by
j t^2 as well as by a t (core.command_shaper.StreamLimits.step_bounds). The filter node derives
its defaults by the same convention (core.command_stream.default_limits), so two nodes given
no limits agree; given the arm's limits file, each reads its own copy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from singular_filter.core.errors import ConfigError
from singular_filter.core.joint_limits_file import FileLimits

#: the limited quantities, in the order a driver checks them within one sample
QUANTITIES = ('velocity', 'acceleration', 'jerk')

ACCELERATION_PER_VELOCITY = 2.0  # 1/s
JERK_PER_VELOCITY = 1000.0  # 1/s^2


@dataclass(frozen=True)
class DriverLimits:
    """
    Per-joint limits a driver enforces, (n,) each, in the arm's joint order.

    ``velocity`` [rad/s], ``acceleration`` [rad/s^2], ``jerk`` [rad/s^3] (m for prismatic
    joints). Velocity and acceleration limits are finite and > 0; a jerk limit may be inf (that
    joint's jerk is not judged).
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.velocity)[0] if np.ndim(self.velocity) == 1 else 0
        for name in QUANTITIES:
            value = np.array(getattr(self, name), dtype=float)
            finite_needed = name != 'jerk'
            bad = ~(value > 0.0) | (np.isinf(value) if finite_needed else np.isnan(value))
            if value.shape != (n,) or n == 0 or np.any(bad):
                raise ConfigError(
                    f'{name} limits must be {n or "a non-empty list of"} numbers > 0'
                    f'{"" if finite_needed else " (inf: not judged)"}, got {value.tolist()}'
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Return the number of joints."""
        return self.velocity.shape[0]


@dataclass(frozen=True)
class ResolvedLimits:
    """The limits in force and, per quantity, the source of each joint's limit."""

    limits: DriverLimits
    sources: dict[str, tuple[str, ...]]

    def describe(self, joint_names) -> str:
        """Return one line: per joint, each limit in force and its source."""
        units = ('rad/s', 'rad/s^2', 'rad/s^3')
        parts = []
        for i, name in enumerate(joint_names):
            values = ', '.join(
                f'{getattr(self.limits, q)[i]:.6g} {u} ({self.sources[q][i]})'
                for q, u in zip(QUANTITIES, units)
            )
            parts.append(f'{name}: {values}')
        return '; '.join(parts)


def _tighter(candidates: list[tuple[np.ndarray, str]], n: int):
    """Return per joint the smallest finite candidate (nan if none) and its source."""
    value, source = np.full(n, np.nan), [''] * n
    for limit, name in candidates:
        for i in range(n):
            if np.isfinite(limit[i]) and not (value[i] <= limit[i]):
                value[i], source[i] = limit[i], name
    return value, source


def resolve_driver_limits(
    urdf_velocity,
    file: FileLimits | None = None,
    acceleration=None,
    jerk=None,
) -> ResolvedLimits:
    """
    Combine the sources into the limits in force (the tighter where two give one).

    ``urdf_velocity`` (n,): inf where the URDF gives none; ``file``: a limits file's, or
    None; ``acceleration``/``jerk``: the parameters' (n,) or None (not given). ConfigError
    for a parameter of the wrong length or not > 0, or a joint with no velocity limit from
    any source (no acceleration default can be derived from it).
    """
    v_urdf = np.array(urdf_velocity, dtype=float)
    n = v_urdf.shape[0]
    given = {}
    for name, value in (('acceleration_limits', acceleration), ('jerk_limits', jerk)):
        if value is None:
            continue
        arr = np.array(value, dtype=float)
        if arr.shape != (n,) or not np.all(arr > 0) or not np.all(np.isfinite(arr)):
            raise ConfigError(
                f'{name} must be {n} finite numbers > 0 (one per joint), got {arr.tolist()}'
            )
        given[name] = arr
    file_name = file.source if file is not None else ''
    velocity, v_src = _tighter(
        [(v_urdf, 'URDF')] + ([(file.velocity, file_name)] if file is not None else []), n
    )
    missing = np.flatnonzero(np.isnan(velocity))
    if missing.size:
        raise ConfigError(
            f'joints {missing.tolist()} have no velocity limit (URDF or limits file), so no '
            'acceleration limit can be derived for them: give the simulator a '
            'joint_limits_file with max_velocity, or acceleration_limits and jerk_limits'
        )
    limits, sources = {'velocity': velocity}, {'velocity': tuple(v_src)}
    for quantity, param, per_velocity in (
        ('acceleration', 'acceleration_limits', ACCELERATION_PER_VELOCITY),
        ('jerk', 'jerk_limits', JERK_PER_VELOCITY),
    ):
        candidates = [(given[param], param)] if param in given else []
        if file is not None:
            candidates.append((getattr(file, quantity), file_name))
        value, src = _tighter(candidates, n)
        default = np.isnan(value)
        value[default] = per_velocity * velocity[default]
        for i in np.flatnonzero(default):
            src[i] = f'default {per_velocity:g} x velocity'
        limits[quantity], sources[quantity] = value, tuple(src)
    return ResolvedLimits(DriverLimits(**limits), sources)
