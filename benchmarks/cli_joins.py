"""
Looking must not stop the arm: JOINT_STATE_STALE cycles while the real ros2 CLI joins and leaves.

A user watches the running arm from other shells: ``ros2 topic echo --once /joint_states``
started ``--joins`` times, one every ``--every`` s, with a ``ros2 node list`` and a
``ros2 param get`` at every fifth, each process on Fast DDS's defaults in the user's discovery
range. Beside them run, on a ROS domain of their own, either ``ros2 launch singular_filter
sim.launch.py dds:=MODE`` (``--target launch``; ``auto`` is what the launch file does without
the argument) or the demo with ``--dds MODE`` (``--target demo``, whose graph is
localhost-only whatever the user's range), for each ``--ranges`` discovery range of the user.

Counted by an rclpy participant on Fast DDS's defaults (which also publishes a twist, as a
teleop there would): the filter's JOINT_STATE_STALE cycles on ``~/filter_state`` from the
first join until the last CLI process has ended (nothing stops the simulator: each is a stop a
look caused), and how many CLI calls got their answer.

Needs the real ``ros2`` (ros2-tools or a ROS 2 installation) and colcon: the package is built
into ``--logs``/ws once, as a user's workspace. ``python -m benchmarks.cli_joins [--target
launch demo] [--dds auto fastdds_defaults udp udp_loopback udp_profile] [--ranges SUBNET
LOCALHOST] [--joins 20] [--every 1.5] [--repeats 1]`` (``udp_profile``: `UDP_PROFILE`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import os
from pathlib import Path
import sys
import time

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))  # the real-CLI helpers, shared with the tests

import ros2_cli  # noqa: E402
from ros2_cli import Background, wait_until  # noqa: E402
from singular_filter.core.status import FILTER_STATE_FIELDS, Status  # noqa: E402
from singular_filter.ros import dds_profile  # noqa: E402

TARGETS = ('launch', 'demo')
#: a candidate measured beside `dds_profile.MODES` (launch only): an XML profile with UDPv4
#: on every interface and no built-in transports, the alternative to
#: FASTDDS_BUILTIN_TRANSPORTS=UDPv4 (``udp``) for keeping remote discovery
UDP_PROFILE = 'udp_profile'
UDP_PROFILE_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_all</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_all" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>udp_all</transport_id>
      </userTransports>
    </rtps>
  </participant>
</profiles>
"""
RANGES = ('SUBNET', 'LOCALHOST')
STATUS = FILTER_STATE_FIELDS.index('status_code')
QDOT_NORM = FILTER_STATE_FIELDS.index('qdot_norm')
STATE_TOPIC = '/singular_filter/filter_state'
_FAST_DDS_SETTINGS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_BUILTIN_TRANSPORTS')
_ANSWER = 30.0  # s a CLI call may take on a loaded machine


@dataclass
class Looked:
    """What one session of joins measured."""

    joins: int  # CLI processes started
    answered: int  # of them, those that got their answer
    stale: int  # JOINT_STATE_STALE cycles from the first join to the end of the last
    cycles: int  # filter_state messages over the same time
    moving: int  # of them, cycles that sent a non-zero command
    window: float  # s
    silent_seconds: int  # whole seconds of the window in which no cycle was heard


def user_env(base: dict[str, str], domain: int, discovery_range: str, logs: Path) -> dict:
    """Return ``base`` as a user's shell on ``domain``: Fast DDS's defaults in that range."""
    env = ros2_cli.ros_environment(base, domain, logs / 'ros_log')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range
    for name in _FAST_DDS_SETTINGS:
        env.pop(name, None)
    return env


def cli_calls(joins: int) -> list[list[list[str]]]:
    """Return, per join, the CLI commands started then: an echo, and at every fifth two more."""
    calls = []
    for i in range(joins):
        now = [['ros2', 'topic', 'echo', '--once', '/joint_states']]
        if i % 5 == 2:
            now.append(['ros2', 'node', 'list'])  # through the daemon, as a user runs it
        if i % 5 == 4:
            now.append(['ros2', 'param', 'get', '/singular_filter', 'rate_hz'])
        calls.append(now)
    return calls


def _answered(args: list[str], code: int | None, output: str) -> bool:
    if code != 0:
        return False
    if args[1] == 'topic':
        return 'position:' in output
    if args[1] == 'node':
        return '/singular_filter' in output.split()
    return 'value is' in output


def look(env: dict, joins: int, every: float, logs: Path) -> tuple[int, int]:
    """Start the calls of `cli_calls`, a slot every ``every`` s; return (started, answered)."""
    running = []
    for i, slot in enumerate(cli_calls(joins)):
        for j, args in enumerate(slot):
            running.append(Background(args, env, logs / f'cli_{i}_{j}.log'))
        time.sleep(every)
    answered = 0
    for call in running:
        code = call.wait(_ANSWER)
        answered += _answered(call.args, code, call.output())
        call.kill()
    return len(running), answered


class StaleCount:
    """An rclpy participant on Fast DDS's defaults counting the filter's statuses."""

    def __init__(self, domain: int, discovery_range: str, teleop: bool) -> None:
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Float64MultiArray

        saved = {k: os.environ.pop(k, None) for k in _FAST_DDS_SETTINGS}
        saved['ROS_AUTOMATIC_DISCOVERY_RANGE'] = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery_range  # read by rclpy.init
        try:
            self.observer = ros2_cli.Observer(domain)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self.states = self.observer.record(Float64MultiArray, STATE_TOPIC)
        if teleop:  # a slow twist, as a teleop on Fast DDS's defaults sends
            twist = Twist()
            twist.linear.y = 0.005  # 0.2 m in a session: far from the reach
            self.observer.publish_periodically(Twist, '/cmd_vel', 0.05).msg = twist

    def between(self, t0: float, t1: float) -> tuple[int, int, int, int]:
        """
        Return the JOINT_STATE_STALE, all and moving cycles heard from ``t0`` to ``t1``.

        And the whole seconds of that time without any cycle heard: a stale cycle that was
        never published (the filter itself stuck) would not be counted.
        """
        heard = [(t, m) for t, m in list(self.states) if t0 <= t <= t1]
        inside = [m for _, m in heard]
        stale = sum(int(m.data[STATUS]) == Status.JOINT_STATE_STALE for m in inside)
        moving = sum(m.data[QDOT_NORM] > 0.0 for m in inside)  # NaN (not solved) is not
        seconds = {int(t - t0) for t, _ in heard}
        silent = sum(k not in seconds for k in range(int(t1 - t0)))
        return stale, len(inside), moving, silent

    def close(self) -> None:
        """Shut the participant down."""
        self.observer.close()


def session(
    target: str, mode: str | None, env: dict, domain: int, joins: int, every: float, logs: Path
) -> Looked:
    """
    Run ``target`` on transport ``mode``, look at it with the CLI; return what happened.

    ``mode`` None: no transport argument, the launch file's or the demo's default.
    """
    logs.mkdir(parents=True, exist_ok=True)
    counter = StaleCount(domain, env['ROS_AUTOMATIC_DISCOVERY_RANGE'], teleop=target == 'launch')
    nodes_env = env
    if mode == UDP_PROFILE:  # the nodes only; the CLI keeps Fast DDS's defaults
        profile = logs / 'fastdds_udp_all.xml'
        profile.write_text(UDP_PROFILE_XML)
        nodes_env = dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
        mode = dds_profile.FASTDDS_DEFAULTS
    if target == 'launch':
        args = ['ros2', 'launch', 'singular_filter', 'sim.launch.py']
        args += [f'dds:={mode}'] if mode else []
    else:  # the script played slowly enough to last the joins and the start-up
        speedup = max(0.1, 10.0 / (joins * every + 15.0))
        args = [sys.executable, '-m', 'singular_filter.tools.demo', '--no-plot']
        args += ['--domain-id', str(domain), '--speedup', f'{speedup:.3f}']
        args += ['--output', str(logs / 'demo.png')] + (['--dds', mode] if mode else [])
    nodes = Background(args, nodes_env, logs / f'{target}.log', cwd=logs)
    try:
        up = wait_until(lambda: len(counter.states) > 50, 60.0)
        assert up, f'no filter_state from {target}:\n{nodes.output()}'
        time.sleep(2.0)  # the start-up's own joins (the counter, the demo's teleop) settle
        t0 = time.monotonic()
        started, answered = look(env, joins, every, logs)
        t1 = time.monotonic()
        stale, cycles, moving, silent = counter.between(t0, t1)
        assert nodes.running(), f'{target} ended during the joins:\n{nodes.output()}'
    finally:
        nodes.interrupt(30.0)
        nodes.kill()
        counter.close()
        ros2_cli.run(['ros2', 'daemon', 'stop'], env, 30.0)  # the node list's daemon
    return Looked(started, answered, stale, cycles, moving, t1 - t0, silent)


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--target', nargs='+', choices=TARGETS, default=['launch'])
    choices = [*dds_profile.MODES, UDP_PROFILE]
    ap.add_argument('--dds', nargs='+', choices=choices, default=list(dds_profile.MODES))
    ap.add_argument('--ranges', nargs='+', choices=RANGES, default=list(RANGES))
    ap.add_argument('--joins', type=int, default=20)
    ap.add_argument('--every', type=float, default=1.5)
    ap.add_argument('--repeats', type=int, default=1)
    ap.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '67')))
    ap.add_argument('--logs', type=Path, default=Path('results/bench/cli_joins'))
    args = ap.parse_args(argv)
    logs = args.logs.resolve()
    ros2_cli.use_ros2_tools_of(sys.prefix)
    env = ros2_cli.build_overlay(logs / 'ws', dict(os.environ))
    print(
        '| target | user range | dds | run | CLI calls answered | JOINT_STATE_STALE cycles | '
        'filter cycles | window s |'
    )
    print('|---|---|---|---:|---:|---:|---:|---:|')
    for run in range(args.repeats):
        for target in args.target:
            for discovery_range in args.ranges:
                for mode in args.dds:
                    tag = f'{target}_{discovery_range}_{mode}_{run}'
                    user = user_env(env, args.domain, discovery_range, logs / tag)
                    r = session(
                        target, mode, user, args.domain, args.joins, args.every, logs / tag
                    )
                    print(
                        f'| {target} | {discovery_range} | {mode} | {run + 1} | '
                        f'{r.answered}/{r.joins} | {r.stale} | {r.cycles} | {r.window:.1f} |',
                        flush=True,
                    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
