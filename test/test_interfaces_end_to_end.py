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

On the trajectory interface, the simulator starved on the shared executor can take a message
later than command_horizon less a period after its stamp; the controller has then left the
curve (for the last message's braking tail), and no stream survives that (README, "A late
cycle is taken up..."). The test tells such a fault
from the stream's own: it records the receipts, and repeats a run whose fault follows a late
one (scripts/trajectory_under_load.sh counts both kinds).
"""

from pathlib import Path
import time

from geometry_msgs.msg import Twist
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import ros_harness
from sensor_msgs.msg import JointState
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import JointSimulator
from std_srvs.srv import SetBool

LIMITS = str(Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml')


def _params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


#: runs of the trajectory case while a late receipt explains each one's fault (_Receipts)
TRAJECTORY_ATTEMPTS = 3
#: how long [s] before a fault a late receipt explains it: the spline a late receipt starts
#: runs to that message's first point still ahead, which may lie in its braking tail, tens of
#: ms on (PUMA limits file, the test's speeds)
EXPLAINS = 0.05


class _Receipts:
    """The simulator's stamped trajectory receipts: (arrival, arrival - stamp) [s]."""

    def __init__(self, sim: JointSimulator) -> None:
        self.driver = sim.driver
        self.log = []
        receive = sim.driver.set_trajectory

        def set_trajectory(points, t, origin=None):
            if origin is not None:  # stamp 0 (timed from the receipt) is never late
                self.log.append((t, t - origin))
            receive(points, t, origin)

        sim.driver.set_trajectory = set_trajectory

    def late_before_fault(self, horizon: float, period: float) -> list[float]:
        """
        Return the lateness [s] of the late receipts in the EXPLAINS before the fault.

        Late: more than the horizon less a period after the stamp, when the message's last
        curve state at most is still ahead (benchmarks.trajectory_margin counts the same).
        """
        fault = self.driver.first_violation
        if fault is None:
            return []
        at = self.driver.sample_time(fault.sample)
        return [late for t, late in self.log
                if at - EXPLAINS <= t <= at and late > horizon - period]


def _drive(ros, interface: str):
    """Press, turn, release, key, pause: return (moved, drift, driver, late receipts)."""
    common = {'joint_limits_file': LIMITS, 'command_interface': interface}
    mode = 'driver' if interface == 'position' else 'strict'
    sim = ros.add(JointSimulator(context=ros.context,
                                 parameter_overrides=_params(mode=mode, **common)))
    filt = ros.add(FilterNode(context=ros.context,
                              parameter_overrides=_params(robot_model='puma560', **common)))
    receipts = _Receipts(sim) if interface == 'trajectory' else None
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
    drift = np.abs(np.array(states[-1].position) - at_pause).max()
    late = []
    if receipts is not None:
        late = receipts.late_before_fault(filt.values['command_horizon'],
                                          1.0 / filt.values['rate_hz'])
    return moved, drift, sim.driver, late


@pytest.mark.parametrize('interface', ['velocity', 'position', 'trajectory'])
def test_the_strict_simulator_accepts_the_stream(interface):
    """
    The arm moves, rests paused, and the strict simulator never faults.

    On the trajectory interface a fault may come from the harness, not the stream: a message
    the simulator, starved on the shared executor, took later than the horizon less a period
    after its stamp (the controller had left the curve; the node cannot see it: README, "A
    late cycle is taken up..."). Such a run is repeated, up to TRAJECTORY_ATTEMPTS runs; a
    fault with every receipt in the EXPLAINS before it on time fails at once.
    """
    attempts = TRAJECTORY_ATTEMPTS if interface == 'trajectory' else 1
    explained = []
    for _ in range(attempts):
        with ros_harness() as ros:
            moved, drift, driver, late = _drive(ros, interface)
        if driver.faults and late:
            explained.append((str(driver.fault), max(late)))
            continue
        assert driver.faults == 0, driver.fault
        assert moved > 0.01, 'the arm moved'
        assert drift < 1e-9, 'and rests paused'
        if interface != 'position':
            assert driver.violations == 0
        return
    pytest.fail(f'every run faulted after a late receipt (fault, lateness [s]): {explained}')
