"""
Publishers that wait in Fast DDS: when a participant starts, and when a subscriber freezes.

Fast DDS 2.14 (the Jazzy wheels' rmw_fastrtps_cpp) has two ways, both in its shared-memory
transport, to make a running node's ``publish`` wait (gdb of the waiting process):

- *a participant starts* (a ``ros2`` call, teleop, ``ros2 topic echo``): the node opens the
  newcomer's port, ``SharedMemTransport::find_port`` -> ``SharedMemGlobal::open_port_internal``,
  waiting on the port's cross-process mutex while holding the participant-wide send lock, so
  every publish waits behind it (the demo's simulator: 0.33 s without a joint state);
- *a subscriber is frozen* (SIGSTOP, a debugger, a hung process) while it holds its port's
  mutex: every publish to it waits in ``SharedMemManager::Port::try_push`` ->
  ``interprocess_mutex::lock`` (the filter: no commands, zeros included, while the
  simulator, or any other subscriber of ``commands``, was frozen).

Scenarios (``--scenario``), each with the nodes on Fast DDS's default transports (shared
memory and UDP) and on ``config/fastdds_udp_loopback.xml`` (UDP on the loopback only),
interleaved. The simulator (250 Hz) and the filter (250 Hz) run beside an observer that
records joint_states, commands and the filter's status and sends a 50 Hz twist. In
``probes`` the simulator and the observer run at SCHED_FIFO when allowed, the observer on
UDP only (so it is never the one that stalls); in ``frozen`` every process runs at normal
priority on the nodes' transport.

- ``probes``: every ``--every`` s a probe participant starts with the default transports,
  subscribes joint_states (as ``ros2 topic echo`` does) and exits after 1 s;
- ``frozen``: a second subscriber of ``commands`` (the nodes' transport) is frozen for
  ``--freeze`` s every ``--every`` s + ``--freeze`` s.

Reported per transport: the largest gaps of joint_states and commands at the observer, the
gaps longer than ``joint_state_timeout`` (0.1 s), the filter's JOINT_STATE_STALE cycles, and
the nodes' CPU (UDP costs a copy through the kernel).

``python -m benchmarks.dds_stalls [--scenario probes frozen] [--window 60] [--every 1.5]
[--repeats 3]``
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from benchmarks.node_loop import _cpu_seconds, FILTER_MODULE
from benchmarks.processes import node_command, node_env, stop
from benchmarks.watchdog_load import false_stale, Gaps, set_realtime
import numpy as np
from singular_filter.ros.dds_profile import FASTDDS_DEFAULTS, UDP_LOOPBACK

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '63'))
TRANSPORTS = {'default (SHM + UDP)': FASTDDS_DEFAULTS, 'UDP loopback profile': UDP_LOOPBACK}
SCENARIOS = ('probes', 'frozen')
PROBE = (
    'import rclpy, time\n'
    'from sensor_msgs.msg import JointState\n'
    'rclpy.init()\n'
    "node = rclpy.create_node('probe')\n"
    "node.create_subscription(JointState, 'joint_states', lambda m: None, 10)\n"
    'end = time.monotonic() + 1.0\n'
    'while time.monotonic() < end:\n'
    '    rclpy.spin_once(node, timeout_sec=0.05)\n'
)


def _start(args: list[str], log: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, stdout=log.open('w'), stderr=subprocess.STDOUT)


def session(
    scenario: str, dds: str, window: float, every: float, freeze: float, logdir: Path
) -> dict:
    """Run the nodes on transport `dds` through `scenario`; return the figures."""
    logdir.mkdir(parents=True, exist_ok=True)
    tag = f'{scenario}_{dds}'
    env = node_env(DOMAIN_ID, dds=dds)
    obs_file = logdir / f'obs_{tag}.npz'
    obs_file.unlink(missing_ok=True)
    procs = []
    try:
        sim = _start(
            node_command('singular_filter.ros.simulator_node', {'robot_model': 'puma560'}),
            logdir / f'sim_{tag}.log',
            env,
        )
        filt = _start(
            node_command(FILTER_MODULE, {'robot_model': 'puma560'}),
            logdir / f'filter_{tag}.log',
            env,
        )
        procs += [sim, filt]
        # probes: the observer on UDP at raised priority, so it is never the one that stalls;
        # frozen: every process on the nodes' transport at normal priority, the set-up in
        # which a frozen subscriber was first seen to stall the filter (5 of 65 freezes)
        realtime = os.geteuid() == 0 and scenario == 'probes'
        observe = [sys.executable, '-m', 'benchmarks.watchdog_load', '--observe', str(obs_file)]
        observe += ['--twist'] + (['--realtime'] if realtime else [])
        obs_env = node_env(DOMAIN_ID, dds=UDP_LOOPBACK) if scenario == 'probes' else env
        observer = _start(observe, logdir / f'obs_{tag}.log', obs_env)
        procs.append(observer)
        if scenario == 'frozen':  # a subscriber of commands on the nodes' transport
            frozen_file = logdir / f'frozen_{tag}.npz'
            watch = [sys.executable, '-m', 'benchmarks.watchdog_load', '--observe']
            frozen = _start([*watch, str(frozen_file)], logdir / f'frozen_{tag}.log', env)
            procs.append(frozen)
        time.sleep(8.0)  # start-up and discovery
        if realtime:
            set_realtime(sim.pid)  # as a real driver runs
        t0 = time.monotonic()
        cpu0 = {p.pid: _cpu_seconds(p.pid) for p in (sim, filt)}
        events = 0
        while time.monotonic() < t0 + window:
            events += 1
            if scenario == 'frozen':
                frozen.send_signal(signal.SIGSTOP)
                time.sleep(freeze)
                frozen.send_signal(signal.SIGCONT)
                time.sleep(every)
                continue
            probe_env = node_env(DOMAIN_ID)  # a user's tool: Fast DDS defaults
            probe = _start([sys.executable, '-c', PROBE], logdir / f'probe_{tag}.log', probe_env)
            time.sleep(every)
            probe.wait(30.0)
        t1 = time.monotonic()
        cpu = {p.pid: (_cpu_seconds(p.pid) - cpu0[p.pid]) / (t1 - t0) for p in (sim, filt)}
        observer.send_signal(signal.SIGINT)
        observer.wait(10.0)
    finally:
        for p in reversed(procs):
            stop(p)
    data = np.load(obs_file)

    def within(rows):
        rows = np.asarray(rows)
        times = rows[:, 0] if rows.ndim == 2 else rows
        return rows[(times >= t0) & (times <= t1)]

    states, statuses = within(data['states']), within(data['statuses'])
    stale, _ = false_stale(statuses, data['states'][:, 0])
    return {
        'events': events,
        'states': Gaps.of(states[:, 0]),
        'commands': Gaps.of(within(data['commands'])),
        'stale': stale,
        'sim_cpu': cpu[sim.pid],
        'filter_cpu': cpu[filt.pid],
    }


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--scenario', nargs='+', choices=SCENARIOS, default=list(SCENARIOS))
    ap.add_argument('--window', type=float, default=30.0)
    ap.add_argument('--every', type=float, default=1.5)
    ap.add_argument('--freeze', type=float, default=0.6)
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--logs', type=Path, default=Path('results/bench/dds_stalls'))
    args = ap.parse_args(argv)
    print(
        '| scenario | transport | run | events | joint_states max gap ms | gaps > 100 ms | '
        'commands max gap ms | gaps > 100 ms | JOINT_STATE_STALE cycles | '
        'sim CPU % | filter CPU % |'
    )
    print('|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    for scenario in args.scenario:
        for run in range(args.repeats):
            for name, dds in TRANSPORTS.items():
                r = session(scenario, dds, args.window, args.every, args.freeze, args.logs)
                s, c = r['states'], r['commands']
                print(
                    f'| {scenario} | {name} | {run + 1} | {r["events"]} | {s.max_ms:.0f} | '
                    f'{s.over_timeout} | {c.max_ms:.0f} | {c.over_timeout} | {r["stale"]} | '
                    f'{100 * r["sim_cpu"]:.0f} | {100 * r["filter_cpu"]:.0f} |',
                    flush=True,
                )
    return 0


if __name__ == '__main__':
    sys.exit(main())
