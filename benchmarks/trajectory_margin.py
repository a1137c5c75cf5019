"""
The trajectory stream's margin for the controller's spline, and its header stamps (issue 17).

    python -m benchmarks.trajectory_margin [--sequences 12] [--stamp-runs 6] [--busy 2]
        [--stamps zero schedule] [--sequences-only | --stamps-only]

1. Margin (core, no transport): random key sequences on the PUMA with its limits file, the
   stream at 250 Hz through the trajectory encoder into the strict driver model at 1 kHz, for
   INTERPOLATION_MARGIN 1.0-1.2; prints the faulted sequences and the worst violation per
   unit of its limit (why core.command_shaper keeps 1/1.2 of the limits).
2. Stamps (in process, one executor): the filter on the trajectory interface and the strict
   simulator, 2 s of a turning twist, ``trajectory_stamp`` zero against schedule; prints
   per run the simulator's faults, the filter's schedule restarts and its resyncs (messages
   that went on from where the controller was after a late cycle), on a quiet machine and
   with ``--busy`` unpinned busy loops beside it (why schedule is the default).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import subprocess
import sys
import time

from benchmarks.harness import test_helper
import numpy as np
from singular_filter.core import command_shaper as shaper
from singular_filter.core.command_output import OutputSettings, TrajectoryCommand
from singular_filter.core.joint_trajectory import TrajectoryPoints

driver = test_helper('test_stream_at_the_driver')  # setup(): stream and strict driver
LIMITS = str(Path(__file__).resolve().parents[1] / 'config' / 'limits' / 'puma560.yaml')


def margin_run(margin: float, plan, pose: str) -> float:
    """Return the worst violation / limit of one sequence (0: no fault)."""
    shaper.INTERPOLATION_MARGIN = margin
    q = driver.POSES[pose].copy()
    stream, model, out_limits = driver.setup('trajectory', 1000.0, q)
    encoder = TrajectoryCommand(OutputSettings(), driver.PUMA.n)
    sent, k = np.zeros(driver.PUMA.n), 0
    for key, cycles in plan + [(0, 300)]:
        for _ in range(cycles):
            t = k * driver.T
            k += 1
            v = stream.update(q, driver.KEYS[key], 'base', 0.0).qdot
            pts = encoder.update(v, (v - sent) / driver.T, q, driver.T, out_limits)
            sent = v
            model.set_trajectory(TrajectoryPoints(pts.times, pts.positions, pts.velocities,
                                                  pts.accelerations), t)
            q = model.advance(t + 1e-9).q
            if model.faulted:
                v = model.first_violation
                return abs(v.value) / v.limit
    return 0.0


def margins(sequences: int) -> str:
    rng = np.random.default_rng(1)
    plans = [[(int(rng.integers(0, len(driver.KEYS))), int(rng.integers(1, 60)))
              for _ in range(3)] for _ in range(sequences)]
    poses = sorted(driver.POSES)
    lines = ['| margin | faulted sequences | worst violation / limit |', '|---|---|---|']
    saved = shaper.INTERPOLATION_MARGIN
    try:
        for m in (1.0, 1.05, 1.1, 1.15, 1.2):
            worst = [margin_run(m, p, poses[i % len(poses)]) for i, p in enumerate(plans)]
            lines.append(f'| {m:.2f} | {sum(w > 0 for w in worst)} of {sequences} | '
                         f'{max(worst):.3f} |')
    finally:
        shaper.INTERPOLATION_MARGIN = saved
    return '\n'.join(lines)


def stamp_run(stamp: str) -> tuple[int, int, int, int]:
    """
    Return (simulator faults, schedule restarts, resyncs, late receipts) of one run.

    Late receipts (``schedule`` only): messages the simulator received more than the horizon
    less one period after their stamp, when its reference had left their curve.
    """
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from singular_filter.ros.filter_node import FilterNode
    from singular_filter.ros.simulator_node import JointSimulator

    ros_helpers = test_helper('ros_helpers')

    def params(**values):
        return [Parameter(k, value=v) for k, v in values.items()]

    common = {'joint_limits_file': LIMITS, 'command_interface': 'trajectory'}
    with ros_helpers.ros_harness() as ros:
        sim = ros.add(JointSimulator(context=ros.context,
                                     parameter_overrides=params(mode='strict', **common)))
        filt = ros.add(FilterNode(context=ros.context, parameter_overrides=params(
            robot_model='puma560', trajectory_stamp=stamp, **common)))
        pub = ros.add(Node('operator', context=ros.context)).create_publisher(
            Twist, 'cmd_vel', 10)
        ros.spin_until(lambda: filt.last_tick is not None, 10.0)
        horizon, period = filt.values['command_horizon'], 1.0 / filt.values['rate_hz']
        late = []
        receive = sim.driver.set_trajectory

        def set_trajectory(points, t, origin=None):
            if origin is not None and t - origin > horizon - period:
                late.append(t - origin)
            receive(points, t, origin)

        sim.driver.set_trajectory = set_trajectory
        end, k = time.monotonic() + 2.0, 0
        while time.monotonic() < end:
            msg = Twist()
            msg.linear.x, msg.angular.z = 0.05 * np.sin(0.2 * k), 0.3 * np.cos(0.13 * k)
            pub.publish(msg)
            ros.spin_for(0.02)
            k += 1
        ros.spin_for(0.5)
        return (sim.driver.faults, filt._output.schedule.restarts,
                filt.counters.trajectory_resyncs, len(late))


def stamps(runs: int, busy: int, kinds=('zero', 'schedule')) -> str:
    lines = ['| trajectory_stamp | busy loops | runs with a simulator fault | schedule restarts '
             'per run | resyncs per run | receipts later than the horizon per run (faulted '
             'runs in bold) |', '|---|---|---|---|---|---|']
    for loops in sorted({0, busy}):
        procs = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                 for _ in range(loops)]
        try:
            for stamp in kinds:
                results = [stamp_run(stamp) for _ in range(runs)]
                late = ', '.join(f'**{r[3]}**' if r[0] else str(r[3]) for r in results)
                lines.append(f'| {stamp} | {loops} | {sum(r[0] > 0 for r in results)} of '
                             f'{runs} | {", ".join(str(r[1]) for r in results)} | '
                             f'{", ".join(str(r[2]) for r in results)} | '
                             f'{late if stamp == "schedule" else "-"} |')
        finally:
            for p in procs:
                p.kill()
                p.wait()
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--sequences', type=int, default=12)
    ap.add_argument('--stamp-runs', type=int, default=6)
    ap.add_argument('--busy', type=int, default=2, help='busy loops beside the loaded runs')
    ap.add_argument('--stamps', nargs='+', default=['zero', 'schedule'],
                    choices=['zero', 'schedule'])
    ap.add_argument('--sequences-only', action='store_true', help='the margin table alone')
    ap.add_argument('--stamps-only', action='store_true', help='the stamp table alone')
    args = ap.parse_args(argv)
    if not args.stamps_only:
        print(margins(args.sequences))
        print()
    if not args.sequences_only:
        print(stamps(args.stamp_runs, args.busy, args.stamps))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
