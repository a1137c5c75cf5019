"""
Figures (PNG) and the Markdown report of a benchmark run.

Only rendering lives here: the numbers come from solver_cost, tracking and node_loop.
The findings sentences are computed from the run's own rows, never written in advance.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
from benchmarks import node_loop, solver_cost, tracking  # noqa: E402, I100
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLORS = {
    'pseudoinverse': 'tab:gray',
    'constant': 'tab:blue',
    'moveit_style': 'tab:red',
    'kdl_wdls': 'tab:purple',
    'variable': 'tab:orange',
    'filtered': 'tab:green',
    'previous_node': 'tab:olive',
    'default': 'tab:cyan',
}


# -- figures -------------------------------------------------------------------------------


def cost_figure(rows: list, path: Path) -> None:
    """Median per-step cost with p99 whiskers, one group of bars per arm."""
    arms = list(dict.fromkeys(r.robot for r in rows))
    methods = list(dict.fromkeys(r.method for r in rows))
    by = {(r.robot, r.method): r for r in rows}
    fig, ax = plt.subplots(figsize=(12, 4.5))
    width = 0.8 / len(arms)
    x = np.arange(len(methods))
    for i, arm in enumerate(arms):
        med = [by[(arm, m)].median_us for m in methods]
        p99 = [by[(arm, m)].p99_us for m in methods]
        ax.bar(
            x + i * width,
            med,
            width,
            label=arm,
            yerr=[np.zeros(len(med)), np.subtract(p99, med)],
            capsize=2,
        )
    ax.set_xticks(x + width * (len(arms) - 1) / 2, methods, rotation=30, ha='right')
    ax.set_ylabel('µs per step (median, whisker to p99)')
    ax.set_title('solver step (Jacobian row: Pinocchio alone), per control cycle')
    ax.legend()
    ax.grid(axis='y', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tracking_figure(case: str, sims, setting, ref_sigma, path: Path) -> None:
    """Eq. 37 error, ‖θ̇‖/‖ẋ_c‖ against B, and the reference σ_min with the threshold."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    thr = tracking.NEIGHBOURHOOD * setting.lambda_max
    inside = ref_sigma < thr
    for sim in sims:
        c = COLORS.get(sim.method)
        k = np.arange(len(sim.error))
        axes[0].plot(k, 100 * sim.error, color=c, lw=1, label=sim.method)
        xc = np.linalg.norm(sim.xdot_c, axis=1)
        axes[1].semilogy(
            k, np.maximum(sim.qdot_norm / np.maximum(xc, 1e-300), 1e-6), color=c, lw=1
        )
    axes[1].axhline(setting.qdot_max, color='k', ls='--', lw=1, label='bound B')
    axes[2].semilogy(np.arange(len(ref_sigma)), np.maximum(ref_sigma, 1e-9), color='k', lw=1)
    axes[2].axhline(thr, color='k', ls=':', lw=1, label=f'threshold λ_max/4 = {thr:g}')
    for ax in axes:
        for a, b in _runs(inside):
            ax.axvspan(a, b, color='0.9', zorder=0)
    axes[0].set_ylabel('tracking error ‖ẋc − Jθ̇‖/‖ẋc‖ [%]')
    axes[0].legend(ncol=3, fontsize=8)
    axes[1].set_ylabel('‖θ̇‖/‖ẋc‖ (halted cycles drawn at 1e-6)')
    axes[1].legend(fontsize=8)
    axes[2].set_ylabel('reference σ_min')
    axes[2].set_xlabel('interval k (grey: singular neighbourhood)')
    axes[2].legend(fontsize=8)
    axes[0].set_title(case)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _runs(mask):
    """(start, end) of each run of True in mask."""
    out, start = [], None
    for i, v in enumerate(list(mask) + [False]):
        if v and start is None:
            start = i
        elif not v and start is not None:
            out.append((start - 0.5, i - 0.5))
            start = None
    return out


def loop_figure(rows: list, path: Path) -> None:
    """Achieved vs requested rate, and twist-to-command latency (median, p99)."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    req = sorted({r.rate_hz for r in rows})
    a1.plot(req, req, 'k--', lw=1, label='requested')
    for node, ex in sorted({(r.node, r.executor) for r in rows}):
        sel = [r for r in rows if r.executor == ex and r.node == node]
        a1.plot(
            [r.rate_hz for r in sel],
            [r.achieved_hz for r in sel],
            'o',
            label=f'achieved, {node}, {ex} (each run)',
        )
    a1.set_xlabel('rate_hz')
    a1.set_ylabel('commands per second')
    a1.legend()
    x = np.arange(len(rows))
    a2.bar(x - 0.2, [r.latency_median_ms for r in rows], 0.4, label='median')
    a2.bar(x + 0.2, [r.latency_p99_ms for r in rows], 0.4, label='p99')
    a2.set_xticks(x, [f'{r.rate_hz:g} Hz\n{r.node}\n{r.executor}' for r in rows], fontsize=7)
    a2.set_ylabel('twist → command latency [ms]')
    a2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- findings ------------------------------------------------------------------------------


def cost_findings(rows: list) -> list[str]:
    """Return the cost targets per arm: default ≤ 2× the floor, k = 2 ≤ 1.25× k = 1."""
    by = {(r.robot, r.method): r for r in rows}
    out = []
    for arm in dict.fromkeys(r.robot for r in rows):
        d, f, k1 = (by.get((arm, m)) for m in ('default', 'floor', 'default_k1'))
        kdl = by.get((arm, 'kdl_wdls'))
        if not (d and f and k1):
            continue
        line = (
            f'{arm}: default (k = 2) {d.median_us:.1f} µs = {d.median_us / f.median_us:.2f}× '
            f'the raw-LAPACK floor (target ≤ 2), {d.median_us / k1.median_us:.2f}× k = 1 '
            f'(target ≤ 1.25); {d.factorisations:.3f} factorisations per step'
        )
        if kdl:
            line += f'; KDL wdls (full SVD per cycle) {kdl.median_us:.1f} µs'
        out.append(line)
    return out


def tracking_findings(rows: list) -> list[str]:
    out = []
    by_case: dict[str, dict] = {}
    for r in rows:
        by_case.setdefault(r.case, {})[r.method] = r
    bounded = [m for m in tracking.METHODS if m != 'pseudoinverse']  # all but the undamped
    over = [
        (c, m.method, m.n_over_bound, m.max_ratio / m.bound)
        for c, d in by_case.items()
        for m in d.values()
        if m.method != 'pseudoinverse' and m.n_over_bound
    ]
    if over:
        out.append(
            'Bound exceeded (method, intervals, peak ratio to B): '
            + '; '.join(f'{c}/{m}: {n}, {x:.4g}' for c, m, n, x in over)
            + '.'
        )
    halts = [
        (c, d['moveit_style'].halted, d['moveit_style'].path_share)
        for c, d in by_case.items()
        if d['moveit_style'].halted
    ]
    if halts:
        out.append(
            f'MoveIt-style halted on {len(halts)} of {len(by_case)} paths (cycles, path '
            'achieved): '
            + '; '.join(f'{c}: {h}, {100 * s:.0f} %' for c, h, s in halts)
            + f'. Its speed ratio never exceeded B on any path: '
            f'{all(d["moveit_style"].n_over_bound == 0 for d in by_case.values())}.'
        )
    best_out, best_in, worse_peak, elbows = [], [], [], []
    ours = 'default'
    for c, d in by_case.items():
        cand = [d[m] for m in bounded if m in d and not math.isnan(d[m].mean_err_out)]
        if cand and min(cand, key=lambda r: r.mean_err_out).method == ours:
            best_out.append(c)
        cand = [d[m] for m in bounded if m in d and not math.isnan(d[m].mean_err_in)]
        if cand and min(cand, key=lambda r: r.mean_err_in).method == ours:
            best_in.append(c)
        f, k = d[ours], d['constant']
        if f.peak_err_out > k.peak_err_out * 1.05 or f.peak_err_in > k.peak_err_in * 1.05:
            worse_peak.append(
                f'{c} ({ours} {100 * max(f.peak_err_out, f.peak_err_in):.0f} % '
                f'vs constant {100 * max(k.peak_err_out, k.peak_err_in):.0f} %)'
            )
        if c.endswith('_elbow') and 'kdl_wdls' in d and 'previous_node' in d:
            elbows.append(
                f'{c}: {ours} {100 * f.mean_err_out:.1f} %, KDL-style '
                f'{100 * d["kdl_wdls"].mean_err_out:.1f} % ({d["kdl_wdls"].n_over_bound} '
                f'intervals over B), previous node defaults '
                f'{100 * d["previous_node"].mean_err_out:.1f} %'
            )
    out.append(
        f'The defaults have the lowest mean error outside the neighbourhood among the '
        f'bounded methods on {len(best_out)} of {len(by_case)} paths '
        f'({", ".join(best_out) or "none"}), inside it on {len(best_in)} '
        f'({", ".join(best_in) or "none"}).'
    )
    if elbows:
        out.append('Elbow paths, mean error outside the neighbourhood: ' + '; '.join(elbows) + '.')
    if worse_peak:
        out.append(
            'The defaults have a higher peak error than constant damping on: '
            + '; '.join(worse_peak)
            + '.'
        )
    return out


# -- report --------------------------------------------------------------------------------


def write_report(
    out: Path,
    *,
    command: str,
    machine: str,
    cost_rows,
    track_rows,
    loop_rows,
    timings: dict,
    figures: list[str],
    loop_error: str | None = None,
) -> Path:
    lines = [
        '# singular_filter benchmarks',
        '',
        f'Command: `{command}`  ',
        f'Machine: {machine}  ',
        'Section run times: ' + ', '.join(f'{k} {v:.0f} s' for k, v in timings.items()),
        '',
        '## 1. Solver cost',
        '',
        solver_cost.__doc__.split('\n\n')[1].replace('\n', ' '),
        '',
        f'Samples per method and arm: {cost_rows[0].samples} ({solver_cost.CHUNK}-step chunks; '
        'the Jacobian row likewise). `default*`, `paper` and `variable` use the estimate of eq. '
        '22-26 (k directions); `filtered_exact` the same laws with a full SVD per step.',
        '',
        solver_cost.table(cost_rows),
        '',
        *[f'- {x}' for x in cost_findings(cost_rows)],
        '',
        '![solver cost](solver_cost.png)',
        '',
        '## 2-3. Tracking through singularities',
        '',
        tracking.__doc__.split('\n\n', 1)[1],
        '',
        tracking.table(track_rows),
        '',
        *[f'- {x}' for x in tracking_findings(track_rows)],
        '',
        *[f'![{f}]({f})' for f in figures if f.startswith('tracking_')],
        '',
        '## 4. Node loop',
        '',
    ]
    if loop_rows:
        lines += [
            node_loop.__doc__.split('\n\n', 1)[1],
            '',
            node_loop.table(loop_rows),
            '',
            '![node loop](node_loop.png)',
            '',
        ]
    else:
        lines += [f'Not run: {loop_error}', '']
    path = out / 'REPORT.md'
    path.write_text('\n'.join(lines))
    return path
