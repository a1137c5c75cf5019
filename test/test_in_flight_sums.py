"""The controller's running sums of recent commands (the in-flight travel in O(1))."""

from hypothesis import given, settings, strategies as st
import numpy as np
from singular_filter.core.controller import _RecentSums


@settings(max_examples=100, deadline=None)
@given(
    count=st.integers(0, 700),
    size=st.integers(1, 64),
    n=st.integers(-2, 80),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_sum_of_the_last_n_equals_the_explicit_sum(count, size, n, seed):
    """last(n) = the sum of the last min(n, size, count) appended vectors, across re-basing."""
    rng = np.random.default_rng(seed)
    vs = rng.uniform(-3.0, 3.0, (count, 6))
    sums = _RecentSums(6, size)
    for v in vs:
        sums.append(v)
    k = min(max(n, 0), size, count)
    expected = vs[-k:].sum(axis=0) if k else np.zeros(6)
    np.testing.assert_allclose(sums.last(n), expected, atol=1e-9)
    assert len(sums) == min(size, count)


def test_clear_forgets_everything():
    """After clear() nothing is in flight."""
    sums = _RecentSums(3, 8)
    for _ in range(5):
        sums.append(np.ones(3))
    sums.clear()
    assert len(sums) == 0 and not np.any(sums.last(10))
