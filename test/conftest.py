"""
Test-session setup shared by every test file.

ROS 2 discovery is isolated before any test imports rclpy: each pytest run picks its own
ROS_DOMAIN_ID (unless the caller fixed one) and localhost-only discovery, so that parallel
runs on one machine, or a real robot on the same network, never hear these tests.
"""

import os
from pathlib import Path
import random
import shutil
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

# CI runs hypothesis derandomized: the same examples on every run, so a submission cannot
# fail on a rare random draw that no one can reproduce. Local runs keep exploring new
# examples (and hypothesis prints a reproduction blob for anything they find).
from hypothesis import settings  # noqa: E402

# No per-example deadline anywhere: on a loaded 2-core machine a slow example is the
# scheduler's doing, and hypothesis would report it as a failure of the code.
settings.register_profile('dev', deadline=None, print_blob=True)
settings.register_profile('ci', derandomize=True, deadline=None, print_blob=True)
settings.load_profile('ci' if os.environ.get('CI') else 'dev')

# The real ros2 tools for test_ros2_cli.py and test_launch.py: when ../shared/ros2-tools is
# installed in this venv (scripts/setup_env.sh does that), the environment its env.sh sets.
import pytest  # noqa: E402
import ros2_cli  # noqa: E402

ros2_cli.use_ros2_tools_of(sys.prefix)


@pytest.fixture(scope='session')
def colcon_overlay(tmp_path_factory):
    """Return the environment of a colcon workspace holding this package (one per session)."""
    if shutil.which('ros2') is None:
        pytest.skip(ros2_cli.MISSING_ROS2)
    if shutil.which('colcon') is None:
        pytest.skip(ros2_cli.MISSING_COLCON)
    return ros2_cli.build_overlay(tmp_path_factory.mktemp('colcon_ws'), dict(os.environ))


@pytest.fixture(scope='module')
def domain():
    """Return the real-tool test module's first ROS domain id; the next two are its too."""
    return ros2_cli.private_domain_triple()


@pytest.fixture(scope='module')
def logs(request, tmp_path_factory):
    """Return a folder for the module's logs and files, named after the module."""
    return tmp_path_factory.mktemp(request.module.__name__.removeprefix('test_'))


@pytest.fixture(scope='module')
def env(colcon_overlay, domain, logs):
    """Return the colcon workspace's environment on the module's domain."""
    return ros2_cli.ros_environment(colcon_overlay, domain, logs / 'ros_log')


@pytest.fixture
def ros():
    """Give each test its own ROS context, executor and nodes, closed afterwards."""
    from ros_helpers import ros_harness  # imports rclpy: only for the tests that use it

    with ros_harness() as harness:
        yield harness
