"""
Fault injection on the running filter node: dropouts, bursts, parameter storms, garbage.

Whatever arrives, every published command is finite and within the velocity limits, the
fault is counted and reported, and the node keeps publishing. Run with ``-s`` to see the
measured latency from an input going stale to the first zero command.
"""

from dataclasses import replace
import math
import random
import time

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameters, QoSProfile
from singular_filter.core.status import Status
from singular_filter.ros import filter_config, filter_params, param_schema
from std_msgs.msg import Float64MultiArray
from test_filter_node import replay_matches, Rig

MOVE = ((0.05, -0.02, 0.03), (0.0, 0.1, 0.0))
LATENCIES: dict[str, list[float]] = {'joint_state_timeout': [], 'command_timeout': []}
#: what the first JOINT_STATE_STALE status may take beyond joint_state_timeout + 2 cycles here:
#: the peer, the filter and the recorder share one executor in one process, so the status also
#: waits for the callbacks queued before it and, on a loaded machine, for the process to be
#: scheduled (the watchdog counts only time the node ran). With the node scheduled the
#: watchdog itself stays within the 2 cycles (docs/node_loop.md, "The new watchdog"); in this
#: test the first stale status came 100.6-104.8 ms after the last state (two runs, 0.1 s
#: timeout: bound 158 ms).
STALE_ALLOWANCE = 0.05  # [s]


def assert_safe(rig):
    """Every command so far is finite and within the velocity limits in force."""
    limits = rig.node.controller.velocity_limits
    for c in rig.commands:
        assert c.shape == limits.shape and np.all(np.isfinite(c))
        assert np.all(np.abs(c) <= limits * (1 + 1e-12))


def first_zero_after(rig, t):
    """Receive time of the first all-zero command received after monotonic time ``t``."""
    for when, c in zip(rig.command_times, rig.commands):
        if when > t and not np.any(c):
            return when
    return None


@pytest.fixture(scope='module', autouse=True)
def report_latency():
    yield
    for name, values in LATENCIES.items():
        if values:
            print(
                f'\nstale -> first zero command, beyond {name}: worst '
                f'{1e3 * max(values):.1f} ms over {len(values)} dropouts '
                f'(loop period {1e3 / filter_params.SPEC_BY_NAME["rate_hz"].default:.1f} ms)'
            )


def test_joint_state_dropout_zeros_then_resumes(ros):
    """
    Check that the output is zero while joint states stop, and the core's once they resume.

    The stop begins (the first JOINT_STATE_STALE status) within joint_state_timeout + 2 cycles
    + STALE_ALLOWANCE of the last joint state sent; the stale->zero delay is recorded.
    """
    rig = Rig(ros, {'joint_state_timeout': 0.1})  # the default: the 108 ms target
    statuses = []  # (receive time, status_code: the last field of ~/filter_state)
    rig.peer.create_subscription(
        Float64MultiArray,
        '/singular_filter/filter_state',
        lambda m: statuses.append((time.monotonic(), m.data[-1])),
        QoSProfile(depth=1000),
    )
    timeout = rig.node.values['joint_state_timeout']
    bound = timeout + 2.0 / rig.node.values['rate_hz'] + STALE_ALLOWANCE
    rig.twist = MOVE
    for _ in range(3):
        assert rig.moving()
        rig.js_on = False
        assert rig.stopped()
        last_state = rig.last_js_time
        stale_at = last_state + timeout
        LATENCIES['joint_state_timeout'].append(first_zero_after(rig, stale_at) - stale_at)
        assert rig.states[-1].data[-1] == float(Status.JOINT_STATE_STALE)
        # the stop begins (first JOINT_STATE_STALE status) within timeout + 2 cycles
        first_stale = min(
            t for t, code in statuses if t > last_state and code == Status.JOINT_STATE_STALE
        )
        assert first_stale - last_state <= bound, (first_stale - last_state, bound)
        rig.js_on = True
    assert rig.moving()
    assert rig.events.count('reset') == 3  # each recovery re-initialises the estimate
    assert replay_matches(rig.events, rig.reference())
    assert rig.node.counters.stale_joint_state_cycles > 0
    assert_safe(rig)


def test_command_dropout_zeros_with_measured_latency(ros):
    """When the operator goes silent the output is zero one timeout later; delay recorded."""
    rig = Rig(ros, {'command_timeout': 0.05, 'stamp_max_age': 0.05})
    for _ in range(3):
        rig.twist = MOVE
        assert rig.moving()
        rig.twist = None
        assert rig.stopped()
        stale_at = rig.last_twist_time + rig.node.values['command_timeout']
        LATENCIES['command_timeout'].append(first_zero_after(rig, stale_at) - stale_at)
    assert_safe(rig)


def test_command_burst_at_ten_times_loop_rate(ros):
    """
    Check that a burst of ten twists per loop period is handled safely.

    The core only ever sees twists between those that were sent (the stream blends a change
    of command in task space, core.command_stream), at most slowed uniformly, the latest
    wins, the node keeps its cycle, and every output is safe.
    """
    rig = Rig(ros)
    assert ros.spin_until(
        lambda: (
            rig.node.last_tick is not None and rig.node.last_tick.status == Status.COMMAND_STALE
        ),
        3.0,
    )
    period = 1.0 / rig.node.values['rate_hz']
    sent = []
    cycles_before = rig.node.counters.cycles
    deadline = time.monotonic() + 0.5
    k = 0
    while time.monotonic() < deadline:
        for _ in range(10):
            k += 1
            vx = 0.05 * math.sin(0.01 * k)
            rig.twist = ((vx, 0.02, 0.0), (0.0, 0.0, 0.05))
            rig.publish_twist()
            sent.append(np.array([vx, 0.02, 0.0, 0.0, 0.0, 0.05]))
        ros.spin_for(period)
    rig.twist = None
    assert ros.spin_until(lambda: np.array_equal(rig.calls[-1][1], sent[-1]), 2.0)
    seen = [c[1] for c in rig.calls if np.any(c[1])]
    lo, hi = np.min(sent, axis=0), np.max(sent, axis=0)
    # A blend of sent twists, possibly slowed uniformly (the contract's last resort, status
    # ACCELERATION_LIMITED): s = r b with b in the box of the sent twists and 0 < r <= 1.
    # Every sent twist has vy = 0.02, so r = s_y / 0.02.
    scales = [s[1] / 0.02 for s in seen]
    assert seen and all(0.0 < r <= 1.0 + 1e-12 for r in scales)
    assert all(((s / r >= lo - 1e-12) & (s / r <= hi + 1e-12)).all() for s, r in zip(seen, scales))
    assert rig.node.counters.cycles > cycles_before and rig.node.counters.twist_rejected == 0
    assert replay_matches(rig.events, rig.reference())
    assert_safe(rig)


# (name, value) candidates for the storm: valid, out of range, wrong type, and values whose
# validity depends on what was set before them (cross-field rules).
STORM = [
    ('max_joint_speed_ratio', 3),
    ('max_joint_speed_ratio', 8.0),
    ('max_joint_speed_ratio', 1e-5),
    ('lambda_max', 0.05),
    ('lambda_max', 0.3),
    ('lambda_max', 0),
    ('formulation', 'variable'),
    ('formulation', 'constant'),
    ('formulation', 'bogus'),
    ('damping_law', 'residual'),
    ('damping_law', 'joint_speed'),
    ('rate_hz', 100),
    ('rate_hz', 400.0),
    ('rate_hz', 0.5),
    ('twist_scale_linear', 0.5),
    ('twist_scale_linear', 2),
    ('command_timeout', 0.3),
    ('stamp_max_age', 0.2),
    ('stamp_max_age', 0.6),
    ('task_axes', 'vx,vy,vz'),
    ('task_axes', 'vx,vy,vz,wx,wy,wz'),
    ('task_axes', 'bad'),
    ('alpha_max', 0.01),
    ('alpha_law', 'constant'),
    ('max_joint_speed_ratio', 'fast'),
    ('robot_model', 'planar_2link'),
    ('velocity_limit_scale', 0.5),
]


def _predict(values, name, value):
    """Return what the node must decide for one set: accepted (and the new set) or refused."""
    spec = filter_params.SPEC_BY_NAME[name]
    prospective = {**values, name: value}
    if spec.read_only or filter_config.validate(prospective):
        return False, values
    return True, {**values, name: param_schema.coerce(spec, value)}


def test_parameter_storm_while_moving(ros):
    """
    Check that forty parameter sets fired without waiting while the arm moves are handled.

    Each is accepted or refused exactly as filter_config.validate decides in arrival order,
    the final configuration is the one those decisions imply, and every output stays safe.
    """
    rig = Rig(ros)
    # The client's response history must hold the whole storm: the EventsExecutor answers
    # queued requests in bursts, and a client with the default history (10) that has not
    # taken its answers yet keeps only the last 10 and loses the rest. With a history that
    # holds them all, every one of the 40 is answered, as this test checks.
    client = AsyncParameterClient(rig.peer, 'singular_filter', qos_profile=qos_profile_parameters)
    assert client.wait_for_services(5.0)
    rig.twist = MOVE
    assert rig.moving()
    rng = random.Random(3)
    storm = [rng.choice(STORM) for _ in range(40)]
    expected = dict(rig.node.values)
    futures = [client.set_parameters([Parameter(n, value=v)]) for n, v in storm]
    assert ros.spin_until(lambda: all(f.done() for f in futures), 10.0)
    for (name, value), future in zip(storm, futures):
        accepted, expected = _predict(expected, name, value)
        (result,) = future.result().results
        assert result.successful == accepted, (name, value, result.reason)
    assert rig.node.values == expected
    # the controller's config is the parameters' plus the stream's braking (command_stream)
    in_force = replace(rig.node.controller.config, braking_deceleration=None, braking_lag=0.0)
    assert in_force == filter_config.build_config(expected, rig.node.kinematics)
    ros.spin_for(0.1)
    assert_safe(rig)


def _nan_twist(rig):
    rig.twist = ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))


def _huge_twist(rig):
    rig.twist = ((1e3, 0.0, 0.0), (0.0, 0.0, 0.0))


def _future_stamp(rig):
    rig.twist_frame, rig.stamp_offset = 'base_link', 10.0


def _unknown_frame(rig):
    rig.twist_frame = 'world'


def _mutate(fn):
    def inject(rig):
        rig.js_mutator = fn

    return inject


def _nan_position(msg):
    msg.position[msg.name.index('joint3')] = math.nan
    return msg


def _missing_joint(msg):
    i = msg.name.index('joint4')
    del msg.name[i]
    del msg.position[i]
    return msg


def _short_positions(msg):
    msg.position = list(msg.position)[:-1]
    return msg


def _duplicate_name(msg):
    msg.name = list(msg.name) + ['joint2']
    msg.position = list(msg.position) + [0.7]
    return msg


FAULTS = [  # (injector, counter that records it, status while it lasts)
    (_nan_twist, 'twist_rejected', Status.INPUT_REJECTED),
    (_huge_twist, 'twist_rejected', Status.INPUT_REJECTED),
    (_future_stamp, 'stamp_rejected', Status.INPUT_REJECTED),
    (_unknown_frame, 'unknown_frame', Status.INPUT_REJECTED),
    (_mutate(_nan_position), 'joint_state_rejected', Status.JOINT_STATE_STALE),
    (_mutate(_missing_joint), 'joint_state_rejected', Status.JOINT_STATE_STALE),
    (_mutate(_short_positions), 'joint_state_rejected', Status.JOINT_STATE_STALE),
    (_mutate(_duplicate_name), 'joint_state_rejected', Status.JOINT_STATE_STALE),
]


FAULT_IDS = [
    'nan_twist',
    'huge_twist',
    'future_stamp',
    'unknown_frame',
    'nan_position',
    'missing_joint',
    'short_positions',
    'duplicate_name',
]


@pytest.mark.parametrize('inject,counter,status', FAULTS, ids=FAULT_IDS)
def test_bad_input_never_reaches_the_output(ros, inject, counter, status):
    """
    Check that no non-finite value reaches the core or the output.

    A bad twist stops the arm at once, a bad joint state is ignored until the state goes
    stale; the fault is counted on /diagnostics; the node keeps publishing and recovers when
    good input returns.
    """
    rig = Rig(ros, {'diagnostics_period': 0.1})
    rig.twist = MOVE
    assert rig.moving()
    inject(rig)
    assert rig.stopped()
    assert ros.spin_until(lambda: rig.states[-1].data[-1] == float(status), 2.0)
    assert getattr(rig.node.counters, counter) > 0
    start = len(rig.diagnostics)
    assert ros.spin_until(lambda: len(rig.diagnostics) > start, 2.0)
    values = {kv.key: kv.value for kv in rig.diagnostics[-1].status[0].values}
    assert int(values[counter]) > 0
    for q, twist, _, out, _h in rig.calls:
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(twist))
    count = len(rig.commands)
    assert ros.spin_until(lambda: len(rig.commands) > count + 5, 2.0)  # still publishing
    rig.twist, rig.twist_frame, rig.stamp_offset, rig.js_mutator = MOVE, None, 0.0, None
    assert rig.moving()
    assert_safe(rig)
