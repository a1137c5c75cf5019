"""
The filter node's command-interface parameters (:mod:`.command_output`), ROS-free.

For the integrator: append :data:`OUTPUT_SPECS` to the filter's table and build the core's
settings with :func:`output_settings`. ``command_interface`` is read-only (it decides the
publisher's type and topic); so are ``trajectory_stamp`` and ``command_horizon``: a change
of either mid-stream would restart the controller's spline off the curve. The position
source and its tolerance may change at runtime (they act from the next cycle).
"""

from __future__ import annotations

from typing import Any, Mapping

from singular_filter.core.command_output import (
    INTERFACES,
    OutputSettings,
    POSITION_SOURCES,
    STAMPS,
)
from singular_filter.ros.param_schema import DOUBLE, ParamRange, ParamSpec, STRING

# the library's defaults are the node's defaults: one source
_DEFAULT = OutputSettings()

#: the topic each interface publishes on, relative to the node's namespace
TOPICS = {'velocity': 'commands', 'position': 'commands', 'trajectory': 'joint_trajectory'}
#: the controller each interface feeds, by the name ros2_control configurations usually give
#: it (the UR driver's JTC is scaled_joint_trajectory_controller: name it in the launch)
CONTROLLERS = {
    'velocity': 'forward_velocity_controller',
    'position': 'forward_position_controller',
    'trajectory': 'joint_trajectory_controller',
}

OUTPUT_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'command_interface',
        STRING,
        'velocity',
        'What the node publishes. velocity (default): std_msgs/Float64MultiArray of joint '
        'velocities on commands, for a JointGroupVelocityController; position: the same '
        'type with joint positions (the shaped velocities integrated, see position_source), '
        'for a JointGroupPositionController; trajectory: trajectory_msgs/JointTrajectory on '
        'joint_trajectory, for a joint_trajectory_controller (positions, velocities and '
        'accelerations, then a braking tail; header stamps per trajectory_stamp). velocity '
        'and position controllers hold each value until the next: run the node at the '
        "driver's rate (UR 500 Hz, Franka 1 kHz), so its samples see the limits the node "
        'keeps; a joint_trajectory_controller splines between points, so 250 Hz is fine.',
        read_only=True,
        choices=INTERFACES,
    ),
    ParamSpec(
        'command_horizon',
        DOUBLE,
        _DEFAULT.horizon,
        'trajectory only [s]: time_from_start of the newest commanded state, a whole number '
        'm of periods (rounded; 0 = one period). Each message carries the m newest states of '
        'the shaped motion at 1..m periods, then a tail that brakes to rest within the '
        'acceleration and jerk limits: the controller is on the shaped motion at every '
        'receipt, m periods late, and up to m - 1 lost messages in a row change nothing. '
        'Default 0.008: 2 periods at 250 Hz, so one lost message changes nothing (with one '
        'period it costs 5.8x the acceleration limit, benchmarks.trajectory_points).',
        ParamRange(0.0, 1.0),
        read_only=True,
    ),
    ParamSpec(
        'trajectory_stamp',
        STRING,
        _DEFAULT.stamp,
        'trajectory only: header.stamp of each message. schedule (default): one period '
        'apart on the ROS clock of this node, so a message received late lands on the same '
        'motion (up to command_horizon less a period late); a cycle later than that, or over '
        '2 % of a period early, restarts the schedule, and that message goes on from where '
        'the controller is in the last one (counted in trajectory_resyncs on /diagnostics). '
        'It uses a command_horizon of at least 2 periods, and needs the controller on the '
        'same clock (one machine, synchronised clocks, or both on /clock). zero (as MoveIt '
        'Servo): the controller times the points from the receipt, so a late receipt warps '
        'the motion in time (up to 40x the acceleration limit for 1 ms of jitter at 250 Hz, '
        'benchmarks.trajectory_points); only cycles over half a period off are resynced. In '
        'process with the strict simulator (benchmarks.trajectory_margin --stamps-only '
        '--stamp-runs 12): zero faulted it in 10 of 12 runs on a quiet machine and 12 of 12 '
        'beside two busy loops, schedule in 0 and 4 of 12 (runs where the simulator received '
        'messages later than the horizon; the figure beside busy loops moves from run to run). '
        'Use zero only across machines whose clocks disagree.',
        read_only=True,
        choices=STAMPS,
    ),
    ParamSpec(
        'position_source',
        STRING,
        _DEFAULT.position_source,
        'position and trajectory only: what the commanded positions integrate from. command: '
        'the last commanded position (the driver sees exactly the shaped velocity, but where '
        'the arm cannot follow, e.g. held in a protective stop, the command runs away and the '
        'arm rushes back to it when free); measured: the measured position every cycle (the '
        "driver sees the measurement's noise differentiated, and a lagging position loop "
        'moves at a fraction of the commanded speed: 4-25 % with 5-50 ms lags); bounded '
        '(default): command, clipped to within position_tolerance of the measured position, '
        'which is command exactly while the arm lags less than the tolerance '
        '(benchmarks.position_source).',
        choices=POSITION_SOURCES,
    ),
    ParamSpec(
        'position_tolerance',
        DOUBLE,
        _DEFAULT.position_tolerance,
        'bounded only [rad]: how far the commanded position may run ahead of the measured '
        "one, per joint. Above the arm's lag at its fastest (velocity limit x its position "
        'loop time constant; for trajectory plus velocity limit x command_horizon, as the '
        'newest state is that far ahead), else the command is clipped while the arm follows '
        '(a fault on an arm that judges its command); an arm held still catches up at about '
        'tolerance / time constant when freed. Default 0.1: 3.2 rad/s with up to a 30 ms lag.',
        ParamRange(1e-4, 10.0),
    ),
)


def output_settings(values: Mapping[str, Any]) -> OutputSettings:
    """Return the core's settings from the parameter values (ConfigError on a bad one)."""
    return OutputSettings(
        position_source=values['position_source'],
        position_tolerance=float(values['position_tolerance']),
        horizon=float(values['command_horizon']),
        stamp=values['trajectory_stamp'],
    )
