"""
Per-joint velocity, acceleration and jerk limits read from a ``joint_limits`` YAML file.

The format is the one MoveIt configs and ros2_control already use::

    joint_limits:
      <joint>:
        has_velocity_limits: true
        max_velocity: 2.175          # rad/s (m/s)
        has_acceleration_limits: true
        max_acceleration: 15.0       # rad/s^2
        has_jerk_limits: true
        max_jerk: 7500.0             # rad/s^3

at the top level, under ``robot_description_planning:`` (MoveIt's parameter namespace), or in
a ROS parameters file under ``<node>: ros__parameters:`` (either of the two). As in
ros2_control, a ``max_*`` counts only together with its ``has_*: true``; a ``max_*`` without
it is recorded in :attr:`FileLimits.ignored`. Other keys (``has_position_limits``,
``min_position``, ``max_effort``, ...) are allowed and ignored: position limits come from the
URDF. A joint the file does not name gets nan: no limit from the file.

Every error is a :class:`~singular_filter.core.errors.ConfigError` of one line naming the file
and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Sequence

import numpy as np
from singular_filter.core.errors import ConfigError
import yaml

#: quantity -> (has_* key, max_* key), in the order of the FileLimits fields
QUANTITIES = {
    'velocity': ('has_velocity_limits', 'max_velocity'),
    'acceleration': ('has_acceleration_limits', 'max_acceleration'),
    'jerk': ('has_jerk_limits', 'max_jerk'),
}


@dataclass(frozen=True)
class FileLimits:
    """
    The limits a file gives, per joint in the arm's order; nan where it gives none.

    ``velocity`` [rad/s], ``acceleration`` [rad/s^2], ``jerk`` [rad/s^3] (m for prismatic
    joints); ``source``: the file path or ``'<text>'``; ``ignored``: one line per ``max_*`` the
    file gives without its ``has_*: true``.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    source: str
    ignored: tuple[str, ...]


def _find_joint_limits(doc: Any, source: str) -> tuple[str, Any]:
    """Return (where, mapping) of the one ``joint_limits`` entry of the document."""
    if not isinstance(doc, dict):
        raise ConfigError(
            f'{source}: no joint_limits mapping (the file holds {type(doc).__name__}, '
            'expected a YAML mapping with a joint_limits key)'
        )
    found: list[tuple[str, Any]] = []

    def look(where: str, node: Any) -> None:
        if not isinstance(node, dict):
            return
        if 'joint_limits' in node:
            found.append((f'{where}joint_limits', node['joint_limits']))
        planning = node.get('robot_description_planning')
        if isinstance(planning, dict) and 'joint_limits' in planning:
            found.append((f'{where}robot_description_planning.joint_limits',
                          planning['joint_limits']))  # fmt: skip

    look('', doc)
    for name, value in doc.items():
        if isinstance(value, dict) and isinstance(value.get('ros__parameters'), dict):
            look(f'{name}.ros__parameters.', value['ros__parameters'])
    if not found:
        raise ConfigError(
            f'{source}: no joint_limits mapping (looked at the top level, under '
            'robot_description_planning and under <node>: ros__parameters)'
        )
    if len(found) > 1:
        raise ConfigError(
            f'{source}: {len(found)} joint_limits mappings ({", ".join(w for w, _ in found)}); '
            'keep one'
        )
    where, mapping = found[0]
    if not isinstance(mapping, dict):
        raise ConfigError(
            f'{source}: {where} must be a mapping joint -> limits, got {mapping!r}'
        )
    return where, mapping


def _positive_max(value: Any, key: str) -> float:
    """Return ``value`` as a finite positive float, or raise ConfigError naming ``key``."""
    number = value if isinstance(value, (int, float)) and not isinstance(value, bool) else None
    if number is None or not (math.isfinite(number) and number > 0.0):
        raise ConfigError(f'{key} must be a finite number > 0, got {value!r}')
    return float(number)


def parse_joint_limits(
    text: str, joint_names: Sequence[str], source: str = '<text>'
) -> FileLimits:
    """
    Read the limits of the arm's ``joint_names`` from the YAML ``text``.

    Raises ConfigError for bad YAML, no (or more than one) ``joint_limits`` mapping, a joint
    the arm does not have, a non-bool ``has_*``, or a ``has_*: true`` without a finite
    positive ``max_*``.
    """
    names = list(joint_names)
    index = {name: i for i, name in enumerate(names)}
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        reason = ' '.join(str(exc).split())
        raise ConfigError(f'{source}: not valid YAML: {reason}') from exc
    where, mapping = _find_joint_limits(doc, source)
    limits = {q: np.full(len(names), np.nan) for q in QUANTITIES}
    ignored: list[str] = []
    for joint, entry in mapping.items():
        key = f'{source}: {where}.{joint}'
        if joint not in index:
            raise ConfigError(f'{key}: the arm has no joint {joint!r} (its joints: {names})')
        if not isinstance(entry, dict):
            raise ConfigError(f'{key} must be a mapping of limits, got {entry!r}')
        for quantity, (has_key, max_key) in QUANTITIES.items():
            has = entry.get(has_key, False)
            if not isinstance(has, bool):
                raise ConfigError(f'{key}.{has_key} must be true or false, got {has!r}')
            if has:
                try:
                    limits[quantity][index[joint]] = _positive_max(entry.get(max_key), max_key)
                except ConfigError as exc:
                    raise ConfigError(f'{key}.{exc} (since {has_key} is true)') from None
            elif max_key in entry:
                ignored.append(f'{joint}: {max_key} without {has_key}: true')
    return FileLimits(**limits, source=source, ignored=tuple(ignored))


def read_joint_limits(path: str, joint_names: Sequence[str]) -> FileLimits:
    """Read the limits file at ``path``; see :func:`parse_joint_limits`."""
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ConfigError(f'cannot read the limits file {path}: {reason}') from exc
    return parse_joint_limits(text, joint_names, source=str(path))
