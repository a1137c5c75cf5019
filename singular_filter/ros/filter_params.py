"""
The filter node's parameters, declared once: type, default, units, range, read-only flag.

The table is the one source of truth: :mod:`.declare` turns it into ``ParameterDescriptor``
objects, :mod:`singular_filter.tools.param_docs` into the README table, and
:mod:`.filter_config` checks a set of values and turns it into the core's configuration.
The solver's defaults are read from :class:`~singular_filter.core.solver.SolverConfig`, so
the library and the node cannot drift apart. A value of ``0`` for ``lambda_max`` /
``alpha_max`` means "derive it" (from eq. 10), because ROS parameters have no ``None``.

Task units: the solver works on the scaled task vector of
:mod:`singular_filter.core.task_space` (angular rows times the characteristic length L), so
singular values and lambda are in m/rad and ``max_joint_speed_ratio`` is in rad/m: the
joint-speed norm [rad/s] allowed per 1 m/s of commanded task speed (the paper's
``qdot_max``).
"""

from __future__ import annotations

from singular_filter.core.controller import ControllerConfig
from singular_filter.core.damping import DAMPING_LAWS
from singular_filter.core.presets import ZONE_SHARE
from singular_filter.core.solver import ALPHA_LAWS, ESTIMATORS, FORMULATIONS
from singular_filter.core.task_space import AXES
from singular_filter.ros.output_params import OUTPUT_SPECS
from singular_filter.ros.param_schema import (
    BOOL,
    by_name,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    ParamRange,
    ParamSpec,
    STRING,
)
from singular_filter.ros.robot_params import ROBOT_SPECS

EXECUTORS = ('events', 'single_threaded')

#: the parameters holding the absurd-magnitude thresholds of a twist (linear, angular)
TWIST_THRESHOLDS = ('linear_speed_reject_threshold', 'angular_speed_reject_threshold')

#: the value of max_joint_speed_ratio and characteristic_length that means "from the arm"
DERIVE = 0.0

# the library's defaults are the node's defaults: one source
_CONTROLLER = ControllerConfig()
_SOLVER = _CONTROLLER.solver

#: The table. Order is the README order: model, task, solver, loop, input, limits, output.
SPECS: tuple[ParamSpec, ...] = ROBOT_SPECS + (
    # --- task space ---
    ParamSpec(
        'task_axes',
        STRING,
        ','.join(_CONTROLLER.task.axes),
        'Commanded twist components, comma separated, among ' + ','.join(AXES) + '; at '
        'most as many as joints (e.g. vx,vy for a planar arm). Other components of the '
        'command are ignored. Default: the full 6-D twist.',
    ),
    ParamSpec(
        'characteristic_length',
        DOUBLE,
        DERIVE,
        'L [m]: one radian of tool rotation counts like L metres of travel, so singular '
        "values of the scaled Jacobian are in m/rad. 0 (default): the arm's reach, the "
        'largest base-to-tip distance over poses drawn within the joint limits (0.93 m for '
        "the PUMA, near the paper's 1 m); logged and on /diagnostics. Values below 0.001 "
        'other than 0 are refused.',
        ParamRange(0.0, 100.0),
    ),
    # --- solver (Maciejewski & Klein 1988) ---
    ParamSpec(
        'formulation',
        STRING,
        _SOLVER.formulation,
        'Solver: filtered = numerical filtering, eq. 27 (damps only the estimated '
        'singular direction); variable = damped least squares with a damping law; '
        'constant = fixed lambda_max; pseudoinverse = undamped baseline; *_exact = the '
        'same with an exact SVD (reference, slower).',
        choices=FORMULATIONS,
    ),
    ParamSpec(
        'damping_law',
        STRING,
        _SOLVER.damping_law,
        'How lambda follows the singular value: joint_speed = eq. 14 (bounds the '
        'joint-speed norm by max_joint_speed_ratio), residual = eq. 16 (bounds the added tracking '
        'error by residual_max), condition = eq. 18 (bounds the condition number by '
        'kappa_max). Always capped by lambda_max. Only joint_speed bounds the joint speed: '
        'residual and condition give little or no damping at a singularity.',
        choices=DAMPING_LAWS,
    ),
    ParamSpec(
        'max_joint_speed_ratio',
        DOUBLE,
        DERIVE,
        'Bound on the joint-speed norm per unit task speed [rad/m, i.e. rad/s per m/s] '
        "that eqs. 10 and 14 enforce (the paper's qdot_max); damping starts below sigma = "
        '1/max_joint_speed_ratio. 0 (default): derived from the arm, so that only '
        'damping_zone_share of the poses drawn within the joint limits are damped (75.2 for '
        "the PUMA, 127 for the UR5; logged and on /diagnostics). The paper's PUMA value "
        '6.25 (lambda_max 0.08) damps 74-100 % of all poses of the arms we measured: the '
        'damp-everything solver the filter replaces. Commands up to '
        'min(velocity limit)/max_joint_speed_ratio (logged at start-up) are never slowed by '
        'the velocity limits at any pose; faster ones are slowed (direction kept) only where '
        'the pose needs joint speeds above a limit. Values below 0.01 other than 0 are '
        'refused.',
        ParamRange(0.0, 1e4),
    ),
    ParamSpec(
        'damping_zone_share',
        DOUBLE,
        ZONE_SHARE,
        'Share [1] of the poses drawn uniformly within the joint limits that lie in the '
        'damping zone when max_joint_speed_ratio is derived (0): the zone edge is this '
        'quantile of sigma_min over the sample. Default 0.10, below the 15 % we allow for a '
        'fresh sample (benchmarks.damping_zone).',
        ParamRange(0.01, 0.5),
    ),
    ParamSpec(
        'lambda_max',
        DOUBLE,
        _SOLVER.lambda_max or 0.0,
        'Cap on the damping factor lambda [m/rad]. 0: derive from eq. 10, '
        '1/(2*max_joint_speed_ratio), which alone bounds the joint-speed norm by '
        'max_joint_speed_ratio per unit command.',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'alpha_law',
        STRING,
        _SOLVER.alpha_law,
        'Filter gain alpha of eq. 27: budget = beyond the paper, alpha and lambda from the '
        'joint speed the filtered solution really produces (sigma/(sigma^2+alpha^2) per unit '
        'of the singular component, not 1/sigma as eq. 35 counts it), so the bound holds '
        "with the least damping; joint_speed = eq. 14 at the estimated sigma (the paper's "
        '2-link runs); constant = alpha_max always (its PUMA runs); command = eq. 14 with '
        'the budget of the whole command given to its singular component. Default budget: '
        'docs/reproduction.md.',
        choices=ALPHA_LAWS,
    ),
    ParamSpec(
        'alpha_max',
        DOUBLE,
        _SOLVER.alpha_max or 0.0,
        'Cap (or constant value) of the filter gain alpha [m/rad]. 0: equal to the '
        'lambda_max in force. Used by the filtered formulations only.',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'same_cycle_correction',
        BOOL,
        _SOLVER.same_cycle_correction,
        "Beyond the paper: when this cycle's estimate of sigma_min needs more damping than "
        "the previous cycle's estimate gave, factor once more with it. The bound guard of "
        'the solver (always on in the node) already re-factors whenever the joint-speed '
        'bound would fail, so this only trades a second Cholesky for damping earlier.',
    ),
    ParamSpec(
        'estimator',
        STRING,
        _SOLVER.estimator,
        'Estimate of the smallest singular values: ritz = Rayleigh-Ritz on J J^T over the '
        "subspace of inverse iteration (any number of directions); norm = the paper's eq. "
        "25 (1/||u'|| - alpha^2 - lambda^2, one direction); rayleigh = eq. 25 with "
        "u.u'/||u'||^2, never larger (one direction).",
        choices=ESTIMATORS,
    ),
    ParamSpec(
        'singular_directions',
        INTEGER,
        _SOLVER.directions,
        'k: how many of the smallest singular directions the filter estimates and damps, '
        'each with its own alpha (subspace inverse iteration on the same Cholesky factor: k '
        'extra right-hand sides, no SVD). 1 is the paper; 2 follows two small singular '
        'values that cross (elbow plus wrist), where one direction loses the minimum. '
        'Default 2: docs/reproduction.md (choice of k).',
        ParamRange(1, 3, 1),
    ),
    ParamSpec(
        'residual_max',
        DOUBLE,
        _SOLVER.residual_max,
        'Delta R_max of eq. 16: largest relative tracking error the residual law may add '
        '[1]. Default 0.05 (5 %). Used by damping_law=residual only.',
        ParamRange(1e-3, 0.999),
    ),
    ParamSpec(
        'kappa_max',
        DOUBLE,
        _SOLVER.kappa_max,
        'kappa_max of eq. 18: largest condition number of J J^T + lambda^2 I [1]. Default '
        '1e4 keeps about 12 significant digits of a double. Used by damping_law=condition '
        'only.',
        ParamRange(1.001, 1e12),
    ),
    # --- loop and timeouts ---
    ParamSpec(
        'executor',
        STRING,
        'events',
        'rclpy executor that runs the node (read at start-up by the filter_node '
        'executable): events = rclpy.experimental.EventsExecutor (default: about half the '
        'CPU per cycle of the other, 0.20-0.23 against 0.53-0.58 ms for a bare node at '
        '250 Hz and 0.41-0.46 against 0.80-0.92 ms for this one, README Benchmarks, Node '
        'loop; the in-process tests run under '
        "both, CI's second pass); single_threaded = rclpy's SingleThreadedExecutor, the "
        'long-standing one, for a Jazzy install where the experimental executor misbehaves. '
        "The node drives either with spin_once: the EventsExecutor's spin() fires no timers "
        'in rclpy 7.1.6.',
        read_only=True,
        choices=EXECUTORS,
    ),
    ParamSpec(
        'thread_priority',
        INTEGER,
        0,
        'SCHED_FIFO priority of every thread of the node (read at start-up): 0 = normal '
        'scheduling. Beside busy processes a normal-priority node runs late, and the zeros '
        'of a real joint-state stop take up to 166 ms instead of joint_state_timeout plus '
        'two cycles; at SCHED_FIFO 19 they took 104-105 ms (README, joint-state watchdog '
        'under load). Needs CAP_SYS_NICE or an rtprio limit (ulimit -r); if refused, the '
        'node warns and runs at normal priority. Default 0: most machines refuse it to '
        'a user, and the driver of the arm needs it first.',
        ParamRange(0, 99, 1),
        read_only=True,
    ),
    ParamSpec(
        'rate_hz',
        DOUBLE,
        250.0,
        'Control loop rate [Hz]; commands and filter_state are published every cycle. '
        'Default 250: about ten times the teleop input rate (key repeat 11-33 Hz, '
        'teleop_twist_joy 20 Hz), so motion is smooth and a timeout is acted on within 4 '
        'ms; at or below common ros2_control update rates (100-1000 Hz; the velocity '
        'controller holds the last value in between: feed a velocity controller at its own '
        'rate, see driver_rate_hz). Measured with the default executor on a quiet 2-core '
        'machine beside the simulator: 0.10-0.11 of a core at 250 Hz (0.41-0.46 ms of CPU '
        'a cycle), and 1000 Hz held at 0.31-0.33 of a core (README, Benchmarks, Node loop).',
        ParamRange(1.0, 1000.0),
    ),
    ParamSpec(
        'command_timeout',
        DOUBLE,
        0.75,
        'A twist older than this [s, by arrival time] counts as released: the command '
        'becomes zero and the arm stops. Default 0.75: teleop_twist_keyboard publishes '
        'one message per character the terminal delivers, and while a key is held the '
        'longest gap is the key-repeat delay (X11 default 660 ms, console 250 ms, then '
        '25-33 Hz), so a shorter timeout would stutter after every key press. After '
        'releasing a key the arm coasts up to this long; any unbound key (e.g. k) stops '
        'it at once. Use 0.1-0.2 with a joystick (teleop_twist_joy repeats at 20 Hz).',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'joint_state_timeout',
        DOUBLE,
        0.1,
        'No usable joint state for this long [s] while the node was running its cycle '
        'means the source stopped: zero command and status JOINT_STATE_STALE. Time the '
        'node itself was not scheduled does not count (a late cycle waits for the state '
        'queued meanwhile, once). Default 0.1: 5-100 missed messages of a '
        'joint_state_broadcaster at 50-1000 Hz, while a Jacobian that old is off by at '
        'most 0.1 s of joint motion.',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'stamp_max_age',
        DOUBLE,
        0.5,
        'cmd_vel_stamped whose header stamp is older than this [s] is rejected; a zero '
        'stamp means unstamped and is accepted. Must not exceed command_timeout, or a '
        'command already older than the timeout could restart motion.',
        ParamRange(1e-3, 10.0),
    ),
    ParamSpec(
        'stamp_max_future',
        DOUBLE,
        0.05,
        'cmd_vel_stamped whose stamp lies further ahead than this [s] is rejected (clock '
        'mismatch, e.g. use_sim_time on one side only). Default 0.05 allows ordinary NTP '
        'offsets between machines.',
        ParamRange(0.0, 10.0),
    ),
    ParamSpec(
        'clock_timeout',
        DOUBLE,
        0.5,
        'With use_sim_time true, a ROS clock that has not advanced for this long [s, '
        'steady time] counts as stopped (simulator paused or gone): zero command and '
        'status INPUT_REJECTED naming the clock; with no /clock yet (ROS time 0) the '
        'command is zero from the first cycle. The cycle and every timeout run on steady '
        'time, so a stopped clock cannot stop them. Default 0.5: five periods of a 10 Hz '
        '/clock.',
        ParamRange(1e-3, 10.0),
    ),
    # --- input handling ---
    ParamSpec(
        'twist_scale_linear',
        DOUBLE,
        _CONTROLLER.twist_scale_linear,
        'Factor applied to the commanded linear velocity [1] (1 m/s in -> this many m/s).',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'twist_scale_angular',
        DOUBLE,
        _CONTROLLER.twist_scale_angular,
        'Factor applied to the commanded angular velocity [1].',
        ParamRange(0.0, 100.0),
    ),
    ParamSpec(
        'linear_speed_reject_threshold',
        DOUBLE,
        _CONTROLLER.max_linear_speed,
        'Absurd-magnitude threshold on an incoming linear velocity norm [m/s]: larger '
        'commands are rejected (not scaled), since they are unit mix-ups or garbage. '
        "Default 5 m/s is ten times teleop_twist_keyboard's default speed.",
        ParamRange(1e-3, 1e3),
    ),
    ParamSpec(
        'angular_speed_reject_threshold',
        DOUBLE,
        _CONTROLLER.max_angular_speed,
        'Absurd-magnitude threshold on an incoming angular velocity norm [rad/s]. '
        "Default 10 rad/s is ten times teleop_twist_keyboard's default turn rate.",
        ParamRange(1e-3, 1e3),
    ),
    # --- joint limits ---
    ParamSpec(
        'velocity_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint speed limits [rad/s or m/s], in joint_names order; tighten-only: a '
        "limit above the URDF's limit velocity attribute is refused (at start-up and by "
        'ros2 param set), since the URDF states what the hardware is rated for. Not given: '
        "the URDF's, and the parameter then holds them. All joint speeds are scaled by one "
        'common factor to respect them, so the tool keeps its direction.',
        derived=True,
    ),
    ParamSpec(
        'velocity_limit_scale',
        DOUBLE,
        _CONTROLLER.velocity_limit_scale,
        'Fraction of the velocity limits actually used [1], e.g. 0.5 for a first test on '
        'hardware.',
        ParamRange(1e-3, 1.0),
    ),
    ParamSpec(
        'posture',
        STRING,
        'auto',
        'Secondary objective in the null space of the task (core.posture: hold the posture '
        'captured when motion starts, keep away from joint limits and from singularities): '
        'auto = on where the task leaves spare joints (more joints than task_axes), on, or off '
        '(the plain filter, output unchanged). Default auto: a redundant arm otherwise drifts '
        '(Panda, 10 loops of a 10 cm square: 0.54 rad; with it 0.003 rad).',
        choices=('auto', 'on', 'off'),
    ),
    ParamSpec(
        'posture_gain',
        DOUBLE,
        _CONTROLLER.posture_gain,
        'Pull towards the nominal posture [1/s]: g = k (q_nom - q), projected into the null '
        'space. Default 2: the smallest gain that reaches the drift floor (benchmarks.posture '
        '--gains).',
        ParamRange(0.0, 50.0),
    ),
    ParamSpec(
        'posture_max_speed',
        DOUBLE,
        0.0,
        'Cap on the speed of the posture term [rad/s]; 0 = 0.2 x the smallest velocity '
        'limit. The task always comes first: the posture term gives way before any limit '
        'binds on the task.',
        ParamRange(0.0, 10.0),
    ),
    ParamSpec(
        'task_priority',
        STRING,
        _CONTROLLER.task_priority,
        'Strict task priority near a singularity (core.priority): none = one solve of the '
        'whole task (default, the output unchanged); position = the linear rows first, the '
        'angular ones in their null space; orientation = the reverse. Within the same '
        'joint-speed bound and limits. PUMA wrist crossing: position error peak 65 % -> 0 '
        '(benchmarks.priority).',
        choices=('none', 'position', 'orientation'),
    ),
    ParamSpec(
        'position_margin',
        DOUBLE,
        _CONTROLLER.position_margin,
        'Band inside each position limit [rad or m] in which a joint may only move away '
        'from the limit; approaching it, joints are slowed so that they cannot enter the '
        'band within one cycle, counting the commands sent since the joint state was '
        'measured. Default 0.02: more than one cycle of travel at 3 rad/s and 250 Hz '
        '(0.012 rad).',
        ParamRange(0.0, 1.0),
    ),
    # --- command interface (ros.output_params) ---
    *OUTPUT_SPECS,
    # --- command stream: what the driver accepts ---
    ParamSpec(
        'acceleration_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint acceleration limits [rad/s^2 or m/s^2], in joint_names order. The '
        'published command holds them as the driver samples it (see driver_rate_hz), '
        'starting, stopping and through singularities. The tighter of this and '
        'joint_limits_file holds; where neither gives one, 2 x the velocity limit per second '
        '(full speed in 0.5 s). Acceleration limiting cannot be switched off. Not given: the '
        'parameter then holds the values in force (logged at start-up with their sources).',
        derived=True,
    ),
    ParamSpec(
        'jerk_limits',
        DOUBLE_ARRAY,
        [],
        'Per-joint jerk limits [rad/s^3 or m/s^3], in joint_names order; the tighter of '
        'this and joint_limits_file; default 1000 x the velocity limit per s^2 (500 x the '
        "default acceleration: Franka's ratio on every joint). Not given: the values in "
        'force, as for acceleration_limits.',
        derived=True,
    ),
    ParamSpec(
        'jerk_limiting',
        BOOL,
        True,
        'Hold the jerk limits too (false: acceleration limits only).',
    ),
    ParamSpec(
        'joint_limits_file',
        STRING,
        '',
        'A joint_limits YAML as MoveIt configs and ros2_control use it (joint_limits: '
        '<joint>: has_acceleration_limits, max_acceleration, has_jerk_limits, max_jerk, '
        'has_velocity_limits, max_velocity); its limits tighten the others. A file that is '
        'missing, malformed or names a joint the arm does not have is refused (FATAL at '
        'start-up). Published arms: share/singular_filter/config/limits/.',
    ),
    ParamSpec(
        'driver_rate_hz',
        DOUBLE,
        0.0,
        "The driver's control rate [Hz], at which it samples the command; 0 = rate_hz. A "
        'velocity (or position) controller holds each message, so at a driver rate above '
        "rate_hz every message's change is seen within one driver sample: the stream then "
        'changes by at most what one driver sample allows, a slower start. Feed such a '
        'controller at its own rate, or use command_interface trajectory. Must be >= '
        'rate_hz. Default 0, not the fastest common driver (1 kHz): assumed at 250 Hz, that '
        'would make every stop up to 16 times longer, motion after the operator let go; a '
        'faster driver is named here (the start-up line gives the rate the stream assumes).',
        ParamRange(0.0, 10000.0),
    ),
    ParamSpec(
        'driver_jitter_margin',
        DOUBLE,
        2.0,
        "Velocity and position interfaces: each message's change is at most 1/this of what "
        'one driver sample allows, so that this many messages arriving within one driver '
        'sample (transport jitter) still hold the limits [1]. Default 2: one late message.',
        ParamRange(1.0, 10.0),
    ),
    ParamSpec(
        'stale_state_stop',
        STRING,
        'ramp',
        'How the arm stops when the joint state goes stale: ramp = brake within the '
        'acceleration limits like every other stop (default: a stale state is usually a '
        'transport hiccup, and a stop over the limits would make a Franka abort with a '
        'reflex; the last command already respected the braking distance to every position '
        'limit, so the blind ramp stays inside them); immediate = zeros at once (the one '
        'exception to the limits, for a driver that brakes by itself). Measured at 5 cm/s '
        '(benchmarks.command_limits): the ramp stops within 0.04-0.34 s and 0.7-8.2 mm; '
        'immediate zeros read as 3.8-21x the acceleration limit.',
        choices=('ramp', 'immediate'),
    ),
    # --- output ---
    ParamSpec(
        'diagnostics_period',
        DOUBLE,
        1.0,
        'Period of /diagnostics [s]. Default 1 s, the rate diagnostic_aggregator and '
        'rqt_robot_monitor expect; per-cycle numbers are on ~/filter_state.',
        ParamRange(0.01, 60.0),
    ),
)

SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)

#: parameters whose change needs a restart (the model and the joint order)
READ_ONLY: frozenset[str] = frozenset(s.name for s in SPECS if s.read_only)
