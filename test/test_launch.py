"""
The launch files under ``ros2 launch``, after a colcon build: start-up, and Ctrl-C.

Ctrl-C is sent as a terminal sends it, to the whole process group: ``ros2 launch`` and both
nodes get SIGINT, and then launch sends each node a SIGINT of its own, so every node is
interrupted twice. It must still end cleanly: exit 0, a final zero command, no traceback
(checked once, on sim.launch.py; the signals one by one: test_entry_points.py).
An in-process rclpy participant drives the arm and records what the filter publishes.
Skipped where ``ros2`` is not on PATH.
"""

import time

from geometry_msgs.msg import Twist
import pytest
import ros2_cli
from ros2_cli import Background, call_service, run_all, wait_until
from sensor_msgs.msg import JointState
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = [ros2_cli.requires('ros2', ros2_cli.MISSING_ROS2), pytest.mark.slow]

PKG = 'singular_filter'
DISCOVERY = 30.0  # s; a new participant takes 3-5 s to match on a loaded machine
SHUTDOWN = 30.0  # s; launch escalates to SIGTERM after 5 s and SIGKILL after 10 s more


@pytest.fixture(scope='module')
def share(env):
    """Return the installed share folder of the package."""
    return ros2_cli.package_share(env)


def _moving_twist():
    twist = Twist()
    twist.linear.y = 0.05  # along y: away from the stretched planar arm's singular direction
    return twist


class LaunchRun:
    """One ``ros2 launch``, with an rclpy participant that records the commands and drives."""

    def __init__(self, env, domain_id, args, log_path, commands_topic='/commands'):
        self.env = {**env, 'ROS_DOMAIN_ID': str(domain_id)}
        self.observer = ros2_cli.Observer(domain_id)
        self.commands = self.observer.record(Float64MultiArray, commands_topic)
        self.joint_states = self.observer.record(JointState, '/joint_states', depth=10)
        self.twist = self.observer.publish_periodically(Twist, '/cmd_vel', 0.05)
        self.launch = Background(['ros2', 'launch', PKG, *args], self.env, log_path)
        self.returncode = None
        self.interrupted_at = None

    def wait_moving(self):
        """Send a twist until the filter's commands move the arm."""
        self.twist.msg = _moving_twist()
        moving = wait_until(lambda: any(any(m.data) for _, m in self.commands), DISCOVERY)
        assert moving, f'no moving command:\n{self.launch.output()}'

    def ctrl_c(self):
        """Interrupt the process group as a terminal's Ctrl-C does; wait for launch to end."""
        self.interrupted_at = time.monotonic()
        self.returncode = self.launch.interrupt(SHUTDOWN)
        # the nodes are gone: wait until the filter's last command (zeros) has arrived
        wait_until(lambda: (after := self._after_interrupt()) and not any(after[-1].data), 2.0)

    def _after_interrupt(self):
        return [m for t, m in self.commands if t > self.interrupted_at]

    def close(self):
        """Kill whatever is left; stop the participant."""
        self.launch.kill()
        self.observer.close()

    def assert_clean_exit(self, processes):
        """
        Assert the Ctrl-C ended everything cleanly.

        ``ros2 launch`` exited 0, every process finished cleanly, nothing printed a
        traceback, the strict simulator never faulted (it logs ``driver fault``), and the last
        command sent was zeros.
        """
        output = self.launch.output()
        assert self.returncode == 0, f'ros2 launch exit {self.returncode}:\n{output}'
        for bad in ('Traceback', 'Exception ignored', 'process has died', 'driver fault'):
            assert bad not in output, f'{bad!r} in the output:\n{output}'
        finished = [line for line in output.splitlines() if 'process has finished cleanly' in line]
        for name in processes:
            assert any(f'[{name}-' in line for line in finished), f'{name} unfinished:\n{output}'
        after = self._after_interrupt()
        assert after, 'no command after Ctrl-C'
        assert not any(after[-1].data), f'last command {list(after[-1].data)} is not zeros'


def test_launch_files_show_their_arguments(env):
    """Both launch files are installed and declare their arguments (ros2 launch --show-args)."""
    sim, real = run_all(
        [
            ['ros2', 'launch', PKG, 'sim.launch.py', '--show-args'],
            ['ros2', 'launch', PKG, 'filter.launch.py', '--show-args'],
        ],
        env,
    )
    assert sim.returncode == 0 and real.returncode == 0, (sim, real)
    for name in ('robot_model', 'robot_description', 'params_file', 'log_level', 'dds'):
        assert f"'{name}':" in sim.output, sim
    for name in (
        'robot_model', 'robot_description', 'params_file', 'controller', 'command_interface',
        'log_level',
    ):
        assert f"'{name}':" in real.output, real


def test_sim_launch_drives_the_builtin_arm_and_ctrl_c_ends_cleanly(env, domain, logs):
    """
    ros2 launch sim.launch.py runs filter and simulator on the PUMA 560; Ctrl-C ends both.

    A ros2 param call comes first: after one, Ctrl-C used to print Future.__del__ noise.
    """
    run_ = LaunchRun(env, domain, ['sim.launch.py'], logs / 'sim_launch.log')
    try:
        run_.wait_moving()
        joints = ArmKinematics.load('puma560', base_frame='base_link', tip_frame='tool')
        assert len(run_.commands[-1][1].data) == joints.n
        got = call_service(
            ['ros2', 'param', 'get', '--no-daemon', '--timeout', '15', '/singular_filter',
             'base_frame'],
            run_.env,
        )  # fmt: skip
        assert 'String value is: base_link' in got.output, got  # config/puma560.yaml
        run_.ctrl_c()
        run_.assert_clean_exit(['filter_node', 'simulator_node'])
    finally:
        run_.close()


def test_sim_launch_with_a_urdf_a_params_file_and_the_udp_profile(env, domain, share, logs):
    """
    sim.launch.py with robot_model:=<URDF path> params_file:=<file> runs that robot in both nodes.

    The simulator publishes the URDF's joints and the filter commands as many.
    The params file's joint_simulator section reaches the simulator: it starts at its
    initial_positions. With dds:=udp_loopback both nodes run without a shared-memory thread,
    and this test's participant (Fast DDS defaults) still reaches them.
    """
    urdf = share / 'models' / 'planar_2link.urdf'
    params = logs / 'planar_2link_with_simulator.yaml'
    sections = yaml.safe_load((share / 'config' / 'planar_2link.yaml').read_text())
    start = [0.4, 1.2]
    sections['joint_simulator'] = {'ros__parameters': {'initial_positions': start}}
    params.write_text(yaml.safe_dump(sections))
    run_ = LaunchRun(
        env,
        domain + 1,
        ['sim.launch.py', f'robot_model:={urdf}', f'params_file:={params}', 'dds:=udp_loopback'],
        logs / 'sim_urdf_launch.log',
    )
    try:
        run_.wait_moving()
        for node in ('filter_node', 'simulator_node'):
            threads = run_.launch.thread_names(node)
            assert any(t.startswith('dds.udp') for t in threads), (node, threads)
            assert not any(t.startswith('dds.shm') for t in threads), (node, threads)
        joints = list(ArmKinematics.load(str(urdf)).joint_names)
        assert wait_until(lambda: run_.joint_states, DISCOVERY), 'no joint_states'
        assert list(run_.joint_states[-1][1].name) == joints
        assert len(run_.commands[-1][1].data) == len(joints)
        assert f'from q0={start} rad (initial_positions)' in run_.launch.output()
    finally:
        run_.close()


def test_filter_launch_for_a_real_arm_commands_the_named_controller(env, domain, share, logs):
    """
    filter.launch.py with a URDF as robot_description sends the joint speeds to the controller.

    The participant plays the arm's joint_state_broadcaster; commands arrive on
    /<controller>/commands. (Ctrl-C, the same node's shutdown: the sim.launch.py test.)
    """
    urdf = (share / 'models' / 'puma560.urdf').read_text()
    controller = 'test_velocity_controller'
    run_ = LaunchRun(
        env,
        domain + 2,
        [
            'filter.launch.py',
            f'robot_description:={urdf}',
            f'params_file:={share / "config" / "puma560.yaml"}',
            f'controller:={controller}',
        ],
        logs / 'filter_launch.log',
        commands_topic=f'/{controller}/commands',
    )
    state = JointState()
    state.name = list(ArmKinematics.load('puma560', tip_frame='tool').joint_names)
    state.position = list(HOME_POSES['puma560'])
    broadcaster = run_.observer.publish_periodically(JointState, '/joint_states', 0.01)
    broadcaster.msg = state
    try:
        run_.wait_moving()
        assert len(run_.commands[-1][1].data) == len(state.name)
    finally:
        run_.close()
