"""
The nodes as a ROS user starts, inspects and stops them: parameters, start-up errors, signals.

The parameter tests go through the parameter services that ``ros2 param dump`` / ``get``
call (rclpy's AsyncParameterClient); the others run the console entry points as processes.
test/test_ros2_cli.py repeats the essentials with the real ``ros2`` tools where they exist.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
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
import yaml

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


@pytest.mark.parametrize('node_class', [FilterNode, JointSimulator], ids=['filter', 'simulator'])
def test_a_dump_loads_back_into_the_same_parameters(ros, node_class, tmp_path):
    """Check that the dumped values, written as a params file, start a node with equal values."""
    given = {'joint_names': PUMA_JOINTS[::-1], 'robot_model': 'puma560'}
    first = ros.add(
        node_class(
            context=ros.context,
            parameter_overrides=[Parameter(k, value=v) for k, v in given.items()],
        )
    )
    peer = ros.add(Node('peer', context=ros.context))
    dumped = _dump(ros, peer, first.get_name())
    dumped.pop('use_sim_time', None)
    path = tmp_path / 'dump.yaml'
    plain = {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in dumped.items()}
    path.write_text(yaml.safe_dump({first.get_name(): {'ros__parameters': plain}}))
    ros.remove(first)
    second = ros.add(
        node_class(context=ros.context, cli_args=['--ros-args', '--params-file', str(path)])
    )
    again = _dump(ros, peer, second.get_name())
    again.pop('use_sim_time', None)
    assert again == dumped
    assert list(again['joint_names']) == given['joint_names']


def _run_entry(module, *ros_args, timeout=60.0):
    return subprocess.run(
        [sys.executable, '-m', module, '--ros-args', *ros_args],
        cwd=ROOT,
        env={**os.environ, 'ROS_LOG_DIR': os.environ.get('ROS_LOG_DIR', '/tmp/sf_test_logs')},
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture(scope='module')
def bad_params_files(tmp_path_factory):
    """Return (missing, malformed) params file paths."""
    d = tmp_path_factory.mktemp('params')
    malformed = d / 'malformed.yaml'
    malformed.write_text('/**:\n  ros__parameters:\n    rate_hz: [1.0, 2\n')
    return str(d / 'missing.yaml'), str(malformed)


@pytest.mark.parametrize(
    'module,args',
    [
        ('singular_filter.ros.filter_node', ['-p', 'max_joint_speed_ratio:=-1.0']),
        ('singular_filter.ros.filter_node', ['-p', 'rate_hz:=fast']),
        ('singular_filter.ros.filter_node', ['-p', 'robot_model:=no_such_robot']),
        ('singular_filter.ros.filter_node', ['--params-file', 'MISSING']),
        ('singular_filter.ros.filter_node', ['--params-file', 'MALFORMED']),
        ('singular_filter.ros.simulator_node', ['-p', 'rate_hz:=0.0']),
        ('singular_filter.ros.simulator_node', ['--params-file', 'MISSING']),
    ],
    ids=[
        'out_of_range',
        'wrong_type',
        'unknown_model',
        'missing_file',
        'malformed_file',
        'sim_out_of_range',
        'sim_missing_file',
    ],
)
def test_start_up_errors_are_one_fatal_line_and_exit_status_2(module, args, bad_params_files):
    """Check that a bad configuration gives exit status 2, one FATAL line, no traceback."""
    missing, malformed = bad_params_files
    args = [{'MISSING': missing, 'MALFORMED': malformed}.get(a, a) for a in args]
    proc = _run_entry(module, *args)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert 'Traceback' not in out, out
    fatal = [line for line in out.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1 and 'cannot start' in fatal[0], out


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
