"""
Task priority (issue 18, item 3): position and orientation error with and without it.

    python -m benchmarks.priority [--rate 250] [--paths puma_demo,ur5_wrist,panda_wrist]
        [--bound 6.25]

Closed loop, joints integrated (q += q̇ T), the node's default configuration
(:func:`singular_filter.ros.filter_config.build_config`) with the posture objective off and
``task_priority`` none, position and orientation. The paths and the twist law are
:mod:`benchmarks.peer`'s: ``puma_demo`` the demo's wrist crossing (k_p = 0, as in teleop),
``ur5_wrist`` and ``panda_wrist`` :mod:`benchmarks.tracking`'s sweeps through the wrist
singularity (k_p = 0.5). ``--bound``: θ̇_max [rad/m] in place of the derived one (at the
derived bound the UR5 and Panda paths are hardly damped).

Per cycle, in the scaled task norm of eq. 37: the position error ‖v − J_v q̇‖/‖x‖ and the
orientation error L‖ω − J_ω q̇‖/‖x‖ (their squares add up to eq. 37's), mean and peak; the
tip's distance from the path's end [mm]; the peak ‖q̇‖/(θ̇_max ‖x‖) (≤ 1: the bound); the
median cost of ``TeleopController.update`` [µs] (the three priorities run one after the
other, not interleaved: compare them within one run).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import math
import time

from benchmarks import peer
from benchmarks.harness import test_helper
import numpy as np
from singular_filter.core.controller import TeleopController
from singular_filter.ros.filter_config import build_config

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

PATHS = ('puma_demo', 'ur5_wrist', 'panda_wrist')
PRIORITIES = ('none', 'position', 'orientation')


def run_path(name: str, rate: float = peer.RATE_HZ, bound: float = 0.0) -> list[dict]:
    """Run the three priorities along path `name` (bound 0: derived); one row each."""
    arm, build, kp = peer.PATHS[name]
    kin = robots.load(arm)
    traj = build(kin, rate)
    rows = []
    values = {'posture': 'off', 'max_joint_speed_ratio': bound}
    for priority in PRIORITIES:
        config = replace(build_config(values, kin), task_priority=priority)
        ctrl = TeleopController(kin, config)
        length = config.task.characteristic_length
        q = peer._into_limits(kin, traj.q0)
        pos, ori, ratio, cost = [], [], 0.0, []
        for k in range(traj.intervals):
            R, p, J6 = kin.forward_and_jacobian(q)
            v, w = peer._twist(traj, k, R, p, kp, rate)
            twist = np.concatenate([v, w])
            t0 = time.perf_counter_ns()
            out = ctrl.update(q, twist, 'base', 1.0 / rate, twist_checked=True)
            cost.append(time.perf_counter_ns() - t0)
            x_norm = float(np.linalg.norm(config.task.twist_to_task(v, w)))
            moved = J6 @ out.qdot
            pos.append(np.linalg.norm(v - moved[:3]) / x_norm)
            ori.append(length * np.linalg.norm(w - moved[3:]) / x_norm)
            ratio = max(ratio, float(np.linalg.norm(out.qdot)) / (config.solver.qdot_max * x_norm))
            q = q + out.qdot / rate
        tip = kin.forward(q)[1]
        rows.append({
            'path': name, 'priority': priority, 'bound': config.solver.qdot_max,
            'pos_mean': float(np.mean(pos)), 'pos_peak': float(np.max(pos)),
            'ori_mean': float(np.mean(ori)), 'ori_peak': float(np.max(ori)),
            'final_mm': 1e3 * float(np.linalg.norm(tip - traj.positions[-1])),
            'bound_ratio': ratio, 'cost_us': float(np.median(cost)) / 1e3,
        })
    return rows


def table(rows: list[dict]) -> str:
    """Markdown table of the rows (errors in % of ‖x‖)."""
    out = [
        '| path | θ̇_max [rad/m] | task_priority | position error mean / peak '
        '| orientation error mean / peak | tip from the end | peak ‖q̇‖/(θ̇_max‖x‖) '
        '| cycle [µs] |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        out.append(
            f"| {r['path']} | {r['bound']:.3g} | {r['priority']} | {100 * r['pos_mean']:.2f} % / "
            f"{100 * r['pos_peak']:.2f} % | {100 * r['ori_mean']:.2f} % / "
            f"{100 * r['ori_peak']:.1f} % | {r['final_mm']:.2f} mm | {r['bound_ratio']:.4f} | "
            f"{r['cost_us']:.0f} |"
        )
    return '\n'.join(out)


def main(argv=None) -> int:
    """Print the table for the chosen paths."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--rate', type=float, default=peer.RATE_HZ)
    ap.add_argument('--paths', default=','.join(PATHS))
    ap.add_argument('--bound', type=float, default=0.0, help='θ̇_max [rad/m]; 0: derived')
    args = ap.parse_args(argv)
    rows = []
    for name in args.paths.split(','):
        rows += run_path(name, args.rate, args.bound)
    print(table(rows))
    worst = max(r['bound_ratio'] for r in rows)
    broken = '' if worst <= 1 + 1e-9 else '  BOUND BROKEN'
    print(f'largest ‖q̇‖/(θ̇_max‖x‖): {worst:.6f}{broken}')
    return 0 if all(math.isfinite(r['pos_peak']) for r in rows) else 1


if __name__ == '__main__':
    raise SystemExit(main())
