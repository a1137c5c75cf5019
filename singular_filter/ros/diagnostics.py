"""
What the filter node reports on ``/diagnostics``: levels, counters, and the message itself.

``/diagnostics`` (diagnostic_msgs/DiagnosticArray) is what rqt_robot_monitor and the
diagnostic aggregator read, once per ``diagnostics_period``; the per-cycle numbers are on
``~/filter_state``. The report carries the worst status of the period (an ERROR that lasted
one cycle is not lost between two reports), the latest cycle's numbers, the event counters
and the loop rate the node really achieved, with a WARN below 90 % of ``rate_hz``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from singular_filter.core.status import Status

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

#: diagnostic level of each status. An idle operator (COMMAND_STALE) is normal operation,
#: damping near a singularity is worth a look, losing the joint state is an error.
LEVELS = {
    Status.NO_WARNING: OK,
    Status.VELOCITY_LIMITED: OK,
    Status.COMMAND_STALE: OK,
    Status.DECELERATE_FOR_APPROACHING_SINGULARITY: WARN,
    Status.HALT_FOR_SINGULARITY: WARN,
    Status.DECELERATE_FOR_LEAVING_SINGULARITY: WARN,
    Status.JOINT_BOUND: WARN,
    Status.INPUT_REJECTED: WARN,
    Status.WAITING_FOR_JOINT_STATE: WARN,
    Status.JOINT_STATE_STALE: ERROR,
    Status.NON_FINITE_OUTPUT: ERROR,
}

#: below this fraction of rate_hz the loop is reported as overloaded
SLOW_LOOP_FRACTION = 0.9


@dataclass
class Counters:
    """Event counts since start-up, reported on /diagnostics."""

    cycles: int = 0
    late_cycles: int = 0  # cycles that started more than 1.5 periods after the previous one
    twist_received: int = 0
    twist_rejected: int = 0
    unknown_frame: int = 0
    stamp_rejected: int = 0
    joint_state_received: int = 0
    joint_state_rejected: int = 0
    stale_command_cycles: int = 0
    stale_joint_state_cycles: int = 0
    core_errors: int = 0
    parameter_updates: int = 0
    parameter_rejections: int = 0

    def as_dict(self) -> dict[str, int]:
        """Return name -> count."""
        return dict(self.__dict__)


def diagnostic_status(
    name: str,
    hardware_id: str,
    latest,
    worst,
    state_fields: Sequence[str],
    counters: Counters,
    settings: Mapping[str, str],
    achieved_rate_hz: float,
    rate_hz: float,
) -> DiagnosticStatus:
    """
    Build the node's DiagnosticStatus.

    ``latest`` and ``worst`` are the last cycle and the worst of the period (objects with
    ``status``, ``message`` and ``state``; None before the first cycle); ``state_fields`` name
    the numbers of ``state``; ``settings`` are extra key/values (formulation, rate).
    """
    status = DiagnosticStatus(name=name, hardware_id=hardware_id)
    if latest is None:
        status.level, status.message = WARN, 'no cycle yet'
    else:
        status.level = LEVELS[worst.status]
        status.message = worst.message
    values = {
        'status': '' if latest is None else latest.status.name,
        'status_code': '' if latest is None else str(int(latest.status)),
    }
    if latest is not None:
        values.update({k: repr(float(x)) for k, x in zip(state_fields, latest.state)})
    values.update({k: str(c) for k, c in counters.as_dict().items()})
    values.update(settings)
    values['achieved_rate_hz'] = repr(float(achieved_rate_hz))
    slow = achieved_rate_hz < SLOW_LOOP_FRACTION * rate_hz
    if latest is not None and status.level == OK and slow and not math.isnan(achieved_rate_hz):
        status.level = WARN
        status.message = (
            f'loop running at {achieved_rate_hz:.0f} Hz of {rate_hz:g} Hz requested '
            '(CPU overloaded?)'
        )
    status.values = [KeyValue(key=k, value=x) for k, x in values.items()]
    return status


def diagnostic_array(status: DiagnosticStatus, stamp) -> DiagnosticArray:
    """Wrap one status in a DiagnosticArray stamped ``stamp`` (a builtin_interfaces Time)."""
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg
