"""
The Fast DDS profile without shared memory that the demo runs with, and its environment.

Fast DDS 2.14 (ROS 2 Jazzy's default RMW) makes a running node's publishes wait in its
shared-memory transport in two cases: while it opens the port of a participant that is
starting (the demo's simulator: 0.33 s without a joint state while a new participant's
port was opened, and the filter rightly sent zeros), and while a subscriber is frozen
holding its port's mutex (the filter: no commands, zeros included, while another subscriber
of ``commands`` was frozen). ``config/fastdds_udp_loopback.xml`` says more;
``benchmarks/dds_stalls.py`` measures both. UDP on the loopback has neither.
"""

from __future__ import annotations

import os
from pathlib import Path

PROFILE = 'fastdds_udp_loopback.xml'
#: the transport choices of the demo and the benchmarks (and of sim.launch.py's ``dds``)
UDP_LOOPBACK = 'udp_loopback'
DEFAULT = 'default'
MODES = (UDP_LOOPBACK, DEFAULT)
_PACKAGE = 'singular_filter'


def profile_path() -> Path | None:
    """
    Return the installed or checked-out profile file, or None if neither is there.

    A colcon install puts it in ``<prefix>/share/singular_filter/config``; a source checkout
    (editable install) has it in ``config/`` beside the package.
    """
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config' / PROFILE]
    candidates += [p / 'share' / _PACKAGE / 'config' / PROFILE for p in here.parents]
    return next((c for c in candidates if c.is_file()), None)


def udp_loopback_environment(env: dict[str, str]) -> tuple[dict[str, str], str]:
    """
    Return ``env`` set to run Fast DDS over UDP on the loopback only, and what was done.

    Leaves ``env`` as it is when it names another RMW or its own Fast DDS profile file (the
    user's configuration wins), or when the profile file cannot be found.
    """
    rmw = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if rmw != 'rmw_fastrtps_cpp':
        return env, f'RMW_IMPLEMENTATION={rmw}: its own transport settings'
    if env.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        return env, f'the Fast DDS profile {env["FASTRTPS_DEFAULT_PROFILES_FILE"]} given'
    path = profile_path()
    if path is None:
        return env, f'Fast DDS defaults ({PROFILE} not found)'
    out = dict(env)
    # LOCALHOST makes rmw_fastrtps configure shared memory itself, over any profile
    out['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    out['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(path)
    return out, f'UDP on the loopback only ({path})'


def environment(mode: str, env: dict[str, str]) -> tuple[dict[str, str], str]:
    """Return ``env`` for transport ``mode`` (one of `MODES`), and what it is."""
    if mode == UDP_LOOPBACK:
        return udp_loopback_environment(env)
    if mode != DEFAULT:
        raise ValueError(f'DDS transport {mode!r} is not one of {MODES}')
    return env, 'Fast DDS defaults (shared memory and UDP)'


def apply_to_this_process(mode: str) -> str:
    """Set this process's environment for transport ``mode`` (before rclpy.init)."""
    env, what = environment(mode, dict(os.environ))
    os.environ.update(env)
    return what
