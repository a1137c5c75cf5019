"""End-to-end: the demo's three node processes over real DDS, checked through its summary."""

import json
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip('rclpy')

from singular_filter.core.kinematics import ArmKinematics  # noqa: E402
from singular_filter.core.models import HOME_POSES  # noqa: E402
from singular_filter.tools.demo_scenario import get_script  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow  # the demo's node processes


def _demo(tmp_path, *args, timeout=240):
    env = dict(os.environ, MPLBACKEND='Agg')
    cmd = [
        sys.executable,
        '-m',
        'singular_filter.tools.demo',
        '--output',
        str(tmp_path / 'demo.png'),
        '--summary-json',
        str(tmp_path / 'summary.json'),
        '--domain-id',
        os.environ['ROS_DOMAIN_ID'],
        *args,
    ]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('demo')
    # at the script's own speed: the joint accelerations grow with the square of the speed,
    # so at 2x the governor slows the tip near theta_5 = 0 for longer than the halved script
    # lasts, and the arm does not get through (the acceleration limits hold, as they must)
    proc = _demo(tmp)
    if proc.returncode != 0:
        pytest.fail(
            f'demo exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}'
        )
    return proc, json.loads((tmp / 'summary.json').read_text()), tmp


def test_demo_completes_and_prints_its_summary(demo_run):
    """The demo exits 0 and prints the summary and the plot path."""
    proc, summary, tmp = demo_run
    assert 'demo summary' in proc.stdout and str(tmp / 'demo.png') in proc.stdout
    assert summary['samples']['filter_state'] > 100 and summary['samples']['commands'] > 100


def test_demo_drives_theta5_through_zero_twice(demo_run):
    """joint5 changes sign on the way in and on the way back: the wrist singularity is crossed."""
    _, summary, _ = demo_run
    assert summary['singular_joint'] == 'joint5'
    assert summary['singular_joint_crossings'] == 2
    assert summary['checks']['singularity_crossed']


def test_demo_joint_speeds_stay_within_the_urdf_limits(demo_run):
    """Every command the filter sent is finite and within each joint's velocity limit."""
    _, summary, _ = demo_run
    assert summary['non_finite_commands'] == 0
    assert 0.0 < summary['max_speed_ratio'] <= 1.0
    assert (
        summary['velocity_limits']
        == ArmKinematics.from_builtin('puma560').velocity_limits.tolist()
    )


def test_demo_gets_near_the_singularity_and_pays_a_bounded_tracking_error(demo_run):
    """σ̂_min falls well below its start value; damping costs some, not total, tracking error."""
    _, summary, _ = demo_run
    kin = ArmKinematics.from_builtin('puma560')
    start = get_script('wrist_singularity').start_pose  # the demo's own, not HOME_POSES
    assert start and not np.allclose(start, HOME_POSES['puma560'])
    home_jacobian = kin.jacobian(np.array(start))
    home_sigma = np.linalg.svd(home_jacobian, compute_uv=False)[-1]
    assert summary['min_sigma_min'] < 0.25 * home_sigma
    assert 0.0 < summary['mean_tracking_error'] < summary['peak_tracking_error'] <= 1.0


def test_demo_writes_the_png(demo_run):
    """The plot file exists and is a PNG."""
    _, summary, tmp = demo_run
    assert Path(summary['plot']) == tmp / 'demo.png'
    assert (tmp / 'demo.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_demo_reports_a_broken_filter_and_exits_1(tmp_path):
    """With an unloadable robot model the demo names the failing node, shows its log, exits 1."""
    proc = _demo(tmp_path, '--filter-param', 'robot_model:=/nonexistent.urdf', timeout=120)
    assert proc.returncode == 1
    assert 'demo failed: singular_filter exited' in proc.stderr
    assert 'nonexistent' in proc.stderr
