"""The cached joint-state mapper gives what map_joint_state gives, message by message."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.errors import SingularFilterError
from singular_filter.core.validation import JointStateMapper, map_joint_state

REQUIRED = ['a', 'b', 'c']
names = st.one_of(
    st.just(['a', 'b', 'c']),
    st.just(['c', 'x', 'a', 'b']),
    st.permutations(['a', 'b', 'c', 'g']),
    st.lists(st.sampled_from(['a', 'b', 'c', 'x']), max_size=5),
)
values = st.one_of(
    st.floats(-3, 3),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308]),
)


@st.composite
def messages(draw):
    n = draw(names)
    k = len(n) + draw(st.sampled_from([0, 0, 0, 1, -1]))
    pos = draw(st.lists(values, min_size=max(k, 0), max_size=max(k, 0)))
    vel = draw(st.sampled_from([[], None])) or draw(
        st.lists(values, min_size=len(n), max_size=len(n))
    )
    return n, pos, vel


def _outcome(fn, *args):
    try:
        s = fn(*args)
    except SingularFilterError as exc:
        return type(exc)
    return s


@settings(max_examples=200, deadline=None)
@given(stream=st.lists(messages(), min_size=1, max_size=12))
def test_same_result_as_map_joint_state_on_every_message(stream):
    """Positions, speeds, or the error type: identical to the uncached function."""
    mapper = JointStateMapper(REQUIRED)
    for n, pos, vel in stream:
        got = _outcome(mapper.sample, n, pos, vel)
        want = _outcome(map_joint_state, n, pos, vel, REQUIRED)
        if isinstance(want, type):
            assert got is want
        else:
            np.testing.assert_array_equal(got.q, want.q)
            assert (got.qdot is None) == (want.qdot is None)
            if want.qdot is not None:
                np.testing.assert_array_equal(got.qdot, want.qdot)


def test_duplicate_required_names_are_a_config_error():
    """The full check still refuses an ambiguous configuration."""
    with pytest.raises(SingularFilterError):
        JointStateMapper(['a', 'a']).sample(['a'], [0.0], [])
