"""
The tool's response at each arm's home pose, measured through the running nodes.

    python -m benchmarks.home_response [--arms puma560 ur5 ...] [--seconds 2.0]

For each arm the filter node (default parameters: the bound and L derived from the arm) and
the joint simulator run in this process on a private ROS context, over DDS. For each
axis-aligned twist (±vx, ±vy, ±vz at 2 cm/s, ±wx, ±wy, ±wz at 0.1 rad/s, those of the task
axes) the simulator starts at the home pose, ``cmd_vel`` carries the twist at 50 Hz for
``--seconds`` and then a zero twist (as teleop_twist_keyboard's ``k``), and the tip is
measured from ``joint_states`` by forward kinematics: the angle between the achieved and the
commanded motion [deg] and the achieved share of the commanded distance. The commanded
distance is the speed times the time from the first twist sent to the zero twist.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import sys
import time

from benchmarks.harness import test_helper
from geometry_msgs.msg import Twist
import numpy as np
import pinocchio as pin
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.ros.filter_node import FilterNode
from singular_filter.ros.simulator_node import JointSimulator

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

ARMS = {
    # name: (robot_model, base, tip, task axes, home pose)
    'puma560': ('puma560', '', '', 'vx,vy,vz,wx,wy,wz', HOME_POSES['puma560']),
    'planar_2link': ('planar_2link', '', '', 'vx,vy', HOME_POSES['planar_2link']),
    'ur5': (None, 'base_link', 'tool0', 'vx,vy,vz,wx,wy,wz', robots.ROBOTS['ur5'].home),
    'panda': (
        None,
        'panda_link0',
        'panda_link8',
        'vx,vy,vz,wx,wy,wz',
        robots.ROBOTS['panda'].home,
    ),
}
LINEAR, ANGULAR = 0.02, 0.1  # m/s, rad/s


def _model(name: str) -> str:
    builtin = ARMS[name][0]
    if builtin:
        return builtin
    return str(robots.example_robot_data_root() / robots.ROBOTS[name].urdf)


def _twists(axes: str):
    for i, axis in enumerate(('vx', 'vy', 'vz', 'wx', 'wy', 'wz')):
        if axis in axes.split(','):
            for sign in (1.0, -1.0):
                t = np.zeros(6)
                t[i] = sign * (LINEAR if i < 3 else ANGULAR)
                yield ('+' if sign > 0 else '-') + axis, t


class _Rig:
    """Filter, simulator and a teleop/recorder node on one private context."""

    def __init__(self, name: str) -> None:
        model, base, tip, axes, home = ARMS[name]
        self.home = list(home)
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.robot = [
            Parameter('robot_model', value=_model(name)),
            Parameter('base_frame', value=base),
            Parameter('tip_frame', value=tip),
        ]
        self.filter = FilterNode(
            context=self.context,
            parameter_overrides=[*self.robot, Parameter('task_axes', value=axes)],
        )
        self.executor.add_node(self.filter)
        self.kin = ArmKinematics.load(_model(name), base_frame=base or None, tip_frame=tip or None)
        self.peer = Node('home_response', context=self.context)
        self.executor.add_node(self.peer)
        self.pub = self.peer.create_publisher(Twist, 'cmd_vel', 10)
        self.q = None
        self.peer.create_subscription(JointState, 'joint_states', self._on_state, 10)
        self.sim = None

    def _on_state(self, msg: JointState) -> None:
        order = {n: i for i, n in enumerate(msg.name)}
        self.q = np.array([msg.position[order[n]] for n in self.kin.joint_names])

    def spin(self, seconds: float, until=None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            self.executor.spin_once(timeout_sec=0.005)

    def restart_simulator(self) -> None:
        if self.sim is not None:
            self.executor.remove_node(self.sim)
            self.sim.destroy_node()
        self.q = None
        self.sim = JointSimulator(
            context=self.context,
            parameter_overrides=[*self.robot, Parameter('initial_positions', value=self.home)],
        )
        self.executor.add_node(self.sim)
        self.spin(10.0, until=lambda: self.q is not None)
        self.spin(0.3)  # discovery settles; the arm is still

    def hold(self, twist: np.ndarray, seconds: float) -> float:
        """Publish ``twist`` at 50 Hz for ``seconds``, then zero; return how long it was sent."""
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.linear.z = twist[:3]
        msg.angular.x, msg.angular.y, msg.angular.z = twist[3:]
        first = time.monotonic()
        while time.monotonic() - first < seconds:
            self.pub.publish(msg)
            self.spin(0.02)
        ran = time.monotonic() - first  # until the zero twist replaces it
        for _ in range(10):
            self.pub.publish(Twist())
            self.spin(0.02)
        self.spin(0.3)  # the arm has stopped (zero twist), the last states arrive
        return ran

    def close(self) -> None:
        for node in (self.sim, self.peer, self.filter):
            if node is not None:
                self.executor.remove_node(node)
                node.destroy_node()
        self.executor.shutdown()
        rclpy.shutdown(context=self.context)


def measure(name: str, seconds: float) -> list[dict]:
    """Return one row per twist: angle [deg] and distance share of the tip's motion."""
    rig = _Rig(name)
    rows = []
    try:
        cfg = rig.filter.controller.config
        for label, twist in _twists(ARMS[name][3]):
            rig.restart_simulator()
            R0, p0 = rig.kin.forward(rig.q)
            ran = rig.hold(twist, seconds)
            R1, p1 = rig.kin.forward(rig.q)
            if label[1] == 'v':
                got, want = p1 - p0, ran * twist[:3]
            else:
                got, want = pin.log3(R1 @ R0.T), ran * twist[3:]
            cos = float(got @ want) / max(np.linalg.norm(got) * np.linalg.norm(want), 1e-300)
            rows.append(
                {
                    'arm': name,
                    'twist': label,
                    'angle_deg': math.degrees(math.acos(max(-1.0, min(1.0, cos)))),
                    'distance_share': float(np.linalg.norm(got) / np.linalg.norm(want)),
                    'bound': cfg.solver.qdot_max,
                    'L': cfg.task.characteristic_length,
                }
            )
    finally:
        rig.close()
    return rows


def main(argv=None) -> int:
    """Measure every arm and print the worst angle and distance share per arm."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--arms', nargs='+', default=list(ARMS), choices=list(ARMS))
    ap.add_argument('--seconds', type=float, default=2.0)
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(150, 200)))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print('| arm | bound [rad/m] | L [m] | twist | angle [deg] | distance [%] |')
    print('|---|---|---|---|---|---|')
    worst = []
    for name in args.arms:
        rows = measure(name, args.seconds)
        for r in rows:
            print(
                f'| {r["arm"]} | {r["bound"]:.3g} | {r["L"]:.3g} | {r["twist"]} | '
                f'{r["angle_deg"]:.2f} | {100 * r["distance_share"]:.1f} |'
            )
        worst.append(
            (
                name,
                max(r['angle_deg'] for r in rows),
                min(r['distance_share'] for r in rows),
                max(r['distance_share'] for r in rows),
            )
        )
    print('\n| arm | worst angle [deg] | distance share, min-max [%] |')
    print('|---|---|---|')
    for name, angle, low, high in worst:
        print(f'| {name} | {angle:.2f} | {100 * low:.1f}-{100 * high:.1f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
