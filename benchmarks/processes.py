"""
Starting and stopping the nodes of a benchmark as processes of their own.

Each benchmark keeps its nodes on its own ROS domain and on this machine, and may run them
from another source tree (a before/after comparison in one run): that tree goes first on
``PYTHONPATH`` and is the working directory.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys

from singular_filter.ros import dds_profile

REPO = Path(__file__).resolve().parents[1]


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
