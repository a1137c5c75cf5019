"""
README "On a real ROS 2 Jazzy installation", run as written with the real ros2 tools.

After a colcon build, each form starts the filter the way the README shows: ``ros2 run`` with
the URDF from the ``/robot_description`` topic (published here by an rclpy participant, as
robot_state_publisher does: transient local, before the filter starts), ``ros2 launch
filter.launch.py`` the same way, and ``ros2 run`` with ``robot_model:=<URDF file>``. The
participant also plays the joint_state_broadcaster and the teleop; each run must move the arm
on /forward_velocity_controller/commands with one entry per joint, and Ctrl-C must leave a
zero command. Arms: the built-in PUMA's URDF, example-robot-data's UR5 and Panda. Skipped
where ``ros2`` is not on PATH.
"""

from pathlib import Path
import sysconfig

from geometry_msgs.msg import Twist
import pytest
import ros2_cli
from ros2_cli import Background, wait_until
from sensor_msgs.msg import JointState
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import builtin_urdf_path
from singular_filter.core.start_pose import non_singular_start
from singular_filter.ros import description_topic
from std_msgs.msg import Float64MultiArray, String

pytestmark = [ros2_cli.requires('ros2', ros2_cli.MISSING_ROS2), pytest.mark.slow]

PKG = 'singular_filter'
DISCOVERY = 30.0
COMMANDS = '/forward_velocity_controller/commands'
ROBOTS = Path(sysconfig.get_paths()['purelib']) / 'cmeel.prefix/share/example-robot-data/robots'
UR5 = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
PANDA = ROBOTS / 'panda_description/urdf/panda.urdf'


@pytest.fixture(scope='module')
def config(env):
    """Return the installed config folder ($CONFIG of the README)."""
    return ros2_cli.package_share(env) / 'config'


def _need(path):
    if not path.is_file():
        pytest.skip(f'example-robot-data not installed ({path})')
    return path


def _drive(env, domain_id, args, urdf_on_topic, kin, log_path):
    """Run ``args`` as the README does; return (moving command, commands after Ctrl-C)."""
    observer = ros2_cli.Observer(domain_id)
    try:
        if urdf_on_topic is not None:  # robot_state_publisher: latched, before the filter
            pub = observer.node.create_publisher(
                String, '/robot_description', description_topic.QOS
            )
            pub.publish(String(data=urdf_on_topic))
        commands = observer.record(Float64MultiArray, COMMANDS)
        state = observer.publish_periodically(JointState, '/joint_states', 0.01)
        state.msg = JointState(
            name=list(kin.joint_names), position=non_singular_start(kin).q.tolist()
        )
        twist = observer.publish_periodically(Twist, '/cmd_vel', 0.05)
        twist.msg = Twist()
        twist.msg.linear.z = 0.02
        proc = Background(args, {**env, 'ROS_DOMAIN_ID': str(domain_id)}, log_path)
        try:
            moving = wait_until(lambda: any(any(m.data) for _, m in commands), DISCOVERY)
            assert moving, f'no moving command on {COMMANDS}:\n{proc.output()}'
            first = next(m for _, m in commands if any(m.data))
            code = proc.interrupt(30.0)
            assert code == 0, f'exit {code}:\n{proc.output()}'
            assert 'Traceback' not in proc.output(), proc.output()
            wait_until(lambda: False, 0.3)  # the last messages
            return first, [m for _, m in commands]
        finally:
            proc.kill()
    finally:
        observer.close()


def _check(first, after, kin):
    assert len(first.data) == kin.n
    assert after and not any(after[-1].data), list(after[-1].data)


RUN = ['ros2', 'run', PKG, 'filter_node', '--ros-args']
REMAP = ['-r', f'commands:={COMMANDS}']


def test_ros2_run_with_the_urdf_on_the_topic_ur5_and_builtin_puma(env, domain, config, logs):
    """The README's first form: the UR5 (config/ur5.yaml) and the PUMA's URDF on the topic."""
    ur5 = ArmKinematics.from_urdf_file(_need(UR5), tip_frame='tool0')
    args = [*RUN, '--params-file', str(config / 'ur5.yaml'), *REMAP]
    first, after = _drive(env, domain, args, UR5.read_text(), ur5, logs / 'run_ur5.log')
    _check(first, after, ur5)
    puma_text = builtin_urdf_path('puma560').read_text()
    puma = ArmKinematics.from_urdf_string(puma_text)
    first, after = _drive(env, domain, [*RUN, *REMAP], puma_text, puma, logs / 'run_puma.log')
    _check(first, after, puma)


def test_ros2_launch_filter_with_the_urdf_on_the_topic(env, domain, config, logs):
    """The README's launch form: filter.launch.py, ur5.yaml, the URDF from the topic."""
    ur5 = ArmKinematics.from_urdf_file(_need(UR5), tip_frame='tool0')
    args = [
        'ros2', 'launch', PKG, 'filter.launch.py', f'params_file:={config / "ur5.yaml"}',
        'controller:=forward_velocity_controller',
    ]  # fmt: skip
    first, after = _drive(env, domain + 1, args, UR5.read_text(), ur5, logs / 'launch_ur5.log')
    _check(first, after, ur5)


def test_panda_to_its_flange_from_the_topic_and_from_a_urdf_file(env, domain, logs):
    """The Panda, tip panda_link8 (seven joints, no finger): URDF on the topic, then a file."""
    panda = ArmKinematics.from_urdf_file(_need(PANDA), tip_frame='panda_link8')
    frames = ['-p', 'base_frame:=panda_link0', '-p', 'tip_frame:=panda_link8']
    args = [*RUN, *frames, *REMAP]
    urdf = PANDA.read_text()
    first, after = _drive(env, domain + 2, args, urdf, panda, logs / 'topic_panda.log')
    _check(first, after, panda)
    args = [*RUN, '-p', f'robot_model:={PANDA}', *frames, *REMAP]
    first, after = _drive(env, domain + 2, args, None, panda, logs / 'run_panda.log')
    _check(first, after, panda)
