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
wrong type), and a missing or malformed params file (rcl fails to initialise).
"""

from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from singular_filter.core.errors import SingularFilterError

try:  # the pybind11 module's exception, raised when rcl fails to initialise
    from rclpy._rclpy_pybind11 import RCLError
except ImportError:  # pragma: no cover - other rclpy builds
    RCLError = RuntimeError

#: exceptions at start-up that mean "fix your configuration", not a bug
STARTUP_ERRORS = (SingularFilterError, ParameterException, RCLError)

#: seconds one spin_once may block, so a stop request is acted on within this long
SPIN_TIMEOUT_S = 0.05


class StopRequest:
    """A flag that SIGINT / SIGTERM set; installed before the node exists."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        self.requested = True

    def install(self) -> None:
        """
        Install the handler for SIGINT and SIGTERM, remembering the previous ones.

        Both explicitly: a process started in the background by a non-interactive shell
        inherits SIGINT as ignored and would otherwise never stop on Ctrl-C.
        """
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def run(
    make_node: Callable[[], Node],
    name: str,
    args=None,
    make_executor: Callable[[Node], Executor] | None = None,
) -> int:
    """
    Run the node ``make_node()`` until SIGINT or SIGTERM; return the exit status.

    0 after a clean stop, 2 after a start-up error (logged as one FATAL line naming the
    cause). ``make_executor(node)`` chooses the executor (default SingleThreadedExecutor).
    """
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
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except STARTUP_ERRORS as exc:
        if node is not None:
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
        rclpy.try_shutdown()
        stop.restore()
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
