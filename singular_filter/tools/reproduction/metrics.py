"""Figures of merit of one simulation, as the paper reports them."""

import numpy as np
from singular_filter.tools.reproduction.simulate import SimResult


def summarise(sim: SimResult, qdot_max: float) -> dict:
    """
    Peak error (%), error integral, and joint speed against the bound, in and out of window.

    The error integral is Σ_k ‖ẋ_c − Jθ̇‖ over the intervals of the window, in task units (cm
    for the 2-link, m for the PUMA): our reading of the paper's "integral error of 9.94 cm".
    The joint-speed bound per interval is θ̇_max‖ẋ_c‖ (eq. 14 normalises by the command).
    """
    a, b = sim.trajectory.singular_window
    xc_norm = np.linalg.norm(sim.xdot_c, axis=1)
    ratio = sim.qdot_norm / np.maximum(xc_norm, 1e-300)
    quarter = max(1, len(sim.error) // 4)
    outside = np.ones(len(sim.error), bool)
    outside[a:b] = False
    return {
        'window': [int(a), int(b)],
        'peak_error_pct': 100.0 * float(np.max(sim.error[a:b])),
        'error_integral': float(np.sum(sim.abs_error[a:b])),
        'path_peak_error_pct': 100.0 * float(np.max(sim.error)),
        'path_median_error_pct': 100.0 * float(np.median(sim.error)),
        'outside_median_error_pct': 100.0 * float(np.median(sim.error[outside])),
        'path_error_integral': float(np.sum(sim.abs_error)),
        'max_qdot_norm': float(np.max(sim.qdot_norm)),
        'max_qdot_bound': float(qdot_max * np.max(xc_norm)),
        'max_qdot_per_command': float(np.max(ratio)),
        'qdot_max': float(qdot_max),
        'bound_exceeded_intervals': int(np.sum(ratio > qdot_max * (1 + 1e-9))),
        # ‖Ûᵀu_m‖ of the estimate (|û·u_m| for k = 1; NaN for methods without one): worst
        # in the window, and the mean and worst over the last quarter, after any late crossing
        'alignment_min_window': _nanmin(sim.alignment[a:b]),
        'alignment_mean_last_quarter': _nanmean(sim.alignment[-quarter:]),
        'alignment_min_last_quarter': _nanmin(sim.alignment[-quarter:]),
        'factorisations_per_cycle_mean': float(np.mean(sim.factorisations)),
        'factorisations_per_cycle_max': int(np.max(sim.factorisations)),
        'max_qdot_per_command_last_quarter': float(np.max(ratio[-quarter:])),
    }


def _nanmin(v) -> float:
    return float(np.nanmin(v)) if np.any(np.isfinite(v)) else float('nan')


def _nanmean(v) -> float:
    return float(np.nanmean(v)) if np.any(np.isfinite(v)) else float('nan')
