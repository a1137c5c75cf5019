"""The driver's judge: verdicts against finite differences of known signals at its rate."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.driver_limits import (
    ACCELERATION_PER_VELOCITY,
    DriverLimits,
    JERK_PER_VELOCITY,
    resolve_driver_limits,
)
from singular_filter.core.errors import ConfigError
from singular_filter.core.joint_limits_file import parse_joint_limits
from singular_filter.core.limit_judge import LimitJudge

DT = 1e-3  # a Franka's 1 kHz
V, A, J = 2.0, 10.0, 5000.0
NO_JERK = DriverLimits(np.array([V, V]), np.array([A, A]), np.array([np.inf, np.inf]))
FRANKA_LIKE = DriverLimits(np.array([V, V]), np.array([A, A]), np.array([J, J]))


def _judge_velocities(limits, velocities):
    """Return the first violation of a (K, 2) stream of velocity samples, from rest."""
    judge = LimitJudge(limits, DT, np.zeros(2))
    for v in velocities:
        found = judge.judge_velocity(v)
        if found is not None:
            return found
    return None


def _ramp(slope, samples, joint=1):
    """Velocity samples v_k = slope * (k + 1) * DT on one joint: acceleration ``slope``."""
    v = np.zeros((samples, 2))
    v[:, joint] = slope * DT * np.arange(1, samples + 1)
    return v


def test_a_step_faults_on_acceleration_with_the_step_over_one_period():
    """A velocity step s from rest is an acceleration s / dt at the first sample."""
    step = np.tile([0.05, 0.0], (5, 1))
    found = _judge_velocities(FRANKA_LIKE, step)
    assert (found.sample, found.joint, found.quantity) == (0, 0, 'acceleration')
    assert found.value == pytest.approx(0.05 / DT) and found.limit == A


@pytest.mark.parametrize('factor, faults', [(0.999, False), (1.001, True)])
def test_a_ramp_just_under_the_acceleration_limit_passes_and_just_over_faults(factor, faults):
    """A velocity ramp of slope factor x A: no violation below, the first sample above."""
    found = _judge_velocities(NO_JERK, _ramp(factor * A, 150))
    assert (found is not None) == faults
    if faults:
        assert (found.sample, found.joint, found.quantity) == (0, 1, 'acceleration')
        assert found.value == pytest.approx(factor * A)


@pytest.mark.parametrize('factor, faults', [(0.999, False), (1.001, True)])
def test_an_acceleration_ramp_just_under_the_jerk_limit_passes_and_just_over_faults(
    factor, faults
):
    """v_k = j dt^2 (k+1)(k+2)/2: acceleration j dt (k+1), jerk j; judged against J."""
    jerk = factor * J
    k = np.arange(1, A / (jerk * DT))  # stay under the acceleration limit
    v = np.zeros((k.size, 2))
    v[:, 0] = jerk * DT**2 * k * (k + 1) / 2
    found = _judge_velocities(FRANKA_LIKE, v)
    assert (found is not None) == faults
    if faults:
        assert (found.sample, found.joint, found.quantity) == (0, 0, 'jerk')
        assert found.value == pytest.approx(jerk)


def test_a_velocity_over_its_limit_faults_as_velocity():
    """A ramp that passes V is caught on velocity at the first sample above it."""
    found = _judge_velocities(NO_JERK, _ramp(0.9 * A, 400))
    assert found.quantity == 'velocity' and found.sample == int(np.ceil(V / (0.9 * A * DT))) - 1


def test_position_samples_are_judged_through_their_differences():
    """Positions integrating a ramp give the ramp's verdicts; a position step faults."""
    for slope, faults in ((0.999 * A, False), (1.001 * A, True)):
        judge = LimitJudge(NO_JERK, DT, np.array([0.3, -0.2]))
        positions = np.array([0.3, -0.2]) + np.cumsum(_ramp(slope, 100), axis=0) * DT
        verdicts = [judge.judge_position(p) for p in positions]
        assert any(v is not None for v in verdicts) == faults
    judge = LimitJudge(FRANKA_LIKE, DT, np.zeros(2))
    found = judge.judge_position([0.0, 0.01])  # 1 cm in one period: 10 rad/s over V
    assert (found.joint, found.quantity) == (1, 'velocity')
    assert found.value == pytest.approx(0.01 / DT)


streams = st.lists(
    st.lists(st.floats(-2.5, 2.5), min_size=2, max_size=2), min_size=1, max_size=40
)


@settings(max_examples=60, deadline=None)
@given(stream=streams, scale=st.sampled_from([1e-4, 1e-3, 1e-2, 1.0]))
def test_the_first_violation_is_the_first_over_limit_finite_difference(stream, scale):
    """Against np.diff from rest: the same first sample, and its quantity is one over there."""
    v = np.array(stream) * scale
    padded = np.vstack([np.zeros((2, 2)), v])
    acc = np.diff(padded, axis=0) / DT
    jerk = np.diff(acc, axis=0) / DT
    over = (
        (np.abs(v) > V * (1 + 1e-9))
        | (np.abs(acc[1:]) > A * (1 + 1e-9))
        | (np.abs(jerk) > J * (1 + 1e-9))
    )
    found = _judge_velocities(FRANKA_LIKE, v)
    bad = np.flatnonzero(over.any(axis=1))
    if bad.size == 0:
        assert found is None
        return
    assert found.sample == bad[0]
    values = {'velocity': v, 'acceleration': acc[1:], 'jerk': jerk}[found.quantity]
    assert found.value == values[bad[0], found.joint]
    assert abs(found.value) > found.limit


def test_defaults_derive_from_velocity_and_the_tighter_source_holds():
    """No source: the convention (2 v, 1000 v); a file and parameters: the smaller, named."""
    text = (
        'joint_limits:\n  a: {has_acceleration_limits: true, max_acceleration: 3.0,'
        ' has_velocity_limits: true, max_velocity: 1.0}\n'
    )
    file = parse_joint_limits(text, ('a', 'b'), source='f.yaml')
    plain = resolve_driver_limits([2.0, 4.0])
    v = np.array([2.0, 4.0])
    np.testing.assert_array_equal(plain.limits.acceleration, ACCELERATION_PER_VELOCITY * v)
    np.testing.assert_array_equal(plain.limits.jerk, JERK_PER_VELOCITY * v)
    mixed = resolve_driver_limits([2.0, 4.0], file, acceleration=[5.0, 5.0])
    np.testing.assert_array_equal(mixed.limits.velocity, [1.0, 4.0])
    np.testing.assert_array_equal(mixed.limits.acceleration, [3.0, 5.0])
    # from the tighter velocity
    np.testing.assert_array_equal(mixed.limits.jerk, JERK_PER_VELOCITY * np.array([1.0, 4.0]))
    assert mixed.sources['acceleration'] == ('f.yaml', 'acceleration_limits')
    assert mixed.sources['velocity'] == ('f.yaml', 'URDF')
    assert 'a: 1 rad/s (f.yaml)' in mixed.describe(('a', 'b'))


@pytest.mark.parametrize(
    'kwargs, words',
    [
        ({'urdf_velocity': [np.inf, 1.0]}, 'no velocity limit'),
        ({'urdf_velocity': [1.0, 1.0], 'acceleration': [1.0]}, 'acceleration_limits'),
        ({'urdf_velocity': [1.0, 1.0], 'jerk': [1.0, 0.0]}, 'jerk_limits'),
    ],
)
def test_unusable_limits_are_config_errors(kwargs, words):
    """A joint with no velocity limit anywhere, or a parameter of the wrong size or sign."""
    with pytest.raises(ConfigError, match=words):
        resolve_driver_limits(**kwargs)
