"""
The filter feeding the strict simulator, in process, for each command interface (issue 17).

The simulator judges the filter's stream on its own samples against its own copy of the
arm's limits (config/limits/puma560.yaml: 10 rad/s², 5000 rad/s³) and faults on the first
sample over one. A key press, a turn, a release (the command timeout), a pause and a key
again: the arm moves and comes to rest, and the strict simulator reports no fault.

The position interface runs the simulator in driver mode: a position controller that holds
each message sees a late message as a sample without motion and the next as a double step,
a velocity pulse no shaping of the stream can prevent (docs/command_stream.md). Both nodes
share one executor here, the worst jitter there is; test_stream_at_the_driver.py holds the
position interface to the strict driver without transport.
"""

from pathlib import Path
import time

from geometry_msgs.msg import Twist
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import JointSimulator
from std_srvs.srv import SetBool

LIMITS = str(Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml')


def _params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize('interface', ['velocity', 'position', 'trajectory'])
def test_the_strict_simulator_accepts_the_stream(ros, interface):
    common = {'joint_limits_file': LIMITS, 'command_interface': interface}
    mode = 'driver' if interface == 'position' else 'strict'
    sim = ros.add(JointSimulator(context=ros.context,
                                 parameter_overrides=_params(mode=mode, **common)))
    filt = ros.add(FilterNode(context=ros.context,
                              parameter_overrides=_params(robot_model='puma560', **common)))
    peer = ros.add(Node('operator', context=ros.context))
    states = []
    peer.create_subscription(JointState, 'joint_states', states.append, 10)
    twist_pub = peer.create_publisher(Twist, 'cmd_vel', 10)
    pause = peer.create_client(SetBool, '/singular_filter/pause')
    assert ros.spin_until(lambda: states and filt.last_tick is not None, 10.0)

    def hold(linear, angular, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = Twist()
            msg.linear.x, msg.linear.y, msg.linear.z = linear
            msg.angular.x, msg.angular.y, msg.angular.z = angular
            twist_pub.publish(msg)
            ros.spin_for(0.02)

    q0 = np.array(states[-1].position)
    hold((0.05, 0.0, 0.0), (0.0, 0.0, 0.0), 0.6)  # press
    hold((0.0, 0.05, 0.0), (0.0, 0.0, 0.3), 0.6)  # a turn
    moved = np.abs(np.array(states[-1].position) - q0).max()
    ros.spin_for(0.8)  # release: the command timeout, then the ramp to rest
    assert pause.wait_for_service(5.0)
    hold((0.0, 0.0, 0.05), (0.0, 0.0, 0.0), 0.4)
    ros.spin_future(pause.call_async(SetBool.Request(data=True)))
    hold((0.0, 0.0, 0.05), (0.0, 0.0, 0.0), 0.5)  # paused: the operator keeps pressing
    at_pause = np.array(states[-1].position)
    ros.spin_for(0.3)
    assert moved > 0.01, 'the arm moved'
    assert np.abs(np.array(states[-1].position) - at_pause).max() < 1e-9, 'and rests paused'
    assert sim.driver.faults == 0
    if interface != 'position':
        assert sim.driver.violations == 0
