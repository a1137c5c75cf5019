"""
The filter node's own work per cycle, in-process, without DDS: what each lever buys.

A FilterNode (PUMA 560, defaults) is built in a private rclpy context; its callbacks are
called directly in the pattern of the node loop (per cycle: one joint state, one tick, and a
twist every fifth cycle, as 250 Hz joint states and 50 Hz twists give at 250 Hz). The
publishers are real, with no subscriber, so a publish costs its serialisation and no
transport. CPU time per cycle (``time.process_time``) is taken over ``--chunks`` chunks of
``--cycles`` cycles; the least chunk over all repeats is the figure least disturbed by the
other users of the machine (the medians are printed beside it); the joint state advances
along a slow wrist motion so the solver does real work.

``--trees NAME=PATH ...`` runs the same measurement on other source trees (e.g. git
worktrees of earlier commits), each in its own process, interleaved ``--repeats`` times,
so the levers' before/after figures come from one run. ``--profile`` prints the top
functions of the current tree by cumulative time.

``python -m benchmarks.node_cycle [--trees base=/tmp/base lever=/tmp/lever] [--profile]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
JOINTS = tuple(f'joint{i}' for i in range(1, 7))


def _setup():
    from geometry_msgs.msg import Twist
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from singular_filter.ros.filter_node import FilterNode

    context = rclpy.Context()
    rclpy.init(context=context)
    node = FilterNode(
        context=context, parameter_overrides=[Parameter('robot_model', value='puma560')]
    )
    js = JointState()
    js.name = list(JOINTS)
    tw = Twist()
    tw.linear.x = 0.02
    return node, js, tw, context


def measure(cycles: int, chunks: int, sleep_s: float = 0.0) -> dict:
    """
    Return per-cycle CPU [µs] of the callbacks of one cycle, median over chunks.

    ``sleep_s`` > 0 sleeps that long between cycles, as the node does between ticks: the
    caches go cold (other processes run meanwhile), which is the cost the node really pays.
    """
    import rclpy

    node, js, tw, context = _setup()
    q0 = np.array([0.0, -0.5, 0.6, 0.0, 0.3, 0.0])
    per_cycle, per_tick, per_js = [], [], []
    k = 0
    try:
        for _ in range(chunks + 1):  # the first chunk warms up
            t_tick = t_js = 0.0
            c0 = time.process_time()
            for _ in range(cycles):
                k += 1
                q = q0 + 1e-4 * k * np.array([0, 0, 0, 0, -1, 0.5])
                js.position = q.tolist()
                js.header.stamp = node.get_clock().now().to_msg()
                a = time.perf_counter()
                node._on_joint_state(js)
                b = time.perf_counter()
                if k % 5 == 0:
                    tw.linear.x = -tw.linear.x
                    node._on_twist(tw)
                c = time.perf_counter()
                node._on_tick()
                t_js += b - a
                t_tick += time.perf_counter() - c
                if sleep_s:
                    time.sleep(sleep_s)
            per_cycle.append((time.process_time() - c0) / cycles * 1e6)
            per_tick.append(t_tick / cycles * 1e6)
            per_js.append(t_js / cycles * 1e6)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    status = node.last_tick.status.name if node.last_tick is not None else ''
    return {
        'cycle_us': float(np.median(per_cycle[1:])),
        'cycle_min_us': float(np.min(per_cycle[1:])),
        'tick_us': float(np.median(per_tick[1:])),
        'joint_state_us': float(np.median(per_js[1:])),
        'last_status': status,
    }


def profile(cycles: int) -> None:
    """Print the top functions of one chunk by cumulative time."""
    import cProfile
    import pstats

    node, js, tw, context = _setup()
    js.position = [0.0, -0.5, 0.6, 0.0, 0.3, 0.0]

    def run():
        for k in range(cycles):
            node._on_joint_state(js)
            if k % 5 == 0:
                node._on_twist(tw)
            node._on_tick()

    run()
    prof = cProfile.Profile()
    prof.runcall(run)
    pstats.Stats(prof).sort_stats('tottime').print_stats(25)


def _run_tree(path: Path, cycles: int, chunks: int, sleep_s: float = 0.0) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = str(path)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # this file's measure(), the tree's singular_filter
    code = (
        'import importlib.util, json, sys; sys.path.insert(0, sys.argv[1]); '
        "spec = importlib.util.spec_from_file_location('node_cycle', sys.argv[4]); "
        'm = importlib.util.module_from_spec(spec); spec.loader.exec_module(m); '
        'print(json.dumps(m.measure(int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[5]))))'
    )
    out = subprocess.run(
        [sys.executable, '-c', code, str(path), str(cycles), str(chunks), __file__, str(sleep_s)],
        cwd=path,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--cycles', type=int, default=500)
    ap.add_argument('--chunks', type=int, default=7)
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--trees', nargs='*', default=[], help='NAME=PATH of other source trees')
    ap.add_argument('--profile', action='store_true')
    ap.add_argument(
        '--sleep-ms', type=float, default=0.0, help='sleep between cycles (4: a 250 Hz node)'
    )
    args = ap.parse_args(argv)
    if args.profile:
        profile(args.cycles)
        return 0
    trees = [('this tree', REPO)] + [
        (t.split('=', 1)[0], Path(t.split('=', 1)[1])) for t in args.trees
    ]
    results: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for _ in range(args.repeats):
        for name, path in trees:
            results[name].append(_run_tree(path, args.cycles, args.chunks, args.sleep_ms * 1e-3))
    base = min(r['cycle_min_us'] for r in results[trees[0][0]])
    print(
        '| tree | CPU per cycle µs, least chunk | median chunk (each repeat) | '
        'tick µs | joint state µs | least / this tree |'
    )
    print('|---|---:|---|---:|---:|---:|')
    for name, rows in results.items():
        least = min(r['cycle_min_us'] for r in rows)
        medians = ', '.join(f'{r["cycle_us"]:.0f}' for r in rows)
        print(
            f'| {name} | {least:.0f} | {medians} | '
            f'{np.median([r["tick_us"] for r in rows]):.0f} | '
            f'{np.median([r["joint_state_us"] for r in rows]):.0f} | {least / base:.2f} |'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
