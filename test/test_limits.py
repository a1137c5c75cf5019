"""Tests of singular_filter.core.limits: uniform velocity scaling and the position guard."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.limits import (
    blocked_checked,
    caps_checked,
    guard_position_limits,
    Headroom,
    scale_to_velocity_limits,
)

N = 6
speeds = arrays(float, N, elements=st.floats(-1e6, 1e6, allow_nan=False))
limits = arrays(float, N, elements=st.one_of(st.floats(1e-3, 1e3), st.just(math.inf)))


@settings(max_examples=150, deadline=None)
@given(speeds, limits)
def test_scaled_speeds_never_exceed_limits(qdot, lim):
    """Every scaled joint speed is within its limit."""
    out = scale_to_velocity_limits(qdot, lim).qdot
    assert np.all(np.abs(out) <= lim)


@settings(max_examples=150, deadline=None)
@given(speeds, limits)
def test_scaling_keeps_direction_and_is_tight(qdot, lim):
    """The output is s*qdot with s in (0, 1], and when s < 1 some joint sits at its limit."""
    res = scale_to_velocity_limits(qdot, lim)
    assert 0.0 < res.scale <= 1.0
    np.testing.assert_allclose(res.qdot, res.scale * qdot, rtol=1e-12, atol=0.0)
    if res.scale < 1.0:
        ratio = np.max(np.abs(res.qdot) / lim)
        assert ratio == pytest.approx(1.0, rel=1e-12)


def test_within_limits_is_untouched():
    """Speeds already inside their limits come back unchanged with scale 1."""
    qdot = np.array([0.5, -0.2, 0.0, 1.0, -1.0, 0.3])
    res = scale_to_velocity_limits(qdot, np.full(6, 1.0))
    assert res.scale == 1.0
    np.testing.assert_array_equal(res.qdot, qdot)


def test_uniform_scaling_differs_from_clipping_in_direction():
    """Per-joint clipping would bend the direction; the uniform factor keeps it (cosine 1)."""
    qdot = np.array([4.0, 1.0])
    lim = np.array([1.0, 1.0])
    out = scale_to_velocity_limits(qdot, lim).qdot
    clipped = np.clip(qdot, -lim, lim)
    cos = lambda a, b: a @ b / (np.linalg.norm(a) * np.linalg.norm(b))  # noqa: E731
    assert cos(out, qdot) == pytest.approx(1.0, abs=1e-15)
    assert cos(clipped, qdot) < 0.9
    np.testing.assert_allclose(out, [1.0, 0.25])


def test_zero_speed_and_infinite_limits_give_scale_one():
    """A zero command and joints without limits are never scaled."""
    assert scale_to_velocity_limits(np.zeros(3), np.ones(3)).scale == 1.0
    res = scale_to_velocity_limits(np.array([1e9, -1e9]), np.array([math.inf, math.inf]))
    assert res.scale == 1.0


@pytest.mark.parametrize('bad', [0.0, -1.0, math.nan])
def test_non_positive_limit_is_a_config_error(bad):
    """A zero, negative or NaN velocity limit raises ConfigError."""
    with pytest.raises(ConfigError):
        scale_to_velocity_limits(np.ones(2), np.array([1.0, bad]))


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_speed_is_an_input_error(bad):
    """Scaling refuses non-finite speeds instead of turning them into plausible numbers."""
    with pytest.raises(InputError):
        scale_to_velocity_limits(np.array([0.1, bad]), np.ones(2))


def test_length_mismatch_is_a_shape_error():
    """Limits of the wrong length raise ShapeError printing the shape."""
    with pytest.raises(ShapeError, match=r'\(3,\)'):
        scale_to_velocity_limits(np.ones(3), np.ones(2))


LOWER = np.array([-1.0, -1.0, -1.0])
UPPER = np.array([1.0, 1.0, 1.0])


@pytest.mark.parametrize(
    'q, qdot, blocked',
    [
        (0.95, +1.0, True),  # inside upper band, moving further in
        (0.95, -1.0, False),  # inside upper band, moving out
        (1.20, +1.0, True),  # beyond upper limit, moving further out
        (1.20, -1.0, False),  # beyond upper limit, driven back: allowed
        (-0.95, -1.0, True),  # inside lower band, moving in
        (-0.95, +1.0, False),
        (0.0, +5.0, False),  # middle of the range
        (0.95, 0.0, False),  # at rest inside the band
    ],
)
def test_guard_blocks_only_motion_into_a_limit(q, qdot, blocked):
    """A joint in the margin band (or beyond) is blocked iff its speed points further in."""
    guard = guard_position_limits([q], [qdot], [-1.0], [1.0], margin=0.1)
    assert bool(guard.blocked[0]) is blocked


@settings(max_examples=150, deadline=None)
@given(
    arrays(float, 3, elements=st.floats(-2.0, 2.0)),
    arrays(float, 3, elements=st.floats(-10.0, 10.0)),
    st.floats(0.0, 0.5),
)
def test_guarded_motion_never_goes_further_into_a_limit(q, qdot, margin):
    """After zeroing blocked joints, no joint in a margin band moves towards its limit."""
    guard = guard_position_limits(q, qdot, LOWER, UPPER, margin)
    safe = np.where(guard.blocked, 0.0, qdot)
    near_upper = q >= UPPER - margin
    near_lower = q <= LOWER + margin
    assert np.all(safe[near_upper] <= 0.0)
    assert np.all(safe[near_lower] >= 0.0)
    # and nothing was blocked that did not need it
    assert np.all(guard.blocked <= (near_upper | near_lower))
    assert guard.any_blocked == bool(np.any(guard.blocked))


def test_continuous_and_unbounded_joints_are_never_blocked():
    """Continuous joints and joints with infinite limits are never blocked."""
    q = np.array([5.0, 5.0, 5.0])
    qdot = np.array([1.0, 1.0, 1.0])
    lower = np.array([-1.0, -math.inf, -1.0])
    upper = np.array([1.0, math.inf, 1.0])
    guard = guard_position_limits(q, qdot, lower, upper, 0.1, continuous=[True, False, False])
    np.testing.assert_array_equal(guard.blocked, [False, False, True])


@pytest.mark.parametrize(
    'kwargs, error',
    [
        ({'margin': -0.1}, ConfigError),
        ({'margin': math.nan}, ConfigError),
        ({'lower': [2.0], 'upper': [1.0]}, ConfigError),
        ({'q': [math.nan]}, InputError),
        ({'qdot': [math.inf]}, InputError),
        ({'qdot': [1.0, 2.0]}, ShapeError),
        ({'continuous': [True, False]}, ShapeError),
    ],
)
def test_guard_rejects_bad_arguments(kwargs, error):
    """Bad margins, inverted limits, non-finite state and wrong lengths raise the right error."""
    args = {
        'q': [0.0],
        'qdot': [0.0],
        'lower': [-1.0],
        'upper': [1.0],
        'margin': 0.1,
        'continuous': None,
    }
    args.update(kwargs)
    with pytest.raises(error):
        guard_position_limits(**args)


# ---------------------------------------------------------------- the headroom test

HEAD_LOWER = np.array([-2.0, -1.0, -math.inf, -3.0, 0.0, -1.5])
HEAD_UPPER = np.array([2.0, 1.0, 1.0, 3.0, math.inf, 1.5])
HEAD_CONTINUOUS = np.array([False, False, False, True, False, False])


@settings(max_examples=300, deadline=None)
@given(
    arrays(float, N, elements=st.floats(-3.5, 3.5)),
    arrays(float, N, elements=st.floats(-1.0, 1.0)),
    arrays(float, N, elements=st.floats(1e-3, 10.0)),
    st.floats(1e-4, 0.2),
    st.floats(0.0, 0.3),
)
def test_headroom_clear_means_no_block_and_no_cap(q, direction, lim, period, margin):
    """
    Where Headroom says clear, no speed within the limits is blocked or capped below them.

    Speeds up to the velocity limit in either direction: the guard blocks none and every
    travel cap is at least the joint's limit, so min(limit, cap) is the limit.
    """
    head = Headroom(HEAD_LOWER, HEAD_UPPER, margin, HEAD_CONTINUOUS, lim)
    if not head.clear(q, period):
        return
    for qdot in (direction * lim, lim, -lim):
        blocked = blocked_checked(q, qdot, HEAD_LOWER, HEAD_UPPER, margin, HEAD_CONTINUOUS)
        assert not blocked.any()
        caps = caps_checked(q, qdot, HEAD_LOWER, HEAD_UPPER, margin, period, HEAD_CONTINUOUS)
        np.testing.assert_array_equal(np.minimum(lim, caps), lim)


def test_headroom_is_not_clear_within_one_period_of_the_band():
    """A joint one period's travel from its band is not clear, at the middle of its range it is."""
    lim = np.ones(N)
    head = Headroom(HEAD_LOWER, HEAD_UPPER, 0.1, HEAD_CONTINUOUS, lim)
    q = np.zeros(N)
    q[4] = 1.0
    assert head.clear(q, 0.01)
    q[0] = 2.0 - 0.1 - 0.01 * 0.999  # upper band edge minus less than one period at the limit
    assert not head.clear(q, 0.01)
    assert head.clear(q, 0.005)  # a shorter period leaves it clear again
    q[0] = 0.0
    q[3] = 100.0  # continuous: never near a limit
    q[2] = -1e6  # no lower limit
    assert head.clear(q, 0.01)
    q[4] = 0.1 + 0.0095  # within one period of the band above its only (lower) limit
    assert not head.clear(q, 0.01)
