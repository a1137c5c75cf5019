"""
What the demo measured: the recording, its summary, the live status line and the plot.

ROS-free: the demo's monitor node hands message fields to :class:`Recorder`; everything
computed from them lives here so it can be tested on synthetic data.

Units: times in s (monotonic, relative to the start of the recording), joint positions in
rad, joint speeds in rad/s, singular values and damping in the filter's task units (m/rad,
see :mod:`singular_filter.core.task_space`), tracking error as a fraction (eq. 37,
‖ẋ − Jθ̇‖/‖ẋ‖; shown in %).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
import math
from pathlib import Path
from typing import Sequence

import numpy as np
from singular_filter.core.status import field_names, FILTER_STATE_FIELDS, Status


class Recorder:
    """
    Accumulates time-stamped samples of the three topics (and the teleop twist).

    ``joint_names``: the controlled joints, in the order of the filter's commands;
    ``velocity_limits`` [rad/s]: their limits, for the speed check; ``acceleration_limits``
    [rad/s²] (None: no check) and ``period`` [s], the filter's: the commanded acceleration
    of consecutive commands, as a driver at the filter's rate reads it.
    """

    def __init__(self, joint_names: Sequence[str], velocity_limits, acceleration_limits=None,
                 period: float = 0.004) -> None:
        self.joint_names = tuple(joint_names)
        self.velocity_limits = np.asarray(velocity_limits, dtype=float)
        self.acceleration_limits = (None if acceleration_limits is None
                                    else np.asarray(acceleration_limits, dtype=float))
        self.period = float(period)
        self.driver_faults = 0  # the strict simulator's count, from its /diagnostics
        self.state_t: list[float] = []
        self.state: list[tuple[float, ...]] = []
        self.joint_t: list[float] = []
        self.positions: list[np.ndarray] = []
        self.joint_speeds: list[np.ndarray] = []
        self.command_t: list[float] = []
        self.commands: list[np.ndarray] = []
        self.twist_t: list[float] = []
        self.twist_norm: list[float] = []
        self._index: dict[str, int] = {name: i for i, name in enumerate(self.joint_names)}

    def add_state(self, t: float, labels: str, data: Sequence[float]) -> None:
        """Add a filter_state sample; ``labels`` is layout.dim[0].label (comma separated)."""
        names = field_names(labels) if labels else list(FILTER_STATE_FIELDS)
        values = dict(zip(names, data))
        self.state_t.append(t)
        self.state.append(tuple(float(values.get(f, math.nan)) for f in FILTER_STATE_FIELDS))

    def add_joint_state(self, t: float, names: Sequence[str], positions, velocities) -> None:
        """Add a joint_states sample, mapped by name (other joints ignored, missing ones NaN)."""
        n = len(self.joint_names)
        q = np.full(n, math.nan)
        v = np.full(n, math.nan)
        for k, name in enumerate(names):
            i = self._index.get(name)
            if i is None:
                continue
            if k < len(positions):
                q[i] = positions[k]
            if k < len(velocities):
                v[i] = velocities[k]
        self.joint_t.append(t)
        self.positions.append(q)
        self.joint_speeds.append(v)

    def add_command(self, t: float, data: Sequence[float]) -> None:
        """Add a commands sample (entry i for joint i); a wrong length is kept as NaNs."""
        c = np.asarray(data, dtype=float)
        if c.shape != (len(self.joint_names),):
            c = np.full(len(self.joint_names), math.nan)
        self.command_t.append(t)
        self.commands.append(c)

    def add_twist(self, t: float, linear: Sequence[float], angular: Sequence[float]) -> None:
        """Add a cmd_vel sample; only its norm is kept (to know when motion was commanded)."""
        self.twist_t.append(t)
        self.twist_norm.append(float(np.linalg.norm([*linear, *angular])))

    # ------------------------------------------------------------------ views
    def state_array(self) -> np.ndarray:
        """(k, len(FILTER_STATE_FIELDS)) array of filter_state samples."""
        return np.array(self.state, dtype=float).reshape(-1, len(FILTER_STATE_FIELDS))

    def field(self, name: str) -> np.ndarray:
        """One filter_state field over time."""
        return self.state_array()[:, FILTER_STATE_FIELDS.index(name)]

    def position_array(self) -> np.ndarray:
        return np.array(self.positions, dtype=float).reshape(-1, len(self.joint_names))

    def command_array(self) -> np.ndarray:
        return np.array(self.commands, dtype=float).reshape(-1, len(self.joint_names))

    def acceleration_ratios(self) -> np.ndarray:
        """(k-1, n) |Δ command| / period / acceleration limit of consecutive commands."""
        cmds = self.command_array()
        if self.acceleration_limits is None or len(cmds) < 2:
            return np.zeros((0, len(self.joint_names)))
        return np.abs(np.diff(cmds, axis=0)) / self.period / self.acceleration_limits

    def moving_mask(self) -> np.ndarray:
        """Return, per filter_state sample, whether the latest twist before it was non-zero."""
        if not self.twist_t:
            return np.zeros(len(self.state_t), dtype=bool)
        idx = np.searchsorted(np.array(self.twist_t), np.array(self.state_t), side='right') - 1
        norms = np.array(self.twist_norm)
        return (idx >= 0) & (norms[np.clip(idx, 0, None)] > 0.0)


@dataclass(frozen=True)
class DemoSummary:
    """The numbers the demo reports; ``checks`` are the pass/fail verdicts."""

    script: str
    formulation: str
    duration_s: float
    samples: dict[str, int]
    velocity_limits: list[float]
    max_joint_speed: float  # max_i,t |qdot_i| [rad/s] over the commands
    max_speed_ratio: float  # max_i,t |qdot_i| / limit_i  (<= 1 when within bound)
    fastest_joint: str
    max_qdot_norm: float  # max_t ‖qdot‖ [rad/s]
    min_sigma_min: float  # smallest sigma_min estimate reported [m/rad]
    singular_joint: str
    singular_joint_crossings: int  # sign changes of that joint's position
    singular_joint_min_abs_deg: float
    peak_tracking_error: float  # [1]
    mean_tracking_error: float  # [1], over cycles with a non-zero twist
    non_finite_commands: int
    statuses: dict[str, int]
    max_acceleration_ratio: float = math.nan  # max_i,t |a_i| / limit_i of the commands
    driver_faults: int = 0  # the strict simulator's faults
    plot: str | None = None
    checks: dict[str, bool] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def ok(self) -> bool:
        return all(self.checks.values())


def _nanmax(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else math.nan


def _nanmin(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.min(x)) if x.size else math.nan


def sign_changes(x: np.ndarray) -> int:
    """Return the number of sign changes of ``x`` over time (exact zeros and NaNs skipped)."""
    s = np.sign(x[np.isfinite(x)])
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def summarize(
    rec: Recorder,
    *,
    script: str,
    formulation: str,
    duration_s: float,
    singular_joint: str = '',
    plot: str | None = None,
) -> DemoSummary:
    """Summary of a recording (see :class:`DemoSummary` for the fields and units)."""
    cmds = rec.command_array()
    finite_rows = np.all(np.isfinite(cmds), axis=1)
    good = cmds[finite_rows]
    if good.size:
        ratios = np.abs(good) / rec.velocity_limits
        worst = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
        max_ratio = float(ratios[worst])
        fastest = rec.joint_names[worst[1]]
        max_speed = float(np.max(np.abs(good)))
        max_norm = float(np.max(np.linalg.norm(good, axis=1)))
    else:
        max_ratio = max_speed = max_norm = math.nan
        fastest = ''
    err = rec.field('tracking_error')
    moving = rec.moving_mask() & np.isfinite(err)
    status_codes = rec.field('status_code')
    statuses = Counter()
    for code in status_codes[np.isfinite(status_codes)].astype(int):
        try:
            statuses[Status(code).name] += 1
        except ValueError:
            statuses[f'code_{code}'] += 1
    crossings, min_abs = 0, math.nan
    if singular_joint in rec.joint_names:
        angle = rec.position_array()[:, rec.joint_names.index(singular_joint)]
        crossings = sign_changes(angle)
        min_abs = math.degrees(_nanmin(np.abs(angle)))
    checks = {
        'commands_received': bool(good.size),
        'joint_speeds_within_limits': bool(good.size) and max_ratio <= 1.0 + 1e-9,
        'all_commands_finite': bool(np.all(finite_rows)),
    }
    accel = rec.acceleration_ratios()
    accel = accel[np.all(np.isfinite(accel), axis=1)]
    max_accel = float(np.max(accel)) if accel.size else math.nan
    if rec.acceleration_limits is not None:
        # a message the monitor missed doubles one step: the jitter margin's case, not a fault
        checks['accelerations_within_limits'] = bool(accel.size) and max_accel <= 1.0 + 1e-9
        checks['no_driver_faults'] = rec.driver_faults == 0
    if singular_joint:
        checks['singularity_crossed'] = crossings > 0
    return DemoSummary(
        script=script,
        formulation=formulation,
        duration_s=float(duration_s),
        samples={
            'filter_state': len(rec.state_t),
            'joint_states': len(rec.joint_t),
            'commands': len(rec.command_t),
            'cmd_vel': len(rec.twist_t),
        },
        velocity_limits=[float(v) for v in rec.velocity_limits],
        max_joint_speed=max_speed,
        max_speed_ratio=max_ratio,
        fastest_joint=fastest,
        max_qdot_norm=max_norm,
        min_sigma_min=_nanmin(rec.field('sigma_min')),
        singular_joint=singular_joint,
        singular_joint_crossings=crossings,
        singular_joint_min_abs_deg=min_abs,
        peak_tracking_error=_nanmax(err),
        mean_tracking_error=float(np.mean(err[moving])) if np.any(moving) else math.nan,
        non_finite_commands=int(np.count_nonzero(~finite_rows)),
        statuses=dict(statuses),
        max_acceleration_ratio=max_accel,
        driver_faults=int(rec.driver_faults),
        plot=plot,
        checks=checks,
    )


def status_line(rec: Recorder, t: float, singular_joint: str = '') -> str:
    """One line describing the latest samples (for the live display)."""
    if not rec.state:
        return f't={t:5.1f} s  waiting for the filter...'
    s = dict(zip(FILTER_STATE_FIELDS, rec.state[-1]))
    parts = [
        f't={t:5.1f} s',
        f'σ̂min={s["sigma_min"]:.4f}',
        f'λ={s["lambda"]:.4f}',
        f'α={s["alpha"]:.4f}',
        f'err={100.0 * s["tracking_error"]:5.1f} %',
        f'|q̇|={s["qdot_norm"]:.3f} rad/s',
    ]
    if singular_joint in rec.joint_names and rec.positions:
        angle = rec.positions[-1][rec.joint_names.index(singular_joint)]
        parts.append(f'{singular_joint}={math.degrees(angle):+6.1f}°')
    if math.isfinite(s['status_code']):
        try:
            parts.append(Status(int(s['status_code'])).name)
        except ValueError:
            parts.append(f'status {int(s["status_code"])}')
    return '  '.join(parts)


def format_summary(s: DemoSummary) -> str:
    """Human-readable multi-line summary with a ✓/✗ per check."""
    mark = {True: 'ok ', False: 'FAIL'}
    lines = [
        f'demo summary: script {s.script!r}, formulation {s.formulation!r}, {s.duration_s:.1f} s',
        '  samples: ' + ', '.join(f'{k} {v}' for k, v in s.samples.items()),
        f'  max joint speed: {s.max_joint_speed:.3f} rad/s ({s.fastest_joint}), '
        f'{100.0 * s.max_speed_ratio:.1f} % of its limit; max ‖q̇‖ {s.max_qdot_norm:.3f} rad/s',
        f'  min σ̂_min reached: {s.min_sigma_min:.5f} m/rad',
    ]
    if s.singular_joint:
        lines.append(
            f'  {s.singular_joint} crossed 0: {s.singular_joint_crossings} time(s) '
            f'(closest |{s.singular_joint}| {s.singular_joint_min_abs_deg:.2f}°)'
        )
    lines += [
        f'  tracking error: peak {100.0 * s.peak_tracking_error:.1f} %, mean while moving '
        f'{100.0 * s.mean_tracking_error:.2f} %',
        f'  non-finite commands: {s.non_finite_commands}',
        f'  max commanded acceleration: {100.0 * s.max_acceleration_ratio:.1f} % of its limit; '
        f'strict simulator faults: {s.driver_faults}',
        '  statuses: ' + (', '.join(f'{k} {v}' for k, v in sorted(s.statuses.items())) or '-'),
        '  checks: ' + ', '.join(f'[{mark[v]}] {k}' for k, v in s.checks.items()),
    ]
    if s.plot:
        lines.append(f'  plot: {s.plot}')
    return '\n'.join(lines)


def plot_recording(
    rec: Recorder,
    path: str | Path,
    title: str,
    singular_joint: str = '',
    t_start: float | None = None,
) -> Path:
    """
    Save σ̂_min, λ/α, tracking error, joint speeds, accelerations, the singular joint as a PNG.

    ``t_start`` [s, recording time]: the moment the script started (its first twist); the time
    axis then counts from it, and the idle start-up before it (beyond half a second) is left
    out.
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    origin = 0.0 if t_start is None else float(t_start)
    lo = -math.inf if t_start is None else -0.5

    def shifted(times):
        return np.array(times, dtype=float) - origin

    ts = shifted(rec.state_t)
    rows = 5 if singular_joint in rec.joint_names else 4
    accel = rec.acceleration_ratios()
    rows += int(accel.size > 0)
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(9, 2.1 * rows), layout='constrained')
    ax = axes[0]
    ax.plot(ts, rec.field('sigma_min'), color='C0')
    ax.set_ylabel(r'$\hat\sigma_{\min}$ [m/rad]')
    ax.set_ylim(bottom=0.0)
    ax = axes[1]
    ax.plot(ts, rec.field('lambda'), label=r'$\lambda$', color='C1')
    ax.plot(ts, rec.field('alpha'), label=r'$\alpha$', color='C2', linestyle='--')
    ax.set_ylabel('damping [m/rad]')
    ax.legend(loc='upper right')
    ax = axes[2]
    ax.plot(ts, 100.0 * rec.field('tracking_error'), color='C3')
    ax.set_ylabel('tracking error [%]')
    ax = axes[3]
    tc = shifted(rec.command_t)
    cmds = rec.command_array()
    for i, name in enumerate(rec.joint_names):
        ax.plot(tc, np.abs(cmds[:, i]) / rec.velocity_limits[i], label=name, linewidth=1.0)
    ax.axhline(1.0, color='k', linestyle=':', linewidth=1.0)
    ax.set_ylabel(r'$|\dot q_i|$ / limit$_i$')
    ax.legend(loc='upper right', ncol=min(6, len(rec.joint_names)), fontsize='small')
    if accel.size:
        ax = axes[4]
        for i, name in enumerate(rec.joint_names):
            ax.plot(tc[1:], accel[:, i], label=name, linewidth=1.0)
        ax.axhline(1.0, color='k', linestyle=':', linewidth=1.0)
        ax.set_ylabel(r'$|\ddot q_i|$ / limit$_i$')
    if singular_joint in rec.joint_names:
        ax = axes[-1]
        i = rec.joint_names.index(singular_joint)
        ax.plot(shifted(rec.joint_t), np.degrees(rec.position_array()[:, i]), color='C4')
        ax.axhline(0.0, color='k', linestyle=':', linewidth=1.0)
        ax.set_ylabel(f'{singular_joint} [deg]')
    axes[-1].set_xlabel('time [s]' if t_start is None else 'time since the script started [s]')
    if t_start is not None:
        end = max((t[-1] for t in (rec.state_t, rec.command_t, rec.joint_t) if t), default=0.0)
        axes[-1].set_xlim(lo, end - origin)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
