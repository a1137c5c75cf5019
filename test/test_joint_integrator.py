"""Tests of the simulator's ROS-free joint integrator."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.joint_integrator import JointIntegrator

LOWER = np.array([-1.0, -2.0, -math.inf])
UPPER = np.array([1.0, 2.0, math.inf])
Q0 = np.array([0.1, -0.3, 5.0])

speeds = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3)
partitions = st.lists(st.floats(1e-4, 0.05), min_size=1, max_size=30)


def _integrator(timeout=10.0, q0=Q0):
    return JointIntegrator(LOWER, UPPER, q0, command_timeout=timeout)


@settings(max_examples=40, deadline=None)
@given(v=speeds, dts=partitions)
def test_constant_command_is_integrated_exactly_for_any_step_partition(v, dts):
    """Within the limits, q(t) = clip(q0 + v (t - t0)), whatever the step times."""
    integ = _integrator()
    integ.step(0.0)
    integ.set_command(v, 0.0)
    t = 0.0
    for dt in dts:
        t += dt
        out = integ.step(t)
    expected = np.clip(Q0 + np.array(v) * t, LOWER, UPPER)
    np.testing.assert_allclose(out.q, expected, rtol=0, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(v=speeds, timeout=st.floats(0.01, 0.2), dts=partitions)
def test_motion_stops_exactly_one_timeout_after_the_last_command(v, timeout, dts):
    """The displacement is v * min(t, timeout) and the reported speed is 0 after expiry."""
    integ = _integrator(timeout=timeout)
    integ.step(0.0)
    integ.set_command(v, 0.0)
    t = 0.0
    for dt in dts:
        t += dt
        integ.step(t)
    t_end = t + timeout + 0.01
    integ.step(t_end)  # straddles the expiry: moves for part of the interval
    late = integ.step(t_end + 0.01)
    expected = np.clip(Q0 + np.array(v) * min(t_end, timeout), LOWER, UPPER)
    np.testing.assert_allclose(late.q, expected, rtol=0, atol=1e-12)
    assert not late.command_fresh
    assert np.all(late.qdot == 0.0)


@settings(max_examples=40, deadline=None)
@given(v=speeds, dts=partitions)
def test_positions_never_leave_the_limits_and_clamped_joints_report_zero_speed(v, dts):
    """Every step keeps lower <= q <= upper; a clamped joint's reported speed is 0."""
    integ = JointIntegrator(LOWER, UPPER, [0.99, -1.99, 0.0], command_timeout=10.0)
    integ.step(0.0)
    cmd = np.array(v) * 50.0
    integ.set_command(cmd, 0.0)
    t = 0.0
    for dt in dts:
        t += dt
        out = integ.step(t)
        assert np.all(out.q >= LOWER) and np.all(out.q <= UPPER)
        assert np.all(out.qdot[out.clamped] == 0.0)
        assert np.all(out.qdot[~out.clamped] == cmd[~out.clamped])


def test_joint_pushing_into_its_limit_is_clamped_and_counted():
    """A joint driven past its upper limit stops on it, is flagged, and clamp_events counts."""
    integ = JointIntegrator(LOWER, UPPER, [0.9, 0.0, 0.0], command_timeout=10.0)
    integ.step(0.0)
    integ.set_command([1.0, 0.5, 0.5], 0.0)
    first = integ.step(0.05)
    assert not first.clamped.any() and integ.clamp_events == 0
    out = integ.step(1.0)
    assert out.q[0] == UPPER[0]
    assert out.clamped.tolist() == [True, False, False]
    assert out.qdot[0] == 0.0 and out.qdot[1] == 0.5
    again = integ.step(1.5)
    assert again.clamped[0] and again.q[0] == UPPER[0]
    assert integ.clamp_events == 2


def test_motion_away_from_a_limit_is_allowed():
    """A joint sitting on a limit moves freely in the direction that leaves it."""
    integ = JointIntegrator(LOWER, UPPER, [1.0, 0.0, 0.0], command_timeout=10.0)
    integ.step(0.0)
    integ.set_command([-0.5, 0.0, 0.0], 0.0)
    out = integ.step(0.2)
    assert not out.clamped.any()
    assert out.q[0] == pytest.approx(0.9, abs=1e-15)


@pytest.mark.parametrize(
    'bad, error',
    [
        ([math.nan, 0.0, 0.0], InputError),
        ([0.0, math.inf, 0.0], InputError),
        ([0.0, 0.0], ShapeError),
        ([0.0, 0.0, 0.0, 0.0], ShapeError),
        (['a', 0.0, 0.0], InputError),
    ],
)
def test_invalid_commands_raise_and_leave_the_previous_command_in_force(bad, error):
    """A rejected command changes nothing: the arm keeps following the last valid command."""
    integ = _integrator()
    integ.step(0.0)
    integ.set_command([0.1, 0.0, 0.0], 0.0)
    with pytest.raises(error):
        integ.set_command(bad, 0.5)
    out = integ.step(1.0)
    np.testing.assert_allclose(out.q, Q0 + [0.1, 0.0, 0.0], atol=1e-15)
    assert np.all(np.isfinite(out.q))


def test_no_command_means_no_motion():
    """Before any command the arm stays at q0 and reports zero speed."""
    integ = _integrator()
    integ.step(0.0)
    out = integ.step(3.0)
    assert np.array_equal(out.q, Q0) and np.all(out.qdot == 0.0)


def test_clock_going_backwards_integrates_nothing():
    """A step to an earlier time than the previous one leaves q unchanged."""
    integ = _integrator()
    integ.step(10.0)
    integ.set_command([0.1, 0.1, 0.1], 10.0)
    before = integ.step(10.5).q
    after = integ.step(9.0).q
    assert np.array_equal(before, after)


@pytest.mark.parametrize(
    'kwargs',
    [
        {'lower': [-1.0], 'upper': [1.0], 'q0': [2.0], 'command_timeout': 0.1},
        {'lower': [-1.0], 'upper': [1.0], 'q0': [math.nan], 'command_timeout': 0.1},
        {'lower': [1.0], 'upper': [-1.0], 'q0': [0.0], 'command_timeout': 0.1},
        {'lower': [-1.0], 'upper': [1.0], 'q0': [0.0], 'command_timeout': 0.0},
        {'lower': [-1.0], 'upper': [1.0], 'q0': [0.0], 'command_timeout': math.inf},
    ],
)
def test_invalid_configuration_raises_config_error(kwargs):
    """q0 outside the limits, crossed limits or a non-positive timeout are ConfigErrors."""
    with pytest.raises(ConfigError):
        JointIntegrator(**kwargs)


def test_mismatched_lengths_raise_shape_error():
    """Limits and q0 of different lengths are a ShapeError naming both shapes."""
    with pytest.raises(ShapeError, match=r'\(2,\)'):
        JointIntegrator([-1.0, -1.0], [1.0, 1.0], [0.0], command_timeout=0.1)
