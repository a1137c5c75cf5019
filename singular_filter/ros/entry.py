"""
The console entry points: the stop request first, then the heavy imports, then the node.

``filter_node``, ``simulator_node`` and ``scripted_teleop`` (``ros2 run singular_filter ...``,
launch files) start
here rather than in the node modules, because importing those loads rclpy and Pinocchio; a
SIGINT in that time is only recorded, and the runner then stops cleanly (exit 0) at once.

Once the node is down, SIGINT and SIGTERM are ignored: Python's finalization resets every
Python-handled signal to the OS default, and tearing down DDS takes tens of milliseconds, so
the second signal of ``ros2 launch`` (group, then process, 20 ms apart in our stress test)
would otherwise kill an already clean process (exit -2; the removed
``benchmarks/shutdown_stress.py``, docs/investigations.md).
"""

from __future__ import annotations

import importlib
import signal

from singular_filter.ros.stop import StopRequest


def _ignore_stop_signals() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def _run(module_name: str, args) -> None:
    """Install the stop request, import the node module, run its ``main``, ignore late signals."""
    stop = StopRequest()
    stop.install()
    try:
        importlib.import_module(f'singular_filter.ros.{module_name}').main(args, stop=stop)
    finally:
        _ignore_stop_signals()


def filter_node(args=None) -> None:
    """Run the filter node (``ros2 run singular_filter filter_node``)."""
    _run('filter_node', args)


def simulator_node(args=None) -> None:
    """Run the joint simulator (``ros2 run singular_filter simulator_node``)."""
    _run('simulator_node', args)


def scripted_teleop(args=None) -> None:
    """Run the scripted teleop (``ros2 run singular_filter scripted_teleop``)."""
    _run('scripted_teleop', args)
