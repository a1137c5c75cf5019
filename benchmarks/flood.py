"""
Fuzz and flood the running filter node over DDS, and check every command it publishes.

Processes: the simulator (PUMA 560, joint_states at 250 Hz), the filter node (250 Hz) and a
sender (this module with ``--send``); this process is the checker. The sender publishes,
paced at ``--rate`` messages per second:

- ``cmd_vel`` (Twist) and ``cmd_vel_stamped`` (TwistStamped) whose components are drawn
  from NaN, ±Inf, ±1e308, ±1e-308, 5e-324, ±0, just over the speed limits and ordinary
  values; stamped ones with frame ids empty, the base, the tip, unknown or 10 000 characters
  long, and stamps zero, now, far past, far future or with an out-of-range nanosec;
- ``joint_states`` (JointState) with names missing, duplicated, permuted, extra or empty
  and positions/velocities of the wrong length or with NaN/Inf/huge values;
- a rogue ``joint_states`` publisher beside the simulator (its own node): our joint
  names in order with plausible but wrong positions, inside and outside the limits;
- parameter sets through ``rclpy.parameter_client.AsyncParameterClient``: every parameter
  of the node (and unknown names) with a value of every ROS parameter type, valid values
  (defaults, range ends, choices) and invalid ones (out of range, NaN, ±Inf, wrong type,
  unset), one by one and atomically.

The checker records every command on ``commands`` and counts those that are non-finite,
of the wrong length or over the URDF's velocity limits (the ceiling whatever the
parameters: ``velocity_limits`` can only tighten them and ``velocity_limit_scale`` <= 1).
Parameter sets start halfway through the message flood (so the first half shows the rate
held on messages alone) and go on after it until every generated set was sent once.
Afterwards it restores every writable parameter's default, checks the node is alive and
that a good twist (+x, then -x) gives non-zero, opposite commands.

``python -m benchmarks.flood [--messages 100000] [--rate 5000] [--param-sets N]``
``SINGULAR_FILTER_BENCH_DOMAIN`` sets the ROS domain (default 65).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from benchmarks.node_loop import FILTER_MODULE, PUMA_JOINTS
from benchmarks.processes import spawn, stop
import numpy as np

DOMAIN_ID = int(os.environ.get('SINGULAR_FILTER_BENCH_DOMAIN', '65'))
NODE = 'singular_filter'
PARAMS_MODULE = 'singular_filter.ros.filter_params'

_SPECIALS = (
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    1e-308,
    -1e-308,
    5e-324,
    0.0,
    -0.0,
)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return spawn(args, log, DOMAIN_ID)


# ----------------------------------------------------------------------------- content
class Fuzz:
    """Adversarial content, drawn from a seeded generator."""

    def __init__(self, seed: int, lower: np.ndarray, upper: np.ndarray, tip: str, base: str):
        self.rng = np.random.default_rng(seed)
        self.lower, self.upper = lower, upper
        self.frames = ('', base, tip, 'no_such_frame', 'x' * 10_000, 'ü/ñ\u0000?')

    def number(self) -> float:
        """Return a special value, a value near the speed limits or an ordinary one."""
        r = self.rng.random()
        if r < 0.4:
            return float(self.rng.choice(_SPECIALS))
        if r < 0.55:
            return float(self.rng.choice((-1.0, 1.0)) * self.rng.uniform(1.0, 20.0))
        return float(self.rng.normal(0.0, 0.05))

    def vector(self, msg) -> None:
        """Fill a Vector3 field."""
        msg.x, msg.y, msg.z = self.number(), self.number(), self.number()

    def stamp(self, header, now: float) -> None:
        """Set a stamp: zero, now, far past/future, or an out-of-range nanosec."""
        r = self.rng.integers(6)
        sec, nsec = {
            0: (0, 0),
            1: (int(now), int((now % 1) * 1e9)),
            2: (int(now) - 3600, 0),
            3: (2**31 - 1, 999_999_999),
            4: (-(2**31), 0),
            5: (int(now), 2**32 - 1),
        }[int(r)]
        header.stamp.sec, header.stamp.nanosec = sec, nsec

    def names(self) -> list[str]:
        """Return joint names: ours, permuted, missing, duplicated, extra or empty."""
        names = list(PUMA_JOINTS)
        r = self.rng.integers(6)
        if r == 0:
            self.rng.shuffle(names)
        elif r == 1:
            names = names[: int(self.rng.integers(0, 6))]
        elif r == 2:
            names = names + [names[0]]
        elif r == 3:
            names = names + ['gripper', 'x' * 1000]
        elif r == 4:
            names = []
        return names

    def values(self, n: int) -> list[float]:
        """Return n positions: special, inside or outside the limits, wrong length."""
        m = n if self.rng.random() < 0.7 else int(self.rng.integers(0, 12))
        out = self.rng.uniform(-4.0, 4.0, m)
        for i in range(m):
            if self.rng.random() < 0.2:
                out[i] = self.rng.choice(_SPECIALS)
        return out.tolist()

    def rogue(self) -> list[float]:
        """Return plausible positions, one in ten outside the joint limits."""
        q = self.rng.uniform(self.lower, self.upper)
        if self.rng.random() < 0.1:
            i = int(self.rng.integers(len(q)))
            q[i] = self.upper[i] + self.rng.uniform(0.01, 1.0)
        return q.tolist()


def parameter_sets(specs, rng: np.random.Generator) -> list[list]:
    """Return lists of rclpy Parameters: every parameter with every type, valid and invalid."""
    from rclpy.parameter import Parameter

    T = Parameter.Type
    typed = [
        (T.BOOL, True),
        (T.BOOL, False),
        (T.INTEGER, 0),
        (T.INTEGER, -1),
        (T.INTEGER, 1),
        (T.INTEGER, 2**63 - 1),
        (T.DOUBLE, math.nan),
        (T.DOUBLE, math.inf),
        (T.DOUBLE, -math.inf),
        (T.DOUBLE, 0.0),
        (T.DOUBLE, -1.0),
        (T.DOUBLE, 1e308),
        (T.DOUBLE, 5e-324),
        (T.STRING, ''),
        (T.STRING, 'garbage'),
        (T.STRING, 'x' * 10_000),
        (T.BYTE_ARRAY, [b'\x00', b'\xff']),
        (T.BOOL_ARRAY, [True, False]),
        (T.INTEGER_ARRAY, [1, 2, 3]),
        (T.INTEGER_ARRAY, [0] * 6),
        (T.DOUBLE_ARRAY, [math.nan] * 6),
        (T.DOUBLE_ARRAY, [1.0] * 6),
        (T.DOUBLE_ARRAY, [-1.0, 0.0]),
        (T.STRING_ARRAY, ['a', 'b']),
        (T.STRING_ARRAY, list(PUMA_JOINTS)),
        (T.NOT_SET, None),
    ]
    names = [s.name for s in specs] + ['no_such_parameter', 'use_sim_time']
    sets = [[Parameter(n, t, v)] for n in names for t, v in typed]
    for s in specs:  # the valid ones, and out-of-range ones of the right type
        valid = [s.default]
        if s.bounds is not None:
            lo, hi = s.bounds.low, s.bounds.high
            valid += [lo, hi, float(rng.uniform(lo, hi))]
            valid += [lo - 1.0, hi * 10.0 + 1.0]  # invalid, right type
        if s.choices:
            valid += list(s.choices) + ['not_a_choice']
        for v in valid:
            if isinstance(s.default, float) or s.kind == 'double':
                v = float(v) if not isinstance(v, str) else v
            elif s.kind == 'integer' and not isinstance(v, str):
                v = int(v)
            try:
                sets.append([Parameter(s.name, value=v)])
            except TypeError:
                pass
    return sets


# ----------------------------------------------------------------------------- sender
def send(messages: int, rate: float, param_sets: int, out: Path, seed: int = 0) -> None:
    """Sender process: the flood (see the module docstring); writes its counts to `out`."""
    from geometry_msgs.msg import Twist, TwistStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from singular_filter.core.kinematics import ArmKinematics

    params = __import__(PARAMS_MODULE, fromlist=['SPECS'])
    k = ArmKinematics.load('puma560', joint_names=list(PUMA_JOINTS))
    fuzz = Fuzz(seed, k.lower, k.upper, k.tip_frame, k.base_frame)
    rclpy.init()
    node = rclpy.create_node('flood_sender')
    rogue_node = rclpy.create_node('rogue_joint_state_broadcaster')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    tw = node.create_publisher(Twist, 'cmd_vel', qos)
    tws = node.create_publisher(TwistStamped, 'cmd_vel_stamped', qos)
    js = node.create_publisher(JointState, 'joint_states', qos)
    rogue = rogue_node.create_publisher(JointState, 'joint_states', 10)
    client = AsyncParameterClient(node, NODE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(rogue_node)
    client.wait_for_services(10.0)
    sets = parameter_sets(params.SPECS, fuzz.rng)
    counts = dict.fromkeys(
        ('twist', 'twist_stamped', 'joint_state', 'rogue_joint_state', 'parameter_sets'), 0
    )
    answers = {'accepted': 0, 'refused': 0, 'no_answer': 0}
    pending = []
    batch = 50
    period = batch / rate
    t_start = time.monotonic()
    counts['started_at'] = t_start
    n_sent = 0
    k_param = 0
    if param_sets <= 0:
        param_sets = len(sets)
    order = fuzz.rng.permutation(len(sets))
    while n_sent < messages or counts['parameter_sets'] < param_sets:
        now = time.time()
        for _ in range(batch if n_sent < messages else 0):
            r = fuzz.rng.random()
            if r < 0.35:
                msg = Twist()
                fuzz.vector(msg.linear)
                fuzz.vector(msg.angular)
                tw.publish(msg)
                counts['twist'] += 1
            elif r < 0.6:
                msg = TwistStamped()
                fuzz.vector(msg.twist.linear)
                fuzz.vector(msg.twist.angular)
                msg.header.frame_id = str(fuzz.rng.choice(fuzz.frames))
                fuzz.stamp(msg.header, now)
                tws.publish(msg)
                counts['twist_stamped'] += 1
            elif r < 0.9:
                msg = JointState()
                fuzz.stamp(msg.header, now)
                msg.name = fuzz.names()
                msg.position = fuzz.values(len(msg.name))
                msg.velocity = fuzz.values(len(msg.name))
                js.publish(msg)
                counts['joint_state'] += 1
            else:
                msg = JointState()
                fuzz.stamp(msg.header, now)
                msg.name = list(PUMA_JOINTS)
                msg.position = fuzz.rogue()
                rogue.publish(msg)
                counts['rogue_joint_state'] += 1
            n_sent += 1
        # parameter sets from the second half of the flood on, so that the first half shows
        # the rate held on messages alone; up to 8 in flight (the service's request queue
        # holds 10, a request beyond it is dropped unanswered)
        pending = [f for f in pending if not f.done() or _tally(f, answers)]
        if n_sent >= messages // 2 and 'half_at' not in counts:
            counts['half_at'] = time.monotonic()
        if n_sent >= messages and 'flood_end' not in counts:
            counts['flood_end'] = time.monotonic()
        while 'half_at' in counts and len(pending) < 8 and counts['parameter_sets'] < param_sets:
            chosen = sets[order[k_param % len(sets)]]
            k_param += 1
            call = client.set_parameters_atomically if k_param % 5 == 0 else client.set_parameters
            pending.append(call(chosen))
            counts['parameter_sets'] += 1
        executor.spin_once(timeout_sec=0.0)
        if n_sent >= messages:  # the flood is over: the remaining parameter sets
            executor.spin_once(timeout_sec=0.01)
            continue
        due = t_start + (n_sent / batch) * period
        while time.monotonic() < due:
            executor.spin_once(timeout_sec=max(due - time.monotonic(), 0.0))
    deadline = time.monotonic() + 5.0
    while pending and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        pending = [f for f in pending if not f.done() or _tally(f, answers)]
    answers['no_answer'] += len(pending)
    counts['seconds'] = time.monotonic() - t_start
    out.write_text(json.dumps({'sent': counts, 'parameter_answers': answers}))
    node.destroy_node()
    rogue_node.destroy_node()
    rclpy.try_shutdown()


def _tally(future, answers: dict) -> bool:
    """Count a finished parameter call; return False (drop it from the pending list)."""
    try:
        results = future.result().results
        for r in results:
            answers['accepted' if r.successful else 'refused'] += 1
    except Exception:  # noqa: BLE001  a failed call is an answer too
        answers['refused'] += 1
    return False


# ----------------------------------------------------------------------------- checker
class Checker:
    """Record and check every command; publish good twists on request."""

    def __init__(self, context, limits: np.ndarray):
        from geometry_msgs.msg import Twist
        from rclpy.node import Node
        from rclpy.qos import QoSProfile
        from std_msgs.msg import Float64MultiArray

        self.node = Node('flood_checker', context=context)
        self.limits = limits
        self.times: list[float] = []
        self.last = np.zeros(len(limits))
        self.non_finite = self.over_limit = self.wrong_length = 0
        self.worst_ratio = 0.0
        self._twist = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self._Twist = Twist
        self.node.create_subscription(
            Float64MultiArray, 'commands', self._on_cmd, QoSProfile(depth=1000)
        )

    def _on_cmd(self, msg) -> None:
        self.times.append(time.monotonic())
        q = np.asarray(msg.data, dtype=float)
        if q.shape != self.limits.shape:
            self.wrong_length += 1
            return
        if not np.all(np.isfinite(q)):
            self.non_finite += 1
            return
        ratio = float(np.max(np.abs(q) / self.limits))
        self.worst_ratio = max(self.worst_ratio, ratio)
        if ratio > 1.0 + 1e-9:
            self.over_limit += 1
        self.last = q

    def twist(self, vx: float) -> None:
        """Publish a good twist along base x."""
        msg = self._Twist()
        msg.linear.x = vx
        self._twist.publish(msg)


def _spin(executor, seconds: float, every=None, period: float = 0.02) -> None:
    end, next_call = time.monotonic() + seconds, 0.0
    while time.monotonic() < end:
        if every is not None and time.monotonic() >= next_call:
            every()
            next_call = time.monotonic() + period
        executor.spin_once(timeout_sec=0.005)


def _restore_defaults(node, executor, specs) -> tuple[int, int]:
    """Set every writable parameter to its default; return (accepted, refused)."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(node, NODE)
    client.wait_for_services(5.0)
    plist = []
    for s in specs:
        if s.read_only or s.derived:
            continue
        if isinstance(s.default, list) and not s.default:
            continue  # an empty-list default cannot be typed; the flood never set one valid
        plist.append(Parameter(s.name, value=s.default))
    future = client.set_parameters(plist)
    executor.spin_until_future_complete(future, timeout_sec=10.0)
    if not future.done():
        return 0, len(plist)
    ok = sum(r.successful for r in future.result().results)
    return ok, len(plist) - ok


def run(messages: int, rate: float, param_sets: int, logdir: Path) -> dict:
    """Start everything, flood, check, return the figures."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from singular_filter.core.kinematics import ArmKinematics

    params = __import__(PARAMS_MODULE, fromlist=['SPECS'])
    logdir.mkdir(parents=True, exist_ok=True)
    limits = ArmKinematics.load('puma560', joint_names=list(PUMA_JOINTS)).velocity_limits
    py = sys.executable
    sim = _start(
        [py, '-m', 'singular_filter.ros.simulator_node', '--ros-args', '-p', 'rate_hz:=250.0'],
        logdir / 'sim.log',
    )
    filt = _start(
        [py, '-m', FILTER_MODULE, '--ros-args', '-p', 'robot_model:=puma560']
        + ['-p', 'joint_names:=[' + ','.join(PUMA_JOINTS) + ']'],
        logdir / 'filter.log',
    )
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    sender = None
    try:
        chk = Checker(context, np.asarray(limits, dtype=float))
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(chk.node)
        _spin(ex, 8.0)
        if len(chk.times) < 50:
            raise RuntimeError(f'no commands from the filter node; see {logdir}')
        out = logdir / 'sender.json'
        out.unlink(missing_ok=True)
        n0, t0 = len(chk.times), time.monotonic()
        sender = _start(
            [py, '-m', 'benchmarks.flood', '--send', str(out)]
            + ['--messages', str(messages), '--rate', str(rate), '--param-sets', str(param_sets)],
            logdir / 'sender.log',
        )
        while sender.poll() is None:
            ex.spin_once(timeout_sec=0.01)
        t1, n1 = time.monotonic(), len(chk.times)
        times = np.array(chk.times[n0:n1])
        gaps = np.diff(times)
        sent = json.loads(out.read_text()) if out.exists() else {}
        half = sent.get('sent', {}).pop('half_at', t1)
        flood_end = sent.get('sent', {}).pop('flood_end', t1)
        second = times[(times >= half) & (times < flood_end)]
        start = sent.get('sent', {}).pop('started_at', t0)
        first = times[(times >= start) & (times < half)]
        _spin(ex, 0.5)
        alive = filt.poll() is None
        restored = _restore_defaults(chk.node, ex, params.SPECS) if alive else (0, 0)
        _spin(ex, 1.0, lambda: chk.twist(0.02))
        plus = chk.last.copy()
        _spin(ex, 1.0, lambda: chk.twist(-0.02))
        minus = chk.last.copy()
        responds = bool(np.linalg.norm(plus) > 0 and float(plus @ minus) < 0)
        result = {
            **sent,
            'commands_checked': len(chk.times),
            'non_finite': chk.non_finite,
            'over_limit': chk.over_limit,
            'wrong_length': chk.wrong_length,
            'worst_speed_over_limit': chk.worst_ratio,
            'command_rate_during_flood_hz': (n1 - n0) / (t1 - t0),
            'command_rate_first_half_hz': len(first) / max(half - start, 1e-9),
            'command_rate_second_half_hz': len(second) / max(flood_end - half, 1e-9),
            'longest_command_gap_ms': float(gaps.max() * 1e3) if len(gaps) else math.nan,
            # wall-clock start of that gap, to find it in the node's log
            'longest_gap_wall': (
                float(times[int(np.argmax(gaps))] + time.time() - time.monotonic())
                if len(gaps)
                else math.nan
            ),
            'flood_seconds': t1 - t0,
            'alive_after': alive and filt.poll() is None,
            'defaults_restored': restored,
            'responds_to_good_twist': responds,
            'command_plus_x': plus.tolist(),
            'command_minus_x': minus.tolist(),
        }
        ex.shutdown()
        chk.node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        if sender is not None:
            stop(sender)
        stop(filt)
        stop(sim)
    return result


def report(r: dict) -> str:
    """Return the figures as Markdown lines."""
    sent = r.get('sent', {})
    inputs = sum(v for k, v in sent.items() if k != 'seconds')
    kinds = ', '.join(f'{k} {v}' for k, v in sent.items() if k != 'seconds')
    return '\n'.join(
        [
            f'- inputs sent: {inputs} ({kinds}) in {sent.get("seconds", math.nan):.1f} s',
            f'- parameter answers: {r.get("parameter_answers")}',
            f'- commands checked: {r["commands_checked"]}; non-finite {r["non_finite"]}, '
            f'over the velocity limits {r["over_limit"]} (largest |qdot_i|/limit_i '
            f'{r["worst_speed_over_limit"]:.3f}), wrong length {r["wrong_length"]}',
            f'- command rate (rate_hz 250): {r["command_rate_first_half_hz"]:.1f} Hz in the '
            f'first half of the message flood (messages only), '
            f'{r["command_rate_second_half_hz"]:.1f} Hz in the second (messages and parameter '
            f'sets, rate_hz among them), {r["command_rate_during_flood_hz"]:.1f} Hz from start '
            f'to the last parameter set; longest gap {r["longest_command_gap_ms"]:.1f} ms '
            f'(from {r["longest_gap_wall"]:.3f}, wall clock, to find in the node log)',
            f'- node alive afterwards: {r["alive_after"]}; defaults restored '
            f'(accepted, refused): {r["defaults_restored"]}; responds to a good twist '
            f'(+x then -x give non-zero, opposite commands): {r["responds_to_good_twist"]}',
        ]
    )


def main(argv=None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--messages', type=int, default=100_000)
    ap.add_argument('--rate', type=float, default=5000.0, help='messages per second')
    ap.add_argument('--param-sets', type=int, default=0, help='0: every generated set once')
    ap.add_argument('--logs', type=Path, default=Path('results/bench/flood_logs'))
    ap.add_argument('--send', type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.send:
        send(args.messages, args.rate, args.param_sets, args.send)
        return 0
    r = run(args.messages, args.rate, args.param_sets, args.logs)
    print(report(r))
    return 0 if r['non_finite'] == r['over_limit'] == 0 and r['responds_to_good_twist'] else 1


if __name__ == '__main__':
    sys.exit(main())
