"""
Is the joint state stale? Judged by what the node knows, not by how late it got to run.

A joint state that is old when a cycle runs means one of two things: the source stopped (or
the transport lost its messages), or this node was not scheduled, and newer states are
waiting in its subscription queue. Only the first is a reason to stop the arm. After a pause
of the node, rclpy's executors run the overdue timer before the waiting subscription, so
judging by "arrival time older than the timeout" calls the node's own pause a stale joint
state and sends zeros although the stream never stopped (benchmarks/watchdog_load.py
measures both).

So the watchdog counts *listening time*: the time since the last state during which the node
was demonstrably running its cycle. Each check credits the time since the previous check (or
the last state), but at most ``max_credit`` seconds: a longer interval means the node itself
was not running, and the states of that interval have not been taken yet. The default,
``max(2 periods, timeout / 2)``, credits in full the late cycles of a loaded machine (so a
real stop still gives zeros one cycle after the timeout), and cannot by itself make a
continuous stream look stale: that would take half a timeout of real silence before it.

- STALE when the node has listened for longer than ``timeout`` without a new state (the
  source stopped: with the node on time, zeros follow within ``timeout`` plus one cycle), or
  when the clock went back (the stored state is of unknown age);
- DEFER when the state is older than ``timeout`` but the node has not listened that long:
  the node was paused and the next state is probably queued. The cycle publishes nothing
  (the velocity controller keeps the last command, as it did during the pause) and the next
  state to arrive runs it. Once only: the executor takes the queued messages before the
  next tick, so a second old-state verdict without a new state in between is STALE (a pause
  of the node can delay the zeros of a real stop by one cycle, never more);
- FRESH otherwise.

The header stamps tell how many states were missed: the source's period is estimated from
consecutive stamps, and listening time over that period is the count reported. A stamp is
never compared with this node's clock for the verdict (the source may run on another
machine's clock); a jump between consecutive stamps longer than ``timeout`` is counted as a
gap of the source itself.
"""

from __future__ import annotations

import enum
import math
from typing import NamedTuple


class Freshness(enum.Enum):
    """Verdict on the stored joint state."""

    FRESH = 'fresh'
    DEFER = 'defer'
    STALE = 'stale'


class Verdict(NamedTuple):
    """Verdict with the figures behind it [s]."""

    freshness: Freshness
    age: float  # now - arrival of the state
    unheard: float  # listening time since the state arrived
    missed: int  # states the source would have sent meanwhile (-1: period not known yet)


class JointStateWatchdog:
    """
    Listening time without a joint state, and the verdict on the stored one.

    ``timeout`` [s]: listening time without a state after which it is stale. ``period`` [s]:
    the node's cycle period. ``max_credit`` [s]: the most one check may add to the listening
    time (None: ``max(2 period, timeout / 2)``).
    """

    def __init__(self, timeout: float, period: float, max_credit: float | None = None) -> None:
        self.configure(timeout, period, max_credit)
        self._unheard = 0.0
        self._deferred = False
        self._mark: float | None = None  # time up to which listening was credited
        self._last_stamp = 0.0
        self._source_period = math.nan
        self.source_gaps = 0

    def configure(self, timeout: float, period: float, max_credit: float | None = None) -> None:
        """Change the timeout and the period (the listening time so far is kept)."""
        if max_credit is None and timeout > 0.0 and period > 0.0:
            max_credit = max(2.0 * period, 0.5 * timeout)
        if not (
            timeout > 0.0 and period > 0.0 and max_credit is not None and max_credit >= period
        ):
            raise ValueError(
                f'timeout={timeout!r}, period={period!r} must be > 0, '
                f'max_credit={max_credit!r} at least one period'
            )
        self.timeout = float(timeout)
        self.period = float(period)
        self.max_credit = float(max_credit)

    def heard(self, now: float, stamp: float = 0.0) -> None:
        """
        Record a usable state taken at node time ``now`` with header stamp ``stamp`` [s].

        ``stamp`` <= 0 means none; stamps only feed the source period and its gap count.
        """
        self._unheard = 0.0
        self._mark = now
        self._deferred = False
        if stamp > 0.0 and self._last_stamp > 0.0:
            step = stamp - self._last_stamp
            if step > self.timeout:
                self.source_gaps += 1
            elif step > 0.0:
                # a slow average: one late message must not change the estimate much
                p = self._source_period
                self._source_period = step if math.isnan(p) else 0.9 * p + 0.1 * step
        if stamp > 0.0:
            self._last_stamp = stamp

    def judge(self, now: float, arrival: float) -> Verdict:
        """Credit the listening time up to ``now`` and judge the state that arrived then."""
        if self._mark is not None and now >= self._mark:
            self._unheard += min(now - self._mark, self.max_credit)
        if self._mark is None or now >= self._mark:
            self._mark = now
        age = now - arrival
        p = self._source_period
        missed = int(self._unheard / p) if p > 0.0 else -1
        if age < 0.0 or self._unheard > self.timeout or (age > self.timeout and self._deferred):
            freshness = Freshness.STALE
        elif age > self.timeout:
            freshness = Freshness.DEFER
            self._deferred = True
        else:
            freshness = Freshness.FRESH
        return Verdict(freshness, age, self._unheard, missed)

    def reset(self) -> None:
        """Forget the listening time and the stamps (e.g. a new source)."""
        self._unheard = 0.0
        self._mark = None
        self._deferred = False
        self._last_stamp = 0.0
        self._source_period = math.nan
