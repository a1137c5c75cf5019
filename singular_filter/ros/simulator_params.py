"""
The simulator node's parameters, through the same schema as the filter's.

The robot parameters are the filter's own (:data:`~.robot_params.ROBOT_SPECS`), so both
nodes agree on the model and the joint order when given the same params file, except that
``robot_model`` defaults to ``puma560`` here: a simulator is a stand-in robot, and it
publishes the URDF it simulates on ``robot_description`` for a filter given none. All of them
are read at start-up.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from singular_filter.ros.param_schema import (
    by_name,
    check_fields,
    defaults,
    DOUBLE,
    DOUBLE_ARRAY,
    ParamRange,
    ParamSpec,
)
from singular_filter.ros.robot_params import robot_reasons, ROBOT_SPECS

_ROBOT_SPECS = tuple(
    dataclasses.replace(
        s,
        default='puma560',
        description='Built-in model name (puma560, planar_2link) or a URDF file path; used '
        'only when robot_description is empty. Default puma560: a stand-in robot, so the '
        'simulator runs out of the box.',
    )
    if s.name == 'robot_model'
    else s
    for s in ROBOT_SPECS
)

SPECS: tuple[ParamSpec, ...] = _ROBOT_SPECS + (
    ParamSpec(
        'initial_positions',
        DOUBLE_ARRAY,
        [],
        'Initial joint positions [rad or m], in joint_names order. Not given: the built-in '
        "model's home pose (singular_filter.core.models.HOME_POSES), else for a URDF the "
        'middle of the joint ranges if it lies outside the damping zone, or a pose searched '
        'outwards from there until sigma_min is twice the zone edge '
        '(singular_filter.core.start_pose; logged); the parameter then holds the pose used.',
        read_only=True,
        derived=True,
    ),
    ParamSpec(
        'rate_hz',
        DOUBLE,
        250.0,
        'joint_states publication rate [Hz]; the integration is exact at any rate. Default '
        "250, the filter's default loop rate.",
        ParamRange(1.0, 2000.0),
        read_only=True,
    ),
    ParamSpec(
        'command_timeout',
        DOUBLE,
        0.1,
        'The joints stop when no valid command arrived for this long [s]. Default 0.1: a '
        'real velocity controller holds its last command forever, this simulator does not, '
        'so a filter that died stops the simulated arm.',
        ParamRange(1e-3, 10.0),
        read_only=True,
    ),
)

SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)


def validate(values: Mapping[str, Any]) -> list[str]:
    """Give the reasons why ``values`` is not a usable simulator set (empty list: it is)."""
    reasons = check_fields(SPECS, values)
    if reasons:
        return reasons
    return robot_reasons({**defaults(SPECS), **values})
