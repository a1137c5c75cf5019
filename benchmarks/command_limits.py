"""
What the driver sees: accelerations, jerks, ramps and stops of the command stream (issue 17).

    python -m benchmarks.command_limits [--markdown]

Closed loop in the core (no ROS): the filter node's defaults plus each arm's published
limits file (config/limits/), core.command_stream at 250 Hz, the joints integrated from the
command, and the command read by a driver at its own rate with a zero-order hold (velocity
interface) or, for the trajectory interface, the stream itself (the controller's spline
follows it). Per arm and scenario:

- the largest acceleration and jerk the driver reads, per unit of its limit (must be ≤ 1);
- for key presses: the time until the command equals the filter's solution, against the
  limit-optimal time (the slowest joint at the stream's acceleration box, plus one cycle);
- the largest angle of the tip's motion off the commanded line during the ramp (through the
  Jacobian at the measured pose);
- for stops: the stopping time and the tip's travel meanwhile;
- faults: driver samples over a limit (must be 0).

The wrist crossing is the demo's PUMA script (θ5 through 0 and back) with Franka-like limits
(10 rad/s², 5000 rad/s³ on every joint): it reports the limits, the speed the governor gave
up (smallest speed_scale) and the largest angle between the command's tip motion and the
filter's solution.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from benchmarks.harness import test_helper
import numpy as np
from singular_filter.core.command_stream import CommandStream
from singular_filter.ros import filter_config
from singular_filter.tools.demo_scenario import SCRIPTS

robots = test_helper('robots')  # the benchmark arms (test/robots.py)

ROOT = Path(__file__).resolve().parents[1]
RATE = 250.0
PERIOD = 1.0 / RATE

#: arm -> (limits file, driver rate [Hz], interface): a PUMA driver at the filter's rate, the
#: UR's 500 Hz loop, a Franka's 1 kHz, and a Franka through a joint_trajectory_controller
CASES = {
    'puma560': ('puma560.yaml', 250.0, 'velocity'),
    'ur5': ('ur5.yaml', 500.0, 'velocity'),
    'panda': ('panda.yaml', 1000.0, 'velocity'),
    'panda (trajectory)': ('panda.yaml', 1000.0, 'trajectory'),
}
SPEED = 0.05  # m/s: a teleop_twist_keyboard-like key


def build(arm: str, limits_file: str, driver_rate: float, interface: str):
    """Return (kinematics, stream, acceleration limits, jerk limits) of a case."""
    kin = robots.load(arm)
    path = str(ROOT / 'config' / 'limits' / limits_file)
    values = {'rate_hz': RATE, 'driver_rate_hz': driver_rate, 'command_interface': interface,
              'joint_limits_file': path}
    c = filter_config.build_configs(values, kin)
    return (kin, CommandStream(kin, c.controller, c.stream, PERIOD), c.limits.acceleration,
            c.limits.jerk)


def driver_view(commands: np.ndarray, driver_rate: float, interface: str):
    """Return (samples, dt) as the driver reads the commands."""
    if interface == 'trajectory':
        return commands, PERIOD
    m = int(round(driver_rate / RATE))
    return np.repeat(commands, m, axis=0), 1.0 / driver_rate


def judge(commands, driver_rate, interface, acc, jerk):
    """Return (max |a|/limit, max |j|/limit, samples over a limit)."""
    v, dt = driver_view(np.asarray(commands), driver_rate, interface)
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    ra = np.abs(a) / acc
    rj = np.abs(j) / jerk if np.isfinite(jerk).all() else np.zeros_like(j)
    faults = int(np.count_nonzero((ra > 1 + 1e-9).any(axis=1))
                 + np.count_nonzero((rj > 1 + 1e-9).any(axis=1)))
    return float(ra.max(initial=0.0)), float(rj.max(initial=0.0)), faults


def angle(a, b) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na < 1e-12 or nb < 1e-12:
        return 0.0
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb)))))


def run_keys(arm: str, case: str, limits_file: str, driver_rate: float, interface: str):
    """Key press, k, reversal and timeout along each base axis at the arm's home pose."""
    rows = []
    for axis, name in enumerate(('x', 'y', 'z')):
        kin, stream, acc, jerk = build(arm, limits_file, driver_rate, interface)
        key = np.zeros(6)
        key[axis] = SPEED
        q = np.array(robots.ROBOTS[arm].home, dtype=float)
        commands, off, reached = [np.zeros(kin.n)], 0.0, None
        B, _ = stream.limits.step_bounds()
        optimal = None
        for k in range(500):  # press
            out = stream.update(q, key, 'base', 0.0)
            if optimal is None:  # the slowest joint at the stream's box, plus one cycle
                full = out.control.qdot
                optimal = (math.ceil(float(np.max(np.abs(full) / B))) + 1) * PERIOD
                arm_optimal = float(np.max(np.abs(full) / acc))  # at the arm's own limit
            off = max(off, angle(kin.jacobian(q)[:3] @ out.qdot, key[:3]))
            q = q + out.qdot * PERIOD
            commands.append(out.qdot)
            if reached is None and out.on_target and out.ramp == 1.0:
                reached = (k + 1) * PERIOD
        press = judge(commands, driver_rate, interface, acc, jerk)
        stop_cmds, travel, steps = [commands[-1]], 0.0, 0
        p0 = kin.forward(q)[1]
        while not stream.at_rest and steps < 5000:  # k: a zero twist ramps the command down
            v = stream.update(q, np.zeros(6), 'base', 0.0).qdot
            q = q + v * PERIOD
            stop_cmds.append(v)
            steps += 1
        travel = float(np.linalg.norm(kin.forward(q)[1] - p0))
        stop = judge(stop_cmds, driver_rate, interface, acc, jerk)
        # a reversal (+axis to -axis) and a turn (to the next axis), each from full speed: the
        # tip's motion judged against the span of the old and the new commanded motion
        rev_cmds, span_off = [stop_cmds[-1]], 0.0
        turn = np.zeros(6)
        turn[(axis + 1) % 3] = SPEED
        for old, new in ((key, -key), (key, turn)):
            basis = np.linalg.qr(np.c_[old[:3], new[:3]])[0]
            for i in range(800):
                out = stream.update(q, old if i < 400 else new, 'base', 0.0)
                x = kin.jacobian(q)[:3] @ out.qdot
                if i >= 400 and np.linalg.norm(x) >= 0.1 * SPEED:  # a direction to judge
                    span_off = max(span_off, angle(x, basis @ (basis.T @ x)))
                q = q + out.qdot * PERIOD
                rev_cmds.append(out.qdot)
        rev = judge(rev_cmds, driver_rate, interface, acc, jerk)
        rows.append({
            'case': case, 'key': name,
            'acc': max(press[0], stop[0], rev[0]), 'jerk': max(press[1], stop[1], rev[1]),
            'faults': press[2] + stop[2] + rev[2],
            'to_speed': reached if reached is not None else math.nan, 'optimal': optimal,
            'arm_optimal': arm_optimal, 'off_deg': off, 'span_deg': span_off,
            'stop_s': steps * PERIOD, 'stop_mm': 1e3 * travel,
        })
    return rows


def run_stale(arm: str, limits_file: str, driver_rate: float):
    """
    Stop at full speed along x on a stale joint state: stale_state_stop ramp, immediate.

    Ramp: the shaper brakes the last command blind (CommandStream.brake, the braking caps at
    the positions carried forward); immediate: zeros at once. Returns per mode the stopping
    time, the tip's travel and the largest acceleration / limit the driver reads.
    """
    out = {}
    for mode in ('ramp', 'immediate'):
        kin, stream, acc, jerk = build(arm, limits_file, driver_rate, 'velocity')
        key = np.array([SPEED, 0.0, 0.0, 0.0, 0.0, 0.0])
        q = np.array(robots.ROBOTS[arm].home, dtype=float)
        for _ in range(300):
            v = stream.update(q, key, 'base', 0.0).qdot
            q = q + v * PERIOD
        commands, p0, steps = [v], kin.forward(q)[1], 0
        if mode == 'immediate':
            stream.stop_now()
            commands.append(np.zeros(kin.n))
        while not stream.at_rest:
            v = stream.brake().qdot
            q = q + v * PERIOD
            commands.append(v)
            steps += 1
        a, j, faults = judge(commands, driver_rate, 'velocity', acc, jerk)
        out[mode] = {'stop_s': steps * PERIOD, 'stop_mm': 1e3 * float(
            np.linalg.norm(kin.forward(q)[1] - p0)), 'acc': a, 'faults': faults}
    return out


def run_crossing():
    """Run the demo's PUMA wrist crossing with Franka-like limits through the stream."""
    kin, stream, acc, jerk = build('puma560', 'puma560.yaml', 250.0, 'velocity')
    script = SCRIPTS['wrist_singularity']
    q = np.array(script.start_pose)
    commands, off, scale, t, theta5 = [np.zeros(kin.n)], 0.0, 1.0, 0.0, []
    while (seg := script.twist_at(t)) is not None:
        twist = np.r_[seg.linear, seg.angular]
        out = stream.update(q, twist, 'base', 0.0)
        J = kin.jacobian(q)
        off = max(off, angle(J @ out.qdot, J @ out.target))
        scale = min(scale, out.speed_scale)
        q = q + out.qdot * PERIOD
        commands.append(out.qdot)
        theta5.append(q[4])
        t += PERIOD
    while not stream.at_rest:
        commands.append(stream.brake().qdot)
    a, j, faults = judge(commands, 250.0, 'velocity', acc, jerk)
    s = np.sign(theta5)
    crossings = int(np.count_nonzero(s[1:] != s[:-1]))
    return {'acc': a, 'jerk': j, 'faults': faults, 'min_scale': scale, 'off_deg': off,
            'crossings': crossings}


def stale_markdown(stale) -> str:
    """Return the stale-state stop table: ramp against immediate, per arm."""
    lines = ['| arm (driver) | stale_state_stop | stop [s] | tip travel [mm] | max accel / limit '
             '| faults |', '|---|---|---|---|---|---|']
    for case, modes in stale.items():
        for mode, r in modes.items():
            lines.append(f'| {case} | {mode} | {r["stop_s"]:.3f} | {r["stop_mm"]:.2f} | '
                         f'{r["acc"]:.2f} | {r["faults"]} |')
    return '\n'.join(lines)


def markdown(rows, crossing) -> str:
    lines = [
        '| arm (driver) | key | max accel / limit | max jerk / limit | faults | to speed [s] '
        '(stream optimal; at the arm limit) | tip off line [deg] | off span at a turn [deg]* '
        '| stop [s] | stop travel [mm] |',
        '|---|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append(
            f'| {r["case"]} | {r["key"]} | {r["acc"]:.3f} | {r["jerk"]:.3f} | {r["faults"]} | '
            f'{r["to_speed"]:.3f} ({r["optimal"]:.3f}; {r["arm_optimal"]:.3f}) | '
            f'{r["off_deg"]:.1e} | {r["span_deg"]:.2f} | {r["stop_s"]:.3f} | '
            f'{r["stop_mm"]:.2f} |'
        )
    c = crossing
    lines += [
        '',
        f'PUMA wrist crossing (demo script, 10 rad/s², 5000 rad/s³): max accel / limit '
        f'{c["acc"]:.3f}, max jerk / limit {c["jerk"]:.3f}, faults {c["faults"]}, θ5 crossed '
        f'0 {c["crossings"]} times; smallest speed_scale {c["min_scale"]:.3f}; largest angle '
        f'between the command\'s tip motion and the filter\'s solution {c["off_deg"]:.1f}°.',
    ]
    return '\n'.join(lines)


def measure():
    """Return (rows, crossing, worst ratio to a limit, faults) of every case."""
    rows = []
    for case, (limits_file, driver_rate, interface) in CASES.items():
        rows += run_keys(case.split(' ')[0], case, limits_file, driver_rate, interface)
    crossing = run_crossing()
    worst = max([r['acc'] for r in rows] + [r['jerk'] for r in rows] + [crossing['acc']])
    faults = sum(r['faults'] for r in rows) + crossing['faults']
    stale = {case: run_stale(case, f, rate) for case, (f, rate, interface) in CASES.items()
             if interface == 'velocity'}
    return rows, crossing, worst, faults, stale


def report_section() -> str:
    """Return the markdown section of REPORT.md: the table and the worst figures."""
    rows, crossing, worst, faults, stale = measure()
    return (markdown(rows, crossing)
            + f'\n\nWorst acceleration or jerk per unit of its limit: {worst:.3f}; faults: '
            f'{faults}.\n\nA stale joint state at 5 cm/s:\n\n' + stale_markdown(stale) + '\n')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--markdown', action='store_true', help='print the README table')
    args = ap.parse_args(argv)
    rows, crossing, worst, faults, stale = measure()
    print(markdown(rows, crossing) if args.markdown else '\n'.join(map(str, rows + [crossing])))
    print(f'\nworst acceleration or jerk / limit: {worst:.3f}; faults: {faults}')
    print('\nA stale joint state at 5 cm/s:\n\n' + stale_markdown(stale))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
