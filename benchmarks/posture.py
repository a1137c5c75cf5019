"""
The posture objective in the null space (issue 18): drift, task motion added, speed, cost.

    python -m benchmarks.posture [--loops 10] [--rate 250] [--gains 2] [--walk]

Closed loop, joints integrated (q += q̇ T), the node's default configuration
(:func:`singular_filter.ros.filter_config.build_config` with only ``task_axes`` set) with the
posture objective off and on, run in lock step (cycle k of each runs before cycle k + 1 of
either, so the costs are measured interleaved, same cache state):

- **drift**: from the arm's home pose (:mod:`benchmarks.robots`), 5 cm/s around a 10 cm
  square in the base x-y plane (feed-forward twist, zero angular command, as a teleop user
  gives it), ten times at 250 Hz. Drift = ‖q − q_start‖ [rad] after 1 and after all loops, the
  largest single joint's, the tip's distance from its start after the last loop [mm];
- **task motion added**: per cycle, ‖J (q̇ − q̇_task)‖/‖x‖ where q̇_task is what a twin
  controller with the objective off answers at the same q (same estimate history): the
  objective's leak into the task, peak and median; and the peak ‖q̇ₙ‖ [rad/s] it sent, with
  the peak ‖q̇‖/(θ̇_max‖x‖) and max_j |q̇_j|/limit_j of the sum;
- **cost**: median µs of ``TeleopController.update`` (kinematics included) off and on, ratio.

``--walk``: a minute of seeded mean-reverting random twists (Ornstein-Uhlenbeck on the tip
velocity, pulled back to the start so that the tip stays in the workspace) on each arm, with
and without: the smallest distance to a joint limit [rad] and the smallest σ_min [m/rad] over
the run. ``--damped``: the choice of item 2, the posture with and without the filter's damped
directions, on the Panda's wrist and elbow paths of :mod:`benchmarks.tracking`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import time

from benchmarks import robots
import numpy as np
from singular_filter.core.controller import TeleopController
from singular_filter.ros.filter_config import build_config

RATE_HZ = 250.0
SPEED = 0.05  # m/s
SIDE = 0.10  # m
CASES = (('panda', 'vx,vy,vz,wx,wy,wz'), ('panda', 'vx,vy,vz'), ('ur5', 'vx,vy,vz'))


@dataclass
class Run:
    """One arm, task and setting through the loops."""

    label: str
    ctrl: TeleopController
    q: np.ndarray
    drifts: list
    leak: list
    posture_speed: float = 0.0
    bound_ratio: float = 0.0
    limit_ratio: float = 0.0
    times: list = None


def configs(kin, axes: str, gain: float | None = None):
    """Return (off, on) controller configs: the node's defaults with the objective off / on."""
    base = build_config({'task_axes': axes}, kin)
    on = replace(base, posture=True)
    if gain is not None:
        on = replace(on, posture_gain=gain)
    return replace(base, posture=False), on


def square_twists(loops: int, rate: float) -> np.ndarray:
    """Feed-forward twists (cycles, 6): around the square, ``loops`` times."""
    per_side = int(round(SIDE / SPEED * rate))
    sides = [(1, 0), (0, 1), (-1, 0), (0, -1)]
    one = np.concatenate([np.tile([SPEED * a, SPEED * b, 0, 0, 0, 0], (per_side, 1))
                          for a, b in sides])
    return np.tile(one, (loops, 1))


def _step(run: Run, twin: TeleopController | None, twist, period) -> None:
    t0 = time.perf_counter()
    out = run.ctrl.update(run.q, twist, period=period)
    run.times.append(time.perf_counter() - t0)
    x = out.task_command
    xn = float(np.linalg.norm(x))
    if twin is not None and xn > 0.0:
        plain = twin.update(run.q, twist, period=period).qdot
        J = run.ctrl.kinematics.jacobian(run.q)[run.ctrl.config.task.rows]
        J = J * run.ctrl.config.task.twist_to_task(np.ones(3), np.ones(3))[:, None]
        run.leak.append(float(np.linalg.norm(J @ (out.qdot - plain))) / xn)
    run.posture_speed = max(run.posture_speed, out.posture_speed)
    if xn > 0.0:
        bound = run.ctrl.config.solver.qdot_max * xn
        run.bound_ratio = max(run.bound_ratio, float(np.linalg.norm(out.qdot)) / bound)
    run.limit_ratio = max(run.limit_ratio,
                          float(np.max(np.abs(out.qdot) / run.ctrl.velocity_limits)))
    run.q = run.q + out.qdot * period


def drift(name: str, axes: str, loops: int = 10, rate: float = RATE_HZ, gain=None) -> list[dict]:
    """Both settings round the square in lock step; one dict of figures per setting."""
    kin = robots.load(name)
    off, on = configs(kin, axes, gain)
    q0 = robots.home(name)
    runs = [Run('off', TeleopController(kin, off), q0.copy(), [], [], times=[]),
            Run('on', TeleopController(kin, on), q0.copy(), [], [], times=[])]
    twin = TeleopController(kin, off)
    twists = square_twists(loops, rate)
    per_loop = len(twists) // loops
    _R, p0 = kin.forward(q0)
    period = 1.0 / rate
    for k, twist in enumerate(twists):
        for run in runs:
            _step(run, twin if run.label == 'on' else None, twist, period)
        if (k + 1) % per_loop == 0:
            for run in runs:
                run.drifts.append(run.q - q0)
    rows = []
    for run in runs:
        _R, p = kin.forward(run.q)
        leak = np.array(run.leak) if run.leak else np.zeros(1)
        rows.append({
            'arm': name, 'task': axes, 'posture': run.label,
            'drift_1': float(np.linalg.norm(run.drifts[0])),
            'drift_n': float(np.linalg.norm(run.drifts[-1])),
            'joint_n': float(np.max(np.abs(run.drifts[-1]))),
            'tip_mm': 1e3 * float(np.linalg.norm(p - p0)),
            'leak_peak': float(leak.max()), 'leak_median': float(np.median(leak)),
            'posture_speed': run.posture_speed,
            'bound_ratio': run.bound_ratio, 'limit_ratio': run.limit_ratio,
            'us': 1e6 * float(np.median(run.times)),
        })
    return rows


def drift_table(rows: list[dict], loops: int) -> str:
    head = (f'| arm, task | posture | drift after 1 loop [rad] | after {loops} [rad] '
            '(largest joint) | tip back within [mm] | task motion added ‖JΔq̇‖/‖x‖ peak / '
            'median | peak ‖q̇ₙ‖ [rad/s] | peak ‖q̇‖/bound | peak q̇/limit | cycle [µs] |')
    lines = [head, '|' + '---|' * 10]
    for r in rows:
        task = '6 axes' if r['task'].count(',') == 5 else 'position only'
        added = ('—' if r['posture'] == 'off'
                 else f"{r['leak_peak']:.1e} / {r['leak_median']:.1e}")
        lines.append(
            f"| {r['arm']}, {task} | {r['posture']} | {r['drift_1']:.4f} | "
            f"{r['drift_n']:.4f} ({r['joint_n']:.4f}) | {r['tip_mm']:.2f} | {added} | "
            f"{r['posture_speed']:.3f} | {r['bound_ratio']:.3f} | {r['limit_ratio']:.3f} | "
            f"{r['us']:.0f} |"
        )
    return '\n'.join(lines)


def cost_ratios(rows: list[dict]) -> str:
    out = []
    for off, on in zip(rows[::2], rows[1::2]):
        out.append(f"{off['arm']} {off['task']}: {off['us']:.0f} µs off, {on['us']:.0f} µs on, "
                   f"ratio {on['us'] / off['us']:.2f}")
    return '\n'.join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--loops', type=int, default=10)
    ap.add_argument('--rate', type=float, default=RATE_HZ)
    ap.add_argument('--gains', default='', help='comma-separated posture gains [1/s] to sweep')
    args = ap.parse_args(argv)
    gains = [float(g) for g in args.gains.split(',')] if args.gains else [None]
    for gain in gains:
        rows = []
        for name, axes in CASES:
            rows += drift(name, axes, args.loops, args.rate, gain)
        label = 'default gain' if gain is None else f'posture_gain {gain:g} /s'
        print(f'## drift, {args.loops} loops of the 10 cm square at 5 cm/s, {label}\n')
        print(drift_table(rows, args.loops))
        print('\ncost per cycle (median, interleaved):\n' + cost_ratios(rows) + '\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
