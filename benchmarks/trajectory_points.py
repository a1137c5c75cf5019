"""
Which trajectory points keep a joint_trajectory_controller within the limits.

ROS-free. The shaped teleop stream of :mod:`benchmarks.position_source` (six joints along one
direction: ramp up, cruise, reverse, cruise, stop; within 10 rad/s^2 and 5000 rad/s^3) is
sent at ``--rate`` (250 Hz) as JointTrajectory points to the controller stand-in of
``test/quintic_controller.py`` (it splines on receipt from its reference state to
points[0], then through the points, then holds), whose reference is sampled at 1 kHz as a
driver does. Point schemes:

- ``curve m=M``: this package's (:mod:`singular_filter.core.command_output`): the M newest
  states of the shaped curve at 1..M periods, then the braking tail;
- ``taylor h=H``: MoveIt Servo's form: one point at H, q + v H + a H^2 / 2 from the
  commanded positions q (v, a the shaped command), velocity v + a H, acceleration a; then
  the same braking tail from that point.

``stamped``: the message's header stamp is its send time rather than 0, and the controller
times the points from it (skipping those already past), as a joint_trajectory_controller
does with a non-zero stamp on a clock it shares with the node.

Conditions: ``clean`` (every message received one period after the last), ``jitter``
(each receipt late by a uniform 0..``--jitter`` s, order kept), ``lost`` (each message lost
with probability ``--loss``, never two in a row). Figures: the largest acceleration and jerk
of the reference on the 1 kHz samples over the limits (> 1: a fault on an arm that judges
its commands), and ``lag``: the delay [ms] at which the reference's velocity best matches
the commanded one (least squares over whole samples), with the largest position error
left at that delay [mrad].

``python -m benchmarks.trajectory_points [--rate 250] [--jitter 0.001] [--loss 0.05]``
(about 20 s).
"""

from __future__ import annotations

import argparse

from benchmarks.harness import test_helper
from benchmarks.position_source import AMAX, DIRECTION, JMAX, shaped_speed
import numpy as np
from singular_filter.core.braking_tail import braking_tail, Points
from singular_filter.core.command_output import OutputLimits, OutputSettings, TrajectoryCommand

quintic = test_helper('quintic_controller')  # the stand-in controller (test/)
driver_view, QuinticController = quintic.driver_view, quintic.QuinticController

SAMPLE = 0.001  # the driver's period [s]
LIMITS = OutputLimits(AMAX, JMAX)


class Taylor:
    """MoveIt Servo's point: the command extrapolated to ``horizon``, then the tail."""

    def __init__(self, horizon: float, q0) -> None:
        self.horizon = horizon
        self.q = np.array(q0, dtype=float)

    def update(self, v, a, q_meas, dt, limits) -> Points:
        self.q = self.q + v * dt
        h = self.horizon
        p, w = self.q + v * h + a * (h * h / 2.0), v + a * h
        tail = braking_tail(p, w, a, limits.acceleration, limits.jerk_in_force(dt))
        return Points(
            np.concatenate(([h], h + tail.times)),
            np.vstack((p, tail.positions)),
            np.vstack((w, tail.velocities)),
            np.vstack((a, tail.accelerations)),
        )


def run(scheme, dt: float, receipts: np.ndarray, stamped: bool = False):
    """
    Return (acc ratio, jerk ratio, lag [ms], error [mrad]) of one run.

    ``stamped``: each message's header stamp is its send time (instead of 0).
    """
    speed = shaped_speed(dt)
    q0 = np.zeros(len(DIRECTION))
    ctrl = QuinticController(q0)
    messages = []
    previous = np.zeros(len(DIRECTION))
    for u in speed:
        v = u * DIRECTION
        messages.append(scheme.update(v, (v - previous) / dt, ctrl.hold, dt, LIMITS))
        previous = v
    samples, positions = [], []
    pending = [
        (t, m, k * dt if stamped else 0.0)
        for k, (t, m) in enumerate(zip(receipts, messages))
        if np.isfinite(t)
    ]
    i = 0
    end = len(speed) * dt + 0.5
    for s in range(round(end / SAMPLE)):
        t = s * SAMPLE
        while i < len(pending) and pending[i][0] <= t:
            ctrl.receive(pending[i][0], *pending[i][1], stamp=pending[i][2])
            i += 1
        p, v, _ = ctrl.state(t)
        samples.append(v)
        positions.append(p)
    samples, positions = np.array(samples), np.array(positions)
    _, acc, jerk = driver_view(samples, SAMPLE)
    # the commanded velocity and motion on the 1 kHz grid (held over each period)
    per = round(dt / SAMPLE)
    commanded = np.repeat(speed, per)[:, None] * DIRECTION
    commanded = np.vstack((commanded, np.zeros((len(samples) - len(commanded), len(q0)))))
    intended = np.cumsum(commanded, axis=0) * SAMPLE
    best = min(
        range(0, 60),
        key=lambda k: float(np.sum((samples[k:] - commanded[:len(samples) - k]) ** 2)),
    )
    error = np.abs(positions[best:] - intended[:len(samples) - best]).max()
    return (
        float((acc / AMAX).max()),
        float((jerk / JMAX).max()),
        best * SAMPLE * 1e3,
        1e3 * float(error),
    )


def main(argv=None) -> int:
    """Print the table of figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate', type=float, default=250.0, help='node rate [Hz]')
    parser.add_argument('--jitter', type=float, default=0.001, help='largest lateness [s]')
    parser.add_argument('--loss', type=float, default=0.05, help='share of messages lost')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    dt = 1.0 / args.rate
    count = len(shaped_speed(dt))
    nominal = np.arange(count) * dt
    rng = np.random.default_rng(args.seed)
    late = nominal + rng.uniform(0.0, args.jitter, count)
    lost = nominal.copy()
    drop = rng.random(count) < args.loss
    drop &= ~np.roll(drop, 1)  # never two in a row
    drop[-1] = False
    lost[drop] = np.inf
    conditions = (('clean', nominal), ('jitter', late), ('lost', lost))

    def curve(m):
        return lambda: TrajectoryCommand(OutputSettings('command', horizon=m * dt), len(DIRECTION))

    def taylor(m):
        return lambda: Taylor(m * dt, np.zeros(len(DIRECTION)))

    schemes = (  # (name, builder, stamped)
        ('curve m=1', curve(1), False),
        ('curve m=2', curve(2), False),
        ('curve m=5', curve(5), False),
        ('curve m=2 stamped', curve(2), True),
        (f'taylor h={dt * 1e3:g}ms', taylor(1), False),
        (f'taylor h={5 * dt * 1e3:g}ms', taylor(5), False),
        (f'taylor h={5 * dt * 1e3:g}ms stamped', taylor(5), True),
    )
    print(
        f'{args.rate:g} Hz messages, 1 kHz samples; jitter up to {args.jitter * 1e3:g} ms; '
        f'{int(drop.sum())} of {count} messages lost ({args.loss:g}, never two in a row)'
    )
    print(
        f'{"scheme":>24} {"condition":>9} {"a/lim":>7} {"j/lim":>7} {"lag ms":>6} '
        f'{"err mrad":>8}'
    )
    for name, make, stamped in schemes:
        for condition, receipts in conditions:
            acc, jerk, lag, error = run(make(), dt, receipts, stamped)
            print(f'{name:>24} {condition:>9} {acc:7.3f} {jerk:7.3f} {lag:6.0f} {error:8.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
