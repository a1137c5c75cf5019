"""
Why the joint state looks stale under load: the simulator, DDS, or the filter not running.

Processes, each its own: the simulator (joint_states at 250 Hz), the filter node (250 Hz),
two independent observers and, in the loaded phases, two busy processes (``while True``),
one pinned to each of the machine's cores. The observers subscribe ``joint_states`` (best
effort), ``~/filter_state`` and ``commands``; the prioritised one also publishes a 50 Hz
twist so the filter computes real commands. One observer runs at raised priority in every
phase (SCHED_FIFO 20 on every thread), one at normal priority like the filter.

What each figure tells apart (gaps are between consecutive messages):

- *stamp* gaps (the JointState header stamps, as seen by the prioritised observer): when the
  simulator published. A gap there is the source not publishing (not scheduled).
- *arrival* gaps at the prioritised observer: stamp gaps plus DDS delivery to a process
  that always gets a core. Transport delay = arrival wall time - stamp.
- *arrival* gaps at the normal-priority observer: what any process at the filter's
  priority can hear.
- the filter's *ticks* (arrivals of its commands at the prioritised observer) and its
  JOINT_STATE_STALE cycles (its ``~/filter_state`` status). A stale cycle is false when
  the prioritised observer heard the stream without a gap longer than
  ``joint_state_timeout`` over the two timeouts before it: the stream was there, the
  filter had not taken it.

Phases (``--window`` s each, 20 by default): idle machine; two busy processes; two busy
processes with the simulator at raised priority too (as a real driver runs). The last phase
ends with five real stops: the simulator is frozen (SIGSTOP) for 0.6 s, then resumed, and the
time from the last state the prioritised observer heard to the first JOINT_STATE_STALE
status it receives is reported for each (target: ``joint_state_timeout`` + two cycles).
Phase *load_rt_filter* raises the filter too (SCHED_FIFO 19, through its own
``thread_priority`` parameter), which tells the watchdog's own delay from the filter's
scheduling; the idle phase ends with the same five stops.
Phase *load_nice* is the arrangement of issue 15 item 3: the simulator and the prioritised
observer at nice -10 (no SCHED_FIFO), the filter at nice 0, two *unpinned* busy processes at
nice 0; it ends with the five real stops too.
Phase *paused* freezes the filter itself for 0.15 s once a second
(SIGSTOP/SIGCONT) on an idle machine: the stream stays continuous and only the filter is
not scheduled, the case the watchdog must not call a stale joint state. ``--busy-nice``
sets the busy processes' niceness (negative: they outrank the nodes, so the filter is not
scheduled for longer).

``--dds fastdds_defaults udp_loopback`` runs every phase with Fast DDS's shared memory and
again with ``config/fastdds_udp_loopback.xml`` (UDP only), interleaved.

``python -m benchmarks.watchdog_load [--window S] [--phases idle load load_rt]
[--dds fastdds_defaults udp_loopback]`` (as root, for SCHED_FIFO). ``SINGULAR_FILTER_BENCH_DOMAIN``
sets the ROS domain (default 64).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from benchmarks.harness import (
    add_trees_argument,
    cpu_seconds,
    FILTER_MODULE,
    Gaps,
    node_command,
    observer_command,
    parse_trees,
    PUMA_JOINTS,
    REPO,
    set_realtime,
    SIMULATOR_MODULE,
    spawn,
    stop,
)
import numpy as np
from singular_filter.ros import dds_profile

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '64'))
SIM_HZ = 250.0
FILTER_HZ = 250.0
TIMEOUT = 0.1  # the filter's joint_state_timeout default [s]
STALE = 12  # Status.JOINT_STATE_STALE
RT_PRIORITY = 20
STOPS = 5  # real stops of the source at the end of the phases that have them (--stops)
PHASES = ('idle', 'load', 'load_rt', 'load_rt_filter', 'load_nice', 'paused')
RAISED_NICE = -10  # phase load_nice: the simulator and the prioritised observer
PAUSE = 0.15  # [s] the filter is frozen this long once a second in the paused phase
BUSY_NICE = 0  # niceness of the busy processes (negative: they outrank the nodes)


def _spawn(
    args: list[str], log: Path, tree: Path = REPO, dds: str = dds_profile.FASTDDS_DEFAULTS
):
    return spawn(args, log, DOMAIN_ID, tree, dds)


def _node(
    module: str,
    params: dict,
    log: Path,
    tree: Path = REPO,
    dds: str = dds_profile.FASTDDS_DEFAULTS,
):
    return _spawn(node_command(module, params), log, tree, dds)


# ----------------------------------------------------------------------------- analysis
def false_stale(statuses: np.ndarray, heard: np.ndarray) -> tuple[int, int]:
    """
    Count stale cycles, and those while the stream was continuous.

    A stale status received at t is false if the prioritised observer heard the stream
    without a gap longer than joint_state_timeout over (t - 2 joint_state_timeout, t]: the
    source was publishing and DDS delivering; the filter decided without states it could have
    had. (A stall of the source itself shows as such a gap, and its stale cycles are right.)
    """
    stale_t = statuses[statuses[:, 1] == STALE, 0] if len(statuses) else np.array([])
    heard = np.sort(heard)
    false = 0
    for t in stale_t:
        window = heard[(heard > t - 2 * TIMEOUT) & (heard <= t)]
        edges = np.concatenate(([t - 2 * TIMEOUT], window, [t]))
        false += int(np.max(np.diff(edges)) <= TIMEOUT)
    return len(stale_t), false


@dataclass
class Phase:
    """What one phase measured."""

    name: str
    window: float
    stamps: Gaps
    rt_arrivals: Gaps
    normal_arrivals: Gaps
    filter_ticks: Gaps
    transport_p99_ms: float
    transport_max_ms: float
    stale: int
    false_stale: int
    cycles: int
    filter_cpu_pct: float
    stop_to_zero_ms: tuple[float, ...] = ()


def _in(a: np.ndarray, t0: float, t1: float, col: int | None = 0) -> np.ndarray:
    if len(a) == 0:
        return a
    t = a if col is None else a[:, col]
    return a[(t >= t0) & (t <= t1)]


def _busy(cpu: int | None, nice: int) -> subprocess.Popen:
    """Start a busy loop, pinned to ``cpu`` (None: unpinned, the scheduler moves it)."""
    loop = f'import os; os.nice({nice}) if {nice} else None\nwhile True: pass'
    pin = [] if cpu is None else ['taskset', '-c', str(cpu)]
    return subprocess.Popen([*pin, sys.executable, '-c', loop])


def _renice(pid: int, nice: int) -> None:
    """Set the niceness of every thread of ``pid`` (Linux: niceness is per thread)."""
    for tid in os.listdir(f'/proc/{pid}/task'):
        os.setpriority(os.PRIO_PROCESS, int(tid), nice)


def _pause_filter(filt: subprocess.Popen, window: float) -> None:
    """Freeze the filter for PAUSE s once a second: a node that is not scheduled."""
    end = time.monotonic() + window
    while time.monotonic() + 1.0 <= end:
        time.sleep(1.0 - PAUSE)
        filt.send_signal(signal.SIGSTOP)
        time.sleep(PAUSE)
        filt.send_signal(signal.SIGCONT)
    time.sleep(max(end - time.monotonic(), 0.0))


def run_phase(
    name: str,
    window: float,
    logdir: Path,
    busy_nice: int = BUSY_NICE,
    tree: Path = REPO,
    dds: str = dds_profile.FASTDDS_DEFAULTS,
    stops: int = STOPS,
) -> Phase:
    """
    Start everything, run one phase, stop everything, return its figures.

    ``tree``: the source tree the filter node runs from (default this one); ``dds``: every
    process's transport (`dds_profile.MODES`); ``stops``: how many real stops end the
    phases that have them.
    """
    logdir.mkdir(parents=True, exist_ok=True)
    loaded = name in ('load', 'load_rt', 'load_rt_filter', 'load_nice')
    rt = name in ('load_rt', 'load_rt_filter')
    raised = name == 'load_nice'  # a driver usually runs raised; the filter at normal
    procs = []
    try:
        sim = _node(
            SIMULATOR_MODULE,
            {'robot_model': 'puma560', 'rate_hz': SIM_HZ},
            logdir / f'sim_{name}.log',
            dds=dds,
        )
        procs.append(sim)
        filt = _node(
            FILTER_MODULE,
            {
                'robot_model': 'puma560',
                'rate_hz': FILTER_HZ,
                'joint_names': '[' + ','.join(PUMA_JOINTS) + ']',
                'joint_state_timeout': TIMEOUT,
                # the node's own thread_priority parameter raises every one of its threads
                'thread_priority': RT_PRIORITY - 1 if name == 'load_rt_filter' else 0,
            },
            logdir / f'filter_{name}.log',
            tree,
            dds,
        )
        procs.append(filt)
        files = {k: logdir / f'obs_{k}_{name}.npz' for k in ('rt', 'normal')}
        observers = {}
        for kind, path in files.items():
            path.unlink(missing_ok=True)
            prioritised = kind == 'rt'
            fifo = RT_PRIORITY if prioritised and not raised else 0
            args = observer_command(path, fifo, twist=prioritised)
            observers[kind] = _spawn(args, logdir / f'obs_{kind}_{name}.log', dds=dds)
            procs.append(observers[kind])
        time.sleep(6.0)  # start-up and discovery
        if rt:
            set_realtime(sim.pid, RT_PRIORITY)
        if raised:
            _renice(sim.pid, RAISED_NICE)
            _renice(observers['rt'].pid, RAISED_NICE)
        busy = []
        if loaded:
            busy = [_busy(None if raised else cpu, busy_nice) for cpu in range(2)]
            procs += busy
        t0, cpu0 = time.monotonic(), cpu_seconds(filt.pid)
        if name == 'paused':
            _pause_filter(filt, window)
        else:
            time.sleep(window)
        t1, cpu1 = time.monotonic(), cpu_seconds(filt.pid)
        stopped = []
        for _ in range(stops if rt or raised or name == 'idle' else 0):  # real stops
            sim.send_signal(signal.SIGSTOP)
            stopped.append(time.monotonic())
            time.sleep(0.6)
            sim.send_signal(signal.SIGCONT)
            time.sleep(1.0)
        for p in busy:
            p.kill()
            p.wait()
        for p in observers.values():
            p.send_signal(signal.SIGINT)
            p.wait(10.0)
    finally:
        for p in reversed(procs):
            stop(p)
    rt_obs, normal = (np.load(files[k]) for k in ('rt', 'normal'))
    states = _in(rt_obs['states'], t0, t1)
    statuses = _in(rt_obs['statuses'], t0, t1)
    stale, false = false_stale(statuses, rt_obs['states'][:, 0])
    transport = (states[:, 1] - states[:, 2]) * 1e3 if len(states) else np.array([math.nan])
    delays = []
    for t_stop in stopped:
        before = rt_obs['states'][rt_obs['states'][:, 0] <= t_stop + 0.05, 0]
        last = before.max() if len(before) else math.nan
        after = rt_obs['statuses']
        zero = after[(after[:, 0] > last) & (after[:, 1] == STALE), 0]
        delays.append(float((zero.min() - last) * 1e3) if len(zero) else math.inf)
    return Phase(
        name=name,
        window=t1 - t0,
        stamps=Gaps.of(states[:, 2] if len(states) else states, TIMEOUT),
        rt_arrivals=Gaps.of(states[:, 0] if len(states) else states, TIMEOUT),
        normal_arrivals=Gaps.of(_in(normal['states'], t0, t1)[:, 0], TIMEOUT),
        filter_ticks=Gaps.of(_in(rt_obs['commands'], t0, t1, None), TIMEOUT),
        transport_p99_ms=float(np.percentile(transport, 99)),
        transport_max_ms=float(np.max(transport)),
        stale=stale,
        false_stale=false,
        cycles=len(statuses),
        filter_cpu_pct=100.0 * (cpu1 - cpu0) / (t1 - t0),
        stop_to_zero_ms=tuple(delays),
    )


def report(phases: list[Phase]) -> str:
    """Return the Markdown tables of the phases."""
    out = []
    for p in phases:
        out += [
            f'### {p.name} ({p.window:.1f} s; filter CPU {p.filter_cpu_pct:.0f} % of a core)',
            '',
            '| observer | messages | median gap ms | p99 gap ms | max gap ms | '
            f'gaps > {TIMEOUT * 1e3:.0f} ms |',
            '|---|---:|---:|---:|---:|---:|',
            p.stamps.row('simulator stamps (when it published)'),
            p.rt_arrivals.row('arrivals, prioritised observer'),
            p.normal_arrivals.row('arrivals, normal-priority observer'),
            p.filter_ticks.row("filter's commands (when it ran)"),
            '',
            f'- transport delay (arrival - stamp) at the prioritised observer: p99 '
            f'{p.transport_p99_ms:.1f} ms, max {p.transport_max_ms:.1f} ms',
            f'- filter JOINT_STATE_STALE cycles: {p.stale} of {p.cycles}, of which '
            f'{p.false_stale} false (the prioritised observer heard the stream without a gap '
            f'> {TIMEOUT * 1e3:.0f} ms over the {2 * TIMEOUT * 1e3:.0f} ms before)',
        ]
        if p.stop_to_zero_ms:
            d = sorted(p.stop_to_zero_ms)
            target, latest = (TIMEOUT + 2 / FILTER_HZ) * 1e3, (TIMEOUT + 0.05) * 1e3
            within = sum(x <= target for x in d)
            out.append(
                f'- real stop (simulator frozen): last state heard -> first stale status '
                f'{", ".join(f"{x:.1f}" for x in d)} ms over {len(d)} stops, median '
                f'{d[len(d) // 2]:.1f}; {within} of {len(d)} ({100 * within / len(d):.0f} %) '
                f'within timeout + 2 cycles = {target:.0f} ms (target >= 95 %), '
                f'{sum(x > latest for x in d)} later than timeout + 50 ms = {latest:.0f} ms'
            )
        out.append('')
    return '\n'.join(out)


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--window', type=float, default=20.0)
    ap.add_argument('--phases', nargs='+', default=list(PHASES), choices=PHASES)
    ap.add_argument('--logs', type=Path, default=Path('results/bench/watchdog_logs'))
    ap.add_argument(
        '--busy-nice',
        type=int,
        default=BUSY_NICE,
        help='niceness of the busy processes (negative: they outrank the nodes)',
    )
    ap.add_argument(
        '--stops', type=int, default=STOPS, help='real stops at the end of the phases with them'
    )
    add_trees_argument(ap, 'the filter')
    ap.add_argument(
        '--dds',
        nargs='+',
        choices=dds_profile.MODES,
        default=[dds_profile.FASTDDS_DEFAULTS],
        help="every process's DDS transport, interleaved if several (udp_loopback: "
        'config/fastdds_udp_loopback.xml)',
    )
    args = ap.parse_args(argv)
    trees = [('this tree', REPO), *parse_trees(args.trees).items()]
    phases = []
    for name in args.phases:  # the trees and transports interleaved, phase by phase
        for label, tree in trees:
            for dds in args.dds:
                logs = args.logs / f'{label.replace(" ", "_")}_{dds}'
                phase = run_phase(
                    name, args.window, logs, args.busy_nice, tree, dds, args.stops
                )
                phase.name = f'{name}, filter of {label}' + (
                    f', dds {dds}' if len(args.dds) > 1 else ''
                )
                phases.append(phase)
    print(report(phases))
    return 0


if __name__ == '__main__':
    sys.exit(main())
