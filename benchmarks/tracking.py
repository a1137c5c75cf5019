"""
Tracking through singularities: six methods, one joint-speed bound, eight paths.

Paths: the paper's 2-link square and PUMA A/B/C (``singular_filter.tools.reproduction``), and four
of ours on example-robot-data arms, built with the same `Trajectory` record:

``ur5_wrist``     the tool poses of a sweep of θ5 from −0.3 to 0.3 rad in 200 intervals,
                  through θ5 = 0 (axes 4 and 6 aligned); the arm starts on the sweep, so the
                  desired path is achievable and crosses the singular pose at its midpoint,
                  as the paper's paths do;
``ur5_elbow``     two segments (t + r) and (t − r) mm per interval, 100 intervals each,
                  whose vertex is the stretched arm θ3 = 0 (r: outward part of u_m, t ⊥ r),
                  the construction of the paper's trajectory C;
``panda_wrist``   the same with a sweep of θ6 through the Panda's wrist singularity at
                  θ5 = −π/2, θ6 ≈ 3.38 (the σ_min minimum found along θ6). A task-space line
                  through that pose does not do: the 7th joint lets every method pass the
                  pose away from the singular configuration;
``panda_elbow``   V as for ur5_elbow through the Panda's stretched elbow θ4 ≈ −0.47 (the
                  σ_min minimum along θ4; the 0.0825 m link offsets move it off θ4 = 0).

Methods, all at one bound B on ‖θ̇‖/‖ẋ_c‖ (B = θ̇_max = 1/(2λ_max); paper settings:
2-link θ̇_max = 0.02 rad/cm, λ_max = 25 cm; 3-D arms λ_max = 0.08 m, B = 6.25 rad/m):
pseudoinverse (no bound); constant DLS λ = λ_max; MoveIt-style (condition-number scaling
17/30/×2, then a uniform cap at B, standing in for Servo's joint-limit scaling); KDL wdls
(ε = 1/B, λ = λ_max); variable damping (eq. 14 at σ̂_min); filtered (2-link: α by eq. 14;
3-D arms: α = 0.01 as in the paper's PUMA runs, both through `SolverConfig.paper`);
previous_node, the filter node's defaults before issue 8 (α per command, λ from eq. 35, the
same-cycle correction); default, `SolverConfig()` with only the bound set, which is also the
node's solver now (budget laws, k = 2, bound guard; see docs/reproduction.md).

Closed loop: `singular_filter.tools.reproduction.simulate.run` (eq. 36, k_p = 0.1 for the 2-link,
0.5 for the rest), one solver step per interval.

Figures, per method and path:
- singular neighbourhood, common to all methods of a path: the intervals k at which the exact
  σ_min of the task Jacobian at the *reference configuration* of waypoint k is below
  λ_max/4 (there damping at λ_max keeps less than 6 % of a command along u_m:
  λ²/(σ²+λ²) > 0.94). The reference configurations are the Levenberg-Marquardt inverse
  kinematics of the waypoints, each warm-started from the previous one from q0 (for an
  unreachable waypoint: the nearest reachable pose, the stretched arm). "outside" is the
  rest. Mean and peak of the eq. 37 error inside and outside.
- path achieved: share of the desired waypoints that the tip came within 5 mm (and, for
  6-D tasks, 0.05 rad) of at some interval.
- max ‖θ̇‖/‖ẋ_c‖ against B, and the count of intervals above B·(1 + 1e-9).
- halted cycles: intervals with ‖θ̇‖ = 0 while ‖ẋ_c‖ > 0.
- factorisations per cycle: mean Cholesky factorisations per interval (our solvers only).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

from benchmarks.harness import test_helper
import numpy as np
from singular_filter.core.kinematics import ArmKinematics, pose_error, solve_pose
from singular_filter.core.solver import Solver, SolverConfig
from singular_filter.core.task_space import TaskSpace
from singular_filter.tools.reproduction import cases as paper
from singular_filter.tools.reproduction.simulate import run, SimResult, task_jacobian
from singular_filter.tools.reproduction.trajectories import (
    planar_square,
    puma_a,
    puma_b,
    puma_c,
    Trajectory,
)

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

METHODS = (
    'pseudoinverse',
    'constant',
    'moveit_style',
    'kdl_wdls',
    'variable',
    'filtered',
    'previous_node',
    'default',
)
POS_TOL_M = 0.005
NEIGHBOURHOOD = 0.25  # σ_min < NEIGHBOURHOOD·λ_max marks the singular neighbourhood
ROT_TOL = 0.05


# -- our cases ------------------------------------------------------------------------------


def _minimise_sigma(kin, q, joint, lo, hi) -> np.ndarray:
    """Q with joint `joint` moved to the σ_min minimum on [lo, hi] (grid, then golden section)."""

    def sig(v):
        qq = q.copy()
        qq[joint] = v
        return np.linalg.svd(kin.jacobian(qq), compute_uv=False)[-1]

    grid = np.linspace(lo, hi, 201)
    k = int(np.argmin([sig(v) for v in grid]))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        c, d = b - g * (b - a), a + g * (b - a)
        a, b = (a, d) if sig(c) < sig(d) else (c, b)
    out = q.copy()
    out[joint] = 0.5 * (a + b)
    return out


def _lost_translation(kin, q_sing) -> np.ndarray:
    """Return the lost twist's unit translation at q_sing, pointing away from the base."""
    U = np.linalg.svd(kin.jacobian(q_sing))[0]
    r = U[:3, -1]
    r = r / np.linalg.norm(r)
    p = kin.forward(q_sing)[1]
    return r if r @ p >= 0.0 else -r


def _sweep_case(name, model, kin, q_sing, joint, span, intervals, description) -> Trajectory:
    """
    Build the tool poses of a joint sweep q_sing + s·e_joint, s ∈ [−span, span].

    The desired path passes exactly through the singular pose, and the arm starts on it.
    """
    v = np.zeros(kin.n)
    v[joint] = 1.0
    s = np.linspace(-span, span, intervals + 1)
    poses = [kin.forward(q_sing + x * v) for x in s]
    mid = intervals // 2
    return Trajectory(
        name=name,
        model=model,
        task=TaskSpace.parse('vx,vy,vz,wx,wy,wz'),
        q0=q_sing - span * v,
        positions=np.array([p for _, p in poses]),
        rotations=np.array([R for R, _ in poses]),
        unit_scale=1.0,
        singular_window=(mid - 20, mid + 20),
        midpoint=mid,
        description=description,
    )


def _vee_case(name, model, kin, q_sing, half, step, description) -> Trajectory:
    """Two segments (t + r)·step, (t − r)·step per interval meeting at the singular pose."""
    R_s, p_s = kin.forward(q_sing)
    r = _lost_translation(kin, q_sing)
    t = np.cross(r, [0.0, 0.0, 1.0])
    if np.linalg.norm(t) < 1e-6:
        t = np.cross(r, [1.0, 0.0, 0.0])
    t = t / np.linalg.norm(t)
    k = np.arange(2 * half + 1)
    up = np.minimum(k, half) - half
    down = np.maximum(k - half, 0)
    positions = p_s + step * (np.outer(up + down, t) + np.outer(up - down, r))
    rot = np.repeat(R_s[None], len(k), axis=0)
    # Seed from a folded-back elbow so the start is on the branch that reaches the vertex.
    q0 = solve_pose(kin, R_s, positions[0], q_sing)
    return Trajectory(
        name=name,
        model=model,
        task=TaskSpace.parse('vx,vy,vz,wx,wy,wz'),
        q0=q0,
        positions=positions,
        rotations=rot,
        unit_scale=1.0,
        singular_window=(half - 20, half + 20),
        midpoint=half,
        description=description,
    )


def ur5_wrist(kin) -> Trajectory:
    q = robots.home('ur5')
    q[4] = 0.0
    return _sweep_case(
        'ur5_wrist',
        'ur5',
        kin,
        q,
        4,
        0.3,
        200,
        'UR5: tool poses of θ5 swept −0.3 → 0.3 rad (3 mrad/interval) through '
        'the wrist singularity θ5 = 0',
    )


def ur5_elbow(kin) -> Trajectory:
    q = robots.home('ur5')
    q[2] = 0.0
    return _vee_case(
        'ur5_elbow',
        'ur5',
        kin,
        q,
        100,
        1e-3,
        'UR5: two √2 mm/interval segments meeting at the stretched elbow θ3 = 0',
    )


def panda_wrist(kin) -> Trajectory:
    q = robots.home('panda')
    q[4] = -math.pi / 2
    q = _minimise_sigma(kin, q, 5, 2.9, 3.7)
    return _sweep_case(
        'panda_wrist',
        'panda',
        kin,
        q,
        5,
        0.3,
        200,
        f'Panda: tool poses of θ6 swept ±0.3 rad (3 mrad/interval) through the '
        f'wrist singularity θ5 = −π/2, θ6 = {q[5]:.3f}',
    )


def panda_elbow(kin) -> Trajectory:
    q = _minimise_sigma(kin, robots.home('panda'), 3, -1.2, -0.1)
    return _vee_case(
        'panda_elbow',
        'panda',
        kin,
        q,
        100,
        1e-3,
        f'Panda: two √2 mm/interval segments meeting at the stretched elbow θ4 = {q[3]:.3f}',
    )


# -- methods -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """Per-path settings: feedback gain k_p, bound B = θ̇_max, λ_max, filter α rule."""

    kp: float
    qdot_max: float
    lambda_max: float
    alpha_law: str
    alpha_max: float | None


PLANAR = Setting(
    paper.PLANAR_KP, paper.PLANAR_QDOT_MAX, 1 / (2 * paper.PLANAR_QDOT_MAX), 'joint_speed', None
)
SPATIAL = Setting(
    paper.PUMA_KP,
    1 / (2 * paper.PUMA_LAMBDA_MAX),
    paper.PUMA_LAMBDA_MAX,
    'constant',
    paper.PUMA_ALPHA,
)


class _ObservingKinematics:
    """Kinematics proxy that tells a MoveIt-style stepper each configuration it is given."""

    def __init__(self, kin: ArmKinematics, observer) -> None:  # a baselines.MoveItServoStyle
        self._kin, self._observer = kin, observer

    def forward_and_jacobian(self, q, expressed_in: str = 'base'):
        self._observer.observe(q)
        return self._kin.forward_and_jacobian(q, expressed_in)

    def __getattr__(self, name):
        return getattr(self._kin, name)


def make_method(label: str, kin, traj: Trajectory, st: Setting):
    """(kinematics to simulate with, stepper) for method `label` on `traj`."""
    baselines = test_helper('baselines')  # the peers, tested in test/test_baselines.py
    if label == 'moveit_style':
        servo = baselines.MoveItServoStyle(
            lambda q: task_jacobian(kin, traj, q)[2], speed_bound=st.qdot_max
        )
        return _ObservingKinematics(kin, servo), servo
    if label == 'kdl_wdls':
        wdls = baselines.WdlsConfig(eps=1.0 / st.qdot_max, lam=st.lambda_max)
        return kin, baselines.KdlWdls(wdls)
    bound = {'qdot_max': st.qdot_max, 'lambda_max': st.lambda_max}
    if label == 'previous_node':
        # the node's defaults before issue 8: α per command, eq. 35, same-cycle correction
        return kin, Solver(
            SolverConfig.paper(alpha_law='command', same_cycle_correction=True, **bound)
        )
    if label == 'default':
        return kin, Solver(SolverConfig(**bound))
    if label == 'filtered':
        return kin, Solver(
            SolverConfig.paper(alpha_law=st.alpha_law, alpha_max=st.alpha_max, **bound)
        )
    return kin, Solver(SolverConfig.paper(formulation=label, **bound))


# -- metrics -------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingRow:
    """Figures of one method on one path (see the module docstring for the definitions)."""

    case: str
    method: str
    n_inside: int
    mean_err_out: float
    peak_err_out: float
    mean_err_in: float
    peak_err_in: float
    path_share: float
    final_pos_err_m: float
    max_ratio: float
    bound: float
    n_over_bound: int
    halted: int
    factorisations: float = math.nan  # Cholesky factorisations per cycle (our solvers)


def reference_sigma_min(kin, traj: Trajectory, iterations: int = 60) -> np.ndarray:
    """
    (N,) exact σ_min at the reference configuration of waypoints 0..N−1 (see docstring).

    Levenberg-Marquardt on the task error, warm-started from the previous waypoint's
    solution: a step is kept only if it lowers the error (then μ shrinks), else μ grows; so
    an unreachable waypoint converges to the nearest reachable pose instead of cycling.
    """

    def error(q, k):
        R, p, J = task_jacobian(kin, traj, q)
        w = (
            np.zeros(3)
            if traj.rotations is None
            else pose_error(traj.rotations[k], traj.positions[k], R, p)[3:]
        )
        return traj.task.twist_to_task(traj.positions[k] - p, w), J

    q = np.array(traj.q0, float)
    mu = 1e-3 * traj.unit_scale
    out = np.empty(traj.intervals)
    for k in range(traj.intervals):
        e, J = error(q, k)
        for _ in range(iterations):
            if np.linalg.norm(e) < 1e-10 * traj.unit_scale:
                break
            q_new = q + J.T @ np.linalg.solve(J @ J.T + mu * mu * np.eye(len(e)), e)
            e_new, J_new = error(q_new, k)
            if np.linalg.norm(e_new) < np.linalg.norm(e):
                q, e, J, mu = q_new, e_new, J_new, max(mu / 3.0, 1e-6 * traj.unit_scale)
            else:
                mu *= 4.0
                if mu > 1e3 * traj.unit_scale:  # no step helps: a local minimum
                    mu = 1e-3 * traj.unit_scale
                    break
        out[k] = np.linalg.svd(J, compute_uv=False)[-1]
    return out


def _rotations(kin, qs) -> np.ndarray:
    return np.array([kin.forward(q)[0] for q in qs])


def path_share(sim: SimResult, kin, tol_pos: float, tol_rot: float) -> float:
    """Share of desired waypoints the tip came within tolerance of at some interval."""
    traj = sim.trajectory
    d = np.linalg.norm(traj.positions[:, None, :] - sim.tip[None, :, :], axis=2)
    close = d <= tol_pos
    if traj.rotations is not None:
        Ra = _rotations(kin, sim.q)
        # angle of R_d R_aᵀ from its trace, for every (waypoint, interval) pair
        tr = np.einsum('jab,kab->jk', traj.rotations, Ra)
        ang = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
        close &= ang <= tol_rot
    return float(np.mean(close.any(axis=1)))


def summarise(sim: SimResult, kin, st: Setting, ref_sigma: np.ndarray) -> TrackingRow:
    traj = sim.trajectory
    inside = ref_sigma < NEIGHBOURHOOD * st.lambda_max
    xc = np.linalg.norm(sim.xdot_c, axis=1)
    ratio = sim.qdot_norm / np.maximum(xc, 1e-300)
    err = sim.error

    def stat(f, mask):
        return float(f(err[mask])) if mask.any() else math.nan

    return TrackingRow(
        case=traj.name,
        method=sim.method,
        n_inside=int(inside.sum()),
        mean_err_out=stat(np.mean, ~inside),
        peak_err_out=stat(np.max, ~inside),
        mean_err_in=stat(np.mean, inside),
        peak_err_in=stat(np.max, inside),
        path_share=path_share(sim, kin, POS_TOL_M * traj.unit_scale, ROT_TOL),
        final_pos_err_m=float(np.linalg.norm(sim.tip[-1] - traj.positions[-1]) / traj.unit_scale),
        max_ratio=float(np.max(ratio)),
        bound=st.qdot_max,
        n_over_bound=int(np.sum(ratio > st.qdot_max * (1 + 1e-9))),
        halted=int(np.sum((sim.qdot_norm == 0.0) & (xc > 0.0))),
        factorisations=float(np.mean(sim.factorisations)),
    )


# -- driver --------------------------------------------------------------------------------


def all_cases() -> list[tuple[Trajectory, ArmKinematics, Setting]]:
    """(trajectory, kinematics, settings) of every benchmark path."""
    planar = ArmKinematics.from_builtin('planar_2link')
    puma, ur5, panda = robots.load('puma560'), robots.load('ur5'), robots.load('panda')
    out = [(planar_square(), planar, PLANAR)]
    out += [(mk(puma), puma, SPATIAL) for mk in (puma_a, puma_b, puma_c)]
    out += [(mk(ur5), ur5, SPATIAL) for mk in (ur5_wrist, ur5_elbow)]
    out += [(mk(panda), panda, SPATIAL) for mk in (panda_wrist, panda_elbow)]
    return out


def run_all(methods=METHODS, progress: Callable[[str], None] = lambda s: None):
    """Simulate every method on every path: (rows, {case: (sims, kin, setting, ref σ_min)})."""
    rows, sims_by_case = [], {}
    for traj, kin, st in all_cases():
        sims = []
        ref = reference_sigma_min(kin, traj)
        for label in methods:
            sim_kin, stepper = make_method(label, kin, traj, st)
            sim = run(sim_kin, traj, stepper, st.kp, label)
            sims.append(sim)
            rows.append(summarise(sim, kin, st, ref))
        sims_by_case[traj.name] = (sims, kin, st, ref)
        progress(traj.name)
    return rows, sims_by_case


def table(rows: list[TrackingRow]) -> str:
    """Markdown table of every path and method (errors in % of ‖ẋ_c‖, eq. 37)."""
    out = [
        '| path | method | n in | mean err out % | peak err out % | mean err in % | '
        'peak err in % | path achieved % | final pos err mm | max ‖θ̇‖/‖ẋc‖ / B | '
        'n > B | halted | factorisations/cycle |',
        '|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for r in rows:
        fact = '' if not r.factorisations > 0 else f'{r.factorisations:.3f}'
        out.append(
            f'| {r.case} | {r.method} | {r.n_inside} | {100 * r.mean_err_out:.2f} | '
            f'{100 * r.peak_err_out:.1f} | {100 * r.mean_err_in:.1f} | '
            f'{100 * r.peak_err_in:.1f} | {100 * r.path_share:.0f} | '
            f'{1e3 * r.final_pos_err_m:.1f} | {r.max_ratio / r.bound:.3g} | '
            f'{r.n_over_bound} | {r.halted} | {fact} |'
        )
    return '\n'.join(out)


def main(argv=None) -> int:
    rows, _ = run_all(progress=lambda s: print('done', s, flush=True))
    print(table(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
