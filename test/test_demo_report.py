"""The demo's ROS-free bookkeeping: recording, summary numbers, status line and plot."""

import math

import numpy as np
import pytest
from singular_filter.core.status import FILTER_STATE_LABEL, Status
from singular_filter.tools.demo_report import (
    format_summary,
    plot_recording,
    Recorder,
    sign_changes,
    status_line,
    summarize,
)

NAMES = ('a', 'b')
LIMITS = (2.0, 4.0)
LABEL = FILTER_STATE_LABEL


def _state(sigma=0.1, err=0.0, status=Status.NO_WARNING):
    return [sigma, 0.01, 0.02, 0.2, err, 0.5, 1.0, 0.0, 1.0, 0.0, float(int(status))]


def _recording():
    rec = Recorder(NAMES, LIMITS)
    angles = np.linspace(0.3, -0.2, 11)
    for k, ang in enumerate(angles):
        t = 0.1 * k
        rec.add_twist(t, (0.1 if 2 <= k <= 8 else 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        rec.add_state(t + 0.01, LABEL, _state(sigma=0.1 - 0.005 * k, err=0.01 * k))
        rec.add_joint_state(t + 0.02, ['extra', 'b', 'a'], [9.0, ang, 1.0], [0.0, 0.1, 0.2])
        rec.add_command(t + 0.03, [0.5 * k / 10, -1.0 * k / 10])
    return rec


def test_joint_states_are_mapped_by_name():
    """Positions land in the recorder's joint order whatever the message order; extras dropped."""
    rec = _recording()
    q = rec.position_array()
    assert q.shape == (11, 2)
    assert np.all(q[:, 0] == 1.0)
    np.testing.assert_allclose(q[:, 1], np.linspace(0.3, -0.2, 11))


def test_state_labels_reorder_the_fields():
    """filter_state fields are read by their label, not their position."""
    rec = Recorder(NAMES, LIMITS)
    rec.add_state(0.0, 'status_code[code],sigma_min[m/rad]', [3.0, 0.25])
    assert rec.field('sigma_min')[0] == 0.25 and rec.field('status_code')[0] == 3.0
    assert math.isnan(rec.field('lambda')[0])


def test_summary_numbers_follow_from_the_samples():
    """Max speed ratio, min sigma, crossings and mean error over moving cycles are as defined."""
    rec = _recording()
    s = summarize(rec, script='x', formulation='filtered', duration_s=1.0, singular_joint='b')
    # last command: [0.5, -1.0]; ratios 0.25 and 0.25 -> joint a first at the max
    assert s.max_speed_ratio == pytest.approx(0.25)
    assert s.max_joint_speed == pytest.approx(1.0)
    assert s.min_sigma_min == pytest.approx(0.05)
    assert s.singular_joint_crossings == 1
    assert s.peak_tracking_error == pytest.approx(0.10)
    moving = [0.01 * k for k in range(2, 9)]
    assert s.mean_tracking_error == pytest.approx(np.mean(moving))
    assert s.non_finite_commands == 0
    assert s.statuses == {'NO_WARNING': 11}
    assert s.ok


def test_bad_commands_fail_the_checks():
    """A non-finite or over-limit command is counted and fails its check."""
    rec = _recording()
    rec.add_command(2.0, [math.nan, 0.0])
    rec.add_command(2.1, [0.0, 5.0])
    s = summarize(rec, script='x', formulation='f', duration_s=1.0, singular_joint='b')
    assert s.non_finite_commands == 1
    assert s.max_speed_ratio == pytest.approx(1.25)
    assert not s.checks['all_commands_finite']
    assert not s.checks['joint_speeds_within_limits']
    assert not s.ok


def test_no_crossing_fails_the_singularity_check():
    """A singular joint that never changes sign fails singularity_crossed."""
    rec = Recorder(NAMES, LIMITS)
    for k in range(5):
        rec.add_joint_state(k, NAMES, [0.0, 0.1 + k], [0.0, 0.0])
        rec.add_command(k, [0.0, 0.0])
    s = summarize(rec, script='x', formulation='f', duration_s=1.0, singular_joint='b')
    assert s.singular_joint_crossings == 0 and not s.checks['singularity_crossed']


@pytest.mark.parametrize(
    'x, n', [([1, -1, 1], 2), ([1, 0, 1], 0), ([1, 0, -1], 1), ([math.nan, -1, 2], 1), ([], 0)]
)
def test_sign_changes_skip_zeros_and_nans(x, n):
    """sign_changes counts changes of sign between non-zero finite samples."""
    assert sign_changes(np.array(x, dtype=float)) == n


def test_status_line_and_summary_text_carry_the_numbers():
    """The live line shows the latest sigma, error in % and the singular joint in degrees."""
    rec = _recording()
    line = status_line(rec, 1.0, 'b')
    assert 'σ̂min=0.0500' in line and 'err= 10.0 %' in line and 'b= -11.5°' in line
    text = format_summary(
        summarize(rec, script='x', formulation='f', duration_s=1.0, singular_joint='b')
    )
    assert 'b crossed 0: 1 time(s)' in text and 'non-finite commands: 0' in text


def test_plot_is_written_as_png(tmp_path):
    """plot_recording writes a PNG file (magic bytes) at the requested path."""
    path = plot_recording(_recording(), tmp_path / 'sub' / 'demo.png', 't', 'b')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_commanded_acceleration_is_judged_against_the_limits():
    """A ramp at 0.9 of the limit passes, one step at 1.1 of it fails the check."""
    rec = Recorder(NAMES, LIMITS, acceleration_limits=(10.0, 20.0), period=0.004)
    speeds = [0.9 * 10.0 * 0.004 * k for k in range(20)]
    for k, v in enumerate(speeds):
        rec.add_command(0.004 * k, [v, 0.0])
    s = summarize(rec, script='x', formulation='filtered', duration_s=0.1)
    assert s.max_acceleration_ratio == pytest.approx(0.9)
    assert s.checks['accelerations_within_limits']
    rec.add_command(0.08, [speeds[-1], 1.1 * 20.0 * 0.004])
    s = summarize(rec, script='x', formulation='filtered', duration_s=0.1)
    assert s.max_acceleration_ratio == pytest.approx(1.1)
    assert not s.checks['accelerations_within_limits']
