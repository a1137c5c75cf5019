"""
The filter node in a loop with the simulator, beside its floor, measured from outside.

The floor (:mod:`benchmarks.floor_node`) is a minimal rclpy node of the filter node's shape
(cmd_vel and joint_states subscriptions, best effort; a timer; two Float64MultiArray
publishes per tick; the same executor and spin loop). ``dls_floor``
(:mod:`benchmarks.dls_floor_node`) is the floor plus the least damped least-squares step
(a Pinocchio Jacobian, one numpy solve): what any Python DLS node of this shape costs.
Floor and filter run one after the other, interleaved, under the same protocol; what the
filter costs beyond the floor is its own work, and the ratio of their per-cycle CPU (CPU
time / commands sent) is the figure that survives this machine's day-to-day drift.

Processes: ``python -m singular_filter.ros.filter_node`` (PUMA 560, ``rate_hz`` = R) or the
floor, and
``python -m singular_filter.ros.simulator_node`` (joint_states at 250 Hz, a typical
joint_state_broadcaster rate, for every R), each its own process; this process runs the
monitor node, which publishes ``cmd_vel`` (geometry_msgs/Twist) at 50 Hz (each slot
delayed by a random 0-5 ms, so the twists sample every phase of the filter's cycle) and
subscribes to ``commands``. All on ROS_DOMAIN_ID 63 with localhost-only discovery.

Protocol per rate: wait until commands flow; 1 s of a constant twist (+v along base x,
0.02 m/s) fixes the reference joint direction d (the mean command); then, for the window,
every twist flips the sign of v. The joint speeds of a damped least-squares step are odd in
ẋ at a given configuration, so the first command after twist k whose projection on d has
the sign of twist k is the first one that reflects it (the arm moves < 0.4 mrad between
twists, so d stays valid). The filter runs with acceleration and jerk limits far above what
a reversal needs (``REVERSAL_ACCELERATION``, ``REVERSAL_JERK``): with the defaults its
command stream would ramp through zero over several cycles, and the latency would measure
the ramp. Figures over the window:

- achieved rate: commands received / window length [Hz];
- late cycles: share of inter-arrival gaps above 2T (a cycle more than one period late);
- jitter: p99 of |gap − T| [µs];
- CPU: (utime + stime) of the filter process from /proc/<pid>/stat over the window, in % of
  one core (the simulator's and the monitor's own are reported beside it: the three share
  the machine's 2 cores);
- latency: from the publication of twist k (monotonic clock, just before publish) to the
  arrival of the first command reflecting it, median and p99 [ms]; a twist with no such
  command before the next twist is counted as missed (best-effort input may drop one).
  The path is two DDS hops (twist in, command out) plus up to one filter period waiting for
  the next tick; "one hop" is the monitor receiving its own twist: the transport floor.

All times are taken in the monitor, so transport to and from the filter is included, as a
controller would see it. The monitor itself shares the 2 cores.

Each rate runs twice (interleaved), and both rows are reported: the spread between them is
the machine's, shared with other work.

``python -m benchmarks.node_loop [--short] [--window S] [--repeats N] [--rates 250 1000]
[--executors single_threaded events] [--nodes floor dls_floor filter]``; ``--short`` is 5 s
windows, one repeat. ``SINGULAR_FILTER_BENCH_DOMAIN`` sets the ROS domain (default 63).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from benchmarks.harness import (
    add_trees_argument,
    cpu_seconds,
    FILTER_MODULE,
    median_p99,
    node_command,
    parse_trees,
    PUMA_JOINTS,
    REPO,
    SIMULATOR_MODULE,
    spawn,
    stop,
)
import numpy as np
from singular_filter.ros.filter_params import SPEC_BY_NAME

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '63'))
FLOOR_MODULE = 'benchmarks.floor_node'
DLS_FLOOR_MODULE = 'benchmarks.dls_floor_node'
TWIST_HZ = 50.0
SPEED = 0.02  # m/s
SIM_HZ = 250.0
# The filter's stream limits for the protocol [rad/s^2, rad/s^3]: a reversal of the 0.02 m/s
# twist changes a PUMA joint by < 0.1 rad/s, which one step allows at 1 kHz (min(a t,
# j t^2)/2 = 0.5 rad/s at t = 1 ms) as at 250 Hz.
REVERSAL_ACCELERATION = 1000.0
REVERSAL_JERK = 1.0e7


@dataclass(frozen=True)
class LoopRow:
    """Figures of one filter rate (see the module docstring)."""

    rate_hz: float
    node: str  # filter, or floor (benchmarks.floor_node)
    executor: str
    achieved_hz: float
    node_hz: float  # cycles counted by the filter itself (its /diagnostics)
    node_late_share: float  # its own late_cycles counter: starts > 1.5 periods apart
    late_share: float
    jitter_p99_us: float
    cpu_pct: float
    sim_cpu_pct: float
    monitor_cpu_pct: float
    latency_median_ms: float
    latency_p99_ms: float
    hop_median_ms: float
    twists: int
    missed: int

    @property
    def cpu_per_cycle_us(self) -> float:
        """CPU time per command sent [µs] (the rate-independent cost of one cycle)."""
        return 1e4 * self.cpu_pct / self.achieved_hz if self.achieved_hz > 0 else math.nan


def _start(module: str, params: dict, log: Path, tree: Path = REPO) -> subprocess.Popen:
    return spawn(node_command(module, params), log, DOMAIN_ID, tree)


class _Monitor:
    """Twist publisher and command recorder (created inside an initialised rclpy context)."""

    def __init__(self, context):
        from geometry_msgs.msg import Twist
        from rclpy.node import Node
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64MultiArray

        self.node = Node('loop_monitor', context=context)
        self._Twist = Twist
        self._pub = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.node.create_subscription(
            Float64MultiArray, 'commands', self._on_cmd, QoSProfile(depth=1000)
        )
        # Its own twists back: one DDS hop between two Python endpoints, the transport floor.
        self.node.create_subscription(Twist, 'cmd_vel', self._on_echo, QoSProfile(depth=100))
        from diagnostic_msgs.msg import DiagnosticArray

        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.diags: list[tuple[float, int, int]] = []  # (arrival, cycles, late_cycles)
        self.echo: list[float] = []
        self.commands: list[tuple[float, np.ndarray]] = []
        self._rng = np.random.default_rng(0)
        self._arm()
        self.twists: list[tuple[float, float]] = []
        self.mode = 'idle'  # idle: no twist; hold: +v; flip: alternate

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            kv = {v.key: v.value for v in status.values}
            if 'cycles' in kv and 'late_cycles' in kv:
                self.diags.append((time.monotonic(), int(kv['cycles']), int(kv['late_cycles'])))

    def _on_echo(self, msg) -> None:
        self.echo.append(time.monotonic())

    def _on_cmd(self, msg) -> None:
        self.commands.append((time.monotonic(), np.array(msg.data)))

    def _arm(self) -> None:
        """
        Arm a one-shot timer for the next twist.

        50 Hz slots, each delayed by a random 0-5 ms so that publications do not phase-lock
        to the filter's timer (a fixed-period publisher would see one fixed latency per
        rate, not its distribution). Waiting stays inside rcl, so the monitor does not
        busy-poll a core.
        """
        now = time.monotonic()
        due = (math.floor(now * TWIST_HZ) + 1) / TWIST_HZ + self._rng.uniform(0.0, 0.005)
        self._timer = self.node.create_timer(max(due - now, 1e-4), self._fire)

    def _fire(self) -> None:
        self.node.destroy_timer(self._timer)
        self._arm()
        if self.mode == 'idle':
            return
        sign = 1.0
        if self.mode == 'flip':
            sign = -self.twists[-1][1] if self.twists else 1.0
        msg = self._Twist()
        msg.linear.x = sign * SPEED
        t = time.monotonic()
        self._pub.publish(msg)
        self.twists.append((t, sign))


def _spin_until(executor, deadline: float, predicate=lambda: False) -> bool:
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if predicate():
            return True
    return False


#: other source trees of the filter, by name (``--trees NAME=PATH``): node ``filter@NAME``
TREES: dict[str, Path] = {}


def _per_joint(value: float) -> str:
    return '[' + ','.join(f'{value:g}' for _ in PUMA_JOINTS) + ']'


def _node_under_test(node: str, rate_hz: float, executor: str, logdir: Path):
    """Start the node under test: the filter (of this tree or another), or the floor."""
    tree = REPO
    if node.startswith('filter@'):
        tree = TREES[node.split('@', 1)[1]]
    if node in FLOOR_SHAPES:
        shape = FLOOR_SHAPES[node]
        return _start(
            DLS_FLOOR_MODULE if node == 'dls_floor' else FLOOR_MODULE,
            {
                'rate_hz': float(rate_hz),
                'joints': len(PUMA_JOINTS),
                'executor': executor,
                'shape': shape,
            },
            logdir / f'{node}_{rate_hz:g}_{executor}.log',
        )
    # joint_names given explicitly, so both nodes agree on the order whatever the defaults
    # (an early filter_node failed to start with the empty default).
    return _start(
        FILTER_MODULE,
        {
            'robot_model': 'puma560',
            'rate_hz': float(rate_hz),
            'joint_names': '[' + ','.join(PUMA_JOINTS) + ']',
            'executor': executor,
            # limits far above the reversals' needs, so a reversal fits one step of the
            # command stream and the latency is the pipeline's, not the ramp's (the protocol)
            'acceleration_limits': _per_joint(REVERSAL_ACCELERATION),
            'jerk_limits': _per_joint(REVERSAL_JERK),
        },
        logdir / f'{node}_{rate_hz:g}_{executor}.log',
        tree,
    )


def measure_rate(
    rate_hz: float,
    window: float,
    logdir: Path,
    executor: str = SPEC_BY_NAME['executor'].default,
    node: str = 'filter',
) -> LoopRow:
    """
    Start `node` (filter or floor) + simulator at `rate_hz`, run the protocol, return figures.

    `executor` is the node's ``executor`` parameter (single_threaded or events).
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    logdir.mkdir(parents=True, exist_ok=True)
    sim = _start(
        SIMULATOR_MODULE,
        {'robot_model': 'puma560', 'rate_hz': SIM_HZ},
        logdir / f'sim_{rate_hz:g}.log',
    )
    filt = _node_under_test(node, rate_hz, executor, logdir)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    try:
        mon = _Monitor(context)
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(mon.node)
        if not _spin_until(ex, time.monotonic() + 30.0, lambda: len(mon.commands) > 50):
            raise RuntimeError(
                f'no commands from the {node} node at {rate_hz} Hz within 30 s; see {logdir}'
            )
        mon.mode = 'hold'
        _spin_until(ex, time.monotonic() + 1.0)
        tail = [c for _, c in mon.commands[-20:]]
        d = np.mean(tail, axis=0)
        if not np.linalg.norm(d) > 0.0:
            raise RuntimeError(f'the {node} node commands zero joint speed for a held twist')
        d = d / np.linalg.norm(d)
        n_cmd0, n_tw0, n_echo0 = len(mon.commands), len(mon.twists), len(mon.echo)
        mon.mode = 'flip'
        t0, cpu0 = time.monotonic(), cpu_seconds(filt.pid)
        sim0, mon0 = cpu_seconds(sim.pid), time.process_time()
        _spin_until(ex, t0 + window)
        t1, cpu1 = time.monotonic(), cpu_seconds(filt.pid)
        sim1, mon1 = cpu_seconds(sim.pid), time.process_time()
        mon.mode = 'idle'
        _spin_until(ex, time.monotonic() + 0.1)  # collect replies to the last twists
        ex.shutdown()
        mon.node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        stop(filt)
        stop(sim)
    cmds = mon.commands[n_cmd0:]
    times = np.array([t for t, _ in cmds])
    proj = np.array([float(c @ d) for _, c in cmds])
    in_win = (times >= t0) & (times <= t1)
    gaps = np.diff(times[in_win])
    period = 1.0 / rate_hz
    twists = mon.twists[n_tw0:]
    latencies, missed = [], 0
    for k, (tk, sk) in enumerate(twists):
        t_next = twists[k + 1][0] if k + 1 < len(twists) else math.inf
        after = np.nonzero((times > tk) & (times < t_next) & (np.sign(proj) == sk))[0]
        if len(after):
            latencies.append(times[after[0]] - tk)
        else:
            missed += 1
    latency_median, latency_p99 = median_p99(np.array(latencies) * 1e3)
    echo = np.array(mon.echo[n_echo0:])
    hops = [
        echo[np.searchsorted(echo, tk)] - tk
        for tk, _ in twists
        if np.searchsorted(echo, tk) < len(echo)
    ]
    diags = [d for d in mon.diags if t0 <= d[0] <= t1]
    node_hz = node_late = math.nan
    if len(diags) >= 2:
        (ta, ca, la), (tb, cb, lb) = diags[0], diags[-1]
        node_hz = (cb - ca) / (tb - ta)
        node_late = (lb - la) / max(cb - ca, 1)
    return LoopRow(
        rate_hz=float(rate_hz),
        node=node,
        executor=executor,
        achieved_hz=float(in_win.sum() / (t1 - t0)),
        node_hz=float(node_hz),
        node_late_share=float(node_late),
        late_share=float(np.mean(gaps > 2 * period)),
        jitter_p99_us=float(np.percentile(np.abs(gaps - period), 99) * 1e6),
        cpu_pct=100.0 * (cpu1 - cpu0) / (t1 - t0),
        sim_cpu_pct=100.0 * (sim1 - sim0) / (t1 - t0),
        monitor_cpu_pct=100.0 * (mon1 - mon0) / (t1 - t0),
        latency_median_ms=latency_median,
        latency_p99_ms=latency_p99,
        hop_median_ms=float(np.median(hops) * 1e3) if hops else math.nan,
        twists=len(twists),
        missed=missed,
    )


EXECUTORS = ('single_threaded', 'events')
NODES = ('floor', 'filter')
FLOOR_SHAPES = {'floor': 'minimal', 'floor_shaped': 'filter', 'dls_floor': 'minimal'}


def run_all(
    rates=(250.0, 1000.0),
    window: float = 15.0,
    repeats: int = 2,
    logdir: Path = Path('results/bench/node_logs'),
    executors=(SPEC_BY_NAME['executor'].default,),
    nodes=NODES,
) -> list[LoopRow]:
    """
    Every rate, executor and node `repeats` times, interleaved (the machine's load drifts).

    Within a repeat the nodes alternate order (floor first, then filter first), so neither
    always gets the quieter slot.
    """
    rows = []
    for k in range(repeats):
        for r in rates:
            for ex in executors:
                order = nodes if k % 2 == 0 else tuple(reversed(nodes))
                rows += [measure_rate(r, window, logdir, ex, n) for n in order]
    return rows


def floor_of(row: LoopRow, rows: list[LoopRow]) -> LoopRow | None:
    """Return the floor row measured next to `row` (same rate and executor, nearest in the run)."""
    i = rows.index(row)
    floors = [
        (abs(j - i), f)
        for j, f in enumerate(rows)
        if f.node == 'floor' and f.rate_hz == row.rate_hz and f.executor == row.executor
    ]
    return min(floors, key=lambda x: x[0])[1] if floors else None


def table(rows: list[LoopRow]) -> str:
    """Markdown table of the rows, with the filter's cost as a ratio to its floor."""
    out = [
        "| rate_hz | node | executor | achieved Hz (commands received) | node's own Hz | "
        'late (> 2T) % | p99 jitter µs | CPU % of a core | CPU per cycle µs | '
        'per-cycle CPU / floor | simulator / monitor CPU % | latency median ms | '
        'latency p99 ms | one hop median ms | twists | missed |',
        '|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for r in rows:
        f = floor_of(r, rows)
        ratio = r.cpu_per_cycle_us / f.cpu_per_cycle_us if f is not None else math.nan
        out.append(
            f'| {r.rate_hz:g} | {r.node} | {r.executor} | {r.achieved_hz:.1f} | '
            f'{r.node_hz:.1f} | {100 * r.late_share:.2f} | '
            f'{r.jitter_p99_us:.0f} | {r.cpu_pct:.0f} | {r.cpu_per_cycle_us:.0f} | '
            f'{ratio:.2f} | {r.sim_cpu_pct:.0f} / {r.monitor_cpu_pct:.0f} | '
            f'{r.latency_median_ms:.2f} | {r.latency_p99_ms:.2f} | {r.hop_median_ms:.2f} | '
            f'{r.twists} | {r.missed} |'
        )
    return '\n'.join(out)


def summary(rows: list[LoopRow]) -> str:
    """Filter against floor per rate: the issue's targets, as ratios measured in this run."""
    out = []
    for r in rows:
        f = floor_of(r, rows)
        if f is None:
            continue
        if r.node == 'dls_floor':  # one DLS step per tick: what a Python DLS node adds
            out.append(
                f'{r.rate_hz:g} Hz, dls_floor ({r.executor}): per-cycle CPU '
                f'{r.cpu_per_cycle_us / f.cpu_per_cycle_us:.2f}x floor, '
                f'+{r.cpu_per_cycle_us - f.cpu_per_cycle_us:.0f} µs per cycle'
            )
        if not r.node.startswith('filter'):
            continue
        period_ms = 1e3 / r.rate_hz
        out.append(
            f'{r.rate_hz:g} Hz, {r.node} ({r.executor}): '
            f'rate {r.achieved_hz / f.achieved_hz:.3f}x floor, '
            f'late {100 * r.late_share:.2f} % (floor {100 * f.late_share:.2f} %), '
            f'CPU {r.cpu_pct / f.cpu_pct:.2f}x floor (per cycle '
            f'{r.cpu_per_cycle_us / f.cpu_per_cycle_us:.2f}x), latency p99 '
            f'{r.latency_p99_ms:.2f} ms vs floor p99 + one period '
            f'{f.latency_p99_ms + period_ms:.2f} ms'
        )
    return '\n'.join(out)


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--window', type=float, default=15.0)
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--rates', type=float, nargs='+', default=[250.0, 1000.0])
    ap.add_argument('--logs', type=Path, default=Path('results/bench/node_logs'))
    ap.add_argument('--executors', nargs='+', default=[SPEC_BY_NAME['executor'].default])
    ap.add_argument(
        '--nodes',
        nargs='+',
        default=list(NODES),
        help=(
            "floor, floor_shaped (with the filter node's other entities), dls_floor (with "
            'the least damped least-squares step), filter, filter@NAME'
        ),
    )
    add_trees_argument(ap, 'the filter (node filter@NAME)')
    ap.add_argument('--short', action='store_true', help='quick look: 5 s windows, one repeat')
    args = ap.parse_args(argv)
    if args.short:
        args.window, args.repeats = 5.0, 1
    TREES.update(parse_trees(args.trees))
    rows = run_all(args.rates, args.window, args.repeats, args.logs, args.executors, args.nodes)
    print(table(rows))
    print()
    print(summary(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
