"""
What the filter node reports on ``/diagnostics``: levels, counters, and the message itself.

``/diagnostics`` (diagnostic_msgs/DiagnosticArray) is what rqt_robot_monitor and the
diagnostic aggregator read, once per ``diagnostics_period``; the per-cycle numbers are on
``~/filter_state``. Two entries: the arm's (the worst status of the period, so an ERROR that
lasted one cycle is not lost between two reports, the latest cycle's numbers and the input
counters), then the loop's (the rate the node really achieved, with a WARN below 90 % of
``rate_hz``), so that a busy CPU never hides the state of the arm.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from singular_filter.core.status import STATUS_TABLE

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

#: diagnostic level of each status, from core.status.STATUS_TABLE (the README's table too)
LEVELS = {status: getattr(DiagnosticStatus, level) for status, (level, _) in STATUS_TABLE.items()}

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
    deferred_cycles: int = 0  # ticks that waited for a queued joint state (node paused)
    # trajectory messages that went on from the last one's tail: a cycle too late to be on
    # the curve, or a stop that sent nothing (core.command_output.TrajectoryCommand.resync)
    trajectory_resyncs: int = 0
    core_errors: int = 0
    parameter_updates: int = 0
    parameter_rejections: int = 0

    def as_dict(self) -> dict[str, int]:
        """Return name -> count."""
        return dict(self.__dict__)


#: counters that describe the loop, reported with its rate on the loop's own status entry
LOOP_COUNTERS = ('cycles', 'late_cycles', 'deferred_cycles', 'trajectory_resyncs')


def diagnostic_statuses(
    name: str,
    hardware_id: str,
    latest,
    worst,
    state_fields: Sequence[str],
    counters: Counters,
    settings: Mapping[str, str],
    achieved_rate_hz: float,
    rate_hz: float,
) -> list[DiagnosticStatus]:
    """
    Build the node's two DiagnosticStatus entries: the arm first, then the loop.

    The first, ``<name>: arm``, says what matters to the operator: the worst status of the
    period (singularity, limits, stale or rejected input) and its message, the latest
    cycle's numbers (and ``posture_share``, the posture term's share ‖q̇ₙ‖/‖q̇‖ of the joint
    speed sent), the input counters and ``settings``. The second, ``<name>: loop``,
    carries the loop rate the node achieved, WARN below SLOW_LOOP_FRACTION of ``rate_hz``,
    and the loop counters: an overloaded CPU is worth knowing, but it is not the arm's state.
    ``latest`` and ``worst`` are the last cycle and the worst of the period (objects with
    ``status``, ``message``, ``state`` and ``posture_share``; None before the first cycle);
    ``state_fields`` name the numbers of ``state``.
    """
    arm = DiagnosticStatus(name=f'{name}: arm', hardware_id=hardware_id)
    if latest is None:
        arm.level, arm.message = WARN, 'no cycle yet'
    else:
        arm.level = LEVELS[worst.status]
        arm.message = worst.message
    values = {
        'status': '' if latest is None else latest.status.name,
        'status_code': '' if latest is None else str(int(latest.status)),
    }
    if latest is not None:
        values.update({k: repr(float(x)) for k, x in zip(state_fields, latest.state)})
        # the secondary objective's share of the joint speed (core.posture): here only, not a
        # ~/filter_state field; 0 with the objective off or at rest, NaN if the core did not run
        values['posture_share'] = repr(float(latest.posture_share))
    counts = counters.as_dict()
    values.update({k: str(c) for k, c in counts.items() if k not in LOOP_COUNTERS})
    values.update(settings)
    arm.values = [KeyValue(key=k, value=x) for k, x in values.items()]

    loop = DiagnosticStatus(name=f'{name}: loop', hardware_id=hardware_id, level=OK)
    slow = achieved_rate_hz < SLOW_LOOP_FRACTION * rate_hz
    if math.isnan(achieved_rate_hz):
        loop.message = 'no rate measured yet'
    elif slow:
        loop.level = WARN
        loop.message = (
            f'loop running at {achieved_rate_hz:.0f} Hz of {rate_hz:g} Hz requested '
            '(CPU overloaded?)'
        )
    else:
        loop.message = f'loop running at {achieved_rate_hz:.0f} Hz of {rate_hz:g} Hz requested'
    loop_values = {
        'achieved_rate_hz': repr(float(achieved_rate_hz)),
        'rate_hz': repr(float(rate_hz)),
        **{k: str(counts[k]) for k in LOOP_COUNTERS},
    }
    loop.values = [KeyValue(key=k, value=x) for k, x in loop_values.items()]
    return [arm, loop]


def diagnostic_array(statuses: Sequence[DiagnosticStatus], stamp) -> DiagnosticArray:
    """Wrap the statuses in a DiagnosticArray stamped ``stamp`` (a builtin_interfaces Time)."""
    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = stamp
    return msg
