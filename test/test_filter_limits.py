"""The filter node's acceleration and jerk limits: sources, the tighter holding, bad files."""

from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from singular_filter.core.driver_limits import ACCELERATION_PER_VELOCITY, JERK_PER_VELOCITY
from singular_filter.core.errors import ConfigError
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.stream_config import velocity_sources
from test_filter_node import _set

LIMITS = Path(__file__).resolve().parents[1] / 'config' / 'limits'


def _node(ros, **values):
    values = {'robot_model': 'puma560', **values}
    overrides = [Parameter(k, value=v) for k, v in values.items()]
    return ros.add(FilterNode(context=ros.context, parameter_overrides=overrides))


def test_defaults_follow_the_convention_and_the_parameters_hold_them(ros):
    node = _node(ros)
    v = node.kinematics.velocity_limits
    acceleration, jerk = ACCELERATION_PER_VELOCITY * v, JERK_PER_VELOCITY * v
    assert node.get_parameter('acceleration_limits').value == acceleration.tolist()
    assert node.get_parameter('jerk_limits').value == jerk.tolist()
    np.testing.assert_array_equal(node.stream.limits.acceleration, ACCELERATION_PER_VELOCITY * v)


def test_the_tighter_of_the_file_and_the_parameter_holds(ros):
    given = [12.0, 8.0, 12.0, 8.0, 12.0, 8.0]  # the file says 10 everywhere
    node = _node(ros, joint_limits_file=str(LIMITS / 'puma560.yaml'), acceleration_limits=given)
    np.testing.assert_array_equal(node.stream.limits.acceleration, np.minimum(given, 10.0))
    assert node._limits_in_force.acceleration_source == (
        'joint_limits_file', 'parameter') * 3
    np.testing.assert_array_equal(node.stream.limits.jerk, [5000.0] * 6)


def test_jerk_limiting_off_leaves_the_acceleration_box_only(ros):
    node = _node(ros, jerk_limiting=False)
    assert np.isinf(node.stream.limits.jerk).all()
    # jerk_limits still declares the limits from their sources, so a dump loads back
    np.testing.assert_array_equal(node.values['jerk_limits'],
                                  JERK_PER_VELOCITY * node.kinematics.velocity_limits)
    B, C = node.stream.limits.step_bounds()
    np.testing.assert_allclose(B, node.stream.limits.acceleration * 0.004 / 2.0)
    assert np.isinf(C).all()


@pytest.mark.parametrize('text, words', [
    (None, 'cannot read'),
    ('joint_limits: [1, 2]\n', 'joint_limits'),
    ('joint_limits:\n  elbow_of_another_arm: {has_acceleration_limits: true, '
     'max_acceleration: 1.0}\n', 'elbow_of_another_arm'),
])
def test_a_bad_limits_file_is_refused_at_start_up_and_at_runtime(ros, tmp_path, text, words):
    path = tmp_path / 'limits.yaml'
    if text is not None:
        path.write_text(text)
    with pytest.raises(ConfigError, match=words):
        _node(ros, joint_limits_file=str(path))
    node = _node(ros)
    client = AsyncParameterClient(node, 'singular_filter')
    assert client.wait_for_services(5.0)
    (result,) = _set(ros, client, joint_limits_file=str(path))
    assert not result.successful and words in result.reason
    assert node.values['joint_limits_file'] == ''


def test_the_file_tightens_the_velocity_limits_and_says_so():
    rated = np.array([2.0, 2.0, 4.0])

    class File:
        velocity = np.array([1.5, np.nan, 5.0])

    assert velocity_sources(rated, [], File) == ('joint_limits_file', 'URDF', 'URDF')
    assert velocity_sources(rated, [2.0, 1.0, 4.0], None) == ('URDF', 'velocity_limits', 'URDF')
