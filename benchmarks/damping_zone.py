"""
Damping-zone share per arm: the settings shipped before against those derived from the arm.

    python -m benchmarks.damping_zone [--samples N]

For each arm (PUMA 560 with the paper's settings, now config/puma560_paper.yaml; the planar
2-link with config/planar_2link_paper.yaml; UR5 with the earlier config/ur5.yaml, L = 0.2 m;
Panda from example-robot-data with the earlier node defaults and L = 0.2 m) the share of
poses drawn uniformly within the joint limits that lie inside the damping zone
σ_min < 1/θ̇_max, and the share at full damping σ_min < 1/(2θ̇_max), with those L and
θ̇_max, then with `derive_arm_defaults`, the node's default (L = reach, θ̇_max = 1/σ_z with
σ_z the 10 % quantile). The shares are measured on a fresh sample (another seed than the
derivation's), so the derived row shows what the construction generalises to, not its own
quantile back.

Then, at each arm's home pose, the tool's response to axis-aligned 2 cm/s linear and
0.1 rad/s angular twists held for 2 s, through the core controller at 250 Hz (velocity
limits and scaling included), integrating the joint speeds and measuring the tip by forward
kinematics: the angle between the achieved and the commanded motion [deg] and the achieved
share of the commanded distance [%].
"""

from __future__ import annotations

import argparse
import math
import sys

from benchmarks.harness import test_helper
import numpy as np
import pinocchio as pin
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import HOME_POSES
from singular_filter.core.presets import derive_arm_defaults, sample_poses, zone_shares
from singular_filter.core.solver import SolverConfig
from singular_filter.core.task_space import TaskSpace

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

ARMS = {
    # name: (kinematics loader, task axes, (L [m], qdot_max [rad/m]) shipped before issue 8:
    # the paper's values, now config/*_paper.yaml, and config/ur5.yaml's L = 0.2 m)
    'puma560': (lambda: robots.load('puma560'), 'vx,vy,vz,wx,wy,wz', (1.0, 6.25)),
    'planar_2link': (
        lambda: ArmKinematics.from_builtin('planar_2link'),
        'vx,vy',
        (1.0, 2.0),
    ),
    'ur5': (lambda: robots.load('ur5'), 'vx,vy,vz,wx,wy,wz', (0.2, 6.25)),
    'panda': (lambda: robots.load('panda'), 'vx,vy,vz,wx,wy,wz', (0.2, 6.25)),
}


HOME = {'planar_2link': np.array(HOME_POSES['planar_2link'])}


def home_pose(name: str) -> np.ndarray:
    """Return the arm's home pose (the benchmark arms', the built-in planar one)."""
    return HOME[name] if name in HOME else robots.home(name)


def response(kin, task: TaskSpace, solver: SolverConfig, q0, twist, seconds=2.0, rate=250.0):
    """Return (angle deg, distance share) of the tool's motion under a held twist."""
    ctrl = TeleopController(kin, ControllerConfig(solver=solver, task=task))
    q = np.array(q0, float)
    R0, p0 = kin.forward(q)
    dt = 1.0 / rate
    for _ in range(int(round(seconds * rate))):
        q = q + dt * ctrl.update(q, twist, period=dt).qdot
    R1, p1 = kin.forward(q)
    linear = np.linalg.norm(twist[:3]) > 0
    if linear:
        got, want = p1 - p0, seconds * np.asarray(twist[:3])
    else:
        got, want = pin.log3(R1 @ R0.T), seconds * np.asarray(twist[3:])
    cos = float(got @ want) / max(np.linalg.norm(got) * np.linalg.norm(want), 1e-300)
    angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
    return angle, float(np.linalg.norm(got) / np.linalg.norm(want))


def twists(axes: str) -> list[tuple[str, np.ndarray]]:
    """Return the axis-aligned ±twists within the task axes: 2 cm/s, 0.1 rad/s."""
    out = []
    for i, name in enumerate(('vx', 'vy', 'vz', 'wx', 'wy', 'wz')):
        if name in axes:
            for sign in (1.0, -1.0):
                t = np.zeros(6)
                t[i] = sign * (0.02 if i < 3 else 0.1)
                out.append((('+' if sign > 0 else '-') + name, t))
    return out


def run(samples: int = 2000) -> list[dict]:
    """One row per arm and settings (previous, derived): shares and home-pose response."""
    rows = []
    for name, (load, axes, (previous_length, previous_qdot_max)) in ARMS.items():
        kin = load()
        fresh = sample_poses(kin, samples, seed=1)
        derived = derive_arm_defaults(kin, axes.split(','), samples=samples, seed=0)
        for label, length, qdot_max, lam in (
            ('previous', previous_length, previous_qdot_max, None),
            ('derived', derived.characteristic_length, derived.qdot_max, derived.lambda_max),
        ):
            task = TaskSpace.parse(axes, length)
            inside, full = zone_shares(kin, task, qdot_max, fresh)
            solver = SolverConfig(qdot_max=qdot_max, lambda_max=lam)
            resp = [response(kin, task, solver, home_pose(name), t) for _, t in twists(axes)]
            rows.append(
                {
                    'arm': name,
                    'settings': label,
                    'L': length,
                    'qdot_max': qdot_max,
                    'inside_zone': inside,
                    'full_damping': full,
                    'home_worst_angle_deg': max(a for a, _ in resp),
                    'home_worst_distance_share': min(d for _, d in resp),
                    'command_speed_at_limits': (
                        derived.command_speed_at_limits * derived.qdot_max / qdot_max
                    ),
                }
            )
    return rows


def table(rows: list[dict]) -> str:
    """Return the rows as a Markdown table."""
    out = [
        '| arm | settings | L m | qdot_max rad/m | poses in zone % | at full λ % | '
        'home: worst angle ° | home: worst distance % | command at the slowest joint limit m/s |',
        '|---|---|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for r in rows:
        out.append(
            f'| {r["arm"]} | {r["settings"]} | {r["L"]:.2f} | {r["qdot_max"]:.3g} | '
            f'{100 * r["inside_zone"]:.0f} | {100 * r["full_damping"]:.0f} | '
            f'{r["home_worst_angle_deg"]:.2f} | {100 * r["home_worst_distance_share"]:.1f} | '
            f'{r["command_speed_at_limits"]:.3g} |'
        )
    return '\n'.join(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1].strip())
    parser.add_argument('--samples', type=int, default=2000)
    args = parser.parse_args(argv)
    print(table(run(args.samples)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
