"""
The parameter schema: one :class:`ParamSpec` per parameter, and the per-field checks.

Both nodes declare their parameters from tables of specs (:mod:`.filter_params`,
:mod:`.simulator_params`): type, default, units, range, read-only flag and allowed strings are
written once, and :mod:`.declare` turns them into ``ParameterDescriptor`` objects. This module
never imports ROS, so the tables can be checked and documented without it.

Conventions. Lengths in m, angles in rad, times in s, rates in Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping, NamedTuple

# Parameter types, named after rcl_interfaces/ParameterType.
BOOL = 'bool'
INTEGER = 'integer'
DOUBLE = 'double'
STRING = 'string'
DOUBLE_ARRAY = 'double_array'
STRING_ARRAY = 'string_array'


class ParamRange(NamedTuple):
    """Inclusive range ``[low, high]``; ``step`` 0 means continuous (ROS descriptor semantics)."""

    low: float
    high: float
    step: float = 0.0


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter.

    ``kind`` is one of the type constants above; ``description`` gives the units and the
    reason for the default; ``bounds`` is an inclusive range; ``read_only`` parameters need a
    restart; ``choices`` lists the allowed strings. ``derived`` marks a parameter whose default is
    computed at start-up from the robot model (joint names, URDF limits): its ``default`` is
    only a placeholder, and the node declares it with the computed value, so that
    ``ros2 param dump`` shows what is really in force and loads back unchanged.
    """

    name: str
    kind: str
    default: Any
    description: str
    bounds: ParamRange | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None
    derived: bool = False


def by_name(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """Name -> spec."""
    return {s.name: s for s in specs}


def defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Name -> default value (a fresh copy: lists may be mutated by the caller)."""
    return {s.name: (list(s.default) if isinstance(s.default, list) else s.default) for s in specs}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


_TYPE_CHECKS = {
    BOOL: lambda v: isinstance(v, bool),
    INTEGER: lambda v: isinstance(v, int) and not isinstance(v, bool),
    DOUBLE: _is_number,
    STRING: lambda v: isinstance(v, str),
    DOUBLE_ARRAY: lambda v: isinstance(v, (list, tuple)) and all(_is_number(x) for x in v),
    STRING_ARRAY: lambda v: isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v),
}


def field_reasons(spec: ParamSpec, value) -> list[str]:
    """Why ``value`` does not fit ``spec`` (type, finite in range, choices); empty if it fits."""
    if not _TYPE_CHECKS[spec.kind](value):
        return [f'{spec.name}={value!r} must be of type {spec.kind}']
    reasons = []
    if spec.kind in (DOUBLE, INTEGER):
        v = float(value)
        if not math.isfinite(v):
            reasons.append(f'{spec.name}={value!r} must be finite')
        elif spec.bounds is not None and not spec.bounds.low <= v <= spec.bounds.high:
            reasons.append(
                f'{spec.name}={value!r} is outside [{spec.bounds.low:g}, {spec.bounds.high:g}]'
            )
    if spec.choices is not None and value not in spec.choices:
        reasons.append(f'{spec.name}={value!r} is not one of {", ".join(spec.choices)}')
    return reasons


def check_fields(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> list[str]:
    """
    Per-field reasons against a table; names absent from ``values`` take their default.

    Unknown names give one reason each, as does every field that fails :func:`field_reasons`.
    """
    table = by_name(specs)
    reasons = [f'unknown parameter {name!r}' for name in values if name not in table]
    merged = {**defaults(table.values()), **{k: x for k, x in values.items() if k in table}}
    for spec in table.values():
        reasons += field_reasons(spec, merged[spec.name])
    return reasons


def coerce(spec: ParamSpec, value):
    """
    Return ``value`` in the Python type the spec promises (int -> float for doubles).

    A value of the wrong type is returned unchanged, for :func:`field_reasons` to report.
    """
    if not _TYPE_CHECKS[spec.kind](value):
        return value
    if spec.kind == DOUBLE and _is_number(value):
        return float(value)
    if spec.kind == DOUBLE_ARRAY:
        return [float(x) for x in value]
    if spec.kind == STRING_ARRAY:
        return [str(x) for x in value]
    return value
