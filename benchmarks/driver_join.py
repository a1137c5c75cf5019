"""
A driver's first contact with the stream: filter and strict simulator started together.

    python -m benchmarks.driver_join [--runs 24] [--busy 0] [--trees before=PATH ...]

Each run starts three processes at once on a private domain: a twist publisher (0.05 m/s
along base x, 20 Hz, so that the operator commands motion from the start), the filter node
(PUMA 560, its shipped config) and the strict simulator on the velocity interface, which
faults on the first driver sample over a limit; Fast DDS over UDP, as the launch files run
them. After 3 s all three get SIGINT. The
simulator here is ``JoinWatch``: the shipped one that also notes, for every command, how long
it took from its publication (source timestamp) to the DDS receipt (received timestamp). A
message more than two periods in transit came in a discovery burst: the reader, on matching
the writer, was resent the writer's history. Per run: faults, the burst's size and how many
of its messages carried motion. ``--trees NAME=PATH`` runs the filter of other source trees
too, alternating runs (a before/after comparison in one sitting); ``--busy N`` starts N busy
loops beside them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from benchmarks.harness import (
    add_trees_argument, FILTER_MODULE, node_command, parse_trees, REPO, spawn, stop,
)  # fmt: skip
from singular_filter.ros.dds_profile import UDP

DOMAIN_ID = 71
WINDOW = 3.0  # s each run lasts
PERIOD = 0.004  # s, the simulator's and the filter's rate (250 Hz)
TWIST_PERIOD = 0.05  # s
SUMMARY = 'JOIN '  # the simulator's last line: SUMMARY + json


def watch_simulator() -> None:
    """Run the shipped simulator, noting every command's transit; print SUMMARY on exit."""
    import time as clock

    from singular_filter.ros import simulator_node
    from std_msgs.msg import Float64MultiArray

    class JoinWatch(simulator_node.JointSimulator):
        """The simulator; its command subscription also records each message's transit."""

        transits: list = []  # (transit [s], moving)

        def create_subscription(self, msg_type, topic, callback, qos, **kwargs):
            if msg_type is not Float64MultiArray:
                return super().create_subscription(msg_type, topic, callback, qos, **kwargs)

            def noted(msg, info):
                transit = (info['received_timestamp'] - info['source_timestamp']) * 1e-9
                self.transits.append((transit, any(msg.data)))
                callback(msg)

            return super().create_subscription(msg_type, topic, noted, qos, **kwargs)

        def destroy_node(self):
            late = [moving for transit, moving in self.transits if transit > 2 * PERIOD]
            fault = self.driver.first_violation
            print(SUMMARY + json.dumps({
                'commands': len(self.transits),
                'burst': len(late),
                'burst_moving': sum(late),
                'faults': self.driver.faults,
                'fault': fault.describe(self.kinematics.joint_names) if fault else '',
                'at': clock.monotonic(),
            }), flush=True)  # fmt: skip
            super().destroy_node()

    simulator_node.main_exit(simulator_node.run(JoinWatch, simulator_node.NODE_NAME))


def twist_publisher() -> None:
    """Publish the operator's twist until SIGINT."""
    from geometry_msgs.msg import Twist
    import rclpy

    rclpy.init()
    node = rclpy.create_node('driver_join_twist')
    publisher = node.create_publisher(Twist, 'cmd_vel', 10)
    msg = Twist()
    msg.linear.x = 0.05
    try:
        while True:
            publisher.publish(msg)
            time.sleep(TWIST_PERIOD)
    except KeyboardInterrupt:
        pass
    node.destroy_node()
    rclpy.try_shutdown()


def one_run(tree: Path, logs: Path, k: int) -> dict:
    """Start twist, simulator and filter (from ``tree``) together; return the summary."""
    robot = {'robot_model': 'puma560', 'base_frame': 'base_link', 'tip_frame': 'tool'}
    me = [sys.executable, '-m', 'benchmarks.driver_join']
    sim_log, filter_log = logs / f'simulator_{k}.log', logs / f'filter_{k}.log'
    procs = [
        spawn([*me, '--twist'], logs / f'twist_{k}.log', DOMAIN_ID, dds=UDP),
        spawn([*me, '--simulator', '--ros-args', '-r', '__node:=joint_simulator',
               *sum((['-p', f'{n}:={v}'] for n, v in robot.items()), [])],
              sim_log, DOMAIN_ID, dds=UDP),
        spawn([*node_command(FILTER_MODULE, {'robot_model': 'puma560'}), '--params-file',
               str(tree / 'config' / 'puma560.yaml')], filter_log, DOMAIN_ID, tree, UDP),
    ]  # fmt: skip
    time.sleep(WINDOW)
    for proc in reversed(procs):
        stop(proc)
    lines = [ln for ln in sim_log.read_text().splitlines() if ln.startswith(SUMMARY)]
    if not lines:
        raise SystemExit(f'run {k}: the simulator printed no summary; see {sim_log}')
    return json.loads(lines[-1][len(SUMMARY):])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=24, help='runs per tree')
    ap.add_argument('--busy', type=int, default=0, help='busy loops beside the processes')
    add_trees_argument(ap, 'the filter')
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--simulator']:  # a role of this module's own: the rest is --ros-args
        sys.argv = [sys.argv[0], *argv[1:]]
        watch_simulator()
        return 0
    if argv[:1] == ['--twist']:
        twist_publisher()
        return 0
    args = ap.parse_args(argv)
    trees = {'this': REPO, **parse_trees(args.trees)}
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(args.busy)]  # fmt: skip
    results: dict[str, list[dict]] = {name: [] for name in trees}
    try:
        with tempfile.TemporaryDirectory(prefix='driver_join_') as tmp:
            for k in range(args.runs):
                for name, tree in trees.items():  # alternating: the same minutes for each
                    res = one_run(tree, Path(tmp), k)
                    results[name].append(res)
                    print(f'{name:>8} run {k + 1:2d}: faults {res["faults"]}, burst '
                          f'{res["burst"]} messages ({res["burst_moving"]} moving), '
                          f'{res["commands"]} commands {res["fault"]}', flush=True)
    finally:
        for proc in busy:
            proc.kill()
    print(f'\n{args.runs} runs per tree, {args.busy} busy loops beside:')
    for name, runs in results.items():
        faulted = sum(r['faults'] > 0 for r in runs)
        bursts = [r for r in runs if r['burst']]
        moving = sum(r['burst_moving'] > 0 for r in bursts)
        print(f'{name:>8}: {faulted} of {len(runs)} runs faulted; {len(bursts)} had a '
              f'discovery burst, {moving} of them with motion in it')
    return 0


if __name__ == '__main__':
    sys.exit(main())
