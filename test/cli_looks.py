"""
Looking at the running arm with the real ros2 CLI: one session of joins, and what it cost.

A user watches the arm from other shells: ``ros2 topic echo --once /joint_states`` started
``joins`` times, one every ``every`` s, with a ``ros2 node list`` and a ``ros2 param get`` at
every fifth, each on Fast DDS's defaults in the user's discovery range, while the launch or
the demo runs. An rclpy participant on Fast DDS's defaults counts the filter's
JOINT_STATE_STALE cycles meanwhile. ``test_cli_joins.py`` requires none for the package's
defaults; ``benchmarks/cli_joins.py`` measures every transport with it.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import sys
import time

import ros2_cli
from ros2_cli import Background, wait_until
from singular_filter.core.status import FILTER_STATE_FIELDS, Status
from singular_filter.ros import dds_profile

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
