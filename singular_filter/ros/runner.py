"""
The entry point both nodes share: start, spin until told to stop, shut down cleanly.

Why not ``rclpy.spin`` with rclpy's signal handler: that handler shuts the context down
from inside the signal, while a callback may be running, after which nothing can be
published; the zero command on Ctrl-C would be lost and a timer could raise "context is not
valid". A handler that raises KeyboardInterrupt is no better: Python runs it between any two
bytecodes, also inside rclpy's message take, where pybind11 turns it into a RuntimeError and
a traceback. So SIGINT and SIGTERM only set a flag; the loop checks it between two
``spin_once`` calls, then the node is destroyed (the filter publishes zeros first) and the
context shut down. A second signal (``ros2 launch`` signals the process group, then the
process) only sets the flag again.

Start-up errors are one FATAL log line and exit status 2: a bad configuration
(ConfigError, ModelError), a parameter rclpy itself refuses at declaration (out of range,
wrong type), and a missing or malformed params file (rcl fails to initialise). A node whose
``starting`` attribute is true is still starting (the filter waiting for its URDF on a
topic): an unusable URDF that arrives then is a start-up error too.
"""

from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from singular_filter.core.errors import SingularFilterError
from singular_filter.ros.stop import StopRequest

try:  # the pybind11 module's exception, raised when rcl fails to initialise
    from rclpy._rclpy_pybind11 import RCLError
except ImportError:  # pragma: no cover - other rclpy builds
    RCLError = RuntimeError

#: exceptions at start-up that mean "fix your configuration", not a bug
STARTUP_ERRORS = (SingularFilterError, ParameterException, RCLError)

#: seconds one spin_once may block, so a stop request is acted on within this long
SPIN_TIMEOUT_S = 0.05


def run(
    make_node: Callable[[], Node],
    name: str,
    args=None,
    make_executor: Callable[[Node], Executor] | None = None,
    stop: StopRequest | None = None,
    until: Callable[[Node], bool] | None = None,
) -> int:
    """
    Run the node ``make_node()`` until SIGINT or SIGTERM; return the exit status.

    0 after a clean stop, 2 after a start-up error (logged as one FATAL line naming the
    cause). ``make_executor(node)`` chooses the executor (default SingleThreadedExecutor).
    ``stop`` is a StopRequest installed earlier (:mod:`.entry` installs one before the heavy
    imports, so a Ctrl-C while the process starts is a clean stop too); else one is made.
    ``until(node)`` true ends the run as well (a node that has finished its job).
    """
    own_stop = stop is None
    if own_stop:
        stop = StopRequest()
        stop.install()
    logger = rclpy.logging.get_logger(name)
    node = None
    executor = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        executor = make_executor(node) if make_executor else SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.requested and rclpy.ok() and not (until and until(node)):
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except STARTUP_ERRORS as exc:
        if node is not None and not getattr(node, 'starting', False):
            raise  # after start-up these are bugs: let them show
        logger.fatal(f'cannot start: {_one_line(exc)}')
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # the flag handler stays until the very end: a second signal during the shutdown
        # (launch signals the group and the process) must not interrupt the zero command
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()  # the filter publishes zeros first
        # rclpy's shutdown uninstalls "its" signal handlers even when it installed none,
        # which leaves SIGINT at the OS default: a second Ctrl-C would then kill the process
        # (exit -2) after the clean stop
        if rclpy.ok():
            rclpy.shutdown(uninstall_handlers=False)
        if own_stop:
            stop.restore()
        else:
            stop.install()  # the caller's request stays in force until the process exits
    return 0


def _one_line(exc: BaseException) -> str:
    """Return the exception's message on one line, prefixed by its type for rclpy's own."""
    text = ' '.join(str(exc).split())
    if isinstance(exc, SingularFilterError):
        return text
    return f'{type(exc).__name__}: {text}'


def main_exit(status: int) -> None:
    """Exit with ``status`` unless it is 0 (so that ``main()`` returns normally then)."""
    if status:
        sys.exit(status)
