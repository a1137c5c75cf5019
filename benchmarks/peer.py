"""
A measured peer: pink's QP differential IK against the filter, closed loop, same paths.

    python -m benchmarks.peer [--rate 250] [--paths ur5_wrist,...] [--solvers quadprog,daqp]

pink (PyPI ``pin-pink``, with ``qpsolvers``, ``quadprog`` and ``daqp``) is an optional
benchmark dependency: ``bash scripts/setup_env.sh --peer`` installs it; the tests never need it.

What runs, per path, in one process and in lock step (interval k of every method runs before
interval k + 1 of any, so both see the same cache state):

- ``ours``: :class:`~singular_filter.core.controller.TeleopController` with the node's default
  parameters (:func:`singular_filter.ros.filter_config.build_config`: the bound and L derived
  from the arm, the URDF's velocity limits, the position margin) but the posture objective
  off, as pink has no posture task here.
- ``pink+<solver>``: ``pink.solve_ik`` with one ``FrameTask`` on the same tip frame, settings
  fixed in advance: position cost 1, orientation cost L (the same characteristic length, so
  both weigh a radian like L metres), ``lm_damping`` 1, pink's default damping, the
  ``ConfigurationLimit`` and ``VelocityLimit`` of the same URDF, no posture task. pink has no
  twist task: each cycle its frame target is the current tip pose moved by the commanded
  twist over one period, which makes its task error exactly the twist.

The twist law is the same for every method: the paths of :mod:`benchmarks.tracking` (waypoints
one period apart) give ẋ_c = (ẋ_d + k_p (x_d − x_a)) / T (eq. 36 with the per-interval gain
k_p = 0.5, T the period); ``puma_demo`` is the demo's first wrist crossing (the demo's start
pose, 4 s of its constant twist, k_p = 0 as in teleop). The joints integrate q += q̇ T.

Figures per path and method (errors eq. 37 in the scaled task norm, ‖x − J q̇‖/‖x‖):
mean error and peak error inside the singular neighbourhood (:mod:`benchmarks.tracking`'s
definition: σ_min at the waypoint's reference configuration < 0.25·0.08 m), both counted over
the intervals where our norm bound does not bind (there pink, which has no such bound, is only
a lower bound on what a bounded method can do; those intervals are counted and reported
separately); the final tip position error against the path's end; the peak of
max_j |q̇_j|/limit_j; the peak commanded acceleration max_j |Δq̇_j|/T between consecutive
commands (the start from rest, common to all, excluded); the lowest tool speed
share ⟨J q̇, x⟩/‖x‖² over the path (1: the commanded speed along the command); the median
per-cycle cost [µs], kinematics included for both (ours: forward kinematics, Jacobian,
filter and limits; pink: ``Configuration.update`` and ``solve_ik``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import time

from benchmarks import tracking
from benchmarks.harness import test_helper
import numpy as np
import pinocchio as pin
from singular_filter.core.controller import TeleopController
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.task_space import TaskSpace
from singular_filter.ros.filter_config import build_config
from singular_filter.tools.demo_scenario import get_script
from singular_filter.tools.reproduction.trajectories import puma_a, puma_b, puma_c, Trajectory

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

KP = 0.5
RATE_HZ = 250.0
SOLVERS = ('quadprog', 'daqp')
#: the start pose of the demo's wrist crossing: the script's own, not the arm's home pose
DEMO_START = get_script('wrist_singularity').start_pose
#: |Δq̇|/T above which a peer's acceleration is no target (the issue's 100 rad/s²)
ACCEL_TARGET_CEILING = 100.0


def demo_crossing(kin: ArmKinematics, rate_hz: float) -> Trajectory:
    """Return the demo's first crossing as a path: its twist for 4 s from its start pose."""
    segment = get_script('wrist_singularity').segments[1]
    steps = int(round(segment.duration * rate_hz))
    R0, p0 = kin.forward(np.array(DEMO_START))
    v = np.array(segment.linear) / rate_hz
    positions = p0 + np.outer(np.arange(steps + 1), v)
    return Trajectory(
        name='puma_demo',
        model='puma560',
        task=TaskSpace.parse('vx,vy,vz,wx,wy,wz'),
        q0=np.array(DEMO_START),
        positions=positions,
        rotations=np.repeat(R0[None], steps + 1, axis=0),
        description=f'the demo crossing: {np.linalg.norm(segment.linear):.3f} m/s for '
        f'{segment.duration:g} s from the demo start pose',
    )


#: path name -> (arm, builder(kin, rate) -> Trajectory, k_p)
PATHS = {
    'ur5_wrist': ('ur5', lambda kin, r: tracking.ur5_wrist(kin), KP),
    'ur5_elbow': ('ur5', lambda kin, r: tracking.ur5_elbow(kin), KP),
    'panda_wrist': ('panda', lambda kin, r: tracking.panda_wrist(kin), KP),
    'panda_elbow': ('panda', lambda kin, r: tracking.panda_elbow(kin), KP),
    'puma_A': ('puma560', lambda kin, r: puma_a(kin), KP),
    'puma_B': ('puma560', lambda kin, r: puma_b(kin), KP),
    'puma_C': ('puma560', lambda kin, r: puma_c(kin), KP),
    'puma_demo': ('puma560', demo_crossing, 0.0),
}


class Ours:
    """The filter as the node runs it: TeleopController with the node's default parameters."""

    name = 'ours'

    def __init__(self, kin: ArmKinematics, period: float) -> None:
        # posture off: pink runs no posture task here (issue 18 compares them with it)
        self.config = build_config({'posture': 'off'}, kin)
        self.controller = TeleopController(kin, self.config)
        self.period = period
        self.bound = self.config.solver.qdot_max

    def __call__(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        # twist_checked: the feedback term of eq. 36 can exceed the node's absurd-input
        # threshold where a method lags (Panda elbow); it is no operator input to refuse
        twist = np.concatenate([v, w])
        out = self.controller.update(q, twist, 'base', self.period, twist_checked=True)
        return out.qdot


class Pink:
    """pink.solve_ik on the arm's chain, one FrameTask whose target is one period ahead."""

    def __init__(self, kin: ArmKinematics, length: float, period: float, solver: str) -> None:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask

        self.name = f'pink+{solver}'
        self._pink, self._solver, self._period = pink, solver, period
        full = pin.buildModelFromXML(kin.urdf)
        keep = set(kin.joint_names)
        locked = [
            j for j in range(1, full.njoints) if full.names[j] not in keep
        ]
        model = pin.buildReducedModel(full, locked, pin.neutral(full))
        if model.nq != kin.n or model.nv != kin.n:
            raise RuntimeError(f'{kin!r}: the reduced model has nq={model.nq}, nv={model.nv}')
        order = [model.getJointId(name) - 1 for name in kin.joint_names]
        if order != list(range(kin.n)):
            raise RuntimeError(f'joint order differs from the chain: {order}')
        self.model, self.data = model, model.createData()
        self._tip = kin.tip_frame
        self._base = model.getFrameId(kin.base_frame)
        self.task = FrameTask(
            kin.tip_frame, position_cost=1.0, orientation_cost=length, lm_damping=1.0
        )
        self.limits = [ConfigurationLimit(model), VelocityLimit(model)]

    def __call__(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        conf = self._pink.Configuration(self.model, self.data, q)
        oMb = conf.data.oMf[self._base]
        oMt = conf.get_transform_frame_to_world(self._tip)
        # the twist is in base axes (tool origin velocity, tool angular velocity)
        R_b = oMb.rotation
        T = self._period
        target = pin.SE3(
            pin.exp3(R_b @ w * T) @ oMt.rotation, oMt.translation + R_b @ v * T
        )
        self.task.set_target(target)
        return self._pink.solve_ik(
            conf, [self.task], T, solver=self._solver, limits=self.limits
        )


@dataclass(frozen=True)
class PeerRow:
    """Figures of one method on one path (definitions in the module docstring)."""

    path: str
    method: str
    intervals: int
    n_inside: int
    n_bound: int
    mean_err: float
    peak_err_in: float
    final_pos_mm: float
    peak_limit_ratio: float
    peak_accel: float
    min_speed_share: float
    cost_us: float
    mean_err_bound: float


def _twist(traj: Trajectory, k: int, R: np.ndarray, p: np.ndarray, kp: float, rate: float):
    v = traj.positions[k + 1] - traj.positions[k] + kp * (traj.positions[k] - p)
    w = pin.log3(traj.rotations[k + 1] @ traj.rotations[k].T) + kp * pin.log3(
        traj.rotations[k] @ R.T
    )
    return v * rate, w * rate


def _into_limits(kin: ArmKinematics, q0) -> np.ndarray:
    """Q0 with each joint moved by whole turns into its position limits (same pose)."""
    q = np.array(q0, float)
    lo, hi = kin.lower, kin.upper
    for j in range(kin.n):
        while q[j] > hi[j] and q[j] - 2 * math.pi >= lo[j]:
            q[j] -= 2 * math.pi
        while q[j] < lo[j] and q[j] + 2 * math.pi <= hi[j]:
            q[j] += 2 * math.pi
    if np.any(q < lo) or np.any(q > hi):
        raise RuntimeError(f'start pose {q0} lies outside the joint limits of {kin!r}')
    return q


def run_path(name: str, rate_hz: float = RATE_HZ, solvers=SOLVERS) -> list[PeerRow]:
    """Run ours and pink with each solver in lock step along path `name`."""
    arm, build, kp = PATHS[name]
    kin = robots.load(arm)
    traj = build(kin, rate_hz)
    period = 1.0 / rate_hz
    q0 = _into_limits(kin, traj.q0)  # a path's IK start may be a whole turn off
    ours = Ours(kin, period)
    task = ours.config.task
    methods = [ours] + [Pink(kin, task.characteristic_length, period, s) for s in solvers]
    N, n = traj.intervals, kin.n
    limits = np.asarray(kin.velocity_limits, float)
    rec = {
        m.name: {
            'q': q0.copy(),
            'qdot': np.zeros((N, n)),
            'x': np.zeros((N, task.m)),
            'Jqdot': np.zeros((N, task.m)),
            'ns': np.zeros(N),
        }
        for m in methods
    }
    for k in range(N):
        for m in methods:
            r = rec[m.name]
            R, p, J6 = kin.forward_and_jacobian(r['q'])
            v, w = _twist(traj, k, R, p, kp, rate_hz)
            t0 = time.perf_counter_ns()
            qdot = np.asarray(m(r['q'], v, w), float)
            r['ns'][k] = time.perf_counter_ns() - t0
            r['qdot'][k] = qdot
            r['x'][k] = task.twist_to_task(v, w)
            r['Jqdot'][k] = task.select(J6) @ qdot
            r['q'] = r['q'] + qdot * period
    ref = tracking.reference_sigma_min(kin, traj)
    inside = ref < tracking.NEIGHBOURHOOD * tracking.SPATIAL.lambda_max
    ours_rec = rec[ours.name]
    xn = np.linalg.norm(ours_rec['x'], axis=1)
    binds = np.linalg.norm(ours_rec['qdot'], axis=1) >= (1 - 1e-6) * ours.bound * xn
    free = ~binds
    rows = []
    for m in methods:
        r = rec[m.name]
        xnorm = np.maximum(np.linalg.norm(r['x'], axis=1), 1e-300)
        err = np.linalg.norm(r['x'] - r['Jqdot'], axis=1) / xnorm
        share = np.einsum('ij,ij->i', r['Jqdot'], r['x']) / xnorm**2
        accel = np.abs(np.diff(r['qdot'], axis=0)) * rate_hz
        tip = kin.forward(r['q'])[1]
        rows.append(
            PeerRow(
                path=name,
                method=m.name,
                intervals=N,
                n_inside=int(inside.sum()),
                n_bound=int(binds.sum()),
                mean_err=float(err[free].mean()) if free.any() else math.nan,
                peak_err_in=float(err[inside & free].max()) if (inside & free).any() else math.nan,
                final_pos_mm=1e3 * float(np.linalg.norm(tip - traj.positions[-1])),
                peak_limit_ratio=float(np.max(np.abs(r['qdot']) / limits)),
                peak_accel=float(accel.max()),
                min_speed_share=float(share.min()),
                cost_us=float(np.median(r['ns'])) / 1e3,
                mean_err_bound=float(err[binds].mean()) if binds.any() else math.nan,
            )
        )
    return rows


def table(rows: list[PeerRow]) -> str:
    """Markdown table of the rows (errors in %, see the module docstring)."""
    out = [
        '| path | method | mean err % | peak err in % | final pos mm | peak q̇/limit | '
        'peak accel rad/s² | min speed share % | cost µs | bound binds (mean err %) |',
        '|---|---|---:|---:|---:|---:|---:|---:|---:|---|',
    ]
    for r in rows:
        bound = f'{r.n_bound} of {r.intervals}'
        if r.n_bound:
            bound += f' ({100 * r.mean_err_bound:.1f})'
        out.append(
            f'| {r.path} | {r.method} | {100 * r.mean_err:.2f} | {100 * r.peak_err_in:.1f} | '
            f'{r.final_pos_mm:.1f} | {r.peak_limit_ratio:.2f} | {r.peak_accel:.3g} | '
            f'{100 * r.min_speed_share:.0f} | {r.cost_us:.0f} | {bound} |'
        )
    return '\n'.join(out)


def targets(rows: list[PeerRow]) -> list[str]:
    """One line per path and target of the issue on limits-aware filtering: met or not."""
    lines = []
    by_path: dict[str, list[PeerRow]] = {}
    for r in rows:
        by_path.setdefault(r.path, []).append(r)
    for path, group in by_path.items():
        ours = next(r for r in group if r.method == 'ours')
        for peer in (r for r in group if r.method != 'ours'):
            checks = [
                ('mean err', ours.mean_err <= peer.mean_err + 1e-9),
                ('peak err in', not ours.peak_err_in > peer.peak_err_in + 1e-9),
                # 0.05 mm: both on the path's end, to the resolution of the closed loop
                ('final pos', ours.final_pos_mm <= peer.final_pos_mm + 0.05),
                (
                    'peak accel',
                    peer.peak_accel >= ACCEL_TARGET_CEILING or ours.peak_accel <= peer.peak_accel,
                ),
                (
                    'speed share',
                    peer.min_speed_share < 0.5 or ours.min_speed_share >= 0.5,
                ),
                ('cost', ours.cost_us <= 0.5 * peer.cost_us),
            ]
            missed = [n for n, ok in checks if not ok]
            lines.append(
                f'{path} vs {peer.method}: '
                + ('all met' if not missed else 'missed: ' + ', '.join(missed))
            )
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description='Our filter against pink, closed loop.')
    ap.add_argument('--rate', type=float, default=RATE_HZ, help='cycle rate [Hz]')
    ap.add_argument('--paths', default=','.join(PATHS), help='comma-separated path names')
    ap.add_argument('--solvers', default=','.join(SOLVERS), help="pink's QP solvers")
    args = ap.parse_args(argv)
    try:
        import pink  # noqa: F401
    except ImportError:
        print('pink is not installed: bash scripts/setup_env.sh --peer')
        return 2
    rows = []
    for name in args.paths.split(','):
        rows += run_path(name, args.rate, tuple(args.solvers.split(',')))
        print('done', name, flush=True)
    print(table(rows))
    print('\n'.join(targets(rows)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
