"""TaskSpace: selection and scaling S W are consistent across Jacobian, twist and inverse."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, ShapeError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.task_space import AXES, TaskSpace

axis_subsets = st.lists(st.sampled_from(AXES), min_size=1, max_size=6, unique=True)
lengths = st.floats(0.01, 10.0)


def test_parse_string_and_list_give_canonical_order():
    """Axes are stored in [vx vy vz wx wy wz] order whatever order they were given in."""
    a = TaskSpace.parse('wz, vy,vx')
    b = TaskSpace.parse(['vx', 'wz', 'vy'])
    assert a.axes == b.axes == ('vx', 'vy', 'wz')
    assert a == b and a.m == 3
    assert TaskSpace.parse('vx vy').axes == ('vx', 'vy')
    assert TaskSpace().axes == AXES


@settings(max_examples=40, deadline=None)
@given(axes=axis_subsets, L=lengths, seed=st.integers(0, 2**32 - 1))
def test_select_and_twist_to_task_apply_the_same_map(axes, L, seed):
    """select(J) qdot == twist_to_task(J qdot): task velocities are S W times the twist."""
    rng = np.random.default_rng(seed)
    task = TaskSpace(tuple(axes), L)
    J6 = rng.normal(size=(6, 4))
    qdot = rng.normal(size=4)
    twist = J6 @ qdot
    np.testing.assert_allclose(task.select(J6) @ qdot, task.twist_to_task(twist[:3], twist[3:]))


@settings(max_examples=40, deadline=None)
@given(axes=axis_subsets, L=lengths, seed=st.integers(0, 2**32 - 1))
def test_task_to_twist_inverts_on_selected_axes(axes, L, seed):
    """twist_to_task(task_to_twist(x)) == x, and unselected twist components are zero."""
    task = TaskSpace(tuple(axes), L)
    x = np.random.default_rng(seed).normal(size=task.m)
    tw = task.task_to_twist(x)
    np.testing.assert_allclose(task.twist_to_task(tw[:3], tw[3:]), x, rtol=1e-12)
    missing = [i for i, a in enumerate(AXES) if a not in task.axes]
    np.testing.assert_array_equal(tw[missing], 0.0)


def test_angular_rows_scaled_by_length():
    """Angular rows are multiplied by L [m], linear rows untouched; L = 1 is the plain Jacobian."""
    J6 = np.arange(1.0, 13.0).reshape(6, 2)
    np.testing.assert_array_equal(TaskSpace(AXES, 1.0).select(J6), J6)
    S = TaskSpace(('vz', 'wx'), 0.25).select(J6)
    np.testing.assert_array_equal(S, [J6[2], 0.25 * J6[3]])


def test_length_scales_wrist_singular_values_only():
    """On the PUMA, scaling by L scales the singular values of the pure-rotation (wrist) part."""
    kin = ArmKinematics.from_builtin('puma560')
    J6 = kin.jacobian(np.array([0.3, -0.8, 0.4, 0.5, 0.9, -0.2]))
    # Angular rows, wrist columns: the block that maps wrist rates to angular velocity.
    for L in (0.1, 1.0, 3.0):
        Jw = TaskSpace(('wx', 'wy', 'wz'), L).select(J6)[:, 3:]
        np.testing.assert_allclose(
            np.linalg.svd(Jw, compute_uv=False),
            L * np.linalg.svd(J6[3:, 3:], compute_uv=False),
            rtol=1e-12,
        )


def test_validate_for_rejects_more_axes_than_joints():
    """M > n raises ConfigError telling the user to pick task axes; m <= n passes."""
    task = TaskSpace.parse('vx,vy,wz')
    task.validate_for(3)
    with pytest.raises(ConfigError, match='task has 3 axes but the arm has 2 joints.*task_axes'):
        task.validate_for(2)


@pytest.mark.parametrize(
    'axes',
    [('vx', 'vq'), (), ('vx', 'vx'), 'vx'],
    ids=['unknown', 'empty', 'duplicate', 'bare-str'],
)
def test_bad_axes_rejected(axes):
    """Unknown, empty, duplicate axes (and a bare string) raise ConfigError."""
    with pytest.raises(ConfigError):
        TaskSpace(axes)


def test_parse_rejects_empty_and_duplicates():
    """parse("") and parse("vx,vx") raise ConfigError."""
    for spec in ('', ' , ', 'vx,vx'):
        with pytest.raises(ConfigError):
            TaskSpace.parse(spec)


@pytest.mark.parametrize('L', [0.0, -1.0, math.nan, math.inf, 'abc'])
def test_bad_length_rejected(L):
    """The characteristic length must be a finite positive number of metres."""
    with pytest.raises(ConfigError, match='characteristic_length'):
        TaskSpace(AXES, L)


def test_shapes_checked():
    """select, twist_to_task and task_to_twist raise ShapeError on wrong shapes."""
    task = TaskSpace.parse('vx,vy')
    with pytest.raises(ShapeError):
        task.select(np.zeros((5, 2)))
    with pytest.raises(ShapeError):
        task.twist_to_task(np.zeros(2), np.zeros(3))
    with pytest.raises(ShapeError):
        task.task_to_twist(np.zeros(3))


def test_frozen():
    """A TaskSpace cannot be mutated after construction."""
    task = TaskSpace.parse('vx')
    with pytest.raises(AttributeError):
        task.characteristic_length = 2.0
