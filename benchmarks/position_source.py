"""
What the position command integrates from: ``command``, ``measured`` or ``bounded``.

ROS-free. A JointGroupPositionController (zero-order hold, fed at its own rate) drives an arm
whose position loop lags: each joint follows its command as a first-order lag,
dq/dt = (p - q) / tau, integrated exactly over each driver period. The node measures the arm
one period late (the joint state it has is the previous sample's) with Gaussian noise, and
with ``--late`` a share of cycles in which the newest state has not arrived yet (the node
uses the one before: two periods old).
Every cycle the node commands, from a shaped stream v_k (a teleop-like sequence on the six
joints along one direction: ramp up, cruise, reverse, cruise, stop; every joint within the
velocity, acceleration and jerk limits below), the positions of
:class:`~singular_filter.core.command_output.PositionCommand`.

Figures, per position source, lag tau and noise sigma:

- ``speed``: the arm's mean speed over the cruise, over the commanded speed [1];
- ``track``: the largest distance of the arm from the intended motion (the stream integrated
  exactly), over the run [mrad];
- ``drift``: the same, 0.5 s after the stop [mrad] (what is left once the arm has settled);
- ``v/a/j``: the largest velocity, acceleration and jerk of the command as the driver sees it
  on its samples ((p_k - p_(k-1)) / dt and its differences), over the limits [1]: > 1 is a
  fault on an arm that judges its command stream (a Franka's reflex);
- ``catch-up``: the run again with the arm held still for 0.3 s during the cruise (a
  protective stop, an obstacle), then released: the arm's largest speed afterwards over its
  velocity limit [1], i.e. how hard its position loop rushes to where the command went.

``python -m benchmarks.position_source [--rate 500] [--taus 0.005 0.02 0.05]
[--sigmas 0 2e-5 2e-4] [--tolerances 0.1] [--late 0]`` (a few seconds).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from singular_filter.core.command_output import (
    DEFAULT_TOLERANCE,
    OutputSettings,
    PositionCommand,
)

#: a UR5-like six-joint group: its velocity limits, and the demo's Franka-like acceleration
#: and jerk limits
VMAX = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
AMAX = np.full(6, 10.0)
JMAX = np.full(6, 5000.0)
#: the direction of the teleop motion, scaled so its largest entry is 1
DIRECTION = np.array([1.0, -0.6, 0.8, -0.3, 0.5, 0.2])
#: (start time [s], target speed along DIRECTION [rad/s of the largest joint])
PLAN = ((0.0, 0.0), (0.1, 1.0), (1.1, -1.0), (2.1, 0.0))
DURATION = 3.0  # [s]; the stop is over by 2.5 s, ``drift`` is read at the end
CRUISE = (0.6, 1.1)  # a window of steady speed [s]
BLOCK = (0.7, 1.0)  # the arm held still, in the catch-up run [s]


def shaped_speed(dt: float) -> np.ndarray:
    """Return the speed (K,) along DIRECTION: PLAN's targets, jerk- and acceleration-limited."""
    amax, jmax = float(AMAX.min()), float(JMAX.min())
    steps = round(DURATION / dt)
    u, a = 0.0, 0.0
    out = np.empty(steps)
    for k in range(steps):
        target = [speed for start, speed in PLAN if start <= k * dt][-1]
        err = target - u
        # the acceleration that still lets the jerk limit end it at the target
        wish = math.copysign(min(amax, math.sqrt(2.0 * jmax * abs(err))), err)
        a = min(max(wish, a - jmax * dt), a + jmax * dt)
        if abs(err) < abs(a) * dt:  # land exactly rather than cross
            a = err / dt
        u += a * dt
        out[k] = u
    return out


def run(
    source: str, tolerance: float, tau: float, sigma: float, rate: float, block: bool,
    late: float = 0.0, seed: int = 1,
):
    """Return the figures of one simulated teleop sequence (module docstring)."""
    dt = 1.0 / rate
    rng = np.random.default_rng(seed)
    speed = shaped_speed(dt)
    command = PositionCommand(OutputSettings(source, tolerance), len(VMAX))
    q = np.zeros(len(VMAX))
    q_meas = q.copy()
    older = q.copy()  # the state before, used when the newest is late
    decay = math.exp(-dt / tau)
    sent, arm, intended = [], [], []
    goal = np.zeros(len(VMAX))
    for k, u in enumerate(speed):
        v = u * DIRECTION
        heard = older if late and rng.random() < late else q_meas  # no draw when 0
        p = command.update(v, heard, dt).copy()
        goal = goal + v * dt
        older, q_meas = q_meas, q + rng.normal(0.0, sigma, q.shape)  # read now, used next
        held = block and BLOCK[0] <= k * dt < BLOCK[1]
        if not held:
            q = p + (q - p) * decay
        sent.append(p)
        arm.append(q.copy())
        intended.append(goal.copy())
    sent, arm, intended = np.array(sent), np.array(arm), np.array(intended)
    cmd_v = np.diff(sent, axis=0) / dt
    cmd_a = np.diff(cmd_v, axis=0) / dt
    cmd_j = np.diff(cmd_a, axis=0) / dt
    arm_v = np.diff(arm, axis=0) / dt
    window = slice(round(CRUISE[0] / dt), round(CRUISE[1] / dt))
    commanded = np.abs(speed[window]).mean()
    achieved = np.abs(arm_v[window] @ DIRECTION).mean() / (DIRECTION @ DIRECTION)
    after = slice(round(BLOCK[1] / dt), None)
    return {
        'speed': achieved / commanded,
        'track': 1e3 * np.abs(arm - intended).max(),
        'drift': 1e3 * np.abs(arm[-1] - intended[-1]).max(),
        'v': float((np.abs(cmd_v) / VMAX).max()),
        'a': float((np.abs(cmd_a) / AMAX).max()),
        'j': float((np.abs(cmd_j) / JMAX).max()),
        'catch_up': float((np.abs(arm_v[after]) / VMAX).max()),
    }


def main(argv=None) -> int:
    """Print the table of figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=500.0, help='node = driver rate [Hz]')
    parser.add_argument('--taus', type=float, nargs='+', default=[0.005, 0.02, 0.05])
    parser.add_argument('--sigmas', type=float, nargs='+', default=[0.0, 2e-5, 2e-4])
    parser.add_argument(
        '--tolerances', type=float, nargs='+', default=[DEFAULT_TOLERANCE],
        help='position_tolerance of bounded [rad], one row each',
    )
    parser.add_argument(
        '--late', type=float, default=0.0, help='share of cycles whose newest state is late'
    )
    args = parser.parse_args(argv)
    variants = [('command', DEFAULT_TOLERANCE), ('measured', DEFAULT_TOLERANCE)] + [
        ('bounded', tol) for tol in args.tolerances
    ]
    print(
        f'position loop: first-order lag tau; measurement one period late, noise sigma, '
        f'{args.late:g} of the cycles one more period late; '
        f'{args.rate:g} Hz; limits a {AMAX[0]:g} rad/s^2, j {JMAX[0]:g} rad/s^3'
    )
    header = (
        f'{"source":>13} {"tau ms":>6} {"sigma":>7} {"speed":>6} {"track":>7} {"drift":>7} '
        f'{"v/lim":>6} {"a/lim":>7} {"j/lim":>8} {"catch-up":>8}'
    )
    print(header)
    for tau in args.taus:
        for sigma in args.sigmas:
            for source, tol in variants:
                f = run(source, tol, tau, sigma, args.rate, False, args.late)
                held = run(source, tol, tau, sigma, args.rate, True, args.late)
                name = f'bounded {tol:g}' if source == 'bounded' else source
                print(
                    f'{name:>13} {tau * 1e3:6.0f} {sigma:7.0e} {f["speed"]:6.3f} '
                    f'{f["track"]:7.2f} {f["drift"]:7.3f} {f["v"]:6.3f} {f["a"]:7.3f} '
                    f'{f["j"]:8.3f} {held["catch_up"]:8.3f}'
                )
    print(
        'speed: arm/commanded over the cruise; track, drift: arm from the intended motion '
        '[mrad], largest / at the end; v, a, j: the command on the samples of the driver, '
        'over the limits; catch-up: peak speed of the arm over its limit after a 0.3 s hold'
    )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
