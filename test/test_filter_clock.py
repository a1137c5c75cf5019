"""
The filter node under a ROS clock that never starts, stops or jumps back (use_sim_time).

The loop runs on steady time, so it keeps publishing whatever the ROS clock does; while that
clock is unusable the command is zero and the reason names the clock.
"""

import time

import numpy as np
from rosgraph_msgs.msg import Clock
from singular_filter.core.status import Status
from test_filter_node import Rig

MOVE = ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0))


def _status(msg):
    return Status(int(msg.data[-1]))


def _diagnostic_messages(rig):
    return [s.message for arr in rig.diagnostics for s in arr.status]


class SimClock:
    """A /clock source on the rig's peer: ``offset`` + steady time, while ``running``."""

    def __init__(self, rig, start=1000.0):
        self.offset = start - time.monotonic()
        self.running = True
        self._pub = rig.peer.create_publisher(Clock, '/clock', 10)
        rig.peer.create_timer(0.01, self._tick)

    def _tick(self):
        if self.running:
            t = self.offset + time.monotonic()
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = int(t), int((t % 1.0) * 1e9)
            self._pub.publish(msg)


def test_sim_time_without_clock_sends_zeros_and_says_why(ros):
    """use_sim_time with no /clock: the loop still runs, every command is zero, /clock named."""
    rig = Rig(ros, {'use_sim_time': True, 'diagnostics_period': 0.2})
    rig.twist = MOVE
    assert rig.spin_until_commands(lambda c: not np.any(c), count=20), 'no commands at all'
    assert all(not np.any(c) for c in rig.commands)
    assert ros.spin_until(lambda: rig.diagnostics, 3.0), 'no /diagnostics'
    assert _status(rig.states[-1]) is Status.INPUT_REJECTED
    assert any('no /clock' in m for m in _diagnostic_messages(rig)), _diagnostic_messages(rig)


def test_clock_that_stops_brings_zeros_within_clock_timeout(ros):
    """A /clock that stops: zeros within clock_timeout plus cycles, the reason on /diagnostics."""
    rig = Rig(ros, {'use_sim_time': True, 'clock_timeout': 0.3, 'diagnostics_period': 0.2})
    clock = SimClock(rig)
    rig.twist = MOVE
    assert rig.moving(), 'no motion while the clock runs'
    clock.running = False
    stopped_at = time.monotonic()
    assert rig.stopped(), 'commands did not go to zero after the clock stopped'
    first_zero = next(
        t for t, c in zip(rig.command_times, rig.commands) if t > stopped_at and not np.any(c)
    )
    assert first_zero - stopped_at < 0.3 + 0.2, first_zero - stopped_at
    assert _status(rig.states[-1]) is Status.INPUT_REJECTED
    assert ros.spin_until(
        lambda: any('stood at' in m for m in _diagnostic_messages(rig)), 3.0
    ), _diagnostic_messages(rig)
    clock.offset -= time.monotonic() - stopped_at  # resumes where it stood, like a pause
    clock.running = True
    assert rig.moving(), 'motion did not resume with the clock'


def test_clock_that_jumps_back_gives_zeros_and_needs_a_new_command(ros):
    """A clock jumping back: a zero command naming the jump, then motion on the next twist."""
    rig = Rig(ros, {'use_sim_time': True})
    clock = SimClock(rig)
    rig.twist = MOVE
    assert rig.moving()
    rig.twist = None  # the operator holds: the stored twist is still fresh
    seen = len(rig.states)
    clock.offset -= 900.0  # simulation reset
    assert rig.stopped(), 'the jump back did not stop the arm'
    jumped = [m for m in rig.states[seen:] if _status(m) is Status.INPUT_REJECTED]
    assert jumped, [_status(m) for m in rig.states[seen:]]
    # the twist stored before the jump is dropped: no motion without a new one
    ros.spin_for(0.2)
    assert not np.any(rig.commands[-1])
    rig.twist = MOVE
    assert rig.moving(), 'a new twist after the jump did not move the arm'
