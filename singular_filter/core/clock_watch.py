"""
Is the ROS clock usable? Judged on steady time, so a clock that stops cannot hide it.

The filter's cycle, its timeouts and the arrival times of its inputs run on steady time
(the monotonic clock), which neither stops nor jumps: a cycle that ran on the ROS clock
would stop with it (sim time with no ``/clock``, a paused simulator), and the velocity
controller would hold the last command forever. The ROS clock is still what header stamps
are compared with, and what a simulated arm moves on; so each cycle also judges it:

- JUMPED_BACK when it reads earlier than at the previous check (simulation reset,
  ``use_sim_time`` switched on, an NTP step of the system clock): the stored command's
  relation to the new time is unknown, and the caller drops it;
- NOT_STARTED when it is simulated (``use_sim_time``) and still at 0: no ``/clock`` yet;
- STOPPED when it is simulated and has not advanced for ``timeout`` seconds of steady time
  (simulator paused or dead): a simulated arm is not moving on our commands any more, and
  would run on them when the clock comes back;
- RUNNING otherwise. The system clock (no ``use_sim_time``) is never judged stopped.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple


class ClockState(enum.Enum):
    """Verdict on the ROS clock."""

    RUNNING = 'running'
    JUMPED_BACK = 'jumped back'
    NOT_STARTED = 'not started'
    STOPPED = 'stopped'


class ClockVerdict(NamedTuple):
    """Verdict with the reason a person reads ('' when RUNNING)."""

    state: ClockState
    reason: str


_RUNNING = ClockVerdict(ClockState.RUNNING, '')


class ClockWatch:
    """
    Watch a ROS clock from steady time.

    ``timeout`` [s, steady]: longest time a simulated clock may stand still before it counts
    as stopped.
    """

    def __init__(self, timeout: float) -> None:
        self.configure(timeout)
        self._last_ros = math.nan  # ROS time at the previous check [s]
        self._advanced = math.nan  # steady time the ROS clock last advanced [s]

    def configure(self, timeout: float) -> None:
        """Change the timeout (what was seen so far is kept)."""
        if not timeout > 0.0:
            raise ValueError(f'timeout={timeout!r} must be > 0')
        self.timeout = float(timeout)

    def check(self, steady: float, ros: float, simulated: bool) -> ClockVerdict:
        """Judge the ROS clock reading ``ros`` [s] taken at steady time ``steady`` [s]."""
        last = self._last_ros
        self._last_ros = ros
        if math.isnan(last) or ros > last:
            self._advanced = steady
        elif ros < last:
            self._advanced = steady
            return ClockVerdict(
                ClockState.JUMPED_BACK,
                f'ROS clock jumped back by {last - ros:.3f} s (to {ros:.3f} s): '
                'the stored command is dropped',
            )
        if not simulated:
            return _RUNNING
        if ros == 0.0:
            return ClockVerdict(
                ClockState.NOT_STARTED,
                'use_sim_time is true and no /clock has arrived (ROS time 0)',
            )
        still = steady - self._advanced
        if still > self.timeout:
            return ClockVerdict(
                ClockState.STOPPED,
                f'use_sim_time is true and /clock has stood at {ros:.3f} s for {still:.3f} s '
                f'(clock_timeout {self.timeout:g} s): simulator paused or gone',
            )
        return _RUNNING
