"""
The filter node's command publisher, for its ``command_interface`` (ROS layer only).

One :class:`CommandOutput` per node owns the publisher and its message, and turns each
cycle's shaped velocity into what the interface needs (:mod:`singular_filter.core.
command_output` does the arithmetic):

- ``velocity``: std_msgs/Float64MultiArray of joint velocities [rad/s] on ``commands``, for
  a JointGroupVelocityController;
- ``position``: std_msgs/Float64MultiArray of joint positions [rad] on ``commands``, for a
  JointGroupPositionController;
- ``trajectory``: trajectory_msgs/JointTrajectory on ``joint_trajectory``, for a
  joint_trajectory_controller.

Topics are relative: remap them to the controller's (``/<controller>/commands``,
``/<controller>/joint_trajectory``). The Float64MultiArray messages are preallocated: the
message keeps one ``array.array('d')``, which rosidl takes without checking each element (a
list is type- and range-checked entry by entry). A JointTrajectory has a header stamp
(``trajectory_stamp`` ``schedule``: one period apart on the node's ROS clock,
:class:`~singular_filter.core.command_output.StampSchedule`; ``zero``: 0, the controller
starts it on receipt), the joint names, and points with positions, velocities and
accelerations (so the controller fits quintics); time_from_start in whole nanoseconds.
:meth:`CommandOutput.begin_cycle` times each cycle's message before the stream is stepped,
so that a cycle that is not one period on can be resynced.

:meth:`CommandOutput.publish_rest` sends what leaves the arm at rest: zeros (a velocity
controller holds its last command forever), the last positions again, or a trajectory's
state at rest; see :meth:`~singular_filter.core.command_output.TrajectoryCommand.rest` for
when a trajectory sends nothing.
"""

from __future__ import annotations

import array
import time

from builtin_interfaces.msg import Duration, Time
import numpy as np
from singular_filter.core.braking_tail import Points
from singular_filter.core.command_output import (
    INTERFACES,
    OutputLimits,
    OutputSettings,
    PositionCommand,
    StampSchedule,
    TrajectoryCommand,
)
from singular_filter.core.errors import ConfigError
from singular_filter.ros.output_params import TOPICS
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

#: ``zero`` stamps: the share of a period a cycle's start may be off one period after the
#: last one's before the curve is resynced. The controller times a message from its receipt,
#: which the cycle's start predicts only within the cycle's own compute time and the
#: transport's jitter; below that the resync would add the error it removes
ZERO_STAMP_RESYNC = 0.5

#: an origin begin_cycle fixed this many periods before a send is not that cycle's
STALE_ORIGIN_PERIODS = 10


class CommandOutput:
    """
    The publisher of the configured interface, and what it needs to remember.

    ``settings`` (:class:`~singular_filter.core.command_output.OutputSettings`) is read for
    ``position`` and ``trajectory``; ConfigError for an unknown interface.
    """

    def __init__(
        self, node, interface: str, joint_names, settings: OutputSettings, depth: int = 10
    ) -> None:
        if interface not in INTERFACES:
            raise ConfigError(
                f'command_interface must be one of {", ".join(INTERFACES)}, got {interface!r}'
            )
        self.interface = interface
        self.joint_names = list(joint_names)
        n = len(self.joint_names)
        self.topic = TOPICS[interface]
        self._clock = node.get_clock()
        self.schedule = StampSchedule()
        #: this cycle's and the last message's origin [ns] on the controller's time line
        #: (begin_cycle): the stamp (``schedule``) or the steady send time (``zero``)
        self._origin: int | None = None
        self._origin_time = 0.0  # the steady time begin_cycle timed it at
        self._sent_origin: int | None = None
        if interface == 'trajectory':
            self.publisher = node.create_publisher(JointTrajectory, self.topic, depth)
            self.builder = TrajectoryCommand(settings, n)
            self._msg = JointTrajectory(joint_names=self.joint_names)
        else:
            self.publisher = node.create_publisher(Float64MultiArray, self.topic, depth)
            self.builder = PositionCommand(settings, n) if interface == 'position' else None
            self._msg = Float64MultiArray()
            self._buf = array.array('d', bytes(8 * n))
            self._view = np.frombuffer(self._buf, dtype=float)
            self._zero = np.zeros(n)

    @property
    def positions(self):
        """
        Return the positions last commanded (None: ``velocity``, or nothing sent yet).

        For ``trajectory`` the newest curve state's, which the controller reaches one horizon
        later. They lead the measured ones by the arm's lag (``bounded``: at most
        ``position_tolerance``), so a position-limit guard should judge them too.
        """
        if isinstance(self.builder, PositionCommand):
            return self.builder.positions
        if self.builder is not None and self.builder.knot is not None:
            return self.builder.knot[0]
        return None

    def apply(self, settings: OutputSettings) -> None:
        """Put new settings in force from the next cycle (none matter for ``velocity``)."""
        if self.builder is not None:
            self.builder.settings = settings

    def reset(self) -> None:
        """
        Start again from the measured state, at rest: at start-up, or after the arm may have moved.

        E.g. after a stale joint state. For ``trajectory`` the next message then starts a
        curve at rest where the arm is measured: call it when the stream is at rest.
        """
        if self.builder is not None:
            self.builder.reset()
        self.schedule.reset()
        self._origin = self._sent_origin = None

    def begin_cycle(self, now: float, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """
        Time this cycle's trajectory message before the stream is stepped.

        ``now`` [s]: the cycle's steady time; ``dt``: the period [s]. The message's origin
        is its stamp (``schedule``) or ``now`` (``zero``: the controller times it from the
        receipt). Return the (v, Δv) the stream must go on from when that origin is not one
        period after the last message's (:meth:`~singular_filter.core.command_output.
        TrajectoryCommand.resync`), else None; always None for the other interfaces.
        """
        if self.interface != 'trajectory':
            return None
        self._origin, self._origin_time = self._cycle_origin(now, dt), time.monotonic()
        if self._sent_origin is None:
            return None
        elapsed = (self._origin - self._sent_origin) * 1e-9
        if self.builder.settings.stamp == 'schedule':
            return self.builder.resync(elapsed, dt)
        return self.builder.resync(elapsed, dt, ZERO_STAMP_RESYNC * dt)

    @property
    def resyncs(self) -> int:
        """Return how many trajectory messages went on from where the controller was."""
        return self.builder.resyncs if self.interface == 'trajectory' else 0

    def _cycle_origin(self, now: float, dt: float) -> int:
        """Return the origin [ns] of a message sent now (begin_cycle)."""
        settings = self.builder.settings
        if settings.stamp == 'schedule':
            # a message up to the horizon less one period late still lies ahead: keep the curve
            late = settings.horizon - dt
            return self.schedule.propose(self._clock.now().nanoseconds, dt, late)
        return round(now * 1e9)

    def publish(self, v, a, q_meas, dt: float, limits: OutputLimits) -> None:
        """
        Publish one cycle's command for the shaped velocity ``v`` and acceleration ``a``.

        ``q_meas``: the measured positions; ``dt``: the period [s]; ``limits``: what a
        trajectory's tail brakes within. ``velocity`` sends ``v`` as it is (the node has
        checked it); the others raise InputError on non-finite inputs, sending nothing.
        """
        if self.interface == 'velocity':  # the fast path: today's command, as it was
            self._send_array(v)
        elif self.interface == 'position':
            self._send_array(self.builder.update(v, q_meas, dt))
        else:
            self._send_points(self.builder.update(v, a, q_meas, dt, limits), dt)

    def publish_rest(self, dt: float, limits: OutputLimits) -> bool:
        """Publish the command that leaves the arm at rest; return whether one was sent."""
        if self.interface == 'velocity':
            self._send_array(self._zero)
            return True
        if self.interface == 'position':
            held = self.builder.rest()
            if held is None:
                return False
            self._send_array(held)
            return True
        points = self.builder.rest(dt, limits)
        if points is None:
            return False
        self._send_points(points, dt)
        return True

    def _send_array(self, values) -> None:
        self._view[:] = values
        self._msg.data = self._buf  # an array.array('d') is taken as it is
        self.publisher.publish(self._msg)

    def _send_points(self, points: Points, dt: float) -> None:
        msg = self._msg
        now = time.monotonic()
        # not timed by this cycle's begin_cycle (a send outside a cycle, e.g. at shutdown
        # after a cycle that sent nothing): now. A cycle's own compute time, however long
        # under load, keeps the origin its resync used
        if self._origin is None or now - self._origin_time > STALE_ORIGIN_PERIODS * dt:
            self._origin = self._cycle_origin(now, dt)
        if self.builder.settings.stamp == 'schedule':
            ns = self._origin
            self.schedule.take(ns, dt)
            msg.header.stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        self._sent_origin, self._origin = self._origin, None
        msg.points = [
            JointTrajectoryPoint(
                positions=array.array('d', points.positions[k].tobytes()),
                velocities=array.array('d', points.velocities[k].tobytes()),
                accelerations=array.array('d', points.accelerations[k].tobytes()),
                time_from_start=duration(points.times[k]),
            )
            for k in range(len(points.times))
        ]
        self.publisher.publish(msg)


def duration(seconds: float) -> Duration:
    """Return ``seconds`` >= 0 as a Duration, rounded to the nearest nanosecond."""
    total = round(seconds * 1e9)
    return Duration(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)
