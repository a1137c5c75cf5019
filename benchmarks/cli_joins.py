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
LOCALHOST] [--joins 20] [--every 1.5] [--repeats 1]`` (``udp_profile``: ``UDP_PROFILE`` of
``test/cli_looks.py``, where the session is).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys

from benchmarks.harness import test_helper
from singular_filter.ros import dds_profile

# the real-CLI helpers and the session of joins, shared with test_cli_joins.py
ros2_cli = test_helper('ros2_cli')
cli_looks = test_helper('cli_looks')


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--target', nargs='+', choices=cli_looks.TARGETS, default=['launch'])
    choices = [*dds_profile.MODES, cli_looks.UDP_PROFILE]
    ap.add_argument('--dds', nargs='+', choices=choices, default=list(dds_profile.MODES))
    ranges = cli_looks.RANGES
    ap.add_argument('--ranges', nargs='+', choices=ranges, default=list(ranges))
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
                    user = cli_looks.user_env(env, args.domain, discovery_range, logs / tag)
                    r = cli_looks.session(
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
