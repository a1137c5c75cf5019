"""
Trajectory messages that are not one period on: late or skipped cycles, and stops between.

A joint_trajectory_controller (the independent stand-in of quintic_controller) follows each
message from its origin: the stamp (``schedule``) or the receipt (``zero``). When a cycle is
later than the curve's states reach, the controller is in the last message's braking tail;
core.command_output.TrajectoryCommand.resync takes the curve up there and the shaper goes on
from that state. These tests send shaped streams at irregular times and judge the
controller's reference at 1 kHz against the limits.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quintic_controller import draw_limits, driver_view, QuinticController
from singular_filter.core.command_output import (
    OutputLimits,
    OutputSettings,
    StampSchedule,
    TrajectoryCommand,
)
from singular_filter.core.command_shaper import CommandShaper, INTERPOLATE, StreamLimits
from singular_filter.core.joint_trajectory import state_at

SAMPLE = 0.001  # the controller's period: a Franka's 1 kHz
SLACK = 1.0 + 1e-6
#: the jerk's: a resync merges points less than MIN_PIECE (1 us) apart, so the controller's
#: quintic from a receipt just before a change of jerk may span it for that long (and
#: quintics over pieces of microseconds round)
JERK_SLACK = 1.001
#: from send to receipt [s]: a receipt never lands exactly on a point's time, where the
#: stand-in would spline over a zero-length segment
LATENCY = 2e-5


@st.composite
def late_streams(draw):
    """Limits, a period, target speeds per cycle, and each cycle's delay (None: skipped)."""
    n = draw(st.integers(1, 4))
    # without a jerk limit the tail ends an acceleration in one period
    vmax, amax, jmax = draw_limits(draw, st, n, amin=2.0, jmin=200.0)
    dt = draw(st.sampled_from([0.002, 0.004]))
    cycles = draw(st.integers(10, 50))
    # targets held for a few cycles at a time, as key presses are
    targets, target = [], np.zeros(n)
    for _ in range(cycles):
        if draw(st.integers(0, 5)) == 0:
            target = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(n)]) * vmax
        targets.append(target)
    delays = [draw(st.one_of(st.just(0.0), st.floats(0.0, 3.0), st.none()))
              for _ in range(cycles - 1)] + [0.0]  # fmt: skip  (the last is sent: its tail ends)
    stamp = draw(st.sampled_from(['zero', 'schedule']))
    # zero stamps with one state per message too (horizon 0 or one period)
    horizon = draw(st.sampled_from([0, 1, 2, 3] if stamp == 'zero' else [2, 3])) * dt
    return vmax, amax, jmax, dt, np.array(targets), delays, stamp, horizon


def _run(case, resync=True):
    """
    Send the stream at grid time k dt plus delay_k periods (None: that cycle sends nothing).

    Return the controller's velocity samples at 1 kHz until the last tail has ended, and
    the number of resyncs. Zero stamps are resynced here on any offset: the receipt is the
    send time plus a constant latency (the node resyncs them only beyond half a period,
    since there the cycle's start predicts the receipt only within its compute time).
    """
    vmax, amax, jmax, dt, targets, delays, stamp, horizon = case
    n = len(vmax)
    shaper = CommandShaper(StreamLimits.build(vmax, amax, jmax, dt, sampling=INTERPOLATE))
    builder = TrajectoryCommand(OutputSettings(horizon=horizon, stamp=stamp), n)
    limits = OutputLimits(amax, jmax)
    schedule = StampSchedule()
    ctrl = QuinticController(np.zeros(n))
    sent_origin, last_send = None, -math.inf
    samples = []  # the reference at 1 kHz from 1 s, each from the message in force then
    for k, (target, delay) in enumerate(zip(targets, delays)):
        if delay is None:
            continue
        # messages leave in order; from 1 s, since a stamp of 0 means "on receipt"
        t = max(1.0 + k * dt + delay * dt, last_send + 1e-4)
        t = round(t / 1e-6) * 1e-6
        if stamp == 'schedule':
            origin = schedule.propose(round(t * 1e9), dt, horizon - dt)
        else:
            origin = round(t * 1e9)
        if resync and sent_origin is not None:
            resumed = builder.resync((origin - sent_origin) * 1e-9, dt)
            if resumed is not None:
                shaper.resume(*resumed)
        before = shaper.qdot
        v = shaper.step(target).qdot
        points = builder.update(v, (v - before) / dt, ctrl.state(t)[0], dt, limits)
        if stamp == 'schedule':
            schedule.take(origin, dt)
        arrival = t + LATENCY
        while 1.0 + len(samples) * SAMPLE < arrival:
            samples.append(ctrl.state(1.0 + len(samples) * SAMPLE)[1])
        ctrl.receive(arrival, *points, stamp=origin * 1e-9 if stamp == 'schedule' else 0.0)
        sent_origin, last_send = origin, t
        end = (origin * 1e-9 if stamp == 'schedule' else arrival) + points.times[-1]
    while 1.0 + len(samples) * SAMPLE < end + 5 * SAMPLE:
        samples.append(ctrl.state(1.0 + len(samples) * SAMPLE)[1])
    return np.array(samples), builder.resyncs


def _ratios(samples, case):
    """Return the worst |v|, |a| and |jerk| over their limits (jerk: where there is one)."""
    vmax, amax, jmax, *_ = case
    v, acc, jerk = driver_view(samples, SAMPLE)
    limited = np.isfinite(jmax)
    worst_jerk = float(np.max(jerk[limited] / jmax[limited])) if limited.any() else 0.0
    return float(np.max(v / vmax)), float(np.max(acc / amax)), worst_jerk


@settings(max_examples=60, deadline=None)
@given(late_streams())
def test_late_and_skipped_cycles_keep_the_controller_within_the_limits(case):
    samples, _ = _run(case)
    v, acc, jerk = _ratios(samples, case)
    assert v <= SLACK and acc <= SLACK and jerk <= JERK_SLACK, (v, acc, jerk)
    np.testing.assert_allclose(samples[-3:], 0.0, atol=1e-9)  # and it ends at rest


def test_without_the_resync_one_skipped_cycle_breaks_the_acceleration_limit():
    """The failure the resync exists for: a message that goes on along a curve left behind."""
    dt = 0.004
    targets = np.tile([1.0, -0.8], (40, 1))
    delays = [0.0] * 40
    delays[25] = delays[26] = None  # two cycles skipped: the schedule restarts
    case = (np.array([2.0, 2.0]), np.array([10.0, 10.0]), np.array([5000.0, 5000.0]), dt,
            targets, delays, 'schedule', 2 * dt)  # fmt: skip
    samples, resyncs = _run(case)
    assert resyncs == 1 and _ratios(samples, case)[1] <= SLACK
    old, _ = _run(case, resync=False)
    assert _ratios(old, case)[1] > 2.0  # the controller pulled back onto the old curve


@pytest.mark.parametrize('stamp', ['zero', 'schedule'])
def test_on_time_messages_are_never_resynced_and_unchanged(stamp):
    n, dt = 3, 0.004
    case = (np.full(n, 2.0), np.full(n, 10.0), np.full(n, 5000.0), dt,
            np.tile([0.5, -1.0, 1.5], (30, 1)), [0.0] * 30, stamp, 2 * dt)  # fmt: skip
    samples, resyncs = _run(case)
    reference, _ = _run(case, resync=False)
    assert resyncs == 0
    np.testing.assert_array_equal(samples, reference)


def test_state_at_is_where_an_independent_controller_is():
    n, dt = 2, 0.004
    builder = TrajectoryCommand(OutputSettings(horizon=2 * dt), n)
    limits = OutputLimits(np.full(n, 10.0), np.full(n, 2000.0))
    v = np.zeros(n)
    for k in range(6):
        new = np.array([0.02, -0.015]) * (k + 1)
        points = builder.update(new, (new - v) / dt, np.zeros(n), dt, limits)
        v = new
    ctrl = QuinticController(np.zeros(n))
    ctrl.receive(1.0, *points)
    for tau in np.linspace(points.times[0], points.times[-1] + 0.01, 57):
        mine = state_at(points, float(tau))
        theirs = ctrl.state(1.0 + float(tau))
        for x, y in zip(mine, theirs):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)


def test_a_resync_goes_on_from_the_tail_state_the_shaper_can_hold():
    """The (v, dv) handed back describe the newest resampled state: v = V + A dt/2, dv = A dt."""
    n, dt = 2, 0.004
    builder = TrajectoryCommand(OutputSettings(horizon=2 * dt), n)
    limits = OutputLimits(np.full(n, 10.0), np.full(n, 2000.0))
    v = np.array([0.3, -0.2])
    points = builder.update(v, np.zeros(n), np.zeros(n), dt, limits)
    elapsed = 5 * dt  # the controller is three periods into the tail
    resumed = builder.resync(elapsed, dt)
    p, velocity, a = state_at(points, elapsed + dt)
    np.testing.assert_allclose(resumed[0], velocity + a * dt / 2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(resumed[1], a * dt, rtol=0, atol=1e-15)
    assert np.all(np.abs(velocity) < np.abs(v))  # braking
    assert builder.resync(dt, dt) is None  # one period on: nothing to do


def test_a_change_of_period_resyncs_whatever_the_tolerance():
    """Messages built at 250 Hz, the next at 200 Hz: its states are not one period on."""
    n, old, new = 2, 0.004, 0.005
    builder = TrajectoryCommand(OutputSettings(horizon=0.0, stamp='zero'), n)
    limits = OutputLimits(np.full(n, 10.0), np.full(n, 2000.0))
    points = builder.update(np.array([0.3, -0.2]), np.zeros(n), np.zeros(n), old, limits)
    resumed = builder.resync(new, new, tolerance=0.5 * new)
    p, velocity, a = state_at(points, new)
    assert resumed is not None
    np.testing.assert_allclose(resumed[0], velocity + a * new / 2, rtol=0, atol=1e-15)


def test_one_state_per_message_resyncs_on_the_spline_to_the_first_point():
    """With one state a message, a cycle short of one period finds the controller splining."""
    n, dt = 1, 0.004
    builder = TrajectoryCommand(OutputSettings(horizon=dt, stamp='zero'), n)
    limits = OutputLimits(np.full(n, 10.0), np.full(n, 2000.0))
    v, start = np.zeros(n), None
    for k in range(4):
        new = np.array([0.01 * (k + 1)])
        before = builder.knot
        points = builder.update(new, (new - v) / dt, np.zeros(n), dt, limits)
        v, start = new, before
    ctrl = QuinticController(np.zeros(n))
    ctrl.receive(0.0, np.array([dt]), *[np.array([start[i]]) for i in range(3)])
    ctrl.receive(dt, *points)  # the controller at the last message's origin: at `start`
    resumed = builder.resync(0.4 * dt, dt)
    p, velocity, a = ctrl.state(dt + 0.4 * dt)
    np.testing.assert_allclose(resumed[0], velocity + a * dt / 2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(resumed[1], a * dt, rtol=0, atol=1e-12)
