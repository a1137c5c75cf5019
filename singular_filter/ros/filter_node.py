"""
ROS 2 node ``singular_filter``: teleop twists in, joint velocity commands out.

A thin translation between messages and the core (:class:`~singular_filter.core.controller.
TeleopController`): the callbacks only validate an input and store it with its arrival time;
a timer at ``rate_hz`` does the work.

Two clocks, each for what it can do (:mod:`singular_filter.core.clock_watch`): the cycle and
diagnostics timers, the arrival times of inputs and every timeout run on *steady* time, which
cannot stop or jump; header stamps (``cmd_vel_stamped``, the ``/diagnostics`` stamp) are on
the *ROS* clock (``use_sim_time``). So sim time with no ``/clock``, a paused or dead clock, or
a clock that jumps back (also ``ros2 param set ... use_sim_time true`` at runtime, which rclpy
applies) cannot stall the loop: each cycle judges the ROS clock, and while it has not started
or has stood still for ``clock_timeout`` the command is zero, status INPUT_REJECTED with the
clock named, a throttled warning in the log; a jump back drops the stored command.

Topics (names relative, so a namespace or a remap moves them):

=========================  ==================================  =====  ==========================
name                       type                                dir.   rate
=========================  ==================================  =====  ==========================
``cmd_vel``                geometry_msgs/Twist (base frame)    in     as published
``cmd_vel_stamped``        geometry_msgs/TwistStamped          in     as published
``joint_states``           sensor_msgs/JointState              in     as published
``robot_description``      std_msgs/String (transient local)   in     once, if no model given
``commands``               std_msgs/Float64MultiArray          out    every cycle (rate_hz)
``~/filter_state``         std_msgs/Float64MultiArray          out    every cycle (rate_hz)
``/diagnostics``           diagnostic_msgs/DiagnosticArray     out    every diagnostics_period
=========================  ==================================  =====  ==========================

Every cycle: no joint state yet, or none for ``joint_state_timeout`` of this node running
(:mod:`singular_filter.core.watchdog`: time the node was not scheduled does not count; a
late cycle waits once for the state queued meanwhile) -> zero command (status
WAITING_FOR_JOINT_STATE / JOINT_STATE_STALE); a command older than
``command_timeout`` or the last command rejected -> the solver runs on a zero twist, which
gives exactly zero joint speeds (status COMMAND_STALE / INPUT_REJECTED); no subscriber of the
command topic that has acknowledged the stream -> the same, status WAITING_FOR_DRIVER (a
driver still joining is resent the messages it missed at once, so they must all be rest:
:mod:`singular_filter.ros.command_link`); otherwise the core's output. ``commands`` holds
one entry per joint in ``joint_names`` order, for a ros2_control JointGroupVelocityController
(remap ``commands:=/<controller>/commands``). That controller holds its last value forever, so
this node also publishes zeros when it shuts down.

Inputs are subscribed best-effort: such a subscription matches reliable *and* best-effort
publishers (teleop_twist_keyboard has used both), and a lost message costs at most one
``command_timeout``. With ``teleop_twist_keyboard --ros-args -p stamped:=true`` remap its
``cmd_vel:=cmd_vel_stamped``.

``~/filter_state`` layout (``layout.dim[0].label`` lists it as ``name[units]``,
:data:`~singular_filter.core.status.FILTER_STATE_LABEL`): sigma_min (the solver's estimate for
the arm's task Jacobian, angular rows times L), lambda, alpha, sigma_eff [all m/rad, task
units], tracking_error [1, eq. 37 of the speeds sent against the command scaled as they
were: direction and shape, not speed] and qdot_norm [rad/s] of the command actually sent
(after position blocking and velocity scaling), velocity_scale [1], limit_damping [1, the
largest share of a singular direction's command component that the joint limits took out
before any uniform scaling: core.limit_fit], status_code (of
:class:`~singular_filter.core.status.Status`). The numbers are NaN in a cycle where the solver
did not run (no or stale joint state, a numerical failure).

The robot: the ``robot_description`` parameter, else ``robot_model``, else the URDF on the
``robot_description`` topic (:mod:`singular_filter.ros.description_topic`): with neither
parameter the node waits for it, publishing no command, refusing its own parameters and
saying so in the log and on ``/diagnostics``; it never runs on a model it was not given.

After a stale joint state the core's singular-vector estimate is reset (the arm may have
moved meanwhile), so the first cycle afterwards starts from an exact SVD.
"""

from __future__ import annotations

import array
from functools import partial
import math
import time
from typing import Callable, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from singular_filter.core.clock_watch import ClockState, ClockWatch
from singular_filter.core.command_output import OutputLimits
from singular_filter.core.command_stream import CommandStream
from singular_filter.core.controller import ControlOutput
from singular_filter.core.errors import ConfigError, InputError, SingularFilterError
from singular_filter.core.limits import never_scaled_task_speed
from singular_filter.core.status import (
    describe,
    FILTER_STATE_FIELDS,
    FILTER_STATE_LABEL,
    SINGULARITY_STATUSES,
    Status,
)
from singular_filter.core.validation import (
    check_stamp,
    check_twist,
    JointStateMapper,
    resolve_frame,
)
from singular_filter.core.watchdog import Freshness, JointStateWatchdog
from singular_filter.ros import (
    filter_config,
    filter_params,
    graph_joins,
    output_params,
    scheduling,
    stream_config,
)
from singular_filter.ros.command_link import CommandLink
from singular_filter.ros.command_output import CommandOutput
from singular_filter.ros.declare import (
    coerce_integers,
    declare_checked,
    declare_derived,
    plain,
)
from singular_filter.ros.description_topic import DescriptionWaiter
from singular_filter.ros.diagnostics import (
    Counters,
    diagnostic_array,
    diagnostic_statuses,
    LEVELS,
)
from singular_filter.ros.param_requests import RequestScope
from singular_filter.ros.param_schema import coerce
from singular_filter.ros.robot_params import load_kinematics, model_source
from singular_filter.ros.runner import main_exit, run
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool

NODE_NAME = 'singular_filter'


_THROTTLE_S = 2.0  # seconds between repeats of one warning


class _Joint(NamedTuple):
    q: np.ndarray
    time: float  # arrival, steady time [s]


class _Command(NamedTuple):
    twist: np.ndarray  # (6,) [v m/s; w rad/s] as received (before twist_scale)
    frame: str  # "base" or "tip"
    time: float  # arrival (or stamp, if earlier), steady time [s]
    rejected: str  # reason if this message was rejected (twist is then zero), else ""


class Tick(NamedTuple):
    """
    What one cycle published: the command, the status and the core's numbers (NaN = none).

    ``text`` is the readable line or a function that builds it: most cycles' text is never
    read (diagnostics report one cycle per period), so it is built only for :attr:`message`.
    """

    qdot: np.ndarray
    status: Status
    text: str | Callable[[], str]
    state: tuple[float, ...]  # FILTER_STATE_FIELDS without status
    stop: bool = False  # a stop: the command brakes to rest (or stops at once, see _shape)
    core: ControlOutput | None = None  # the core's output, None where it did not run

    @property
    def posture_share(self) -> float:
        """Return the posture term's share of the joint speed sent (NaN: no core cycle)."""
        return math.nan if self.core is None else self.core.posture_share

    @property
    def message(self) -> str:
        """Return the readable line."""
        return self.text() if callable(self.text) else self.text


#: the core's figures of a cycle: FILTER_STATE_FIELDS without the stream's two and the status
_NAN_STATE = (math.nan,) * (len(FILTER_STATE_FIELDS) - 3)


def _stop(status: Status, text: str) -> Tick:
    """Return a stop cycle: no figures, the command brakes to rest (FilterNode._shape)."""
    return Tick(_NO_MOTION, status, text, _NAN_STATE, stop=True)


_NO_MOTION = np.zeros(0)
_ZERO_TWIST = np.zeros(6)
_ZERO_TWIST.setflags(write=False)


class FilterNode(Node):
    """
    The filter node.

    ``node_kwargs`` go to ``rclpy.node.Node`` (e.g. ``context=``, ``parameter_overrides=``).
    Raises ConfigError / ModelError on a bad configuration.
    """

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        #: True until the model is loaded: a ModelError / ConfigError until then (also from a
        #: URDF arriving on the topic) is a start-up error (runner.py: one FATAL line, exit 2)
        self.starting = True
        self._waiter = None
        try:
            self.counters = Counters()
            self.values = declare_checked(self, filter_params.SPECS, filter_config.validate)
            self._normalise_task_axes(self.values)
            if model_source(self.values).strip():
                self._setup(load_kinematics(self.values))
            else:  # nothing named: never guess a model, wait for the one ROS publishes
                self._wait_for_description()
        except BaseException:
            super().destroy_node()
            raise

    # ------------------------------------------------------------------ set-up
    def _wait_for_description(self) -> None:
        """Refuse our parameters and send nothing until a URDF arrives on the topic."""
        self._waiter = DescriptionWaiter(
            self, self._on_description, self.values['diagnostics_period']
        )
        self.add_on_set_parameters_callback(self._not_yet)

    def _not_yet(self, parameters: list[Parameter]) -> SetParametersResult:
        if any(p.name in filter_params.SPEC_BY_NAME for p in parameters):
            return SetParametersResult(successful=False, reason=self._waiter.waiting)
        return SetParametersResult(successful=True)

    def _on_description(self, urdf: str) -> None:
        """Load the URDF from the topic; a bad one is a start-up error (raised)."""
        kinematics = load_kinematics({**self.values, 'robot_description': urdf})
        self.remove_on_set_parameters_callback(self._not_yet)
        self.get_logger().info(f'robot model from the URDF on {self._waiter.topic}')
        self._setup(kinematics)

    def _setup(self, kinematics) -> None:
        table = filter_params.SPEC_BY_NAME
        values = self.values
        self.kinematics = kinematics
        # declared with what is in force, so a dump shows it and loads back unchanged
        values['joint_names'] = declare_derived(
            self, table['joint_names'], list(self.kinematics.joint_names)
        )
        values['velocity_limits'] = declare_derived(
            self, table['velocity_limits'], self.kinematics.velocity_limits.tolist()
        )
        configs = filter_config.build_configs(values, self.kinematics)
        config, limits_file = configs.controller, configs.file
        # declared with the limits in force, as velocity_limits (a dump then loads back)
        settings, self._limits_in_force = configs.stream, configs.limits
        for name, limit in (('acceleration_limits', configs.limits.acceleration),
                            ('jerk_limits', configs.limits.jerk_given)):
            values[name] = declare_derived(self, table[name], limit.tolist())
        self.stream = CommandStream(self.kinematics, config, settings, 1.0 / values['rate_hz'])
        self.controller = self.stream.controller
        self._paused = False
        self.values = values  # the set in force
        self._requested = values  # what rclpy stores: the set in force plus any held changes
        self._held: set[str] = set()  # names changed in the open request, not yet in force
        self._reverting = False
        self.joint_names = tuple(self.kinematics.joint_names)
        self._pending = None
        self._joint: _Joint | None = None
        self._cmd: _Command | None = None
        self._last_warn: dict[str, float] = {}
        self._period_worst: Tick | None = None
        self._blind = False  # True after a stale joint state, until the next computed cycle
        self._graph = graph_joins.GraphChanges()
        self._stale_onset: float | None = None  # monotonic [s], until its cause is judged
        self._mapper = JointStateMapper(self.joint_names)
        self._watch = JointStateWatchdog(values['joint_state_timeout'], 1.0 / values['rate_hz'])
        self._clock_watch = ClockWatch(values['clock_timeout'])
        self._clock_bad = False  # the last cycle found the ROS clock unusable
        self._deferred = False  # a cycle waits for the joint state queued behind it
        self.last_tick: Tick | None = None
        self._last_tick_start = -math.inf
        self._last_diag = (time.monotonic(), 0)
        n = len(self.joint_names)
        self._zero = np.zeros(n)
        self._zero.setflags(write=False)
        self._sent = np.zeros(n)  # the last velocity published, for its acceleration
        self._state_msg = Float64MultiArray()
        self._state_buf = array.array('d', bytes(8 * len(FILTER_STATE_FIELDS)))
        self._state_view = np.frombuffer(self._state_buf, dtype=float)
        self._clock_handle = self.get_clock().handle
        self._state_msg.layout.dim = [
            MultiArrayDimension(
                label=FILTER_STATE_LABEL,
                size=len(FILTER_STATE_FIELDS),
                stride=len(FILTER_STATE_FIELDS),
            )
        ]

        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Twist, 'cmd_vel', self._on_twist, best_effort)
        self.create_subscription(
            TwistStamped, 'cmd_vel_stamped', self._on_twist_stamped, best_effort
        )
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, best_effort)
        self._output = CommandOutput(self, values['command_interface'], self.joint_names,
                                     output_params.output_settings(values))
        #: whether a subscriber takes the stream live; the stream leaves rest only then
        self.command_link = CommandLink(self._output.publisher, self.get_logger())
        self._state_pub = self.create_publisher(Float64MultiArray, '~/filter_state', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(SetBool, '~/pause', self._on_pause)
        # steady time: a timer on the ROS clock stops with it (sim time, no /clock)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(1.0 / values['rate_hz'], self._on_tick, clock=steady)
        self._diag_timer = self.create_timer(
            values['diagnostics_period'], self._publish_diagnostics, clock=steady
        )
        # wall time: nodes join in real time, also while a simulated clock is paused
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(graph_joins.POLL_PERIOD, self._poll_graph, clock=steady)
        self._poll_graph()  # the baseline: who was there first did not join

        self._coerce = coerce_integers(filter_params.SPEC_BY_NAME)
        self.add_pre_set_parameters_callback(self._prepare_parameters)
        self.add_on_set_parameters_callback(self._check_parameters)
        self._request = RequestScope(self, self._close_request)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.starting = False
        self.get_logger().info(
            f'filtering {self.kinematics.base_frame}->{self.kinematics.tip_frame}, joints '
            f'{list(self.joint_names)}, {config.solver.formulation} at {values["rate_hz"]:g} Hz'
        )
        self._log_bound(config)
        self._log_limits(limits_file, configs.velocity)

    def _log_limits(self, limits_file, velocity) -> None:
        """Log the acceleration and jerk limits in force, their sources, and what is used."""
        log = self.get_logger()
        if limits_file is not None:
            for line in limits_file.ignored:
                log.warning(f'{limits_file.source}: {line}')
        effective = self.stream.limits.effective_acceleration()
        config = self.controller.config
        sources = stream_config.velocity_sources(
            self.kinematics.velocity_limits, config.velocity_limits, limits_file
        )
        log.info(stream_config.describe(self.joint_names, self._limits_in_force, effective,
                                        velocity, sources))

    def _on_pause(self, request, response):
        """~/pause (std_srvs/SetBool): true brakes to rest and holds; false waits for a command."""
        pause = bool(request.data)
        changed = pause != self._paused
        self._paused = pause
        self._cmd = None  # resuming needs a command sent after the resume
        response.success = True
        response.message = (('paused: braking to rest, then zeros' if pause else
                             'resumed: moving again on the next command') if changed else
                            ('already paused' if pause else 'not paused'))
        self.get_logger().info(response.message)
        return response

    def _log_bound(self, config) -> None:
        """Log the bound and length in force, and the speeds the velocity limits never slow."""
        self.get_logger().info(
            f'joint-speed bound {config.solver.qdot_max:.3g} rad/m (lambda_max '
            f'{config.solver.lambda_cap:.3g} m/rad), characteristic length '
            f'{config.task.characteristic_length:.3g} m; '
            + unscaled_speeds(config, self.controller)
        )

    def apply_thread_priority(self) -> None:
        """
        Apply ``thread_priority`` to this process (scheduling.py); a refusal is a warning.

        The entry point calls it once the executor exists, so that every thread is there; a
        FilterNode built in another process (a test, a composed program) leaves it alone.
        """
        priority = self.values['thread_priority']
        if priority <= 0:
            return
        raised, refused = scheduling.raise_to_fifo(priority)
        if refused:
            self.get_logger().warning(
                f'thread_priority {priority} not applied ({raised} threads raised first): '
                f'{refused}; running at normal priority'
            )
            if raised:  # half the threads raised would be worse than none
                scheduling.back_to_normal()
        else:
            self.get_logger().info(f'running at SCHED_FIFO {priority} ({raised} threads)')

    # ------------------------------------------------------------------ parameters
    def _normalise_task_axes(self, values: dict) -> None:
        """Store task_axes given at start-up in its one spelling, so param get shows that."""
        canonical = filter_config.canonical_task_axes(values['task_axes'])
        if canonical is not None and canonical != values['task_axes']:
            self.set_parameters([Parameter('task_axes', value=canonical)])  # no callbacks yet
            values['task_axes'] = canonical

    def _prepare_parameters(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set: integers for doubles become doubles; task_axes takes its one spelling."""
        out = []
        for p in self._coerce(parameters):
            if p.name == 'task_axes' and p.type_ == Parameter.Type.STRING:
                canonical = filter_config.canonical_task_axes(p.value)
                if canonical is not None:  # a bad spelling stays, for the check to refuse
                    p = Parameter('task_axes', value=canonical)
            out.append(p)
        return out

    def _check_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """
        On-set: validate the whole prospective set and build its config (nothing applied).

        Inside a ``~/set_parameters`` request (ros2 param set / load) a change that breaks
        only a rule between parameters (filter_config.order_dependent_reasons) is held: stored
        but not in force, since a later parameter of the same request may make the set
        consistent (a dump loads in alphabetical order). :meth:`_close_request` applies or
        reverts it when the request has been served.
        """
        self._pending = None
        if self._reverting:
            return SetParametersResult(successful=True)
        updates = {}
        for p in parameters:
            if p.name not in filter_params.SPEC_BY_NAME:
                continue  # e.g. use_sim_time: not ours to judge
            if p.type_ == Parameter.Type.NOT_SET:
                return self._refuse(f'{p.name} cannot be unset')
            updates[p.name] = plain(p.value)
        if not updates:
            return SetParametersResult(successful=True)
        table = filter_params.SPEC_BY_NAME
        prospective = {**self._requested, **updates}
        prospective = {k: coerce(table[k], x) for k, x in prospective.items()}
        reasons = filter_config.validate(prospective)
        if reasons and self._request.open:
            if reasons == filter_config.order_dependent_reasons(prospective):
                arm = filter_config.arm_reasons(prospective, self.kinematics)
                if arm:
                    return self._refuse('; '.join(arm))
                self._pending = (prospective, None)
                self._held.update(updates)
                return SetParametersResult(
                    successful=True,
                    reason='held until the rest of this request makes the set consistent: '
                    + '; '.join(reasons),
                )
        try:  # validates the whole set first; its message lists every reason
            configs = filter_config.build_configs(prospective, self.kinematics)
            config, settings = configs.controller, (configs.stream, configs.limits)
        except ConfigError as exc:
            return self._refuse(str(exc))
        self._pending = (prospective, (config, settings))
        return SetParametersResult(successful=True)

    def _close_request(self, request, response):
        """
        After a ``~/set_parameters`` request: revert changes it left held, and refuse them.

        The set it leaves is consistent (then the held changes are in force already, applied
        with the parameter that completed the set) or not: then every held change is set back
        to the value in force and its result becomes a refusal that says why.
        """
        if not self._held:
            return response
        held, self._held = self._held, set()
        reasons = '; '.join(filter_config.order_dependent_reasons(self._requested))
        self._reverting = True  # back to the values in force: nothing to check or apply
        try:
            self.set_parameters_atomically(
                [Parameter(name, value=self.values[name]) for name in sorted(held)]
            )
        finally:
            self._reverting = False
        self._requested = self.values
        for i, p in enumerate(request.parameters):
            if p.name in held and response.results[i].successful:
                response.results[i] = SetParametersResult(
                    successful=False,
                    reason=f'{reasons} (the set this request left; {p.name} kept its value)',
                )
        self._refuse(f'{", ".join(sorted(held))} back to the values in force: {reasons}')
        return response

    def _refuse(self, reason: str) -> SetParametersResult:
        self.counters.parameter_rejections += 1
        self.get_logger().warning(f'parameter change refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        """Post-set: hand the checked config to the core; effective from the next cycle."""
        if self._pending is None:
            return
        values, config = self._pending
        self._pending = None
        self._requested = values
        if config is None:  # held: not in force until the request completes the set
            return
        self._held = set()
        old = self.values
        config, (settings, self._limits_in_force) = config
        self.stream.reconfigure(config, settings, 1.0 / values['rate_hz'])
        self._output.apply(output_params.output_settings(values))
        self.values = values
        self.counters.parameter_updates += 1
        changed = ', '.join(f'{k}={values[k]!r}' for k in values if values[k] != old[k])
        self.get_logger().info(
            f'parameters applied from the next cycle: {changed}'
            if changed
            else 'parameters set to the values already in force'
        )
        self._watch.configure(values['joint_state_timeout'], 1.0 / values['rate_hz'])
        self._clock_watch.configure(values['clock_timeout'])
        if any(values[k] != old[k] for k in filter_params.TWIST_THRESHOLDS):
            self._recheck_twist()
        if values['rate_hz'] != old['rate_hz']:
            self._timer.timer_period_ns = int(round(1e9 / values['rate_hz']))
        if values['diagnostics_period'] != old['diagnostics_period']:
            self._diag_timer.timer_period_ns = int(round(1e9 * values['diagnostics_period']))

    # ------------------------------------------------------------------ inputs
    def _now(self) -> float:
        """Return steady time [s]: arrivals, timeouts and the cycle run on it."""
        return time.monotonic()  # CLOCK_MONOTONIC, the clock of rcl's STEADY_TIME timers

    def _ros_now(self) -> float:
        """Return the node's ROS clock [s] (sim time if use_sim_time): stamps are on it."""
        handle = self._clock_handle  # without building a Time per call
        with handle:
            return handle.get_now().nanoseconds * 1e-9

    def _warn(self, key: str, text: str) -> None:
        """Log a warning at most every _THROTTLE_S [s, steady time] per key."""
        now = self._now()
        if now - self._last_warn.get(key, -math.inf) >= _THROTTLE_S:
            self._last_warn[key] = now
            self.get_logger().warning(text)

    def _poll_graph(self, now: float | None = None) -> None:
        """
        Date the nodes that join or leave; name them as the cause of a stale joint state near.

        Reported once per stale episode, throttled: the stall sits in the joint_states
        publisher (the driver), so the warning says what to set there (graph_joins.advice).
        """
        now = time.monotonic() if now is None else now
        self._graph.observe(now, graph_joins.full_names(self.get_node_names_and_namespaces()))
        onset = self._stale_onset
        if onset is None:
            return
        changes = self._graph.changes_near(onset)
        if changes:
            self._stale_onset = None
            topic = self.resolve_topic_name('joint_states')
            infos = self.get_publishers_info_by_topic(topic)
            publishers = graph_joins.full_names((i.node_name, i.node_namespace) for i in infos)
            self._warn(
                'joint_state_stale_join',
                f'the stale {topic} came as the ROS graph changed ({", ".join(changes)}), '
                'the likely cause: ' + graph_joins.advice(sorted(set(publishers))),
            )
        elif now - onset > graph_joins.COINCIDENCE:
            self._stale_onset = None  # nobody came or went: the publisher stopped for itself

    def _check_twist(self, linear, angular) -> np.ndarray:
        """:func:`check_twist` against the thresholds in force, its advice naming them."""
        v = self.values
        lin, ang = filter_params.TWIST_THRESHOLDS
        return check_twist(linear, angular, v[lin], v[ang], filter_params.TWIST_THRESHOLDS)

    def _store_twist(self, linear, angular, frame: str, now: float) -> None:
        try:
            twist = self._check_twist(linear, angular)
        except SingularFilterError as exc:
            self._reject_twist(str(exc), now)
            return
        self._cmd = _Command(twist, frame, now, '')

    def _recheck_twist(self) -> None:
        """
        Check the stored twist against thresholds just changed.

        The cycle trusts the stored twist (checked once, on arrival), so a twist accepted
        before the thresholds were lowered must be judged again.
        """
        cmd = self._cmd
        if cmd is None or cmd.rejected:
            return
        try:
            self._check_twist(cmd.twist[:3], cmd.twist[3:])
        except SingularFilterError as exc:
            self._reject_twist(str(exc), cmd.time)

    def _reject_twist(self, reason: str, now: float) -> None:
        """Drop the message and stop: the operator's device is sending something unusable."""
        self.counters.twist_rejected += 1
        self._cmd = _Command(np.zeros(6), 'base', now, reason)
        self._warn('twist', f'twist rejected, stopping: {reason}')

    def _on_twist(self, msg: Twist) -> None:
        self.counters.twist_received += 1
        now = self._now()
        self._store_twist(_xyz(msg.linear), _xyz(msg.angular), 'base', now)

    def _on_twist_stamped(self, msg: TwistStamped) -> None:
        self.counters.twist_received += 1
        now = self._now()
        ros_now = self._ros_now()
        v = self.values
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        try:
            frame = resolve_frame(
                msg.header.frame_id, self.kinematics.base_frame, self.kinematics.tip_frame
            )
        except SingularFilterError as exc:
            self.counters.unknown_frame += 1
            self._reject_twist(str(exc), now)
            return
        try:
            check_stamp(stamp, ros_now, v['stamp_max_age'], v['stamp_max_future'])
        except SingularFilterError as exc:
            self.counters.stamp_rejected += 1
            self._reject_twist(str(exc), now)
            return
        # A stamped command ages from its stamp when that is earlier than its arrival, so
        # stamp_max_age + transport cannot extend how long it drives the arm: its age on the
        # ROS clock is carried over to steady time.
        age = max(0.0, ros_now - stamp) if stamp > 0.0 else 0.0
        self._store_twist(_xyz(msg.twist.linear), _xyz(msg.twist.angular), frame, now - age)

    def _on_joint_state(self, msg: JointState) -> None:
        """
        Keep the latest usable joint state.

        A rejected message is dropped without stopping: several publishers often share
        /joint_states (arm, gripper) and a message without our joints is normal; the timeout
        still stops the arm if no usable message comes.
        """
        self.counters.joint_state_received += 1
        try:
            sample = self._mapper.sample(msg.name, msg.position, msg.velocity)
        except SingularFilterError as exc:
            self.counters.joint_state_rejected += 1
            self._warn('joint_state', f'joint state ignored: {exc}')
            return
        now = self._now()
        self._joint = _Joint(sample.q, now)
        self._watch.heard(now, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        if self._deferred:  # the cycle that waited for this state runs now
            self._deferred = False
            self._run_cycle(now)

    # ------------------------------------------------------------------ the cycle
    def compute(self, now: float) -> Tick | None:
        """
        One cycle on the stored inputs at steady time ``now`` [s] (no publishing).

        None when the cycle waits for a joint state (see :meth:`_decide`); a stop's command is
        the next step of its ramp to rest (:meth:`_shape`).
        """
        tick = self._decide(now)
        return None if tick is None else self._shape(tick)

    def _decide(self, now: float) -> Tick | None:
        """
        Decide the cycle: a stop, or the filter's command through the stream.

        None when the cycle waits for a joint state (see :mod:`singular_filter.core.watchdog`:
        the stored one is old because this node was not running, and a newer one is queued).
        """
        v = self.values
        zero = self._zero
        linked = self._judge_link()
        clock = self._judge_clock(now)
        if clock is not None:
            return clock
        if self._joint is None:
            status = Status.WAITING_FOR_JOINT_STATE
            topic = self.resolve_topic_name('joint_states')
            return _stop(status, describe(status, detail=f'none on {topic} yet'))
        # Stale by listening time, not by age: a cycle that runs late (this node was not
        # scheduled) has not yet taken the states queued meanwhile. A negative age (a
        # caller's time before the arrival) is stale too.
        verdict = self._watch.judge(now, self._joint.time)
        age = verdict.age
        if verdict.freshness is Freshness.DEFER:
            self.counters.deferred_cycles += 1
            return None
        if verdict.freshness is Freshness.STALE:
            self.counters.stale_joint_state_cycles += 1
            if not self._blind:  # the onset: _poll_graph judges whether a join caused it
                self._stale_onset = time.monotonic()
            self._blind = True
            status = Status.JOINT_STATE_STALE
            missed = f', about {verdict.missed} missed' if verdict.missed >= 0 else ''
            detail = (
                f'none for {verdict.unheard:.3f} s of this node running{missed}, last one '
                f'{age:.3f} s ago; joint_state_timeout {v["joint_state_timeout"]:g} s'
            )
            self._warn('joint_state_stale', f'joint state stale, sending zeros: {detail}')
            return _stop(status, describe(status, detail=detail))
        if self._blind:
            # the arm may have moved while this node was blind: re-initialise the estimate of
            # the minimum singular vector from an exact SVD instead of trusting the old one
            self.controller.reset()
            self._blind = False
        cmd = self._cmd
        override, detail = None, ''
        if not linked:
            twist, frame, override = _ZERO_TWIST, 'base', Status.WAITING_FOR_DRIVER
            detail = self.command_link.describe()
        elif self._paused:
            twist, frame, override = _ZERO_TWIST, 'base', Status.PAUSED
            detail = 'paused (~/pause): a command sent after the resume moves the arm again'
        elif cmd is None or not 0.0 <= now - cmd.time <= v['command_timeout']:
            self.counters.stale_command_cycles += 1
            twist, frame, override = _ZERO_TWIST, 'base', Status.COMMAND_STALE
        elif cmd.rejected:
            twist, frame, override = _ZERO_TWIST, 'base', Status.INPUT_REJECTED
            detail = cmd.rejected
        else:
            twist, frame = cmd.twist, cmd.frame
        try:
            # the speeds act for one period, computed from a joint state `age` old
            # the twist was checked on arrival (and again if the thresholds changed since)
            # a stop with a joint state (no or a rejected command, a pause) is a zero twist:
            # the stream ramps the command in force down along its line (core.command_stream)
            res = self.stream.update(self._joint.q, twist, frame, age, twist_checked=True)
            out = res.control
        except InputError as exc:
            # e.g. linear_speed_reject_threshold lowered below a twist accepted earlier: the
            # input is what is refused, not the computation
            self._warn('input', f'input refused by the core, holding still: {exc}')
            status = Status.INPUT_REJECTED
            return _stop(status, describe(status, detail=str(exc)))
        except Exception as exc:  # noqa: BLE001  last resort: never let a cycle kill the node
            self.counters.core_errors += 1
            self._warn('core', f'core failed, holding still: {type(exc).__name__}: {exc}')
            self.controller.hold()
            status = Status.NON_FINITE_OUTPUT
            return _stop(status, describe(status, detail=str(exc)))
        qdot = np.asarray(res.qdot, dtype=float)
        if qdot.shape != zero.shape or not np.isfinite(qdot).all():
            # last line of defence: the velocity controller would drop it and hold the old value
            self.counters.core_errors += 1
            status = Status.NON_FINITE_OUTPUT
            return _stop(status, describe(status, detail=f'core returned {qdot}'))
        s = out.step
        qdot_norm = math.sqrt(float(qdot @ qdot))  # what is sent, after limits and blocking
        if s is None:  # the core solved nothing (zeros for a numerical failure): no figures
            state = (*_NAN_STATE[:5], qdot_norm, math.nan, math.nan)
        else:  # sigma_min of the arm, also when the speeds come from a blocked re-solve
            state = (
                float(out.sigma_min),
                float(s.lam),
                float(s.alpha),
                float(s.sigma_eff),
                float(out.tracking_error),
                qdot_norm,
                float(out.velocity_scale),
                float(out.limit_damping),
            )
        state += (res.speed_scale, res.acceleration_ratio)
        if override is None:
            status, text = self._stream_status(out, res)
            return Tick(qdot, status, text, state, core=out)
        if qdot.any():
            detail = f'{detail}, braking to rest' if detail else 'braking to rest'
        return Tick(qdot, override, partial(describe, override, detail=detail), state, core=out)

    def _stream_status(self, out, res):
        """
        Return the status and text of a computed cycle: the core's, or what the stream did.

        The tip slowed for a singularity (the speed governor) comes first, then a joint at a
        position limit and the damping near a singularity (the core's), then a command still
        ramping towards the filter's solution, then the core's velocity scaling.
        """
        status = out.status
        near = out.step is not None and (out.step.lam > 0.0 or out.step.alpha > 0.0)
        if res.speed_scale < 1.0 and (near or status in SINGULARITY_STATUSES):
            status = Status.SLOWED_FOR_SINGULARITY
        elif res.speed_scale < 1.0:  # e.g. the posture term turning: not a singularity
            status = Status.ACCELERATION_LIMITED
        elif (res.ramp < 1.0 or not res.on_target) and res.qdot.any() and status not in (
            Status.JOINT_BOUND, *SINGULARITY_STATUSES
        ):  # ramping: at rest under a zero command nothing is limited
            status = Status.ACCELERATION_LIMITED
        if status is out.status:
            return status, partial(getattr, out, 'message')
        extra = f'acceleration {res.acceleration_ratio:.0%} of the limits'
        if res.speed_scale < 1.0:
            extra = f'speed scale {res.speed_scale:.3g}, ' + extra
        return status, partial(describe, status, out.step, sigma_min=out.sigma_min,
                               detail=extra)

    def _shape(self, tick: Tick) -> Tick:
        """
        Turn a stop cycle's command into the next step of the ramp to rest.

        Every stop brakes within the acceleration (and jerk) limits and ends in exact zeros;
        a stale joint state stops at once when stale_state_stop is immediate.
        """
        if not tick.stop:
            return tick
        immediate = self.values['stale_state_stop'] == 'immediate'
        if tick.status is Status.JOINT_STATE_STALE and immediate:
            self.stream.stop_now()
            qdot, ratio = self._zero, 0.0
        else:
            step = self.stream.brake()
            qdot, ratio = step.qdot, step.acceleration_ratio
        state = tick.state[:len(_NAN_STATE)]
        text = tick.text
        if qdot.any():
            text = partial(_braking_text, tick.text)
        return tick._replace(qdot=qdot, text=text, state=state + (1.0, ratio))

    def _judge_link(self) -> bool:
        """Return whether the stream may leave rest (ros.command_link); log each change."""
        link = self.command_link
        was, linked = link.confirmed, link.up(self.stream.at_rest)
        if linked and not was:
            self._cmd = None  # a twist from before the driver took the stream does not move it
            self.get_logger().info(
                f'{link.publisher.topic_name} is taken: the next command moves the arm'
            )
        elif was and not linked and link.subscribers == 0:
            self.get_logger().warning(link.describe())  # the driver is gone
        elif was and not linked:  # one joined at rest: a driver restarting, an echo
            self.get_logger().info(link.describe())
        return linked

    def _judge_clock(self, now: float) -> Tick | None:
        """Return a zero cycle while the ROS clock is unusable, else None (clock_watch)."""
        verdict = self._clock_watch.check(
            now, self._ros_now(), self.get_clock().ros_time_is_active
        )
        if verdict.state is ClockState.RUNNING:
            if self._clock_bad:
                self._clock_bad = False
                self.get_logger().info('ROS clock running again: commands resume')
            return None
        if verdict.state is ClockState.JUMPED_BACK:
            self._cmd = None  # its age is unknown on the new time line: wait for a new one
        self._clock_bad = True
        self.controller.hold()  # a stop: the next motion captures a new posture
        self._warn('clock', f'sending zeros: {verdict.reason}')
        status = Status.INPUT_REJECTED
        return _stop(status, describe(status, detail=verdict.reason))

    def _on_tick(self) -> None:
        started = time.monotonic()
        if started - self._last_tick_start > 1.5 / self.values['rate_hz']:
            self.counters.late_cycles += int(self.counters.cycles > 0)
        self._last_tick_start = started
        self._deferred = False
        self._run_cycle(self._now())

    def _run_cycle(self, now: float) -> None:
        """Compute and publish one cycle, or mark it deferred to the next joint state."""
        self._resync_output(now)
        tick = self.compute(now)
        if tick is None:
            self._deferred = True
            return
        self.counters.cycles += 1
        self.last_tick = tick
        # the worst level of the period is reported; among equals the latest, being current
        worst = self._period_worst
        if worst is None or LEVELS[tick.status] >= LEVELS[worst.status]:
            self._period_worst = tick
        if self._publish_command(tick.qdot):
            self.command_link.sent()
        view = self._state_view
        view[:-1] = tick.state
        view[-1] = int(tick.status)
        self._state_msg.data = self._state_buf  # an array.array('d') is taken as it is
        self._state_pub.publish(self._state_msg)

    def _publish_command(self, qdot) -> bool:
        """
        Publish the cycle's velocity in the form of command_interface (ros.command_output).

        Return whether a message went out (position and trajectory need a joint state).
        """
        period = 1.0 / self.values['rate_hz']
        if self._output.interface == 'velocity':  # the fast path: no acceleration needed
            self._output.publish(qdot, None, None, period, None)
        else:
            q = self._joint.q if self._joint is not None else None
            if q is None:
                return False  # no position known: nothing a position or trajectory can say
            accel = (qdot - self._sent) / period
            self._output.publish(qdot, accel, q, period, self._output_limits())
            self.counters.trajectory_resyncs = self._output.resyncs  # once per message sent
        self._sent = np.array(qdot, dtype=float)
        return True

    def _resync_output(self, now: float) -> None:
        """
        Go on from where a trajectory controller is, if it did not get this cycle on time.

        A late or skipped cycle, or a stop that sent nothing, leaves the controller in the
        last message's braking tail: the stream continues from there (core.command_output).
        """
        resumed = self._output.begin_cycle(now, 1.0 / self.values['rate_hz'])
        if resumed is not None:
            self._sent = self.stream.resume(*resumed)

    def _output_limits(self) -> OutputLimits:
        limits = self._limits_in_force
        return OutputLimits(limits.acceleration, limits.jerk)

    def _publish_diagnostics(self) -> None:
        tick = self.last_tick
        worst = self._period_worst or tick
        self._period_worst = None
        # the rate the loop really ran at since the last report, by the monotonic clock
        now, cycles = time.monotonic(), self.counters.cycles
        last_time, last_cycles = self._last_diag
        self._last_diag = (now, cycles)
        achieved = (cycles - last_cycles) / (now - last_time) if now > last_time else math.nan
        statuses = diagnostic_statuses(
            name=self.get_name(),
            hardware_id=f'{self.kinematics.base_frame}->{self.kinematics.tip_frame}',
            latest=tick,
            worst=worst,
            state_fields=FILTER_STATE_FIELDS[:-1],
            counters=self.counters,
            settings={
                'formulation': self.values['formulation'],
                'rate_hz': repr(float(self.values['rate_hz'])),
                # the values in force when the parameters say 0 = "derive from the arm"
                'max_joint_speed_ratio_in_force': repr(self.controller.config.solver.qdot_max),
                'characteristic_length_in_force': repr(
                    self.controller.config.task.characteristic_length
                ),
            },
            achieved_rate_hz=achieved,
            rate_hz=self.values['rate_hz'],
        )
        self._diag_pub.publish(diagnostic_array(statuses, self.get_clock().now().to_msg()))

    # ------------------------------------------------------------------ shutdown
    def publish_zeros(self) -> None:
        """
        Brake to rest within the limits, then send zeros (a controller holds the last one).

        The ramp is published at the node's rate, for as many cycles as the limits need: on a
        machine too slow to keep the rate it takes longer, rather than ending in a step (a
        wall-clock guard of a few stopping times still ends a hung one).
        """
        if self.starting:
            return  # no model yet: nothing was ever sent, and the joint count is unknown
        if self.context.ok():
            period = 1.0 / self.values['rate_hz']
            stopping = self.stream.stopping_time()
            start = time.monotonic()
            deadline = start + 4.0 * stopping + 0.5
            for k in range(1, math.ceil(stopping / period) + 2):
                if self.stream.at_rest or time.monotonic() > deadline:
                    break
                self._resync_output(time.monotonic())
                self._publish_command(self.stream.brake().qdot)
                time.sleep(max(0.0, start + k * period - time.monotonic()))  # on the rate
            self.stream.stop_now()
            if self._output.interface == 'velocity' or self._joint is not None:
                self._output.publish_rest(period, self._output_limits())
            # give the zeros a chance to reach reliable subscribers before the writer goes
            self._output.publisher.wait_for_all_acked(Duration(seconds=0.2))

    def destroy_node(self) -> None:
        """Publish zeros, then destroy the node."""
        try:
            self.publish_zeros()
        except Exception as exc:  # noqa: BLE001 - shutting down: never mask the destroy
            self.get_logger().error(f'could not publish zeros on shutdown: {exc}')
        super().destroy_node()


def _braking_text(text) -> str:
    return (text() if callable(text) else text) + ', braking to rest'


def _round_down(x: float) -> float:
    """Return ``x`` > 0 rounded down to 3 significant digits (a guarantee must not round up)."""
    step = 10.0 ** (math.floor(math.log10(x)) - 2)
    return math.floor(x / step) * step


def unscaled_speeds(config, controller) -> str:
    """
    Say which commands the velocity limits never slow (the start-up line's second half).

    :func:`~singular_filter.core.limits.never_scaled_task_speed` in task units, turned into
    twist speeds: a purely linear command of ‖v‖ gives ‖ẋ‖ = twist_scale_linear·‖v‖, a
    purely angular one L·twist_scale_angular·‖ω‖.
    """
    speed = never_scaled_task_speed(controller.velocity_limits, config.solver)
    if speed == 0.0:
        return (
            f'formulation {config.solver.formulation} bounds no joint speed: near a '
            'singularity any command may be slowed by the velocity limits'
        )
    parts = []
    for scale, unit, what in (
        (config.twist_scale_linear, 'm/s', 'linear'),
        (config.task.characteristic_length * config.twist_scale_angular, 'rad/s', 'angular'),
    ):
        if scale > 0.0:
            parts.append(f'{_round_down(speed / scale):.3g} {unit} {what}')
    return (
        f'commands up to {" or ".join(parts)} (||task twist|| {_round_down(speed):.3g} m/s) '
        'are never slowed by the velocity limits, at any pose; faster ones only where the '
        'pose needs a joint above its limit'
    )


def _xyz(vector) -> tuple[float, float, float]:
    return (vector.x, vector.y, vector.z)


def make_executor(node: FilterNode):
    """
    Build the executor the node's ``executor`` parameter names (filter_params: measured cost).

    Then applies ``thread_priority``: every thread of the process exists by now.

    The runner drives it with ``spin_once``: the EventsExecutor of rclpy 7.1.6 (Jazzy) never
    fired timers from ``spin()`` in our test, but does from ``spin_once``.
    """
    if node.values['executor'] == 'events':
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    node.apply_thread_priority()
    return executor


def main(args=None, stop=None) -> None:
    """
    Console entry point ``filter_node``.

    Exits with status 0 on SIGINT / SIGTERM after publishing zeros, 2 on a bad
    configuration (one FATAL line); see :mod:`singular_filter.ros.runner`.
    """
    main_exit(run(FilterNode, NODE_NAME, args=args, make_executor=make_executor, stop=stop))


if __name__ == '__main__':
    main()
