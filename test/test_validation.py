"""Tests of singular_filter.core.validation: twists, joint states, stamps and frames."""

import array
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.validation import (
    check_stamp,
    check_twist,
    map_joint_state,
    resolve_frame,
)

# ---------------------------------------------------------------- twists

FIELDS = [f'{part}.{axis}' for part in ('linear', 'angular') for axis in 'xyz']


def test_valid_twist_is_returned_as_linear_then_angular():
    """A sane twist comes back as the (6,) vector [v; w]."""
    out = check_twist([0.1, -0.2, 0.3], (0.4, 0.5, -0.6), 10.0, 10.0)
    np.testing.assert_array_equal(out, [0.1, -0.2, 0.3, 0.4, 0.5, -0.6])
    assert out.shape == (6,)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize('index', range(6))
def test_non_finite_component_is_rejected_and_named(index, bad):
    """A non-finite entry anywhere raises InputError naming that field."""
    values = np.zeros(6)
    values[index] = bad
    with pytest.raises(InputError, match=FIELDS[index].replace('.', r'\.')):
        check_twist(values[:3], values[3:], 10.0, 10.0)


@pytest.mark.parametrize(
    'linear, angular, field',
    [
        ([3.0, 4.0, 0.0], [0.0, 0.0, 0.0], 'linear'),  # norm 5 > 4.9
        ([0.0, 0.0, 0.0], [0.0, 0.0, -2.0], 'angular'),  # norm 2 > 1.9
    ],
)
def test_absurd_norm_is_rejected_with_its_value(linear, angular, field):
    """A twist whose norm exceeds the absurd threshold raises InputError naming field and norm."""
    with pytest.raises(InputError, match=rf'{field} norm (5|2) '):
        check_twist(linear, angular, 4.9, 1.9)


def test_norm_at_the_threshold_is_accepted():
    """The threshold itself is allowed (the check is 'above', not 'at')."""
    check_twist([3.0, 4.0, 0.0], [0.0, 0.0, 2.0], 5.0, 2.0)


def test_huge_components_are_rejected_not_overflowed():
    """Components near the float maximum (norm overflows to inf) are still rejected."""
    with pytest.raises(InputError):
        check_twist([1e308, 1e308, 1e308], [0, 0, 0], 1e300, 1.0)


@pytest.mark.parametrize(
    'linear, error',
    [
        ([0.0, 0.0], ShapeError),
        (['a', 0.0, 0.0], InputError),
    ],
)
def test_malformed_twist_fields(linear, error):
    """A wrong-length or non-numeric field raises ShapeError / InputError."""
    with pytest.raises(error):
        check_twist(linear, [0.0, 0.0, 0.0], 1.0, 1.0)


@pytest.mark.parametrize('max_linear', [0.0, -1.0, math.nan])
def test_bad_threshold_is_a_config_error(max_linear):
    """A non-positive or NaN threshold is a configuration error."""
    with pytest.raises(ConfigError):
        check_twist([0, 0, 0], [0, 0, 0], max_linear, 1.0)


# ---------------------------------------------------------------- joint states

REQUIRED = ['j1', 'j2', 'j3']


@settings(max_examples=60, deadline=None)
@given(
    st.permutations(['j1', 'j2', 'j3', 'gripper', 'head_pan']),
    st.lists(st.floats(-3.0, 3.0), min_size=5, max_size=5),
)
def test_joint_state_is_mapped_by_name(order, values):
    """Whatever the message order and extra joints, q[k] is the position named REQUIRED[k]."""
    by_name = dict(zip(['j1', 'j2', 'j3', 'gripper', 'head_pan'], values))
    positions = [by_name[name] for name in order]
    velocities = [10.0 * by_name[name] for name in order]
    sample = map_joint_state(order, positions, velocities, REQUIRED)
    np.testing.assert_array_equal(sample.q, [by_name[n] for n in REQUIRED])
    np.testing.assert_array_equal(sample.qdot, [10.0 * by_name[n] for n in REQUIRED])


def test_message_arrays_and_empty_velocity_are_accepted():
    """array.array fields (as rclpy gives them) work; an empty velocity maps to None."""
    q, qdot = map_joint_state(
        ['j3', 'j1', 'j2'], array.array('d', [3.0, 1.0, 2.0]), array.array('d'), REQUIRED
    )
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    assert qdot is None


def test_missing_joint_is_named():
    """A missing required joint raises InputError naming it."""
    with pytest.raises(InputError, match='j2'):
        map_joint_state(['j1', 'j3'], [0.0, 0.0], [], REQUIRED)


@pytest.mark.parametrize(
    'positions, velocities, lengths',
    [
        ([0.0, 0.0], [], r'3 names but 2 positions'),
        ([0.0, 0.0, 0.0], [0.0], r'3 names but 1 velocities'),
    ],
)
def test_length_mismatch_prints_lengths(positions, velocities, lengths):
    """Arrays whose length differs from the names raise InputError printing both lengths."""
    with pytest.raises(InputError, match=lengths):
        map_joint_state(REQUIRED, positions, velocities, REQUIRED)


def test_duplicate_names_are_rejected():
    """A name listed twice makes the message ambiguous and is rejected."""
    with pytest.raises(InputError, match='twice'):
        map_joint_state(['j1', 'j2', 'j3', 'j1'], [0.0] * 4, [], REQUIRED)


def test_duplicate_required_names_are_a_config_error():
    """Duplicates in the required list are a configuration error, not an input error."""
    with pytest.raises(ConfigError):
        map_joint_state(['j1'], [0.0], [], ['j1', 'j1'])


@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_non_finite_required_position_is_rejected(bad):
    """A non-finite position of a required joint raises InputError naming the joint."""
    with pytest.raises(InputError, match='j2'):
        map_joint_state(REQUIRED, [0.0, bad, 0.0], [], REQUIRED)


def test_non_finite_values_of_ignored_joints_are_harmless():
    """A NaN in a joint we do not use does not reject the message."""
    q, _ = map_joint_state(REQUIRED + ['gripper'], [1.0, 2.0, 3.0, math.nan], [], REQUIRED)
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])


def test_non_finite_velocity_means_unknown_velocity():
    """A NaN velocity (joint_state_broadcaster's 'no interface') gives qdot=None, q kept."""
    q, qdot = map_joint_state(REQUIRED, [1.0, 2.0, 3.0], [0.0, math.nan, 0.0], REQUIRED)
    np.testing.assert_array_equal(q, [1.0, 2.0, 3.0])
    assert qdot is None


# ---------------------------------------------------------------- stamps


def test_fresh_stamp_reports_its_age():
    """A recent stamp is accepted and its age is now - stamp."""
    res = check_stamp(99.9, 100.0, max_age=0.5, max_future=0.1)
    assert res.stamped and res.age == pytest.approx(0.1)


def test_zero_stamp_is_unstamped():
    """A zero stamp is accepted as unstamped, whatever the clock says."""
    res = check_stamp(0.0, 1.7e9, max_age=0.5, max_future=0.1)
    assert not res.stamped and res.age == 0.0


def test_old_stamp_is_rejected():
    """A stamp older than max_age raises InputError quoting the age."""
    with pytest.raises(InputError, match=r'1\.000 s old'):
        check_stamp(99.0, 100.0, max_age=0.5, max_future=0.1)


def test_future_stamp_is_rejected_and_hints_at_clocks():
    """A stamp too far in the future raises InputError that points at use_sim_time."""
    with pytest.raises(InputError, match='use_sim_time'):
        check_stamp(101.0, 100.0, max_age=0.5, max_future=0.1)
    check_stamp(100.05, 100.0, max_age=0.5, max_future=0.1)  # small skew tolerated


@pytest.mark.parametrize(
    'args, error',
    [
        ((math.nan, 100.0, 0.5, 0.1), InputError),
        ((100.0, math.inf, 0.5, 0.1), InputError),
        ((100.0, 100.0, 0.0, 0.1), ConfigError),
        ((100.0, 100.0, 0.5, -0.1), ConfigError),
    ],
)
def test_bad_stamp_arguments(args, error):
    """Non-finite times are input errors; non-positive tolerances are config errors."""
    with pytest.raises(error):
        check_stamp(*args)


# ---------------------------------------------------------------- frames


@pytest.mark.parametrize(
    'frame, expected',
    [
        ('', 'base'),
        ('base_link', 'base'),
        ('/base_link', 'base'),
        ('tool0', 'tip'),
        ('/tool0', 'tip'),
    ],
)
def test_known_frames_resolve(frame, expected):
    """Empty and base frame ids mean base, the tip frame means tip (leading '/' ignored)."""
    assert resolve_frame(frame, 'base_link', 'tool0') == expected


def test_unknown_frame_names_itself_and_the_accepted_ones():
    """An unknown frame raises InputError listing the frame and both accepted frames."""
    with pytest.raises(InputError) as info:
        resolve_frame('world', 'base_link', 'tool0')
    text = str(info.value)
    assert "'world'" in text and "'base_link'" in text and "'tool0'" in text
