"""
The DDS transport the package's launchers give their nodes, as environment variables.

Fast DDS 2.14 (ROS 2 Jazzy's default RMW) makes a running node's publishes wait in its
shared-memory transport in two cases: while it opens the port of a participant that is
starting (a ``ros2`` command, ``ros2 topic echo``, a teleop: the simulator went 0.33 s
without a joint state, and the filter rightly sent zeros), and while a subscriber is frozen
holding its port's mutex (the filter: no commands, zeros included, while another subscriber
of ``commands`` was frozen). UDP has neither. The removed ``benchmarks/dds_stalls.py``
(docs/investigations.md) and ``benchmarks/cli_joins.py`` measured them; README, "DDS
transport".

The choices (`MODES`), used by both launch files' ``dds`` argument, the demo's ``--dds`` and
the benchmarks:

- ``auto`` (the launchers' default): no shared memory, within the discovery range the user
  set. Under the default range (SUBNET, or SYSTEM_DEFAULT) ``udp``, which still reaches other
  machines; under LOCALHOST (or the deprecated ``ROS_LOCALHOST_ONLY=1``) ``udp_loopback``,
  because there rmw_fastrtps configures shared memory itself whatever a profile or
  ``FASTDDS_BUILTIN_TRANSPORTS`` says, and the loopback profile keeps the user's intent
  (this machine only); under OFF nothing.
- ``udp``: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, Fast DDS's UDP on every interface.
- ``udp_loopback``: ``config/fastdds_udp_loopback.xml``, UDP on 127.0.0.1 only, with the
  range switched to SYSTEM_DEFAULT (the only way to keep shared memory out on this machine).
- ``fastdds_defaults``: the environment as it is (Fast DDS: shared memory and UDP).

Whatever the choice, the user's own settings win and the environment is left as it is: an
RMW other than rmw_fastrtps_cpp, ``FASTRTPS_DEFAULT_PROFILES_FILE``,
``FASTDDS_BUILTIN_TRANSPORTS``, a ``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory
(Fast DDS loads it from there), and ``ROS_STATIC_PEERS`` under LOCALHOST (the loopback profile
would drop the peers). ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp`` itself (ros2-tools' env.sh and
many setups export it) names the default RMW, not a transport, so it does not count.
"""

from __future__ import annotations

import os
from pathlib import Path

from singular_filter.config_files import config_file

PROFILE = 'fastdds_udp_loopback.xml'
#: the file Fast DDS 2.x loads from the working directory when no profile file is named
CWD_PROFILE = 'DEFAULT_FASTRTPS_PROFILES.xml'
AUTO = 'auto'
UDP = 'udp'
UDP_LOOPBACK = 'udp_loopback'
FASTDDS_DEFAULTS = 'fastdds_defaults'
#: the transport choices, the launchers' default first
MODES = (AUTO, UDP, UDP_LOOPBACK, FASTDDS_DEFAULTS)
#: the launch files' ``dds`` argument
DESCRIPTION = (
    'DDS transport of the nodes. auto: no shared memory (whose stalls README "DDS transport" '
    'measures) in your discovery range: UDP on every interface, or on the loopback only '
    'under LOCALHOST; udp: FASTDDS_BUILTIN_TRANSPORTS=UDPv4; udp_loopback: '
    'config/fastdds_udp_loopback.xml; fastdds_defaults: your environment as it is. Your own '
    'RMW_IMPLEMENTATION, FASTRTPS_DEFAULT_PROFILES_FILE, FASTDDS_BUILTIN_TRANSPORTS or '
    'DEFAULT_FASTRTPS_PROFILES.xml always win.'
)
_RMW = 'rmw_fastrtps_cpp'


def profile_path() -> Path | None:
    """Return the installed or checked-out profile file, or None if neither is there."""
    return config_file(PROFILE)


def localhost_only(env: dict[str, str]) -> bool:
    """Return whether ``env`` confines discovery to this machine (as rcl reads it)."""
    if env.get('ROS_LOCALHOST_ONLY') == '1':  # deprecated, but rcl still honours it first
        return True
    return env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'


def users_own_setting(env: dict[str, str], cwd: str | os.PathLike) -> str | None:
    """Return the user's own DDS setting found in ``env`` and ``cwd`` (what wins), or None."""
    rmw = env.get('RMW_IMPLEMENTATION') or _RMW
    if rmw != _RMW:
        return f'RMW_IMPLEMENTATION={rmw}'
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_BUILTIN_TRANSPORTS'):
        if env.get(name):
            return f'{name}={env[name]}'
    if (Path(cwd) / CWD_PROFILE).is_file():
        return f'{CWD_PROFILE} in {cwd}'
    if localhost_only(env) and env.get('ROS_STATIC_PEERS'):
        return f'ROS_STATIC_PEERS={env["ROS_STATIC_PEERS"]} under LOCALHOST'
    return None


def udp_environment(env: dict[str, str]) -> tuple[dict[str, str], str]:
    """Return ``env`` with Fast DDS's built-in transports cut down to UDPv4, and what it is."""
    out = dict(env, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    if localhost_only(env):
        return out, 'UDPv4 asked for, but under LOCALHOST rmw_fastrtps adds shared memory back'
    return out, 'UDP on every interface, no shared memory (FASTDDS_BUILTIN_TRANSPORTS=UDPv4)'


def udp_loopback_environment(env: dict[str, str]) -> tuple[dict[str, str], str]:
    """Return ``env`` set to run Fast DDS over UDP on the loopback only, and what it is."""
    path = profile_path()
    if path is None:
        return env, f'Fast DDS defaults ({PROFILE} not found)'
    out = dict(env)
    # LOCALHOST makes rmw_fastrtps configure shared memory itself, over any profile; the
    # profile keeps discovery on this machine instead
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    if out.get('ROS_LOCALHOST_ONLY') == '1':
        out['ROS_LOCALHOST_ONLY'] = '0'  # else rcl ignores the range and goes LOCALHOST
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(path)
    return out, f'UDP on the loopback only, no shared memory ({path})'


def environment(
    mode: str, env: dict[str, str], cwd: str | os.PathLike | None = None
) -> tuple[dict[str, str], str]:
    """
    Return ``env`` for transport ``mode`` (one of `MODES`) in working directory ``cwd``.

    Also returns what the transport is, for a log line. ``cwd`` (default: this process's) is
    where the nodes will run, for its ``DEFAULT_FASTRTPS_PROFILES.xml``.
    """
    if mode not in MODES:
        raise ValueError(f'DDS transport {mode!r} is not one of {MODES}')
    if mode == FASTDDS_DEFAULTS:
        return env, 'Fast DDS defaults (shared memory and UDP)'
    own = users_own_setting(env, os.getcwd() if cwd is None else cwd)
    if own is not None:
        return env, f'your own DDS settings ({own})'
    if mode == AUTO:
        if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'OFF' and not localhost_only(env):
            return env, 'discovery OFF: the environment as it is'
        mode = UDP_LOOPBACK if localhost_only(env) else UDP
    if mode == UDP:
        return udp_environment(env)
    return udp_loopback_environment(env)


def changes(mode: str, env: dict[str, str], cwd: str | os.PathLike | None = None):
    """Return the variables ``mode`` sets or changes in ``env`` (additional_env), and what."""
    out, what = environment(mode, env, cwd)
    return {k: v for k, v in out.items() if env.get(k) != v}, what


def apply_to_this_process(mode: str) -> str:
    """Set this process's environment for transport ``mode`` (before rclpy.init)."""
    env, what = environment(mode, dict(os.environ))
    os.environ.update(env)
    return what
