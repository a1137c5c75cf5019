"""
The stop request both nodes obey: SIGINT and SIGTERM set a flag, nothing else.

Standard library only, so that :mod:`.entry` can install it before importing rclpy,
Pinocchio and the nodes (a few seconds on a loaded machine), during which a Ctrl-C would
otherwise end in a KeyboardInterrupt traceback from some import.
"""

from __future__ import annotations

import signal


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
