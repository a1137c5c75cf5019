"""
Closed-loop resolved-rate simulation of eq. 36-37, one step per computation interval.

Each interval k: the commanded velocity is ẋ_c = ẋ_d + k_p (x_d − x_a) (eq. 36), with ẋ_d the
desired displacement over the interval and the orientation error taken as the rotation vector
log(R_d R_aᵀ); the solver gives θ̇ (radians per interval) and the arm moves by θ_{k+1} = θ_k + θ̇
(exact integration of a constant joint rate over one interval). The normalised tracking
error is eq. 37, ‖ẋ_c − Jθ̇‖/‖ẋ_c‖. The exact SVD of J is taken at every interval for the
figures (it never feeds back into the solver).
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.subspace import subspace_alignment
from singular_filter.tools.reproduction.trajectories import Trajectory


@dataclass(frozen=True)
class SimResult:
    """Per-interval records (index k = 0..N−1) of one method on one trajectory."""

    trajectory: Trajectory
    method: str
    q: np.ndarray  # (N+1, n) joint configurations
    tip: np.ndarray  # (N+1, 3) actual tip positions, task units
    xdot_c: np.ndarray  # (N, m) commanded velocity, eq. 36
    error: np.ndarray  # (N,) eq. 37
    abs_error: np.ndarray  # (N,) ‖ẋ_c − Jθ̇‖, task units per interval
    qdot_norm: np.ndarray  # (N,) ‖θ̇‖, rad per interval
    qdot: np.ndarray  # (N, n)
    lam: np.ndarray
    alpha: np.ndarray
    sigma_hat: np.ndarray  # (N,) the solver's σ̂_min
    singular_values: np.ndarray  # (N, m) exact, of the task Jacobian
    alignment: np.ndarray  # (N,) ‖Ûᵀu_m‖, |ûᵀu_m| for k = 1 (nan when there is no Û)
    factorisations: np.ndarray  # (N,) Cholesky factorisations the solver took per interval


def task_jacobian(kin: ArmKinematics, traj: Trajectory, q):
    """Tip pose and the task Jacobian in task units (linear rows scaled to cm for the 2-link)."""
    R, p, J6 = kin.forward_and_jacobian(q)
    J6 = J6.copy()
    J6[:3] *= traj.unit_scale
    return R, p * traj.unit_scale, traj.task.select(J6)


def run(kin: ArmKinematics, traj: Trajectory, solver, kp: float, method: str = '') -> SimResult:
    """Simulate `solver` (anything with ``step(J, xdot)`` returning a StepResult) along `traj`."""
    N, n, m = traj.intervals, kin.n, traj.task.m
    q = np.array(traj.q0, float)
    rec = {
        key: np.full(N, np.nan)
        for key in (
            'error',
            'abs_error',
            'qdot_norm',
            'lam',
            'alpha',
            'sigma_hat',
            'alignment',
            'factorisations',
        )
    }
    qs, tips = np.empty((N + 1, n)), np.empty((N + 1, 3))
    xdot_c, qdots, svals = np.empty((N, m)), np.empty((N, n)), np.empty((N, m))
    for k in range(N):
        R, p, J = task_jacobian(kin, traj, q)
        qs[k], tips[k] = q, p
        v = traj.positions[k + 1] - traj.positions[k] + kp * (traj.positions[k] - p)
        w = np.zeros(3)
        if traj.rotations is not None:
            w = pin.log3(traj.rotations[k + 1] @ traj.rotations[k].T) + kp * pin.log3(
                traj.rotations[k] @ R.T
            )
        xc = traj.task.twist_to_task(v, w)
        r = solver.step(J, xc)
        U, s, _ = np.linalg.svd(J, full_matrices=False)
        U_hat = getattr(solver, 'subspace', None)
        if U_hat is not None:
            rec['alignment'][k] = subspace_alignment(U_hat, U[:, -1])
        xdot_c[k], qdots[k], svals[k] = xc, r.qdot, s
        resid = float(np.linalg.norm(xc - J @ r.qdot))
        rec['abs_error'][k] = resid
        rec['error'][k] = resid / max(float(np.linalg.norm(xc)), 1e-300)
        rec['qdot_norm'][k], rec['lam'][k], rec['alpha'][k] = r.qdot_norm, r.lam, r.alpha
        rec['sigma_hat'][k] = r.sigma_min
        rec['factorisations'][k] = r.factorisations
        q = q + r.qdot
    qs[N] = q
    tips[N] = task_jacobian(kin, traj, q)[1]
    return SimResult(
        trajectory=traj,
        method=method,
        q=qs,
        tip=tips,
        xdot_c=xdot_c,
        qdot=qdots,
        singular_values=svals,
        **rec,
    )
