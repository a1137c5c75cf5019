"""The joint_limits YAML loader: placements, ros2_control semantics, published files, errors."""

from pathlib import Path

import numpy as np
import pytest
from singular_filter.core.errors import ConfigError, ModelError
from singular_filter.core.joint_limits_file import parse_joint_limits, read_joint_limits
from singular_filter.core.kinematics import ArmKinematics

LIMITS_DIR = Path(__file__).resolve().parents[1] / 'config' / 'limits'
JOINTS = ('a', 'b', 'c')

#: Franka's datasheet (GUIDE.md section 3b), typed here independently of config/limits/panda.yaml
FRANKA_ACCELERATION = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
FRANKA_JERK = [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]

BODY = """\
  b:
    has_acceleration_limits: true
    max_acceleration: 7.5
    has_jerk_limits: true
    max_jerk: 300
  a:
    has_velocity_limits: true
    max_velocity: 2.0
    has_position_limits: true
    min_position: -1.0
    max_effort: 87.0
"""


def _indent(text: str, spaces: int) -> str:
    return ''.join(' ' * spaces + line + '\n' for line in text.splitlines())


def _with(entry: str) -> str:
    """Return a top-level file whose only joint ``a`` has the YAML ``entry`` (one line each)."""
    return 'joint_limits:\n  a:\n' + _indent(entry, 4)


@pytest.mark.parametrize(
    'text',
    [
        'joint_limits:\n' + BODY,
        'robot_description_planning:\n  joint_limits:\n' + _indent(BODY, 2),
        'filter:\n  ros__parameters:\n    joint_limits:\n' + _indent(BODY, 4),
        '/**/sim:\n  ros__parameters:\n    robot_description_planning:\n'
        '      joint_limits:\n' + _indent(BODY, 6),
    ],
    ids=['top', 'planning', 'ros__parameters', 'ros__parameters.planning'],
)
def test_every_placement_gives_the_limits_in_the_arm_order_nan_where_none(text):
    """Each placement reads the same limits, in joint_names order (not the file's)."""
    limits = parse_joint_limits(text, JOINTS)
    nan = np.nan
    np.testing.assert_array_equal(limits.velocity, [2.0, nan, nan])
    np.testing.assert_array_equal(limits.acceleration, [nan, 7.5, nan])
    np.testing.assert_array_equal(limits.jerk, [nan, 300.0, nan])
    assert limits.source == '<text>' and limits.ignored == ()


def test_a_max_counts_only_with_its_has_true():
    """ros2_control semantics: max_* without has_*: true (absent or false) is ignored, and said."""
    text = _with('max_velocity: 1.0\nhas_acceleration_limits: false\nmax_acceleration: 3.0\n'
                 'has_jerk_limits: true\nmax_jerk: 50.0')
    limits = parse_joint_limits(text, JOINTS)
    assert np.isnan(limits.velocity[0]) and np.isnan(limits.acceleration[0])
    assert limits.jerk[0] == 50.0
    assert limits.ignored == (
        'a: max_velocity without has_velocity_limits: true',
        'a: max_acceleration without has_acceleration_limits: true',
    )


def test_integer_limits_are_read_as_floats():
    """A YAML integer max (``max_jerk: 5000``) is a limit like 5000.0."""
    limits = parse_joint_limits(_with('has_jerk_limits: true\nmax_jerk: 5000'), JOINTS)
    assert limits.jerk[0] == 5000.0 and limits.jerk.dtype == float


@pytest.mark.parametrize(
    'text, words',
    [
        ('joint_limits: [a, b', ['not valid YAML']),
        ('', ['no joint_limits mapping']),
        ('limits:\n  a: {}', ['no joint_limits mapping']),
        ('joint_limits: 3', ['joint_limits must be a mapping']),
        ('joint_limits:\n  z:\n    has_velocity_limits: true', ['joint_limits.z', "'z'"]),
        ('joint_limits:\n  a: 2.0', ['joint_limits.a must be a mapping']),
        (_with('has_velocity_limits: "true"\nmax_velocity: 1.0'),
         ['joint_limits.a.has_velocity_limits', 'true or false']),
        (_with('has_jerk_limits: 1\nmax_jerk: 1.0'), ['joint_limits.a.has_jerk_limits']),
        (_with('has_velocity_limits: true'), ['joint_limits.a.max_velocity', 'None']),
        (_with('has_velocity_limits: true\nmax_velocity: 0.0'), ['joint_limits.a.max_velocity']),
        (_with('has_acceleration_limits: true\nmax_acceleration: -2.0'),
         ['joint_limits.a.max_acceleration']),
        (_with('has_jerk_limits: true\nmax_jerk: .nan'), ['joint_limits.a.max_jerk', 'nan']),
        (_with('has_jerk_limits: true\nmax_jerk: .inf'), ['joint_limits.a.max_jerk', 'inf']),
        (_with('has_jerk_limits: true\nmax_jerk: fast'), ['joint_limits.a.max_jerk', 'fast']),
        (_with('has_jerk_limits: true\nmax_jerk: true'), ['joint_limits.a.max_jerk']),
        ('joint_limits:\n  a: {}\nrobot_description_planning:\n  joint_limits:\n    b: {}',
         ['2 joint_limits mappings']),
    ],
    ids=['yaml', 'empty', 'no-key', 'not-mapping', 'unknown-joint', 'entry-scalar',
         'has-string', 'has-int', 'max-missing', 'max-zero', 'max-negative', 'max-nan',
         'max-inf', 'max-string', 'max-bool', 'two-mappings'],
)
def test_bad_files_are_one_line_config_errors_naming_source_and_key(text, words):
    """Each malformed file raises ConfigError: one line, the source, the offending key."""
    with pytest.raises(ConfigError) as info:
        parse_joint_limits(text, JOINTS, source='arm.yaml')
    message = str(info.value)
    assert '\n' not in message and message.startswith('arm.yaml')
    for word in words:
        assert word in message, message


def test_a_missing_file_is_a_config_error_naming_it(tmp_path):
    """A missing path raises ConfigError naming the path; a present file names it as source."""
    missing = tmp_path / 'none.yaml'
    with pytest.raises(ConfigError, match='none.yaml'):
        read_joint_limits(str(missing), JOINTS)
    present = tmp_path / 'arm.yaml'
    present.write_text(_with('has_velocity_limits: true\nmax_velocity: 1.5'))
    limits = read_joint_limits(str(present), JOINTS)
    assert limits.source == str(present) and limits.velocity[0] == 1.5


def test_the_puma_file_has_the_urdf_velocities_and_the_franka_like_demo_limits():
    """config/limits/puma560.yaml: velocity = the URDF's, 10 rad/s^2 and 5000 rad/s^3 on all."""
    kin = ArmKinematics.from_builtin('puma560')
    limits = read_joint_limits(str(LIMITS_DIR / 'puma560.yaml'), kin.joint_names)
    np.testing.assert_array_equal(limits.velocity, kin.velocity_limits)
    np.testing.assert_array_equal(limits.acceleration, np.full(kin.n, 10.0))
    np.testing.assert_array_equal(limits.jerk, np.full(kin.n, 5000.0))
    assert limits.ignored == ()


def _urdf_arm(name: str) -> ArmKinematics:
    try:
        import robots  # test/robots.py: the benchmark arms

        return robots.load(name)
    except (ImportError, ModelError):
        pytest.skip('example-robot-data (the UR5 and Panda URDFs) is not installed')


def test_the_panda_file_is_the_franka_datasheet_on_the_urdf_joints():
    """config/limits/panda.yaml: every Panda joint, URDF velocities, Franka's acc and jerk."""
    kin = _urdf_arm('panda')
    limits = read_joint_limits(str(LIMITS_DIR / 'panda.yaml'), kin.joint_names)
    np.testing.assert_array_equal(limits.velocity, kin.velocity_limits)
    np.testing.assert_array_equal(limits.acceleration, FRANKA_ACCELERATION)
    np.testing.assert_array_equal(limits.jerk, FRANKA_JERK)


def test_the_ur5_file_names_every_joint_with_the_urdf_velocities():
    """config/limits/ur5.yaml: velocity = the URDF's, an acceleration, no jerk (UR gives none)."""
    kin = _urdf_arm('ur5')
    limits = read_joint_limits(str(LIMITS_DIR / 'ur5.yaml'), kin.joint_names)
    np.testing.assert_array_equal(limits.velocity, kin.velocity_limits)
    assert np.all(np.isfinite(limits.acceleration)) and np.all(np.isnan(limits.jerk))
