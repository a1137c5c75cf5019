"""
The nodes as a ROS user starts, inspects and stops them: parameters, start-up errors, signals.

The parameter tests go through the parameter services that ``ros2 param dump`` / ``get``
call (rclpy's AsyncParameterClient); the others run the console entry points as processes.
One test per contract: start-up errors (exit status 2) and signals (Ctrl-C) here, a dump
loading back through the real ``ros2`` tools in test/test_ros2_cli.py.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import sysconfig
import time

from geometry_msgs.msg import Twist
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import JointSimulator
from singular_filter.ros.stop import StopRequest
from std_msgs.msg import Float64MultiArray

ROOT = Path(__file__).resolve().parents[1]
PUMA_JOINTS = [f'joint{i}' for i in range(1, 7)]


def _dump(ros, peer, node_name):
    """Return name -> value of every parameter of ``node_name``, as ``ros2 param dump`` reads."""
    client = AsyncParameterClient(peer, node_name)
    assert client.wait_for_services(5.0)
    names = ros.spin_future(client.list_parameters()).result.names
    values = ros.spin_future(client.get_parameters(list(names))).values
    assert len(values) == len(names), 'get_parameters answered for only some names'
    return {n: parameter_value_to_python(v) for n, v in zip(names, values)}


@pytest.mark.parametrize('node_class', [FilterNode, JointSimulator], ids=['filter', 'simulator'])
def test_every_parameter_has_a_value_so_a_dump_lists_them_all(ros, node_class):
    """Check that one get_parameters request for every name answers for all of them."""
    puma = [Parameter('robot_model', value='puma560')]
    node = ros.add(node_class(context=ros.context, parameter_overrides=puma))
    peer = ros.add(Node('peer', context=ros.context))
    dumped = _dump(ros, peer, node.get_name())
    assert len(dumped) >= 5
    assert all(v is not None for v in dumped.values()), dumped
    assert list(dumped['joint_names']) == PUMA_JOINTS


def test_derived_parameters_hold_what_is_in_force(ros):
    """Check that joint_names and velocity_limits, not given, hold the URDF's chain and limits."""
    puma = [Parameter('robot_model', value='puma560')]
    node = ros.add(FilterNode(context=ros.context, parameter_overrides=puma))
    assert node.get_parameter('joint_names').value == PUMA_JOINTS
    urdf_limits = node.kinematics.velocity_limits
    np.testing.assert_array_equal(node.get_parameter('velocity_limits').value, urdf_limits)
    np.testing.assert_array_equal(node.controller.velocity_limits, urdf_limits)


PANDA_URDF = (
    Path(sysconfig.get_paths()['purelib'])
    / 'cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf'
)
FILTER, SIMULATOR = 'singular_filter.ros.filter_node', 'singular_filter.ros.simulator_node'
#: case -> (module, its --ros-args, what the FATAL line must name)
START_UP_ERRORS = {
    'out_of_range': (FILTER, ['-p', 'max_joint_speed_ratio:=-1.0'], 'max_joint_speed_ratio'),
    'wrong_type': (FILTER, ['-p', 'rate_hz:=fast'], 'rate_hz'),
    'unknown_model': (FILTER, ['-p', 'robot_model:=no_such_robot'], 'no_such_robot'),
    'below_eq10': (  # lambda_max below eq. 10 for the derived bound
        FILTER, ['-p', 'robot_model:=puma560', '-p', 'lambda_max:=0.001'], 'lambda_max'
    ),
    'task_axes': (FILTER, ['-p', 'robot_model:=planar_2link'], 'task_axes'),  # 6 axes, 2 joints
    'tip_frame': (
        FILTER, ['-p', 'robot_model:=puma560', '-p', 'tip_frame:=no_such_link'], 'tip_frame'
    ),
    'bad_urdf_text': (FILTER, ['-p', "robot_description:=<robot name='x'><link"],
                      'robot_description'),
    # example-robot-data's Panda with no tip_frame: the deepest link is a finger
    'gripper_tip': (FILTER, ['-p', f'robot_model:={PANDA_URDF}'], 'panda_finger_joint2'),
    'missing_file': (FILTER, ['--params-file', 'MISSING'], 'missing.yaml'),
    'malformed_file': (FILTER, ['--params-file', 'MALFORMED'], 'malformed.yaml'),
    'sim_out_of_range': (SIMULATOR, ['-p', 'rate_hz:=0.0'], 'rate_hz'),
    'sim_missing_file': (SIMULATOR, ['--params-file', 'MISSING'], 'missing.yaml'),
}


@pytest.fixture(scope='module')
def start_up_errors(tmp_path_factory):
    """Start every case of START_UP_ERRORS at once; return case -> (exit status, output)."""
    d = tmp_path_factory.mktemp('params')
    malformed = d / 'malformed.yaml'
    malformed.write_text('/**:\n  ros__parameters:\n    rate_hz: [1.0, 2\n')
    files = {'MISSING': str(d / 'missing.yaml'), 'MALFORMED': str(malformed)}
    env = {**os.environ, 'ROS_LOG_DIR': os.environ.get('ROS_LOG_DIR', '/tmp/sf_test_logs')}
    procs = {
        case: subprocess.Popen(
            [sys.executable, '-m', module, '--ros-args', *[files.get(a, a) for a in args]],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for case, (module, args, _) in START_UP_ERRORS.items()
    }
    results = {}
    for case, proc in procs.items():
        try:
            out = proc.communicate(timeout=120.0)[0]
        except subprocess.TimeoutExpired:
            proc.kill()
            out = proc.communicate()[0] + '\n[killed: still running after 120 s]'
        results[case] = (proc.returncode, out)
    return results


@pytest.mark.parametrize('case', list(START_UP_ERRORS))
@pytest.mark.slow  # starts processes
def test_start_up_errors_are_one_fatal_line_naming_the_culprit_and_exit_status_2(
    start_up_errors, case
):
    """Check that a bad configuration exits 2 with one FATAL line naming it and no traceback."""
    if case == 'gripper_tip' and not PANDA_URDF.is_file():
        pytest.skip(f'example-robot-data not installed ({PANDA_URDF})')
    code, out = start_up_errors[case]
    assert code == 2, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1 and 'cannot start' in fatal[0], out
    assert START_UP_ERRORS[case][2] in fatal[0], out


def test_the_signal_handler_only_sets_a_flag():
    """Check that the handler returns without raising (raising inside a message take crashes)."""
    stop = StopRequest()
    stop._handle(signal.SIGINT, None)
    stop._handle(signal.SIGINT, None)
    assert stop.requested


@pytest.mark.parametrize(
    'signals',
    [(signal.SIGINT,), (signal.SIGTERM,), (signal.SIGINT, signal.SIGINT)],
    ids=['SIGINT', 'SIGTERM', 'SIGINT twice 20 ms apart'],
)
@pytest.mark.slow  # starts processes
def test_a_signal_while_the_arm_moves_ends_the_filter_cleanly_with_zeros(ros, signals):
    """
    Check that Ctrl-C (SIGINT), kill (SIGTERM) or launch's two SIGINTs end the filter cleanly.

    The console script runs in another process under a 1 kHz joint-state stream (many message
    takes to interrupt) and a twist that moves the arm; after the signal it must exit 0
    without a traceback, and its last command is zero. The second SIGINT comes 20 ms after
    the first, as ``ros2 launch`` delivers them (group, then process): it used to land in
    Python's finalization, which resets handlers to the OS default (exit -2). The same
    contract through the real ``ros2 launch``: test_launch.py.
    """
    peer = ros.add(Node('peer', context=ros.context))
    commands = []
    peer.create_subscription(
        Float64MultiArray,
        'commands',
        lambda m: commands.append(list(m.data)),
        QoSProfile(depth=1000),
    )
    pub = peer.create_publisher(JointState, 'joint_states', 10)
    twist_pub = peer.create_publisher(Twist, 'cmd_vel', 10)
    twist = Twist()
    twist.linear.x = 0.05

    def publish_state():
        msg = JointState(name=PUMA_JOINTS, position=[0.0, -0.8, 2.3, 0.0, 0.5, 0.0])
        msg.header.stamp = peer.get_clock().now().to_msg()
        pub.publish(msg)

    peer.create_timer(0.001, publish_state)
    peer.create_timer(0.02, lambda: twist_pub.publish(twist))
    proc = subprocess.Popen(
        # the console script users run
        [str(Path(sys.executable).parent / 'filter_node'), '--ros-args', '-p',
         'robot_model:=puma560'],  # fmt: skip
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        moving = ros.spin_until(lambda: commands and any(commands[-1]), 30.0)
        assert moving, 'no moving command from the node'
        before = len(commands)
        for k, sig in enumerate(signals):
            if k:
                time.sleep(0.02)  # the gap between launch's two signals: the thing under test
            proc.send_signal(sig)
        assert ros.spin_until(lambda: proc.poll() is not None, 10.0)
        # the node is gone: wait until its last command (zeros) has arrived
        ros.spin_until(lambda: len(commands) > before and not any(commands[-1]), 2.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate()[0]
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'Exception' not in out, out
    assert len(commands) > before and not any(commands[-1])
