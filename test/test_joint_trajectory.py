"""The joint_trajectory_controller reference: splines from the current state, then hold."""

import numpy as np
import pytest
from singular_filter.core.errors import InputError, ShapeError
from singular_filter.core.joint_trajectory import SplineReference, TrajectoryPoints

DT = 2e-3  # a UR's 500 Hz


def _fd(samples):
    """Return central finite differences d/dt of (K, n) samples DT apart (K - 2 rows)."""
    return (samples[2:] - samples[:-2]) / (2 * DT)


def _sampled(ref, t0, t1):
    times = np.arange(t0, t1, DT)
    p, v, a = (np.array(x) for x in zip(*(ref.sample(t) for t in times)))
    return times, p, v, a


def test_a_quintic_meets_the_start_state_and_every_point_state():
    """From (p0, v0, a0) through two points: each point's p, v, a are met; v, a are p's rates."""
    start = (np.array([0.1, -0.2]), np.array([0.3, 0.0]), np.array([-1.0, 2.0]))
    points = TrajectoryPoints(
        [0.2, 0.5],
        [[0.2, -0.1], [0.25, -0.1]],
        [[0.1, 0.2], [0.0, 0.0]],
        [[0.0, -0.5], [0.0, 0.0]],
    )
    ref = SplineReference(1.0, *start, 1.0, points)
    for got, want in zip(ref.sample(1.0), start):
        np.testing.assert_allclose(got, want, atol=1e-12)
    for i, t in enumerate((1.2, 1.5 - 1e-12)):
        p, v, a = ref.sample(t)
        np.testing.assert_allclose(p, points.positions[i], atol=1e-9)
        np.testing.assert_allclose(v, points.velocities[i], atol=1e-7)
        np.testing.assert_allclose(a, points.accelerations[i], atol=1e-4)
    times, p, v, a = _sampled(ref, 1.0, 1.5)
    away = np.abs(times[1:-1] - 1.2) > DT  # the jerk jumps at a point: differences straddle it
    np.testing.assert_allclose(_fd(p), v[1:-1], atol=1e-3)
    np.testing.assert_allclose(_fd(v)[away], a[1:-1][away], atol=2e-2)


def test_after_the_last_point_the_reference_holds_it_at_rest():
    """Past the last point: its position, zero speed and acceleration."""
    points = TrajectoryPoints([0.1], [[0.5, 0.5]], [[0.2, 0.0]])
    ref = SplineReference(0.0, np.zeros(2), np.zeros(2), np.zeros(2), 0.0, points)
    assert ref.end_time == pytest.approx(0.1)
    p, v, a = ref.sample(0.3)
    np.testing.assert_array_equal(p, [0.5, 0.5])
    assert not v.any() and not a.any()


def test_cubic_and_linear_segments_follow_the_fields_given():
    """Positions and velocities: a cubic meeting both; positions only: a straight line."""
    zeros = np.zeros(1)
    cubic = SplineReference(0.0, zeros, zeros, zeros, 0.0,
                            TrajectoryPoints([0.4], [[1.0]], [[0.5]]))  # fmt: skip
    p, v, _ = cubic.sample(0.4 - 1e-12)
    assert p[0] == pytest.approx(1.0) and v[0] == pytest.approx(0.5)
    line = SplineReference(0.0, zeros, zeros, zeros, 0.0, TrajectoryPoints([0.4], [[1.0]]))
    for t in (0.1, 0.25):
        p, v, a = line.sample(t)
        assert p[0] == pytest.approx(t / 0.4) and v[0] == pytest.approx(2.5) and a[0] == 0


def test_points_already_past_are_skipped_and_a_wholly_past_trajectory_refused():
    """Points at or before the start sample are dropped; none left is an InputError."""
    points = TrajectoryPoints([0.1, 0.3], [[1.0], [2.0]])
    zeros = np.zeros(1)
    ref = SplineReference(0.2, zeros, zeros, zeros, 0.0, points)
    assert ref.sample(0.3 - 1e-12)[0][0] == pytest.approx(2.0)
    with pytest.raises(InputError, match='past'):
        SplineReference(0.5, zeros, zeros, zeros, 0.0, points)


@pytest.mark.parametrize(
    'kwargs, error',
    [
        ({'times': [0.0], 'positions': [[1.0]]}, InputError),
        ({'times': [0.2, 0.1], 'positions': [[1.0], [2.0]]}, InputError),
        ({'times': [0.1], 'positions': [[np.nan]]}, InputError),
        ({'times': [0.1], 'positions': [[1.0]], 'velocities': [[1.0, 2.0]]}, ShapeError),
        ({'times': [0.1], 'positions': [[1.0]], 'accelerations': [[1.0]]}, InputError),
        ({'times': [], 'positions': []}, ShapeError),
    ],
    ids=['time-zero', 'time-back', 'nan', 'shape', 'acc-without-vel', 'empty'],
)
def test_unusable_points_are_refused(kwargs, error):
    """Times not > 0 and increasing, non-finite values, mismatched shapes: refused."""
    with pytest.raises(error):
        TrajectoryPoints(**kwargs)
