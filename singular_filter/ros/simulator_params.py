"""
The simulator node's parameters, through the same schema as the filter's.

The robot parameters are the filter's own (:data:`~.robot_params.ROBOT_SPECS`), so both
nodes agree on the model and the joint order when given the same params file, except that
``robot_model`` defaults to ``puma560`` here: a simulator is a stand-in robot, and it
publishes the URDF it simulates on ``robot_description`` for a filter given none. All of them
are read at start-up.

The driver's limits (``joint_limits_file``, ``acceleration_limits``, ``jerk_limits``) are the
simulator's own, never read from the filter's parameters, so that a wrong limit in the filter
shows up as a fault here.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from singular_filter.core.driver_model import INTERFACES, MODES as DRIVER_MODES
from singular_filter.ros.param_schema import (
    by_name,
    check_fields,
    defaults,
    DOUBLE,
    DOUBLE_ARRAY,
    ParamRange,
    ParamSpec,
    STRING,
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

#: the simulator's modes: the driver model's, and the exact integrator of joint speeds
MODES = DRIVER_MODES + ('ideal',)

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
        'mode',
        STRING,
        'strict',
        'What the simulated arm does with the command stream. strict (default): as a Franka, it '
        'follows the command exactly and faults on the first driver sample over a velocity, '
        'acceleration or jerk limit: it stops where it is, reports ERROR on /diagnostics and '
        'ignores commands until ~/reset_fault. driver: it follows the command within its '
        "acceleration and velocity limits, as a real arm's tracking does, and counts the "
        'samples over the limits. ideal: the exact integrator of joint speeds with no limit but '
        'position (singular_filter.core.joint_integrator; velocity interface only), as for '
        "the paper's reproduction.",
        read_only=True,
        choices=MODES,
    ),
    ParamSpec(
        'command_interface',
        STRING,
        'velocity',
        'The controller the simulator stands in for. velocity (default): '
        'JointGroupVelocityController, Float64MultiArray speeds on commands. position: '
        'JointGroupPositionController, Float64MultiArray positions on commands. trajectory: '
        'joint_trajectory_controller, trajectory_msgs/JointTrajectory on joint_trajectory '
        '(header.stamp 0: start on receipt; it splines from its current reference to the '
        'points, then holds the last).',
        read_only=True,
        choices=INTERFACES,
    ),
    ParamSpec(
        'rate_hz',
        DOUBLE,
        250.0,
        "The driver's control rate [Hz]: it reads the last command (zero-order hold), judges "
        'it and publishes joint_states once per period. 1000 for a Franka, 500 for a UR. '
        "Default 250, the filter's default loop rate. In ideal mode only the joint_states "
        'rate: the integration is exact at any rate.',
        ParamRange(1.0, 2000.0),
        read_only=True,
    ),
    ParamSpec(
        'command_timeout',
        DOUBLE,
        0.1,
        'Velocity interface: the joints stop when no valid command arrived for this long [s]. '
        'A real velocity controller holds its last command forever; this simulator does not, '
        'so a filter that died stops the simulated arm. In strict and driver mode that stop '
        'is a ramp within the acceleration and jerk limits (never a fault). The position and '
        'trajectory interfaces hold the last position, as their controllers do. Default 0.1.',
        ParamRange(1e-3, 10.0),
        read_only=True,
    ),
    ParamSpec(
        'joint_limits_file',
        STRING,
        '',
        "The simulated arm's own joint_limits YAML (MoveIt / ros2_control format: "
        'joint_limits: <joint>: has_velocity_limits, max_velocity, has_acceleration_limits, '
        'max_acceleration, has_jerk_limits, max_jerk), e.g. config/limits/panda.yaml. Never '
        "the filter's limits. Where it and the URDF or acceleration_limits / jerk_limits both "
        'give a limit, the tighter holds; the start-up log names the source of each. Empty: '
        'none.',
        read_only=True,
    ),
    ParamSpec(
        'acceleration_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint acceleration limits of the simulated driver [rad/s^2 or m/s^2], in '
        'joint_names order, > 0. Not given (nor in joint_limits_file): 2 x the velocity limit '
        'per s (0 to full speed in 0.5 s, below every arm known here; logged), and the '
        'parameter then holds the values in force.',
        read_only=True,
        derived=True,
    ),
    ParamSpec(
        'jerk_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint jerk limits of the simulated driver [rad/s^3 or m/s^3], in joint_names '
        'order, > 0. Not given (nor in joint_limits_file): 40 x the velocity limit per s^2 (the '
        'default acceleration reached in 0.05 s; logged), and the parameter then holds the '
        'values in force.',
        read_only=True,
        derived=True,
    ),
    ParamSpec(
        'position_lag',
        DOUBLE,
        0.0,
        'Time constant [s] of a first-order position loop: the measured joint positions follow '
        "the driver's reference with this lag, as a lagging arm does (strict and driver "
        'mode). Default 0: no lag.',
        ParamRange(0.0, 1.0),
        read_only=True,
    ),
    ParamSpec(
        'diagnostics_period',
        DOUBLE,
        1.0,
        'Period [s] of the /diagnostics report (name joint_simulator: driver: mode, counters, '
        "the fault); a fault is also reported at once. Default 1.0, as the filter's.",
        ParamRange(0.05, 60.0),
        read_only=True,
    ),
)

SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)


def validate(values: Mapping[str, Any]) -> list[str]:
    """Give the reasons why ``values`` is not a usable simulator set (empty list: it is)."""
    reasons = check_fields(SPECS, values)
    if reasons:
        return reasons
    merged = {**defaults(SPECS), **values}
    if merged['mode'] == 'ideal' and merged['command_interface'] != 'velocity':
        reasons.append(
            'mode=ideal integrates joint speeds: command_interface='
            f"{merged['command_interface']!r} needs mode strict or driver"
        )
    return reasons + robot_reasons(merged)
