"""
What the benchmarks share: processes, the observer process, source trees, statistics.

Processes: each benchmark keeps its nodes on its own ROS domain and on this machine, and may
run them from another source tree (a before/after comparison in one run): that tree goes
first on ``PYTHONPATH`` and is the working directory. The observer is a process of its own
(``python -m benchmarks.harness --observe FILE``) that records ``joint_states``,
``~/filter_state`` and ``commands`` with its arrival times, and may publish a twist, so that
it can run at a priority of its own. The test helpers the benchmarks use (the frozen
references, the peer baselines, the arms, the real-CLI helpers) are in ``test/``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from types import ModuleType
from typing import NamedTuple

import numpy as np
from singular_filter.ros import dds_profile

REPO = Path(__file__).resolve().parents[1]
TEST_HELPERS = REPO / 'test'
FILTER_MODULE = 'singular_filter.ros.filter_node'
SIMULATOR_MODULE = 'singular_filter.ros.simulator_node'
PUMA_JOINTS = tuple(f'joint{i}' for i in range(1, 7))
FILTER_STATE_TOPIC = '/singular_filter/filter_state'


def test_helper(name: str) -> ModuleType:
    """Import and return the module `name` of ``test/`` (a reference, baselines, CLI helpers)."""
    if str(TEST_HELPERS) not in sys.path:
        sys.path.insert(0, str(TEST_HELPERS))
    return importlib.import_module(name)


# ----------------------------------------------------------------------------- processes
def node_env(
    domain_id: int, tree: Path = REPO, dds: str = dds_profile.FASTDDS_DEFAULTS
) -> dict:
    """
    Return this process's environment for a node on ``domain_id`` run from ``tree``.

    ``dds`` is the transport (`dds_profile.MODES`). A Fast DDS profile file or transport
    setting of the caller's is not passed on: the benchmarks compare Fast DDS's own transports.
    """
    env = dict(os.environ)
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    env.pop('FASTDDS_BUILTIN_TRANSPORTS', None)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        PYTHONPATH=str(tree) + os.pathsep + env.get('PYTHONPATH', ''),
        PYTHONUNBUFFERED='1',
    )
    return dds_profile.environment(dds, env)[0]


def node_command(module: str, params: dict) -> list[str]:
    """Return the command line that runs ``python -m module`` with ``-p name:=value`` each."""
    args = [sys.executable, '-m', module, '--ros-args']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return args


def spawn(
    args: list[str],
    log: Path,
    domain_id: int,
    tree: Path = REPO,
    dds: str = dds_profile.FASTDDS_DEFAULTS,
) -> subprocess.Popen:
    """Start ``args`` with its output (both streams) in ``log``, on transport ``dds``."""
    return subprocess.Popen(
        args,
        cwd=tree,
        env=node_env(domain_id, tree, dds),
        stdout=log.open('w'),
        stderr=subprocess.STDOUT,
    )


def stop(proc: subprocess.Popen) -> None:
    """
    Stop a node as Ctrl-C would: SIGINT (it publishes zeros and shuts down), SIGKILL after 5 s.

    SIGCONT first, so that a process a benchmark froze (SIGSTOP) can act on the SIGINT.
    """
    if proc.poll() is None:
        proc.send_signal(signal.SIGCONT)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def cpu_seconds(pid: int) -> float:
    """Utime + stime [s] of process pid (fields 14 and 15 of /proc/<pid>/stat)."""
    raw = Path(f'/proc/{pid}/stat').read_text()
    tail = raw.rindex(')') + 2  # after "(comm)"; the split's [0] is field 3
    fields = raw[tail:].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def set_realtime(pid: int, priority: int) -> int:
    """Put every thread of process `pid` under SCHED_FIFO `priority`; return the count."""
    tids = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
    for tid in tids:
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    return len(tids)


# ----------------------------------------------------------------------------- source trees
def add_trees_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--trees NAME=PATH ...``: other source trees to run `what` from."""
    parser.add_argument(
        '--trees', nargs='*', default=[], metavar='NAME=PATH', help=f'also run {what} of PATH'
    )


def parse_trees(items: list[str]) -> dict[str, Path]:
    """Return ``{NAME: PATH}`` of ``--trees`` items; a PATH that is no source tree is an error."""
    trees = {}
    for item in items:
        name, sep, path = item.partition('=')
        tree = Path(path).resolve()
        if not sep or not name or not (tree / 'singular_filter').is_dir():
            raise SystemExit(f'--trees {item!r}: want NAME=PATH of a singular_filter source tree')
        trees[name] = tree
    return trees


# ----------------------------------------------------------------------------- statistics
def median_p99(values) -> tuple[float, float]:
    """Return the median and the 99th percentile of `values` (NaN, NaN when there are none)."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return math.nan, math.nan
    return float(np.median(a)), float(np.percentile(a, 99))


class Gaps(NamedTuple):
    """Gap statistics of one stream of times [s]."""

    count: int
    median_ms: float
    p99_ms: float
    max_ms: float
    over: int  # gaps longer than the `over` of `of`

    @staticmethod
    def of(times, over: float) -> Gaps:
        """Return the statistics of the gaps between consecutive `times`, counting > `over` s."""
        g = np.diff(np.sort(np.asarray(times, dtype=float)))
        if len(g) == 0:
            return Gaps(len(times), math.nan, math.nan, math.nan, 0)
        median, p99 = median_p99(g * 1e3)
        return Gaps(len(times), median, p99, float(g.max() * 1e3), int(np.sum(g > over)))

    def row(self, observer: str) -> str:
        """Return a Markdown table row."""
        return (
            f'| {observer} | {self.count} | {self.median_ms:.1f} | {self.p99_ms:.1f} | '
            f'{self.max_ms:.1f} | {self.over} |'
        )


# ----------------------------------------------------------------------------- observer
def observer_command(out: Path, realtime: int = 0, twist: bool = False) -> list[str]:
    """
    Return the command line of an observer process that saves what it heard to `out`.

    ``realtime`` > 0: SCHED_FIFO at that priority for every thread; ``twist``: it also
    publishes a 50 Hz twist (0.02 m/s along x, its sign flipped each time) so that the filter
    computes real commands.
    """
    args = [sys.executable, '-m', 'benchmarks.harness', '--observe', str(out)]
    if realtime:
        args += ['--realtime', str(realtime)]
    if twist:
        args.append('--twist')
    return args


def observe(out: Path, realtime: int, twist: bool) -> None:
    """Observer process: record joint_states, filter_state and commands until SIGINT."""
    if realtime:  # before rclpy starts its threads, so that they all inherit the policy
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime))
    from geometry_msgs.msg import Twist
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    stopping = []
    signal.signal(signal.SIGINT, lambda *_: stopping.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f'observer_{os.getpid()}')
    states, statuses, commands = [], [], []

    def on_state(msg):
        states.append(
            (time.monotonic(), time.time(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        )

    def on_status(msg):
        statuses.append((time.monotonic(), msg.data[-1] if len(msg.data) else math.nan))

    def on_command(msg):
        commands.append(time.monotonic())

    best_effort = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(JointState, 'joint_states', on_state, best_effort)
    node.create_subscription(Float64MultiArray, FILTER_STATE_TOPIC, on_status, 100)
    node.create_subscription(Float64MultiArray, 'commands', on_command, 100)
    if twist:
        pub = node.create_publisher(Twist, 'cmd_vel', 10)
        sign = [1.0]

        def send():
            sign[0] = -sign[0]
            msg = Twist()
            msg.linear.x = 0.02 * sign[0]
            pub.publish(msg)

        node.create_timer(0.02, send)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stopping:
        executor.spin_once(timeout_sec=0.05)
    np.savez(
        out,
        states=np.array(states).reshape(-1, 3),
        statuses=np.array(statuses).reshape(-1, 2),
        commands=np.array(commands),
    )
    node.destroy_node()
    rclpy.try_shutdown()


def main(argv=None) -> int:
    """Run the observer process (see `observer_command`)."""
    ap = argparse.ArgumentParser(description="The benchmarks' observer process.")
    ap.add_argument('--observe', type=Path, required=True, help='file the recording goes to')
    ap.add_argument('--realtime', type=int, default=0, help='SCHED_FIFO priority (0: none)')
    ap.add_argument('--twist', action='store_true', help='publish a 50 Hz twist too')
    args = ap.parse_args(argv)
    observe(args.observe, args.realtime, args.twist)
    return 0


if __name__ == '__main__':
    sys.exit(main())
