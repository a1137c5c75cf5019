"""non_singular_start: the simulator's start for a URDF is outside the damping zone."""

from pathlib import Path
import sysconfig

import numpy as np
import pytest
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.presets import derive_arm_defaults
from singular_filter.core.start_pose import MARGIN, middle, non_singular_start

ROBOTS = Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix/share/example-robot-data/robots'
UR5 = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
PANDA = ROBOTS / 'panda_description/urdf/panda.urdf'


def _load(path, tip):
    if not path.is_file():
        pytest.skip(f'example-robot-data not installed ({path})')
    return ArmKinematics.from_urdf_file(path, tip_frame=tip)


def _sigma_min(kin, q):
    J = kin.jacobian(q)
    J[3:] *= derive_arm_defaults(kin).characteristic_length
    return np.linalg.svd(J, compute_uv=False)[-1]


def test_ur5_middle_is_singular_and_the_search_leaves_the_zone():
    """The UR5's mid-range pose is singular; the start found is within limits, out of the zone."""
    kin = _load(UR5, 'tool0')
    edge = derive_arm_defaults(kin).zone_sigma
    assert _sigma_min(kin, middle(kin)) < 1e-9  # its zero pose: the elbow stretched
    start = non_singular_start(kin)
    assert np.all(start.q >= kin.lower) and np.all(start.q <= kin.upper)
    assert _sigma_min(kin, start.q) >= MARGIN * edge  # recomputed, not the returned figure
    assert start.how.startswith('searched')
    np.testing.assert_array_equal(non_singular_start(kin).q, start.q)  # reproducible


def test_panda_middle_is_kept_when_outside_the_zone():
    """A mid-range pose already outside the zone (the Panda's) is the start, unchanged."""
    kin = _load(PANDA, 'panda_link8')
    start = non_singular_start(kin)
    np.testing.assert_array_equal(start.q, middle(kin))
    assert _sigma_min(kin, start.q) >= MARGIN * derive_arm_defaults(kin).zone_sigma


def test_arm_with_fewer_than_six_joints_starts_in_the_middle_and_says_so():
    """A 2-joint arm cannot be judged on a 6-D twist: the middle, with the reason in how."""
    kin = ArmKinematics.from_builtin('planar_2link')
    start = non_singular_start(kin)
    np.testing.assert_array_equal(start.q, middle(kin))
    assert 'not judged' in start.how
