"""
A driver's first contact with the stream: filter and strict simulator started together.

    python -m benchmarks.driver_join [--runs 24] [--busy 0] [--trees before=PATH ...]

Each run starts three processes at once on a private domain: a twist publisher (0.05 m/s
along base x, 20 Hz, so that the operator commands motion from the start), the filter node
(PUMA 560, its shipped config) and the strict simulator on the velocity interface, which
faults on the first driver sample over a limit; Fast DDS's transport as the launch files
choose it (``dds:=auto``; under the localhost discovery used here, UDP on the loopback). After
3 s all three get SIGINT. The simulator here is ``JoinWatch``: the shipped one that also
notes, for every command, its DDS receipt (received timestamp) and how long it took from its
publication (source timestamp). The join burst is the clump of messages received within
``CLUMP`` of the first one; a replay when the oldest of them took over two periods in
transit: the reader, on matching the writer, was sent the writer's history. Per run: faults,
the burst (its size, how many of its messages carried motion, the oldest one's transit), and
whether and when the arm moved (the first command with motion, from the first command
received; a run where the arm never moved shows no fault for no merit). ``--trees NAME=PATH``
runs the filter of other source trees too, alternating runs (a before/after comparison in one
sitting); ``--busy N`` starts N busy loops beside them.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from benchmarks.harness import (
    add_trees_argument, FILTER_MODULE, node_command, parse_trees, REPO, spawn, stop,
)  # fmt: skip
from singular_filter.ros.dds_profile import AUTO

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '71'))
WINDOW = 3.0  # s each run lasts
PERIOD = 0.004  # s, the simulator's and the filter's rate (250 Hz)
TWIST_PERIOD = 0.05  # s
CLUMP = 0.002  # s after the first receipt within which the join burst is received
SUMMARY = 'JOIN '  # the simulator's last line: SUMMARY + json


def watch_simulator() -> None:
    """Run the shipped simulator, noting every command's transit; print SUMMARY on exit."""
    from singular_filter.ros import simulator_node
    from std_msgs.msg import Float64MultiArray

    class JoinWatch(simulator_node.JointSimulator):
        """The simulator; its command subscription also records each message's receipt."""

        def create_subscription(self, msg_type, topic, callback, qos, **kwargs):
            if msg_type is not Float64MultiArray:
                return super().create_subscription(msg_type, topic, callback, qos, **kwargs)
            self.receipts = []  # (received [s], transit [s], moving)

            def noted(msg, info):
                received, sent = info['received_timestamp'], info['source_timestamp']
                self.receipts.append((received * 1e-9, (received - sent) * 1e-9, any(msg.data)))
                callback(msg)

            return super().create_subscription(msg_type, topic, noted, qos, **kwargs)

        def destroy_node(self):
            print(SUMMARY + json.dumps(summary(self.receipts, self.driver, self.kinematics)),
                  flush=True)  # fmt: skip
            super().destroy_node()

    simulator_node.main_exit(simulator_node.run(JoinWatch, simulator_node.NODE_NAME))


def summary(receipts, driver, kinematics) -> dict:
    """Return one run's figures from the simulator's receipts and driver."""
    first = receipts[0][0] if receipts else 0.0
    burst = [(transit, moving) for received, transit, moving in receipts
             if received - first <= CLUMP]  # fmt: skip
    moved = [received for received, _, moving in receipts if moving]
    fault = driver.first_violation
    return {
        'commands': len(receipts),
        'burst': len(burst),
        'burst_moving': sum(moving for _, moving in burst),
        'burst_oldest_ms': 1e3 * max((transit for transit, _ in burst), default=0.0),
        'moved_after_s': moved[0] - first if moved else None,
        'faults': driver.faults,
        'fault': fault.describe(kinematics.joint_names) if fault else '',
    }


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
    logs.mkdir(parents=True, exist_ok=True)
    sim_log, filter_log = logs / f'simulator_{k}.log', logs / f'filter_{k}.log'
    ros_args = node_command('', robot)
    ros_args = ros_args[ros_args.index('--ros-args'):]  # -p name:=value each
    procs = [
        spawn([*me, '--twist'], logs / f'twist_{k}.log', DOMAIN_ID, dds=AUTO),
        spawn([*me, '--simulator', *ros_args], sim_log, DOMAIN_ID, dds=AUTO),
        spawn([*node_command(FILTER_MODULE, {'robot_model': 'puma560'}), '--params-file',
               str(tree / 'config' / 'puma560.yaml')], filter_log, DOMAIN_ID, tree, AUTO),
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
    logs = Path(tempfile.mkdtemp(prefix='driver_join_'))
    print(f'logs in {logs}')
    try:
        for k in range(args.runs):
            for name, tree in trees.items():  # alternating: the same minutes for each
                res = one_run(tree, logs / name, k)
                results[name].append(res)
                moved = res['moved_after_s']
                print(f'{name:>8} run {k + 1:2d}: faults {res["faults"]}, burst {res["burst"]} '
                      f'({res["burst_moving"]} moving, oldest {res["burst_oldest_ms"]:.1f} ms '
                      f'in transit), moved after '
                      f'{"never" if moved is None else f"{moved:.3f} s"}, '
                      f'{res["commands"]} commands {res["fault"]}', flush=True)
    finally:
        for proc in busy:
            proc.kill()
    print(f'\n{args.runs} runs per tree, {args.busy} busy loops beside:')
    for name, runs in results.items():
        faulted = sum(r['faults'] > 0 for r in runs)
        moved = sorted(r['moved_after_s'] for r in runs if r['moved_after_s'] is not None)
        bursts = [r for r in runs if r['burst'] > 1 and r['burst_oldest_ms'] > 2e3 * PERIOD]
        moving = sum(r['burst_moving'] > 0 for r in bursts)
        sizes = sorted({r['burst'] for r in bursts})
        ages = [r['burst_oldest_ms'] for r in bursts]
        when = f', after {moved[0]:.3f}-{moved[-1]:.3f} s' if moved else ''
        print(f'{name:>8}: {faulted} of {len(runs)} runs faulted; the arm moved in '
              f'{len(moved)}{when}; {len(bursts)} began with a replay'
              + (f' ({"/".join(map(str, sizes))} messages, the oldest {min(ages):.0f}-'
                 f'{max(ages):.0f} ms in transit)' if bursts else '')
              + f', {moving} of them with motion in it')
    return 0


if __name__ == '__main__':
    sys.exit(main())
