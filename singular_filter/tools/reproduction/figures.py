"""Plots in the style of the paper's Figures 3 and 6-10 (matplotlib, Agg backend, PNG)."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402


def planar_figure(sims, path: Path) -> None:
    """Figure 3: per method, the tip path over the square, the error and the joint speed."""
    fig, axes = plt.subplots(3, len(sims), figsize=(4 * len(sims), 10), squeeze=False)
    for col, sim in enumerate(sims):
        traj = sim.trajectory
        ax = axes[0, col]
        ax.plot(traj.positions[:, 0], traj.positions[:, 1], 'k--', lw=0.8, label='desired')
        ax.plot(sim.tip[:, 0], sim.tip[:, 1], 'b', lw=1.2, label='actual')
        ax.add_patch(plt.Circle((0, 0), 210, fill=False, ls=':', color='grey'))
        ax.set_aspect('equal')
        ax.set_title(sim.method)
        ax.set_xlabel('x [cm]')
        ax.set_ylabel('y [cm]')
        axes[1, col].plot(100 * sim.error)
        axes[1, col].set_ylabel('normalised error [%] (eq. 37)')
        axes[2, col].plot(sim.qdot_norm)
        axes[2, col].axhline(0.05, color='r', ls=':', label='0.05 rad bound')
        axes[2, col].set_ylabel('‖θ̇‖ [rad/interval]')
        axes[2, col].set_xlabel('interval')
        for ax in axes[1:, col]:
            ax.axvspan(*traj.singular_window, color='orange', alpha=0.15)
    axes[0, 0].legend(loc='lower right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def puma_figure(sims, kin, path: Path) -> None:
    """Figures 6-8: stick figures every 25 intervals (x-z projection), error and joint speed."""
    fig = plt.figure(figsize=(12, 8))
    sticks = [s for s in sims if s.method in ('constant', 'filtered')]
    for i, sim in enumerate(sticks):
        ax = fig.add_subplot(2, 2, i + 1)
        for q in sim.q[::25]:
            pts = kin.frame_positions(q)
            ax.plot(pts[:, 0], pts[:, 2], '-', color='grey', lw=0.8)
        ax.plot(sim.trajectory.positions[:, 0], sim.trajectory.positions[:, 2], 'k--', lw=0.8)
        ax.plot(sim.tip[:, 0], sim.tip[:, 2], 'b', lw=1)
        ax.set_aspect('equal')
        ax.set_title(f'{sim.trajectory.name}: {sim.method} (x-z projection)')
    ax_err, ax_qd = fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4)
    for sim in sims:
        ax_err.plot(100 * sim.error, label=sim.method, lw=1)
        ax_qd.plot(sim.qdot_norm, label=sim.method, lw=1)
    ax_err.set_ylabel('normalised error [%]')
    ax_qd.set_ylabel('‖θ̇‖ [rad/interval]')
    for ax in (ax_err, ax_qd):
        ax.set_xlabel('interval')
        ax.axvspan(*sims[0].trajectory.singular_window, color='orange', alpha=0.15)
    ax_err.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def singular_values_figure(sim, path: Path) -> None:
    """Figure 9: all singular values of J along the path."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(sim.singular_values.shape[1]):
        ax.semilogy(np.maximum(sim.singular_values[:, i], 1e-6), label=f'σ{i + 1}')
    ax.set_xlabel('interval')
    ax.set_ylabel('singular value')
    ax.set_title(f'{sim.trajectory.name}: singular values ({sim.method})')
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def estimate_figure(sim, path: Path) -> None:
    """Figure 10: σ5, σ6, the estimate σ̂ and |û·u_6| along the modified trajectory C."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax.plot(sim.singular_values[:, -2], label='σ5 (exact)')
    ax.plot(sim.singular_values[:, -1], label='σ6 (exact)')
    ax.plot(sim.sigma_hat, 'k--', label='σ̂_min (estimate)')
    ax.set_ylabel('singular value')
    ax.legend(fontsize=8)
    ax.set_title(f'{sim.trajectory.name}: estimate of σ_min ({sim.method})')
    ax2.plot(sim.alignment)
    ax2.set_ylabel('‖Ûᵀu6‖ (|û · u6| for one direction)')
    ax2.set_xlabel('interval')
    ax2.set_ylim(0, 1.05)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
