"""
What the node sends for each command interface, built from the shaped joint velocity.

The shaper hands over, every period ``dt``, the joint velocity v_k to command and its
acceleration a_k = (v_k - v_(k-1)) / dt, both within the velocity, acceleration and jerk
limits. This module turns them into positions (``position``: JointGroupPositionController)
or trajectory points (``trajectory``: joint_trajectory_controller); ``velocity`` sends v_k as
it is. Angles in rad, times in s.

Positions: p_k = p_(k-1) + v_k dt, so that a driver sampling them at the node's rate sees
(p_k - p_(k-1)) / dt = v_k: exactly the shaped velocity, acceleration and jerk. What p
starts from and is kept near is ``position_source``:

- ``command``: the last commanded position only (anchored once, at start or after
  :meth:`PositionCommand.reset`, to the measured one). Smooth, but if the arm cannot follow
  (blocked, held by a protective stop) the command runs away from it, and the arm's position
  loop rushes to catch up when it is free again;
- ``measured``: the measured position every cycle, p_k = q_k + v_k dt. Nothing runs away, but
  the command then carries the measurement's noise (differentiated once for the driver's
  velocity, three times for its jerk) and a lagging position loop only ever sees a step of
  v dt ahead of where it is, so it moves at a fraction of the commanded speed;
- ``bounded`` (default): ``command``, kept within ``position_tolerance`` of the measured
  position per joint (clipped to it). While the arm follows (its lag below the tolerance)
  this is ``command`` exactly; when it does not, the command waits at the tolerance, so the
  arm never has more than the tolerance to catch up.

``benchmarks/position_source.py`` measures the three on a first-order lagging position loop
with measurement noise; README "Command interfaces" has the figures behind the default.

Trajectory points: the shaped stream read as a curve whose acceleration is linear between
the samples (a(t_k) = a_k; jerk (a_k - a_(k-1)) / dt, within the jerk limit), velocity
V_k = v_k - a_k dt / 2 = (v_(k-1) + v_k) / 2 (within the velocity limits, a mean of two that
are) and positions its exact integral (cubic between samples; ``position_source`` applies to
them as above). Each message holds this curve's m newest states S_(k-m+1) ... S_k at
time_from_start dt, 2 dt, ..., m dt = ``horizon`` (m = horizon / dt rounded, at least 1;
horizon 0: m = 1), then the braking tail of :mod:`.braking_tail` from S_k.

Why so: a controller that splines on receipt from its current reference state to points[0]
is, one period after the previous message, exactly at that message's points[0] = S_(k-m);
and the quintic between two consecutive curve states is the curve's cubic itself. So its
reference is the shaped curve, delayed by m periods plus transport latency, within the
limits (the contract's "point at horizon" extrapolated with v h + a h^2 / 2 instead puts
the controller off the curve at every receipt, by a jerk's worth, and its quintic then
corrects within h: 2-8x the acceleration limit for h = 20-4 ms, measured in
``benchmarks/trajectory_points.py``). With m >= 2, up to m - 1 messages in a row may be
lost or late without the reference leaving the curve (it runs on through the older
message's states); if the stream stops, the reference runs to S_k and follows the tail to
rest. What it costs: m periods of delay.

Later than that (a cycle the scheduler held back, a skipped one, a stop that sent nothing)
the controller has left the curve for the last message's tail, and a message that went on
along the curve would pull it back: a step of acceleration no arm accepts (the in-process
end-to-end test, beside two busy loops, faulted the strict simulator after one skipped
cycle).
:meth:`TrajectoryCommand.resync` resamples the curve from the last message at the times the
new one's states will have, and the stream goes on from the newest of them (the caller puts
its shaper there): the new message continues what the controller does, within the limits.

Stamps (``trajectory_stamp``): ``zero`` (as MoveIt Servo) makes the controller time each
message from its receipt. The node's own late cycles are resynced (above) on its send
times, but a message received late against them (transport jitter, or a controller that
takes it at its next update tick) warps the curve in time, and the spline corrects that
within one period: measured up to 40x the acceleration limit for 1 ms of jitter at 250 Hz,
whatever the points (``benchmarks/trajectory_points.py``). ``schedule`` (default) stamps
message k with t_0 + k dt (:class:`StampSchedule`), so the curve has one time line
and a late receipt lands on it: within the limits under the same jitter. It takes m >= 2
(a receipt after message k-1's last state would otherwise find the controller in its
tail), and needs the controller on the node's ROS clock (one machine, synchronised clocks,
or both on ``/clock``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

import numpy as np
from singular_filter.core.braking_tail import braking_tail, MIN_PIECE, Points
from singular_filter.core.errors import ConfigError, InputError
from singular_filter.core.joint_trajectory import state_at

INTERFACES = ('velocity', 'position', 'trajectory')
POSITION_SOURCES = ('command', 'measured', 'bounded')
STAMPS = ('zero', 'schedule')

#: the tolerance of ``bounded`` [rad]: above the lag of a position loop at full speed (a
#: 30 ms time constant at a UR5's 3.2 rad/s), since within it ``bounded`` is ``command``;
#: the arm's catch-up after being held is tolerance / time constant (benchmarks.position_source)
DEFAULT_TOLERANCE = 0.1

#: the default horizon [s]: two periods at 250 Hz, so that one lost message changes nothing
DEFAULT_HORIZON = 0.008

#: how far [s] a message's origin may lie from one period after the last one's and still be
#: on the curve's time line: stamps are whole nanoseconds, and a schedule's are exact
RESYNC_TOLERANCE = 1e-6

#: how early, in periods, a message may be sent and keep the schedule's stamp (StampSchedule):
#: its stamp names a curve state the controller has not reached, and its quintic from the
#: receipt spans that state; over a change of jerk from +j to -j that exceeds j by at most
#: 6.5 % at 2 % of the period (test_command_output), within the stream's 1/1.2 of the limit.
#: Enough for a timer that drifts (rclpy rounds the period to whole nanoseconds, a /clock
#: runs slow) without restarting the schedule every few cycles
EARLY_SHARE = 0.02


@dataclass(frozen=True)
class OutputSettings:
    """
    How positions and trajectory points are made (module docstring).

    ``position_source`` among :data:`POSITION_SOURCES`; ``position_tolerance`` [rad] > 0,
    used by ``bounded``; ``horizon`` [s] >= 0, the time_from_start of a trajectory's newest
    curve state, a whole number of periods (0: one; with ``stamp`` ``schedule`` at least
    two); ``stamp`` among :data:`STAMPS`, the trajectory's header stamps. ConfigError on a
    bad value.
    """

    position_source: str = 'bounded'
    position_tolerance: float = DEFAULT_TOLERANCE
    horizon: float = DEFAULT_HORIZON
    stamp: str = 'schedule'

    def __post_init__(self) -> None:
        if self.position_source not in POSITION_SOURCES:
            raise ConfigError(
                f'position_source must be one of {", ".join(POSITION_SOURCES)}, got '
                f'{self.position_source!r}'
            )
        if not (math.isfinite(self.position_tolerance) and self.position_tolerance > 0.0):
            raise ConfigError(
                f'position_tolerance must be a finite number > 0 [rad], got '
                f'{self.position_tolerance!r}'
            )
        if self.stamp not in STAMPS:
            raise ConfigError(f'stamp must be one of {", ".join(STAMPS)}, got {self.stamp!r}')
        if not (math.isfinite(self.horizon) and self.horizon >= 0.0):
            raise ConfigError(
                f'horizon must be a finite number >= 0 [s] (0 = one period), got '
                f'{self.horizon!r}'
            )


@dataclass(frozen=True)
class OutputLimits:
    """
    The limits the trajectory tail brakes within, per joint.

    ``acceleration`` (n,) finite > 0 [rad/s^2]; ``jerk`` (n,) > 0 [rad/s^3], inf or nan where
    there is none (jerk limiting off). ConfigError otherwise. No velocity limits: the tail
    only slows down, once the acceleration in progress has ended, which a shaped stream has
    room for (v + a|a| / 2j within the velocity limit: how it can stop within them itself).
    """

    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        acc = np.array(self.acceleration, dtype=float)
        jerk = np.array(self.jerk, dtype=float)
        if acc.ndim != 1 or jerk.shape != acc.shape:
            raise ConfigError(
                f'acceleration and jerk limits must be two (n,) arrays, got shapes '
                f'{acc.shape} and {jerk.shape}'
            )
        if not (np.isfinite(acc).all() and (acc > 0.0).all()):
            raise ConfigError(f'acceleration limits must be finite and > 0, got {acc}')
        if ((jerk <= 0.0) & ~np.isnan(jerk)).any():
            raise ConfigError(f'jerk limits must be > 0 (inf or nan: none), got {jerk}')
        object.__setattr__(self, 'acceleration', acc)
        object.__setattr__(self, 'jerk', np.where(np.isnan(jerk), math.inf, jerk))

    def jerk_in_force(self, dt: float) -> np.ndarray:
        """
        Return the jerk the tail uses: the limit, or where none, acceleration / ``dt``.

        A controller's spline cannot follow a step of acceleration; without a limit the tail
        reaches its acceleration in one period, as fast as the stream itself could.
        """
        return np.where(np.isfinite(self.jerk), self.jerk, self.acceleration / dt)


def _checked(name: str, x, n: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise InputError(f'{name} must be {n} finite numbers, got {arr!r}')
    return arr


class _Source:
    """What both position-making commands share: the settings and the ``bounded`` clip."""

    def __init__(self, settings: OutputSettings, n: int) -> None:
        self.settings = settings
        self.n = n
        #: cycles in which ``bounded`` moved the command to within the tolerance
        self.bounded_cycles = 0

    def within_tolerance(self, p: np.ndarray, q_meas: np.ndarray) -> np.ndarray:
        """Return ``p`` clipped to within ``position_tolerance`` of ``q_meas``, counted."""
        tol = self.settings.position_tolerance
        clipped = np.clip(p, q_meas - tol, q_meas + tol)
        if (clipped != p).any():
            self.bounded_cycles += 1
        return clipped


class PositionCommand(_Source):
    """Positions for a JointGroupPositionController, one per cycle (module docstring)."""

    def __init__(self, settings: OutputSettings, n: int) -> None:
        super().__init__(settings, n)
        self.positions: np.ndarray | None = None  # the last command sent

    def reset(self) -> None:
        """Forget the last command: the next one starts from the measured positions."""
        self.positions = None

    def update(self, v, q_meas, dt: float) -> np.ndarray:
        """Return the positions to command for velocity ``v`` over ``dt`` [s]."""
        v = _checked('velocity', v, self.n)
        q_meas = _checked('measured positions', q_meas, self.n)
        source = self.settings.position_source
        from_measured = self.positions is None or source == 'measured'
        p = (q_meas if from_measured else self.positions) + v * dt
        if source == 'bounded':
            p = self.within_tolerance(p, q_meas)
        self.positions = p
        return p

    def rest(self) -> np.ndarray | None:
        """Return the command that holds the arm where it was last sent (None: none sent)."""
        return self.positions


class TrajectoryCommand(_Source):
    """Trajectory points for a joint_trajectory_controller (module docstring)."""

    def __init__(self, settings: OutputSettings, n: int) -> None:
        super().__init__(settings, n)
        #: the newest curve states (P, V, A), oldest first; empty before the first message
        self.knots: deque[tuple[np.ndarray, np.ndarray, np.ndarray]] = deque()
        self._stopped = True  # the last velocity given was zero
        self.sent: Points | None = None  # the last message's points, which the controller follows
        self._sent_start = None  # the curve state at the last message's origin
        self._sent_dt: float | None = None  # the period the last message was built with
        self.resyncs = 0  # messages whose curve was taken up where the controller was
        self._inserts: Points | None = None  # the resync's points of the last message
        self._resynced = False  # the next message is built after a resync

    @property
    def knot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Return the newest curve state (P, V, A), None before the first message."""
        return self.knots[-1] if self.knots else None

    def reset(self) -> None:
        """Forget the curve: the next message starts at rest at the measured positions."""
        self.knots.clear()
        self._stopped = True
        self.sent = self._inserts = self._sent_start = None
        self._resynced = False

    def resync(self, elapsed: float, dt: float,
               tolerance: float = RESYNC_TOLERANCE) -> tuple[np.ndarray, np.ndarray] | None:
        """
        Take the curve up where the controller is when this cycle's message is not one period on.

        ``elapsed`` [s]: this message's origin less the last one's, on the controller's time
        line (``schedule``: the stamps; ``zero``: the send times). Exactly ``dt``: nothing to
        do, None. Otherwise (a late or skipped cycle, a schedule restart, a stop that sent
        nothing) the controller has followed the last message for ``elapsed``, into its
        tail if that is longer than its states: the curve's states are resampled from that
        message at this message's times (:func:`~.joint_trajectory.state_at`), and the
        stream must go on from the newest one. Return its (v, Δv) as the shaper holds them
        (v = V + A dt / 2, Δv = A dt), or None when there is no last message. ``tolerance``
        [s]: how far from ``dt`` is still one period on; a change of ``dt`` always resyncs.
        """
        if self.sent is None:
            return None
        if abs(elapsed - dt) <= tolerance and dt == self._sent_dt:
            return None
        m = self._states(dt)
        elapsed = max(elapsed, 0.0)
        # from the state at this message's origin (the controller's at its receipt) on
        taus = elapsed + dt * np.arange(m)
        self.knots = deque(state_at(self.sent, float(tau), self._sent_start) for tau in taus)
        # the last message's own points between now and the newest resampled state go too:
        # the controller's quintic between two points is then one of its cubic pieces, where
        # a quintic across a change of jerk would exceed the jerk (up to 1.75x the limit)
        # (and the next messages keep those still ahead: _add)
        sent = self.sent
        inside = (sent.times > elapsed + MIN_PIECE) & (sent.times < taus[-1] - MIN_PIECE)
        inside &= np.min(np.abs(sent.times[:, None] - taus[None, :]), axis=1) > MIN_PIECE
        self._inserts = Points(sent.times[inside] - elapsed, sent.positions[inside],
                               sent.velocities[inside], sent.accelerations[inside])
        self._resynced = True
        _, velocity, a = self.knots[-1]
        v = velocity + a * (dt / 2.0)
        self._stopped = not v.any()
        return v, a * dt

    def _states(self, dt: float) -> int:
        """Return m, the number of curve states in a message (module docstring)."""
        least = 2 if self.settings.stamp == 'schedule' else 1
        return max(least, round(self.settings.horizon / dt))

    def update(self, v, a, q_meas, dt: float, limits: OutputLimits) -> Points:
        """Return the points of one message (times are time_from_start [s])."""
        v = _checked('velocity', v, self.n)
        a = _checked('acceleration', a, self.n)
        q_meas = _checked('measured positions', q_meas, self.n)
        if not self.knots:  # the stream starts from rest where the arm is
            self.knots.append((q_meas, np.zeros(self.n), np.zeros(self.n)))
        p0, v0, a0 = self.knots[-1]
        velocity = v - a * (dt / 2.0)
        # exact integral of the quadratic velocity between the two samples
        p = p0 + (v0 + velocity) * (dt / 2.0) - (a - a0) * (dt * dt / 12.0)
        source = self.settings.position_source
        if source == 'measured':
            p = q_meas
        elif source == 'bounded':
            p = self.within_tolerance(p, q_meas)
        self._stopped = not v.any()
        return self._add((p, velocity, a), dt, limits)

    def rest(self, dt: float, limits: OutputLimits) -> Points | None:
        """
        Return a message that leaves the arm at rest, or None when sending one would harm.

        After a zero velocity the next curve state is rest (a = 0 - 0): that message. After
        a moving one (a stop without a ramp) None: any new message would restart the
        controller's spline, while the last one's tail already brakes within the limits.
        """
        if not self.knots or not self._stopped:
            return None
        p0, v0, a0 = self.knots[-1]
        p = p0 + v0 * (dt / 2.0) + a0 * (dt * dt / 12.0)
        return self._add((p, np.zeros(self.n), np.zeros(self.n)), dt, limits)

    def _add(self, knot, dt: float, limits: OutputLimits) -> Points:
        """Keep ``knot`` as the newest of the m states, and return the message's points."""
        m = self._states(dt)
        oldest = self.knots[0]
        while len(self.knots) < m:  # the curve was at rest before it started
            self.knots.appendleft((oldest[0], np.zeros(self.n), np.zeros(self.n)))
        self.knots.append(knot)
        while len(self.knots) > m:
            self._sent_start = self.knots.popleft()  # the state at this message's origin
        self._sent_dt = dt
        if self._resynced:
            self.resyncs += 1
            self._resynced = False
        p, v, a = knot
        tail = braking_tail(p, v, a, limits.acceleration, limits.jerk_in_force(dt))
        sent = Points(
            np.concatenate((dt * np.arange(1, m + 1), m * dt + tail.times)),
            np.vstack([k[0] for k in self.knots] + [tail.positions]),
            np.vstack([k[1] for k in self.knots] + [tail.velocities]),
            np.vstack([k[2] for k in self.knots] + [tail.accelerations]),
        )
        inserts = self._inserts
        if inserts is not None:  # after a resync: the old message's points in between
            merged = [np.concatenate((x, y)) for x, y in zip(inserts, sent)]
            order = np.argsort(merged[0], kind='stable')
            sent = Points(*(x[order] for x in merged))
            ahead = inserts.times > dt + MIN_PIECE  # still ahead one period on
            self._inserts = None
            if ahead.any():
                self._inserts = Points(inserts.times[ahead] - dt,
                                       *(x[ahead] for x in inserts[1:]))
        self.sent = sent
        return sent


class StampSchedule:
    """
    Header stamps one period apart, for ``trajectory_stamp`` ``schedule`` (module docstring).

    The first stamp is the clock's time; each next one is one period later, as long as the
    clock agrees: not early (by more than :data:`EARLY_SHARE` of a period), and no later than
    ``late`` [s] (default half a period; the publisher passes the horizon less one period,
    since a message that late still has all its points ahead of the controller, so the curve
    is kept as it is). Otherwise, and after :meth:`reset`, the schedule restarts at the
    clock's time (counted in ``restarts``), and the publisher resyncs the curve
    (:meth:`TrajectoryCommand.resync`). Why not early: the controller has not yet reached the
    curve state at an early message's stamp, which is not among its points (they start one
    period later), so its quintic from the receipt would span a change of jerk: up to 1.75x
    the jerk limit. A timer fires at or after its time, so after a
    restart the schedule settles on the earliest phase the cycles start at. Integer
    nanoseconds, as stamps are.
    """

    def __init__(self) -> None:
        self.origin: int | None = None
        self.count = 0
        self.restarts = 0

    def reset(self) -> None:
        """Start the next schedule at the clock's time."""
        self.origin = None

    def stamp(self, now_ns: int, dt: float, late: float | None = None) -> int:
        """Return the stamp [ns] of the message sent at clock time ``now_ns`` [ns], and take it."""
        stamp = self.propose(now_ns, dt, late)
        self.take(stamp, dt)
        return stamp

    def propose(self, now_ns: int, dt: float, late: float | None = None) -> int:
        """Return the stamp [ns] a message sent at ``now_ns`` [ns] would have; record nothing."""
        if self.origin is not None:
            due = self._due(dt)
            slack = 0.5 * dt if late is None else max(0.5 * dt, late)
            if -EARLY_SHARE * dt * 1e9 <= now_ns - due <= slack * 1e9:
                return due
        return now_ns

    def take(self, stamp_ns: int, dt: float) -> None:
        """Record that a message went out with ``stamp_ns`` (from :meth:`propose`)."""
        if self.origin is not None and stamp_ns == self._due(dt):
            self.count += 1
            return
        if self.origin is not None:
            self.restarts += 1
        self.origin, self.count = stamp_ns, 0

    def _due(self, dt: float) -> int:
        return self.origin + round((self.count + 1) * dt * 1e9)
