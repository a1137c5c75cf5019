"""
``singular_filter_demo``: teleoperate the simulated PUMA through its wrist singularity.

    singular_filter_demo [--output results/demo.png] [--formulation pseudoinverse] ...
    python -m singular_filter.tools.demo --help

Three real ROS 2 processes talk over real DDS, exactly as on a robot:

    scripted_teleop --cmd_vel--> singular_filter --commands--> joint_simulator
                                      ^------------joint_states-------'

plus a monitor node in this process that records ``joint_states``,
``singular_filter/filter_state``, ``commands`` and ``cmd_vel``, prints a live status line,
and at the end prints a summary and saves a plot. The processes run on their own
``ROS_DOMAIN_ID`` (random unless ``--domain-id``) with localhost-only discovery (over UDP on
the loopback, no shared memory: ``--dds``), so the demo
neither hears nor disturbs another ROS graph. Their logs go to ``<output dir>/demo_logs``.

Sequence: start the filter and the simulator; wait until the filter reports a finite
σ̂_min (it has a joint state and runs); start the teleop; record until the teleop's script
ends (or ``--duration`` s after its first twist); stop the children with SIGINT (teleop first,
then the filter, which sends zero commands, then the simulator), SIGKILL after a grace
period, whatever happened. Exit status: 0 after a complete run (with ``--check``: only if
every check of the summary passed), 1 if the pipeline failed, 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from singular_filter.config_files import config_file
from singular_filter.core.command_stream import default_limits
from singular_filter.core.errors import SingularFilterError
from singular_filter.core.joint_limits_file import read_joint_limits
from singular_filter.core.solver import FORMULATIONS
from singular_filter.ros import dds_profile, filter_params as filter_spec
from singular_filter.ros.simulator_node import DIAGNOSTIC_NAME as SIMULATOR_DIAGNOSTICS
from singular_filter.tools.demo_report import (
    format_summary,
    plot_recording,
    Recorder,
    status_line,
    summarize,
)
from singular_filter.tools.demo_scenario import (
    DEFAULT_SCRIPT, filter_arguments, get_script, joint_drift, model_params,
    script_kinematics, SCRIPTS,
)
from std_msgs.msg import Float64MultiArray

_PACKAGE_PARENT = str(Path(__file__).resolve().parents[1])
_STARTUP_TIMEOUT = 60.0  # s for the filter to report its first solved cycle
_FILTER_RATE = filter_spec.SPEC_BY_NAME['rate_hz'].default
_GRACE = 5.0  # s a child gets to exit after SIGINT before it is killed


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='singular_filter_demo',
        description='Drive the simulated PUMA 560 through its wrist singularity with the '
        'singularity filter; print a live status, a summary and save a plot.',
    )
    p.add_argument(
        '--script',
        default=DEFAULT_SCRIPT,
        choices=sorted(s for s, v in SCRIPTS.items() if v.robot_model),
        help='teleop script (its robot model is simulated); default %(default)s',
    )
    p.add_argument(
        '--formulation',
        default='filtered',
        choices=FORMULATIONS,
        help="filter formulation; 'pseudoinverse' shows the undamped blow-up "
        '(default %(default)s)',
    )
    p.add_argument(
        '--output',
        default='results/demo.png',
        type=Path,
        help='plot file (PNG); default %(default)s',
    )
    p.add_argument(
        '--summary-json',
        type=Path,
        default=None,
        help='also write the summary as JSON to this file',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=None,
        help="stop this many seconds after the script's first twist (default: "
        'when the script ends)',
    )
    p.add_argument(
        '--speedup',
        type=float,
        default=1.0,
        help='play the script this many times faster along the same path '
        '(twists scaled up, durations down; the joint accelerations grow with its square, so '
        'near a singularity the filter slows the tip more and a script may end before it '
        'gets through); default %(default)s',
    )
    p.add_argument(
        '--domain-id',
        type=int,
        default=None,
        help="ROS_DOMAIN_ID for the demo's graph (default: random in 1-101)",
    )
    p.add_argument(
        '--filter-param',
        action='append',
        default=[],
        metavar='NAME:=VALUE',
        help='extra parameter for the filter node, e.g. max_joint_speed_ratio:=10 (repeatable)',
    )
    p.add_argument(
        '--dds',
        default=dds_profile.AUTO,
        choices=dds_profile.MODES,
        help='Fast DDS transport of every process of the demo: auto (default), under the '
        "demo's localhost discovery, is udp_loopback, config/fastdds_udp_loopback.xml: UDP "
        'on this machine without shared memory, whose port set-up stalls publishers when a '
        'process starts (README, "DDS transport"); fastdds_defaults is shared memory and UDP; '
        'your own RMW or Fast DDS settings win',
    )
    p.add_argument('--no-plot', action='store_true', help='skip the PNG')
    p.add_argument(
        '--check',
        action='store_true',
        help='exit with status 1 unless every check in the summary passed',
    )
    args = p.parse_args(argv)
    if not (math.isfinite(args.speedup) and 0.1 <= args.speedup <= 10.0):
        p.error(f'--speedup must lie in [0.1, 10], got {args.speedup}')
    if args.duration is not None and not args.duration > 0.0:
        p.error(f'--duration must be > 0 s, got {args.duration}')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        p.error(f'--domain-id must lie in [0, 232], got {args.domain_id}')
    for item in args.filter_param:
        if ':=' not in item:
            p.error(f'--filter-param {item!r}: write NAME:=VALUE')
    return args


class Monitor(Node):
    """Records the demo's topics into a :class:`Recorder` (callbacks only store)."""

    def __init__(self, recorder: Recorder, t0: float, **kwargs) -> None:
        super().__init__('singular_filter_demo_monitor', **kwargs)
        self.rec = recorder
        self.t0 = t0
        self.create_subscription(
            Float64MultiArray, 'singular_filter/filter_state', self._on_state, 100
        )
        self.create_subscription(JointState, 'joint_states', self._on_joints, 100)
        self.create_subscription(Float64MultiArray, 'commands', self._on_command, 100)
        self.create_subscription(Twist, 'cmd_vel', self._on_twist, 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _t(self) -> float:
        return time.monotonic() - self.t0

    def _on_state(self, msg: Float64MultiArray) -> None:
        label = msg.layout.dim[0].label if msg.layout.dim else ''
        self.rec.add_state(self._t(), label, list(msg.data))

    def _on_joints(self, msg: JointState) -> None:
        self.rec.add_joint_state(self._t(), list(msg.name), list(msg.position), list(msg.velocity))

    def _on_command(self, msg: Float64MultiArray) -> None:
        self.rec.add_command(self._t(), list(msg.data))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:  # the strict simulator's fault count
            if status.name == SIMULATOR_DIAGNOSTICS:
                values = {kv.key: kv.value for kv in status.values}
                self.rec.driver_faults = max(self.rec.driver_faults, int(values.get('faults', 0)))

    def _on_twist(self, msg: Twist) -> None:
        lin, ang = msg.linear, msg.angular
        self.rec.add_twist(self._t(), (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z))


class Child:
    """One node process; its output goes to a log file."""

    def __init__(self, name: str, module: str, params: dict, env: dict, log_dir: Path) -> None:
        self.name = name
        self.log_path = log_dir / f'{name}.log'
        cmd = [sys.executable, '-m', module, '--ros-args']
        for key, value in params.items():
            cmd += ['-p', f'{key}:={value}']
        self._log = open(self.log_path, 'w', encoding='utf-8')
        # Own session: a Ctrl-C in the terminal reaches only the demo, which then stops
        # the children in order.
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )

    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        """SIGINT, then SIGKILL after the grace period; always closes the log."""
        try:
            if self.running():
                self.proc.send_signal(signal.SIGINT)
                try:
                    self.proc.wait(timeout=_GRACE)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(timeout=_GRACE)
        finally:
            self._log.close()

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(f'    {ln}' for ln in text.splitlines()[-lines:])


class _Display:
    """Live status: rewritten in place on a terminal, one line per second otherwise."""

    def __init__(self) -> None:
        self.tty = sys.stdout.isatty()
        self._last = -math.inf
        self._width = 0

    def show(self, line: str) -> None:
        now = time.monotonic()
        if now - self._last < (0.1 if self.tty else 1.0):
            return
        self._last = now
        if self.tty:
            sys.stdout.write('\r' + line.ljust(self._width))
            self._width = len(line)
        else:
            sys.stdout.write(line + '\n')
        sys.stdout.flush()

    def finish(self) -> None:
        if self.tty and self._width:
            sys.stdout.write('\n')
            sys.stdout.flush()


def start_positions(script) -> dict:
    """Return the simulator parameters of the script's start pose (none: the home pose)."""
    if not script.start_pose:
        return {}
    return {'initial_positions': '[' + ', '.join(repr(float(x)) for x in script.start_pose) + ']'}


def _child_env(domain_id: int) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    # So that the children import this very package, installed or from a source tree.
    env['PYTHONPATH'] = os.pathsep.join(
        [_PACKAGE_PARENT] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    )
    return env


class _StopRequest:
    """
    SIGINT/SIGTERM handler that only records the request.

    Raising KeyboardInterrupt from the signal handler could interrupt rclpy in the middle of
    converting a message (it then surfaces as a RuntimeError); the demo's loops instead check
    :meth:`check` between callbacks and raise there.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous = {}

    def __enter__(self) -> '_StopRequest':
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def check(self) -> None:
        """Raise KeyboardInterrupt if a stop was requested."""
        if self.signum is not None:
            raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Run the demo described by ``args`` (see :func:`parse_args`); return the exit status."""
    script = get_script(args.script)
    kin = script_kinematics(script)
    domain_id = args.domain_id if args.domain_id is not None else random.randint(1, 101)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # for this process's participant and, through the environment, the children's
    transport = dds_profile.apply_to_this_process(args.dds)
    env = _child_env(domain_id)
    output = Path(args.output)
    log_dir = output.parent / 'demo_logs'
    log_dir.mkdir(parents=True, exist_ok=True)
    filter_params = {**model_params(script), **filter_arguments(script),
                     'formulation': args.formulation}
    # the arm's published limits, read by each node from its own copy of the file: the
    # simulator judges the filter's stream strictly, as a Franka would
    limits_file = config_file('limits', f'{script.robot_model}.yaml')
    node_limits = {} if limits_file is None else {'joint_limits_file': str(limits_file)}
    filter_params.update(node_limits)
    if kin.n < 6:
        filter_params['task_axes'] = 'vx,vy'
    for item in args.filter_param:
        key, value = item.split(':=', 1)
        filter_params[key.strip()] = value.strip()
    print(
        f'singular_filter demo: script {script.name!r} on {script.robot_model} '
        f'({script.description}); formulation {args.formulation!r}; '
        f'ROS_DOMAIN_ID={domain_id}; DDS: {transport}; logs in {log_dir}',
        flush=True,
    )

    context = Context()
    rclpy.init(
        context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO
    )
    acceleration = default_limits(kin.velocity_limits)[0]
    if limits_file is not None:
        given = read_joint_limits(str(limits_file), kin.joint_names).acceleration
        acceleration = np.where(np.isnan(given), acceleration, given)
    rec = Recorder(kin.joint_names, kin.velocity_limits, acceleration,
                   1.0 / float(filter_params.get('rate_hz', _FILTER_RATE)))
    children: list[Child] = []
    display = _Display()
    stop = _StopRequest().__enter__()
    code, interrupted, teleop_start, t_end = 0, False, None, None
    t0 = time.monotonic()
    executor = None
    try:
        monitor = Monitor(rec, t0, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(monitor)
        children.append(
            Child(
                'singular_filter', 'singular_filter.ros.filter_node', filter_params, env, log_dir
            )
        )
        children.append(
            Child(
                'joint_simulator',
                'singular_filter.ros.simulator_node',
                {
                    **model_params(script),
                    # the script's own start, not the central home pose
                    **start_positions(script),
                    'mode': 'strict',
                    **node_limits,
                },
                env,
                log_dir,
            )
        )

        def live() -> bool:
            return any(math.isfinite(s[0]) for s in rec.state[-5:])

        deadline = time.monotonic() + _STARTUP_TIMEOUT
        while not live():
            executor.spin_once(timeout_sec=0.05)
            stop.check()
            dead = [c for c in children if not c.running()]
            if dead or time.monotonic() > deadline:
                why = (
                    f'{dead[0].name} exited with status {dead[0].proc.returncode}'
                    if dead
                    else f'no solved filter cycle within {_STARTUP_TIMEOUT:g} s'
                )
                print(f'\ndemo failed: {why}', file=sys.stderr)
                for c in children:
                    print(f'  {c.name} log ({c.log_path}):\n{c.tail()}', file=sys.stderr)
                return 1
            display.show(status_line(rec, time.monotonic() - t0))

        teleop = Child(
            'scripted_teleop',
            'singular_filter.ros.scripted_teleop',
            {
                'script': script.name,
                'speed_scale': args.speedup,
                'time_scale': args.speedup,
                # the filter and this monitor: start only when both listen
                'wait_for_subscribers': 2,
            },
            env,
            log_dir,
        )
        children.insert(0, teleop)
        teleop_start = time.monotonic()
        while True:
            executor.spin_once(timeout_sec=0.01)
            stop.check()
            now = time.monotonic()
            display.show(status_line(rec, now - t0, script.singular_joint))
            # the script's clock starts with its first twist (after discovery)
            script_start = t0 + rec.twist_t[0] if rec.twist_t else teleop_start
            if args.duration is not None and now - script_start >= args.duration:
                break
            if not teleop.running():
                if t_end is None:
                    t_end = now + 0.3  # record the arm coming to rest
                if now >= t_end:
                    break
            dead = [c for c in children[1:] if not c.running()]
            if dead:
                print(
                    f'\ndemo failed: {dead[0].name} exited with status '
                    f'{dead[0].proc.returncode}:\n{dead[0].tail()}',
                    file=sys.stderr,
                )
                code = 1
                break
        if teleop.proc.poll() not in (None, 0):
            print(f'\ndemo: scripted_teleop failed:\n{teleop.tail()}', file=sys.stderr)
            code = 1
    except KeyboardInterrupt:
        interrupted, code = True, 130
    finally:
        t_stop = time.monotonic()
        display.finish()
        for child in children:
            child.stop()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown(context=context)
        stop.__exit__()

    start = rec.twist_t[0] if rec.twist_t else None  # recording time of the first twist
    duration = t_stop - t0 - (start if start is not None else 0.0)
    plot = None
    if not args.no_plot and rec.state:
        title = f'singular_filter demo: {script.name} on {script.robot_model}, {args.formulation}'
        plot = str(plot_recording(rec, output, title, script.singular_joint, t_start=start))
    summary = summarize(
        rec,
        script=script.name,
        formulation=args.formulation,
        duration_s=duration,
        singular_joint=script.singular_joint,
        plot=plot,
    )
    if interrupted:
        print('interrupted: summary of what was recorded')
    print(format_summary(summary), flush=True)
    drift = joint_drift(script, rec.joint_t, rec.positions, start, args.speedup)
    if drift:
        print(drift, flush=True)
    if args.summary_json is not None:
        args.summary_json.parent.mkdir(parents=True, exist_ok=True)
        args.summary_json.write_text(json.dumps(summary.as_dict(), indent=2, default=float))
    if code == 0 and args.check and not summary.ok:
        code = 1
    return code


def main(argv=None) -> int:
    """Console entry point ``singular_filter_demo``."""
    args = parse_args(argv)
    try:
        return run(args)
    except SingularFilterError as exc:
        print(f'singular_filter_demo: {exc}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
