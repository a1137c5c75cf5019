"""
The posture objective in the null space (issue 18): drift, task motion added, speed, cost.

    python -m benchmarks.posture [--loops 10] [--rate 250] [--gains 2] [--walk] [--profile]

Closed loop, joints integrated (q += q̇ T), the node's default configuration
(:func:`singular_filter.ros.filter_config.build_config` with only ``task_axes`` set) with the
posture objective off and on, run in lock step (cycle k of each runs before cycle k + 1 of
either, so the costs are measured interleaved, same cache state):

- **drift**: from the arm's home pose (``test/robots.py``), 5 cm/s around a 10 cm
  square in the base x-y plane (feed-forward twist, zero angular command, as a teleop user
  gives it), ten times at 250 Hz. Drift = ‖q − q_start‖ [rad] after 1 and after all loops, the
  largest single joint's, the tip's distance from its start after the last loop [mm];
- **task motion added**: per cycle, ‖J (q̇ − q̇_task)‖/‖x‖ where q̇_task is what a twin
  controller with the objective off answers at the same q (same estimate history): the
  objective's leak into the task, peak and median; and the peak ‖q̇ₙ‖ [rad/s] it sent, with
  the peak ‖q̇‖/(θ̇_max‖x‖) and max_j |q̇_j|/limit_j of the sum;
- **cost**: median µs of ``TeleopController.update`` (kinematics included) off and on, ratio.

``--profile``: only the cost of one steady-state cycle (Panda, 6 axes, round the square), off
and on in rounds, the two alternating cycle by cycle (who goes first alternates per round),
and what the posture term's pieces cost in place (:func:`profile`).

``--walk``: a minute of seeded mean-reverting random twists (Ornstein-Uhlenbeck on the tip
velocity, pulled back to the start so that the tip stays in the workspace) on each arm, with
and without: the smallest distance to a joint limit [rad] and the smallest σ_min [m/rad] over
the run, with the posture off, on, and on with the filter's damped directions used.

Always: the choice of item 2 where the filter does damp, the Panda's singular paths of
:mod:`benchmarks.tracking` (6 axes) at the derived bound and at 6.25 rad/m
(:func:`singular_paths`): the posture off, on (damped directions removed, the default) and on
with them used (``posture_uses_damped``): the task motion it adds, error and final tip error.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import math
import time

from benchmarks import tracking
from benchmarks.harness import test_helper
from benchmarks.peer import _into_limits, _twist, KP
import numpy as np
import pinocchio as pin
from singular_filter.core import posture as posture_module
from singular_filter.core.controller import TeleopController
from singular_filter.ros.filter_config import build_config

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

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


def configs(kin, axes: str, gain: float | None = None, bound: float | None = None):
    """Return (off, on) controller configs: the node's defaults with the objective off / on."""
    params = {'task_axes': axes}
    if bound is not None:
        params['max_joint_speed_ratio'] = bound
    base = build_config(params, kin)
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
    """Return the drift rows as a markdown table."""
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
    """Return one line per arm and task: the cycle's median cost off and on, and the ratio."""
    out = []
    for off, on in zip(rows[::2], rows[1::2]):
        out.append(f"{off['arm']} {off['task']}: {off['us']:.0f} µs off, {on['us']:.0f} µs on, "
                   f"ratio {on['us'] / off['us']:.2f}")
    return '\n'.join(out)


WALK_SECONDS = 60.0


def _walk_twists(kin, q, p0, R0, state, rng, dt):
    """One step of the seeded mean-reverting walk: OU velocities pulled back to the start."""
    _R, p = kin.forward(q)
    state[:] += -1.0 * state * dt + np.r_[[0.05] * 3, [0.2] * 3] * math.sqrt(dt) * (
        rng.standard_normal(6)
    )
    pull = np.r_[0.5 * (p0 - p), -0.5 * pin.log3(_R @ R0.T)]
    return state + pull


def walk(name: str, axes: str, seconds: float = WALK_SECONDS, rate: float = RATE_HZ,
         seed: int = 0) -> list[dict]:
    """
    Run a minute of random teleop: off, on, and on with the damped directions allowed.

    Each setting gets the same seeded noise; the twist law depends on where its own tip is.
    """
    kin = robots.load(name)
    off, on = configs(kin, axes)
    damped = replace(on, posture_uses_damped=True)
    settings = (('off', off), ('on', on), ('on, damped directions used', damped))
    task = on.task
    q0 = robots.home(name)
    R0, p0 = kin.forward(q0)
    period = 1.0 / rate
    rows = []
    lower, upper = np.asarray(kin.lower), np.asarray(kin.upper)
    for label, cfg in settings:
        rng = np.random.default_rng(seed)
        ctrl, twin = TeleopController(kin, cfg), TeleopController(kin, off)
        q, state = q0.copy(), np.zeros(6)
        room, sigma, leak, speed = math.inf, math.inf, [], 0.0
        for _ in range(int(seconds * rate)):
            twist = _walk_twists(kin, q, p0, R0, state, rng, period)
            if not task.m == 6:
                twist[3:] = 0.0
            out = ctrl.update(q, twist, period=period)
            J = task.select(kin.jacobian(q))
            xn = float(np.linalg.norm(out.task_command))
            if label != 'off' and xn > 0.0:
                plain = twin.update(q, twist, period=period).qdot
                leak.append(float(np.linalg.norm(J @ (out.qdot - plain))) / xn)
            sigma = min(sigma, float(np.linalg.svd(J, compute_uv=False)[-1]))
            room = min(room, float(np.min(np.minimum(q - lower, upper - q))))
            speed = max(speed, out.posture_speed)
            q = q + out.qdot * period
        leak = np.array(leak) if leak else np.zeros(1)
        rows.append({'arm': name, 'task': axes, 'posture': label, 'room': room,
                     'sigma': sigma, 'drift': float(np.linalg.norm(q - q0)),
                     'leak_peak': float(leak.max()), 'leak_median': float(np.median(leak)),
                     'posture_speed': speed, 'zone': 1.0 / cfg.solver.qdot_max,
                     'margin': cfg.position_margin})
    return rows


def walk_table(rows: list[dict]) -> str:
    """Return the random-walk rows as a markdown table."""
    lines = ['| arm, task | posture | smallest distance to a joint limit [rad] (margin) | '
             'smallest σ_min [m/rad] (damping zone below) | drift at the end [rad] | '
             'task motion added peak / median | peak ‖q̇ₙ‖ [rad/s] |', '|' + '---|' * 7]
    for r in rows:
        task = '6 axes' if r['task'].count(',') == 5 else 'position only'
        added = '—' if r['posture'] == 'off' else f"{r['leak_peak']:.1e} / {r['leak_median']:.1e}"
        lines.append(
            f"| {r['arm']}, {task} | {r['posture']} | {r['room']:.3f} ({r['margin']:g}) | "
            f"{r['sigma']:.4f} ({r['zone']:.4f}) | {r['drift']:.3f} | {added} | "
            f"{r['posture_speed']:.3f} |"
        )
    return '\n'.join(lines)


SINGULAR_PATHS = (tracking.panda_wrist, tracking.panda_elbow)


def singular_paths(rate: float = RATE_HZ, bound: float | None = None) -> list[dict]:
    """
    Measure the damped-direction choice where the filter damps: the Panda's singular paths.

    :mod:`benchmarks.tracking`'s wrist and elbow paths with the twist law of
    :mod:`benchmarks.peer` (k_p = 0.5, waypoints one period apart), 6 axes on 7 joints, the
    posture off, on (damped directions removed) and on with them used. Per setting: the
    share of cycles damped (α > 0), the task motion the posture added (peak over the damped
    cycles, against a twin controller without it at the same q), the mean error eq. 37, the
    final tip position error, the smallest σ_min. ``bound``: the node's
    ``max_joint_speed_ratio`` [rad/m] (None: derived from the arm, the default).
    """
    kin = robots.load('panda')
    off, on = configs(kin, 'vx,vy,vz,wx,wy,wz', bound=bound)
    settings = (('off', off), ('on', on),
                ('on, damped directions used', replace(on, posture_uses_damped=True)))
    period = 1.0 / rate
    rows = []
    for make in SINGULAR_PATHS:
        traj = make(kin)
        for label, cfg in settings:
            ctrl, twin = TeleopController(kin, cfg), TeleopController(kin, off)
            q = _into_limits(kin, traj.q0)
            damped, leak, errors, sigma, speed = 0, [0.0], [], math.inf, 0.0
            for k in range(len(traj.positions) - 1):
                R, p = kin.forward(q)
                v, w = _twist(traj, k, R, p, KP, rate)
                twist = np.r_[v, w]
                # twist_checked, as benchmarks.peer: eq. 36's feedback is no operator input
                out = ctrl.update(q, twist, period=period, twist_checked=True)
                J = cfg.task.select(kin.jacobian(q))
                xn = float(np.linalg.norm(out.task_command))
                is_damped = bool(np.count_nonzero(out.step.alphas)) or out.step.lam > 0.0
                damped += is_damped
                if label != 'off' and xn > 0.0:
                    plain = twin.update(q, twist, period=period, twist_checked=True).qdot
                    if is_damped:
                        leak.append(float(np.linalg.norm(J @ (out.qdot - plain))) / xn)
                errors.append(out.tracking_error)
                sigma = min(sigma, float(np.linalg.svd(J, compute_uv=False)[-1]))
                speed = max(speed, out.posture_speed)
                q = q + out.qdot * period
            final = 1e3 * float(np.linalg.norm(kin.forward(q)[1] - traj.positions[-1]))
            rows.append({'path': traj.name, 'bound': cfg.solver.qdot_max, 'posture': label,
                         'damped': damped / (len(traj.positions) - 1), 'leak': max(leak),
                         'error': float(np.mean(errors)), 'final_mm': final, 'sigma': sigma,
                         'posture_speed': speed})
    return rows


def singular_table(rows: list[dict]) -> str:
    """Return the singular-path rows as a markdown table."""
    lines = ['| path, bound [rad/m] | posture | cycles damped | task motion added, peak over '
             'damped cycles | mean error eq. 37 | final tip error [mm] | smallest σ_min | '
             'peak ‖q̇ₙ‖ |',
             '|' + '---|' * 8]
    for r in rows:
        added = '—' if r['posture'] == 'off' else f"{r['leak']:.2e}"
        lines.append(
            f"| {r['path']}, {r['bound']:.3g} | {r['posture']} | "
            f"{100 * r['damped']:.0f} % | {added} | "
            f"{100 * r['error']:.3f} % | {r['final_mm']:.3f} | {r['sigma']:.4f} | "
            f"{r['posture_speed']:.3f} |"
        )
    return '\n'.join(lines)


def report_section(loops: int = 10, rate: float = RATE_HZ) -> str:
    """Return the default run's figures (drift, cost, the singular paths) as markdown."""
    rows = []
    for name, axes in CASES:
        rows += drift(name, axes, loops, rate)
    singular = singular_paths(rate) + singular_paths(rate, bound=6.25)
    return '\n'.join([
        f'Drift, {loops} loops of the 10 cm square at 5 cm/s, {rate:g} Hz, default gain:', '',
        drift_table(rows, loops), '',
        'Cost per cycle (median, interleaved):', '', cost_ratios(rows), '',
        "The damped directions: the Panda's singular paths, 6 axes:", '',
        singular_table(singular), '',
    ])


#: what :func:`profile` times in place: (owner, attribute, label)
PIECES = ((posture_module.PostureObjective, 'step', 'gradient step g'),
          (posture_module, 'project_with', "projection (the filter's factor)"),
          (posture_module, 'fit_posture', 'fit into cap, bound and box'))


def profile(rounds: int = 4, cycles: int = 2000, rate: float = RATE_HZ) -> str:
    """
    Return the steady-state cost off and on per round, and the posture pieces' median µs.

    Panda, 6 axes, round the square from home. Totals: two controllers (off, on), one cycle
    of each in turn. Pieces: a third run with :data:`PIECES` wrapped in a timer (two clock
    reads each, some 0.1 µs); what the pieces leave of on − off is the glue (arguments,
    the box, the branch choice).
    """
    kin = robots.load('panda')
    off, on = configs(kin, 'vx,vy,vz,wx,wy,wz')
    q0, twists, period = robots.home('panda'), square_twists(1, rate)[:cycles], 1.0 / rate
    lines, ratios = [], []
    for r in range(rounds):
        ctrls = [TeleopController(kin, off), TeleopController(kin, on)]
        if r % 2:
            ctrls.reverse()  # who goes first alternates
        qs, times = [q0.copy(), q0.copy()], [[], []]
        for twist in twists:
            for i, ctrl in enumerate(ctrls):
                t0 = time.perf_counter()
                out = ctrl.update(qs[i], twist, period=period)
                times[i].append(time.perf_counter() - t0)
                qs[i] = qs[i] + out.qdot * period
        us = {c.config.posture: 1e6 * float(np.median(t[100:])) for c, t in zip(ctrls, times)}
        ratios.append(us[True] / us[False])
        lines.append(f'round {r}: {us[False]:.1f} µs off, {us[True]:.1f} µs on, '
                     f'ratio {ratios[-1]:.3f}')
    spent = {label: [] for _owner, _name, label in PIECES}

    def timed(fn, label):
        def run(*args, **kwargs):
            t0 = time.perf_counter()
            result = fn(*args, **kwargs)
            spent[label].append(time.perf_counter() - t0)
            return result
        return run

    saved = [(owner, name, getattr(owner, name)) for owner, name, _label in PIECES]
    try:
        for (owner, name, fn), (_o, _n, label) in zip(saved, PIECES):
            setattr(owner, name, timed(fn, label))
        ctrl, q = TeleopController(kin, on), q0.copy()
        for twist in twists:
            q = q + ctrl.update(q, twist, period=period).qdot * period
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    lines.append(f'median over rounds: ratio {float(np.median(ratios)):.3f} '
                 f'({min(ratios):.3f}-{max(ratios):.3f})')
    lines += [f'{label}: {1e6 * float(np.median(t[100:])):.1f} µs'
              for label, t in spent.items() if t]
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Print the drift tables (one per gain), the costs and, with --walk, the walk table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--loops', type=int, default=10)
    ap.add_argument('--rate', type=float, default=RATE_HZ)
    ap.add_argument('--gains', default='', help='comma-separated posture gains [1/s] to sweep')
    ap.add_argument('--walk', action='store_true', help='also the minute of random teleop')
    ap.add_argument('--profile', action='store_true',
                    help='only the steady-state cost off and on, and the posture pieces')
    args = ap.parse_args(argv)
    if args.profile:
        print(profile(rate=args.rate))
        return 0
    gains = [float(g) for g in args.gains.split(',')] if args.gains else [None]
    for gain in gains:
        rows = []
        for name, axes in CASES:
            rows += drift(name, axes, args.loops, args.rate, gain)
        label = 'default gain' if gain is None else f'posture_gain {gain:g} /s'
        print(f'## drift, {args.loops} loops of the 10 cm square at 5 cm/s, {label}\n')
        print(drift_table(rows, args.loops))
        print('\ncost per cycle (median, interleaved):\n' + cost_ratios(rows) + '\n')
    print("## the damped directions: the Panda's singular paths, 6 axes\n")
    rows = singular_paths(args.rate) + singular_paths(args.rate, bound=6.25)
    print(singular_table(rows) + '\n')
    if args.walk:
        rows = []
        for name, axes in CASES:
            rows += walk(name, axes, rate=args.rate)
        print(f'## a minute of random teleop (seeded, mean-reverting), {args.rate:g} Hz\n')
        print(walk_table(rows))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
