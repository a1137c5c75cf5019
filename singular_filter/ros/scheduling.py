"""
Real-time scheduling of the node's process: the ``thread_priority`` parameter.

At normal priority beside busy processes, the filter's timer runs late, and the zeros of a
real joint-state stop go out 112-166 ms after the last state instead of the timeout plus two
cycles (108 ms); at SCHED_FIFO they take 103.8-104.7 ms (``benchmarks/watchdog_load.py``,
README "Joint-state watchdog under load"). ros2_control's controller manager raises its
thread the same way (its ``thread_priority``, 50).

Every thread of the process is raised, the DDS threads included: a publish or a received
state handled by a thread at normal priority would bring the delay back.
"""

from __future__ import annotations

import os


def raise_to_fifo(priority: int) -> tuple[int, str | None]:
    """
    Put every thread of this process under SCHED_FIFO ``priority`` (1-99).

    Returns (threads raised, None) or (threads raised before the refusal, the reason). A
    thread that ended meanwhile is skipped.
    """
    if not hasattr(os, 'sched_setscheduler'):
        return 0, 'this platform has no sched_setscheduler'
    param = os.sched_param(priority)
    raised = 0
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:
            continue
        except PermissionError:
            return raised, (
                f'not permitted: SCHED_FIFO {priority} needs CAP_SYS_NICE or an rtprio limit '
                f'of at least {priority} (ulimit -r; /etc/security/limits.conf)'
            )
        except OSError as exc:
            return raised, f'{type(exc).__name__}: {exc}'
        raised += 1
    return raised, None


def back_to_normal() -> None:
    """Put every thread of this process back under normal scheduling (SCHED_OTHER)."""
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass  # ended meanwhile, or already normal


def _threads() -> list[int]:
    """Return the ids of this process's threads (0, this thread, where /proc is missing)."""
    try:
        return [int(t) for t in os.listdir('/proc/self/task')]
    except OSError:
        return [0]
