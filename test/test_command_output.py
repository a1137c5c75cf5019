"""Tests of core.command_output and core.braking_tail: positions, trajectory points, tails."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from quintic_controller import (
    draw_limits,
    driver_view,
    quintic,
    QuinticController,
    shaped_stream,
)
from singular_filter.core.braking_tail import braking_tail
from singular_filter.core.command_output import (
    EARLY_SHARE,
    OutputLimits,
    OutputSettings,
    PositionCommand,
    StampSchedule,
    TrajectoryCommand,
)
from singular_filter.core.command_shaper import INTERPOLATION_MARGIN
from singular_filter.core.errors import ConfigError, InputError

SAMPLE = 0.001  # the driver's period: a Franka's 1 kHz
SLACK = 1.0 + 1e-6  # rounding of the splines' evaluation


@st.composite
def streams(draw):
    """Limits, a node period, and wished accelerations for a shaped stream."""
    n = draw(st.integers(1, 6))
    vmax, amax, jmax = draw_limits(draw, st, n, amin=1.0, jmin=100.0)
    dt = draw(st.sampled_from([0.002, 0.004]))
    cycles = draw(st.integers(5, 120))
    wishes = np.array(draw(st.lists(
        st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n),
        min_size=cycles, max_size=cycles,
    ))) * amax
    return vmax, amax, jmax, dt, wishes


def _run(stream, cut=None, horizon=0.0, lost=()):
    """
    Feed the shaped stream's messages to the controller stand-in; sample it at 1 kHz.

    The stream stops after ``cut`` messages (all if None), and the messages whose index is
    in ``lost`` never arrive; sampling goes on until the last message's tail has ended.
    Returns the velocity samples, the controller, and for each receipt the controller's
    state then with the state the last message received meant for that time.
    """
    vmax, amax, jmax, dt, wishes = stream
    n = len(vmax)
    velocities = shaped_stream(wishes, vmax, amax, jmax, dt)
    # the stream is what the shaper gives: within the limits at the node's rate
    acc = np.diff(np.vstack((np.zeros(n), velocities)), axis=0) / dt
    assert np.all(np.abs(velocities) <= vmax * SLACK)
    assert np.all(np.abs(acc) <= amax * SLACK)
    assert np.all(np.abs(np.diff(np.vstack((np.zeros(n), acc)), axis=0)) / dt <= jmax * SLACK)
    if cut is not None:
        velocities = velocities[:cut]
    limits = OutputLimits(amax, jmax)
    builder = TrajectoryCommand(OutputSettings(horizon=horizon), n)
    ctrl = QuinticController(np.linspace(-1.0, 1.0, n))
    previous = np.zeros(n)
    samples, pairs = [], []
    per_message = round(dt / SAMPLE)
    t_index = 0
    last = None  # (receipt time, points) of the last message received
    for k, v in enumerate(velocities):
        t = t_index * SAMPLE
        q_ref = ctrl.state(t)[0]
        points = builder.update(v, (v - previous) / dt, q_ref, dt, limits)
        previous = v
        if k not in lost:
            if last is not None:  # where the last message meant the controller to be now
                i = round((t - last[0]) / dt) - 1
                pairs.append((ctrl.state(t), tuple(x[i] for x in last[1][1:])))
            ctrl.receive(t, *points)
            last = (t, points)
        for _ in range(per_message):
            samples.append(ctrl.state(t_index * SAMPLE)[1])
            t_index += 1
    end = last[0] + last[1].times[-1] + 5 * SAMPLE
    while t_index * SAMPLE <= end:
        samples.append(ctrl.state(t_index * SAMPLE)[1])
        t_index += 1
    return np.array(samples), ctrl, pairs


def _assert_within_limits(samples, stream):
    vmax, amax, jmax, dt, _ = stream
    # without a jerk limit the stream itself may swing its acceleration across the range
    jerk = np.where(np.isfinite(jmax), jmax, 2.0 * amax / dt)
    v, acc, j = driver_view(samples, SAMPLE)
    assert np.all(v <= vmax * SLACK), (v, vmax)
    assert np.all(acc <= amax * SLACK), (acc, amax)
    assert np.all(j <= jerk * SLACK), (j, jerk)


def _assert_on_curve(pairs):
    for (p, v, a), meant in pairs:
        np.testing.assert_allclose(p, meant[0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(v, meant[1], rtol=0, atol=1e-7)
        np.testing.assert_allclose(a, meant[2], rtol=0, atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(streams(), st.data())
def test_controller_reference_holds_the_limits_tail_included(stream, data):
    cut = data.draw(st.integers(1, len(stream[4])))
    samples, ctrl, pairs = _run(stream, cut)
    _assert_within_limits(samples, stream)
    _assert_on_curve(pairs)  # one period after a message, at that message's points[0]
    # the tail ends at rest: the controller holds, the last samples do not move
    assert not ctrl.state(1e9)[1].any()
    np.testing.assert_allclose(samples[-3:], 0.0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(streams(), st.integers(2, 4), st.data())
def test_a_longer_horizon_rides_out_lost_messages_on_the_same_curve(stream, m, data):
    """With m periods of horizon, up to m - 1 lost messages in a row change nothing."""
    cycles = len(stream[4])
    lost = set()
    for k in range(1, cycles - 1):  # the last arrives: its tail, not an older one, ends it
        run_length = next(i for i in range(m) if k - 1 - i not in lost)
        if run_length < m - 1 and data.draw(st.booleans()):
            lost.add(k)
    dt = stream[3]
    samples, ctrl, pairs = _run(stream, horizon=m * dt, lost=lost)
    _assert_within_limits(samples, stream)
    _assert_on_curve(pairs)
    reference, _, _ = _run(stream, horizon=m * dt)
    np.testing.assert_allclose(samples, reference, rtol=0, atol=1e-7)


def test_curve_velocity_is_the_mean_of_consecutive_commands_and_positions_its_integral():
    dt = 0.004
    builder = TrajectoryCommand(OutputSettings(position_source='command'), 2)
    limits = OutputLimits(np.full(2, 10.0), np.full(2, 5000.0))
    previous = np.zeros(2)
    velocities = [np.array([0.01 * k, -0.02 * k * k]) for k in range(1, 8)]
    positions = [np.zeros(2)]
    for v in velocities:
        builder.update(v, (v - previous) / dt, np.zeros(2), dt, limits)
        p, mean, a = builder.knot
        np.testing.assert_allclose(mean, (v + previous) / 2.0, atol=1e-15)
        np.testing.assert_allclose(a, (v - previous) / dt, atol=1e-12)
        positions.append(p)
        previous = v
    # the positions are the integral of the curve whose acceleration is linear between the
    # samples: integrated here by fine steps, independently of the closed form
    accs = np.array([np.zeros(2)] + [(velocities[0]) / dt] + [
        (velocities[k] - velocities[k - 1]) / dt for k in range(1, len(velocities))
    ])
    fine = 1000
    p, w = np.zeros(2), np.zeros(2)
    for k in range(len(velocities)):
        for i in range(fine):
            s0, s1 = i / fine, (i + 1) / fine
            a0 = accs[k] + s0 * (accs[k + 1] - accs[k])
            a1 = accs[k] + s1 * (accs[k + 1] - accs[k])
            w_next = w + (a0 + a1) / 2.0 * (dt / fine)
            p = p + (w + w_next) / 2.0 * (dt / fine)
            w = w_next
        np.testing.assert_allclose(positions[k + 1], p, rtol=0, atol=1e-10)


def test_position_command_differences_are_the_commanded_velocity():
    dt = 0.002
    out = PositionCommand(OutputSettings(position_source='command'), 3)
    q = np.array([0.1, -0.2, 0.3])
    rng = np.random.default_rng(3)
    sent = [out.update(np.zeros(3), q, dt).copy()]
    velocities = rng.uniform(-1.0, 1.0, (50, 3))
    for v in velocities:
        # the measurement wanders: 'command' ignores it after the start
        sent.append(out.update(v, q + rng.normal(0.0, 0.01, 3), dt).copy())
    np.testing.assert_allclose(sent[0], q)
    np.testing.assert_allclose(np.diff(np.array(sent), axis=0) / dt, velocities, atol=1e-9)


def test_measured_source_steps_from_the_measurement():
    out = PositionCommand(OutputSettings(position_source='measured'), 2)
    out.update(np.array([1.0, 1.0]), np.zeros(2), 0.01)
    p = out.update(np.array([1.0, -1.0]), np.array([0.5, 0.5]), 0.01)
    np.testing.assert_allclose(p, [0.51, 0.49])


def test_bounded_source_stays_within_tolerance_of_a_blocked_arm_and_equals_command_else():
    dt, tol = 0.002, 0.05
    bounded = PositionCommand(OutputSettings('bounded', tol), 1)
    command = PositionCommand(OutputSettings('command', tol), 1)
    v = np.array([1.0])
    for k in range(20):  # the arm follows 1 ms behind: within tolerance, identical
        q = np.array([max(0.0, (k - 0.5) * dt)])
        np.testing.assert_array_equal(bounded.update(v, q, dt), command.update(v, q, dt))
    assert bounded.bounded_cycles == 0
    blocked = bounded.positions.copy()
    for _ in range(200):  # the arm is held where it is: the command waits at the tolerance
        p = bounded.update(v, blocked, dt)
        assert np.all(np.abs(p - blocked) <= tol + 1e-15)
    assert abs(p[0] - blocked[0] - tol) < 1e-12
    assert bounded.bounded_cycles > 0


def test_reset_starts_again_from_the_measurement():
    out = PositionCommand(OutputSettings(position_source='command'), 1)
    out.update(np.array([1.0]), np.zeros(1), 0.1)
    out.reset()
    np.testing.assert_allclose(out.update(np.zeros(1), np.array([2.0]), 0.1), [2.0])
    assert out.rest() is not None


def test_trajectory_rest_after_zero_velocity_ends_at_rest_without_a_tail_none_while_moving():
    dt = 0.004
    limits = OutputLimits(np.full(2, 10.0), np.full(2, 5000.0))
    out = TrajectoryCommand(OutputSettings(horizon=2 * dt), 2)
    assert out.rest(dt, limits) is None  # nothing sent: nothing to hold
    out.update(np.array([0.02, 0.0]), np.array([5.0, 0.0]), np.zeros(2), dt, limits)
    assert out.rest(dt, limits) is None  # moving: the last tail brakes, a message would not
    out.update(np.zeros(2), np.array([-5.0, 0.0]), np.zeros(2), dt, limits)
    rest = out.rest(dt, limits)
    np.testing.assert_allclose(rest.times, [dt, 2 * dt])  # the two curve states, no tail
    assert rest.velocities[0].any()  # the state before: still slowing (v = 0 - a dt / 2)
    assert not rest.velocities[-1].any() and not rest.accelerations[-1].any()


@settings(max_examples=100, deadline=None)
@given(
    st.integers(1, 7).flatmap(lambda n: st.tuples(*(
        st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n) for _ in range(2)
    ), st.lists(st.floats(1.0, 20.0), min_size=n, max_size=n),
        st.lists(st.floats(50.0, 1e4), min_size=n, max_size=n)))
)
def test_tail_ends_at_rest_and_brakes_along_one_direction(case):
    v, a, amax, jmax = (np.array(x) for x in case)
    a = np.clip(a, -amax, amax)
    tail = braking_tail(np.zeros(len(v)), v, a, amax, jmax)
    if not (v.any() or a.any()):
        assert len(tail.times) == 0
        return
    assert np.all(np.diff(tail.times) > 0.0) and tail.times[0] > 0.0
    assert not tail.velocities[-1].any() and not tail.accelerations[-1].any()
    assert np.all(np.abs(tail.accelerations) <= amax * SLACK)
    # after phase 1 (accelerations ended) the velocities are multiples of one direction
    ended = np.flatnonzero(~tail.accelerations.any(axis=1))
    start = tail.velocities[ended[0]]
    if start.any():
        unit = start / np.abs(start).max()  # scaled first: a tiny speed's norm underflows
        unit /= np.linalg.norm(unit)
        for w in tail.velocities[ended[0]:]:
            np.testing.assert_allclose(w, (w @ unit) * unit, atol=1e-9)
            assert w @ unit >= -1e-12


def test_bad_settings_and_limits_are_config_errors():
    for bad in (
        {'position_source': 'lagged'},
        {'position_tolerance': 0.0},
        {'position_tolerance': math.nan},
        {'horizon': -0.001},
        {'stamp': 'now'},
    ):
        with pytest.raises(ConfigError):
            OutputSettings(**bad)
    with pytest.raises(ConfigError):
        OutputLimits(np.array([1.0, math.nan]), np.array([1.0, 1.0]))
    with pytest.raises(ConfigError):
        OutputLimits(np.array([1.0, 1.0]), np.array([1.0, 0.0]))
    with pytest.raises(ConfigError):
        OutputLimits(np.array([1.0, 1.0]), np.array([1.0]))
    # nan jerk = no jerk limit: derived from the acceleration and the period
    limits = OutputLimits(np.array([2.0]), np.array([math.nan]))
    np.testing.assert_allclose(limits.jerk_in_force(0.004), [500.0])


def test_non_finite_inputs_are_input_errors():
    out = TrajectoryCommand(OutputSettings(), 2)
    limits = OutputLimits(np.ones(2), np.ones(2))
    with pytest.raises(InputError):
        out.update(np.array([math.nan, 0.0]), np.zeros(2), np.zeros(2), 0.004, limits)
    with pytest.raises(InputError):
        PositionCommand(OutputSettings(), 2).update(np.zeros(3), np.zeros(2), 0.004)


def test_an_early_message_within_the_schedule_stays_within_the_stream_margin():
    """
    Keep a message EARLY_SHARE early on its stamp: its quintic stays within the margin.

    The controller's quintic from the receipt then spans the curve state at the stamp. Over
    the worst change of jerk there, its jerk stays within the stream's margin (the stream
    keeps 1/INTERPOLATION_MARGIN of the limit).
    """
    T = 1.0 + EARLY_SHARE  # from the receipt, early by EARLY_SHARE periods, to points[0]
    worst = 0.0
    for j1, j2 in [(1.0, -1.0), (-1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]:
        s = EARLY_SHARE  # the change of jerk, at the stamp
        a1, v1, p1 = j1 * s, j1 * s * s / 2, j1 * s ** 3 / 6
        d = T - s
        end = (p1 + v1 * d + a1 * d * d / 2 + j2 * d ** 3 / 6, v1 + a1 * d + j2 * d * d / 2,
               a1 + j2 * d)  # fmt: skip
        c = quintic(*(np.zeros(1),) * 3, *(np.array([x]) for x in end), T)
        for t in np.linspace(0.0, T, 401):
            worst = max(worst, abs(float(6 * c[3, 0] + 24 * c[4, 0] * t + 60 * c[5, 0] * t * t)))
    assert 1.0 < worst <= INTERPOLATION_MARGIN  # over the pieces' jerk, within the margin


def test_stamp_schedule_is_one_period_apart_while_on_time_and_restarts_when_not():
    dt = 0.004
    period = 4_000_000
    schedule = StampSchedule()
    start = 1_700_000_000_123_456_789
    rng = np.random.default_rng(5)
    # each cycle up to a fifth of a period late, as a timer fires: on the grid of the first
    # once it starts at the earliest phase (a cycle earlier than the schedule restarts it)
    times = [start + k * period + int(rng.uniform(0.0, 0.2) * period) for k in range(100)]
    times[0] = start
    stamps = [schedule.stamp(t, dt) for t in times]
    assert stamps[0] == start  # the first is the clock's time
    assert set(np.diff(stamps)) == {period}
    assert schedule.restarts == 0
    early = StampSchedule()
    early.stamp(start, dt)
    assert early.stamp(start + period - 60_000, dt) == start + period  # 1.5 % early: kept
    assert early.stamp(start + 2 * period - 100_000, dt) == start + 2 * period - 100_000
    assert early.restarts == 1  # 2.5 % early: a restart at the clock's time
    assert early.stamp(start + 3 * period - 100_000 + 500, dt) == start + 3 * period - 100_000
    assert early.restarts == 1  # then late by 0.5 us: on the new grid
    late = start + 100 * period + period  # a cycle a whole period late
    assert schedule.stamp(late, dt) == late and schedule.restarts == 1
    schedule.reset()
    assert schedule.stamp(late + 7, dt) == late + 7 and schedule.restarts == 1
    # allowed to be late by up to `late` (the horizon less a period): the schedule holds
    held = [schedule.stamp(late + 7 + k * period + int(0.9 * period), dt, late=0.004)
            for k in range(1, 4)]
    assert held == [late + 7 + k * period for k in range(1, 4)] and schedule.restarts == 1
    assert schedule.stamp(late + 7 + 5 * period + 2 * period, dt, late=0.004) != (
        late + 7 + 5 * period) and schedule.restarts == 2  # later than that: a restart
