"""
Gaps in the nodes' streams when new ROS participants start beside them, per DDS transport.

Fast DDS 2.14 (the Jazzy wheels' rmw_fastrtps_cpp) opens the shared-memory port of a
participant it must send to (discovery data, acknowledgements) under a cross-process named
mutex, and holds its participant-wide send lock while it waits for it. A participant that is
starting up (a ``ros2`` call, teleop, ``ros2 topic echo``) holds that port mutex while it
creates its port; on a busy machine it is not scheduled for a while, and every publish of
the nodes that meet it waits. The stack of the simulator's main thread during a 0.33 s
gap of the demo's joint_states: ``rcl_publish`` -> ``RTPSWriter::send_nts`` blocked on a
mutex held by the ``dds.ev`` thread in ``SharedMemTransport::find_port`` ->
``SharedMemGlobal::open_port_internal`` (sleeping). The gap is real: the filter is right to
send zeros, and a real driver stalls the same way.

This benchmark measures it. The simulator (250 Hz) and the filter (250 Hz) run with Fast
DDS's default transports (shared memory and UDP) or with the profile
``config/fastdds_udp_loopback.xml`` (UDP on the loopback only), interleaved. An observer at
raised priority (SCHED_FIFO when allowed, UDP only so it is never the one that stalls)
records joint_states, commands and the filter's status and sends a 50 Hz twist. Every
``--every`` s a probe participant starts with the default transports, subscribes
joint_states (as ``ros2 topic echo`` does) and exits after 1 s. Reported per transport:
the largest gaps of joint_states and commands, the gaps longer than ``joint_state_timeout``
(0.1 s), the filter's JOINT_STATE_STALE cycles, and the nodes' CPU (UDP costs a copy
through the kernel).

``python -m benchmarks.new_participants [--window 30] [--every 1.5] [--repeats 2]``
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import time

from benchmarks.node_loop import _cpu_seconds, FILTER_MODULE
from benchmarks.processes import node_command, node_env, stop
from benchmarks.watchdog_load import false_stale, Gaps, set_realtime
import numpy as np
from singular_filter.ros.dds_profile import udp_loopback_environment

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '63'))
TRANSPORTS = {'default (SHM + UDP)': False, 'UDP loopback profile': True}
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


def _env(udp_only: bool) -> dict:
    env = node_env(DOMAIN_ID)
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    return udp_loopback_environment(env)[0] if udp_only else env


def _start(args: list[str], log: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, stdout=log.open('w'), stderr=subprocess.STDOUT)


def session(udp_only: bool, window: float, every: float, logdir: Path) -> dict:
    """Run the nodes with or without shared memory, a probe every `every` s; return figures."""
    logdir.mkdir(parents=True, exist_ok=True)
    tag = 'udp' if udp_only else 'default'
    env = _env(udp_only)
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
        observe = [sys.executable, '-m', 'benchmarks.watchdog_load', '--observe', str(obs_file)]
        observe += ['--twist'] + (['--realtime'] if os.geteuid() == 0 else [])
        observer = _start(observe, logdir / f'obs_{tag}.log', _env(True))
        procs.append(observer)
        time.sleep(8.0)  # start-up and discovery
        if os.geteuid() == 0:
            set_realtime(sim.pid)  # as a real driver runs
        t0 = time.monotonic()
        cpu0 = {p.pid: _cpu_seconds(p.pid) for p in (sim, filt)}
        probes = 0
        while time.monotonic() < t0 + window:
            probe = _start([sys.executable, '-c', PROBE], logdir / f'probe_{tag}.log', _env(False))
            probes += 1
            time.sleep(every)
            probe.wait(30.0)
        t1 = time.monotonic()
        cpu = {p.pid: (_cpu_seconds(p.pid) - cpu0[p.pid]) / (t1 - t0) for p in (sim, filt)}
        observer.send_signal(2)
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
        'probes': probes,
        'states': Gaps.of(states[:, 0]),
        'commands': Gaps.of(within(data['commands'])),
        'stale': stale,
        'sim_cpu': cpu[sim.pid],
        'filter_cpu': cpu[filt.pid],
    }


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--window', type=float, default=30.0)
    ap.add_argument('--every', type=float, default=1.5)
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--logs', type=Path, default=Path('results/bench/new_participants'))
    args = ap.parse_args(argv)
    print(
        '| transport | run | probes | joint_states max gap ms | gaps > 100 ms | '
        'commands max gap ms | gaps > 100 ms | JOINT_STATE_STALE cycles | '
        'sim CPU % | filter CPU % |'
    )
    print('|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    for run in range(args.repeats):
        for name, transport in TRANSPORTS.items():
            r = session(transport, args.window, args.every, args.logs)
            s, c = r['states'], r['commands']
            print(
                f'| {name} | {run + 1} | {r["probes"]} | {s.max_ms:.0f} | {s.over_timeout} | '
                f'{c.max_ms:.0f} | {c.over_timeout} | {r["stale"]} | '
                f'{100 * r["sim_cpu"]:.0f} | {100 * r["filter_cpu"]:.0f} |',
                flush=True,
            )
    return 0


if __name__ == '__main__':
    sys.exit(main())
