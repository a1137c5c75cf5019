"""
The command stream end to end: filter, speed governor and shaper in closed loop.

Random operator sequences (key presses, reversals, releases), singular poses included, each
joint integrated from the published command: every limit holds at every cycle, stops end in
exact zeros, and no joint passes its position margin.
"""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from singular_filter.core.command_shaper import HOLD, INTERPOLATE
from singular_filter.core.command_stream import (
    CommandStream,
    default_limits,
    StreamSettings,
)
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.ros.filter_config import build_config

PUMA = ArmKinematics.from_builtin('puma560')
T = 0.004
DEG = math.pi / 180.0
POSES = {
    'home': np.array([0.0, -30.0, 195.0, 0.0, 60.0, 0.0]) * DEG,
    'wrist': np.array([0.0, -45.0, 135.0, 0.0, 0.5, 0.0]) * DEG,  # θ5 ≈ 0: singular
    'near_limit': np.array([0.0, -30.0, 195.0, 0.0, 98.0, 0.0]) * DEG,  # θ5 2° from its margin
}
KEYS = [np.zeros(6)] + [s * np.eye(6)[i] * (0.05 if i < 3 else 0.3)
                        for i in range(6) for s in (1.0, -1.0)]

#: Franka-like limits on every joint, and the defaults derived from the velocity limits
LIMITS = {
    'franka_like': ((10.0,) * 6, (5000.0,) * 6),
    'default': tuple(tuple(x.tolist()) for x in default_limits(PUMA.velocity_limits)),
}


def make(sampling=HOLD, limits='franka_like', margin=2.0):
    acc, jerk = LIMITS[limits]
    settings_ = StreamSettings(acc, jerk, sampling=sampling, jitter_margin=margin)
    return CommandStream(PUMA, build_config({}, PUMA), settings_, T)


def judge(v: np.ndarray):
    a = np.diff(v, axis=0) / T
    j = np.diff(a, axis=0) / T
    return np.abs(v).max(0), np.abs(a).max(0), np.abs(j).max(0)


def drive(stream, q, plan):
    """Run the plan [(key index, cycles)] then a stop; return commands and positions."""
    vs, qs = [np.zeros(6)], [q.copy()]
    for key, cycles in plan:
        for _ in range(cycles):
            v = stream.update(q, KEYS[key], 'base', 0.0).qdot if key else stream.brake().qdot
            q = q + v * T
            vs.append(v)
            qs.append(q.copy())
    for _ in range(2000):
        v = stream.brake().qdot
        q = q + v * T
        vs.append(v)
        qs.append(q.copy())
        if stream.at_rest:
            break
    return np.array(vs), np.array(qs)


plans = st.lists(st.tuples(st.integers(0, len(KEYS) - 1), st.integers(1, 80)),
                 min_size=1, max_size=5)


@pytest.mark.parametrize('sampling', [HOLD, INTERPOLATE])
@pytest.mark.parametrize('limits', sorted(LIMITS))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pose=st.sampled_from(sorted(POSES)), plan=plans)
def test_every_limit_holds_at_every_cycle(sampling, limits, pose, plan):
    stream = make(sampling, limits)
    v, q = drive(stream, POSES[pose], plan)
    acc, jerk = (np.array(x) for x in LIMITS[limits])
    B, C = stream.limits.step_bounds()
    vmax, amax, jmax = judge(v)
    assert (vmax <= stream.controller.velocity_limits).all()
    # the stream's own boxes (the driver-sample view: test_command_shaper), and the limits
    assert (np.abs(np.diff(v, axis=0)) <= B * (1 + 1e-9)).all()
    assert (amax <= acc * (1 + 1e-9)).all() and (jmax <= jerk * (1 + 1e-9)).all()
    assert stream.at_rest and not v[-1].any(), 'the stop ends in exact zeros'
    assert stream.shaper.clips == 0
    margin = stream.controller.config.position_margin
    inside = (q >= PUMA.lower + margin - 1e-9) & (q <= PUMA.upper - margin + 1e-9)
    started_inside = inside[0]
    assert inside[:, started_inside].all(), 'a joint passed its position margin'


def test_a_joint_driven_into_its_limit_brakes_before_the_margin_band():
    """θ5 driven towards its upper limit at full wrist speed: it stops outside the band."""
    stream = make()
    q = POSES['near_limit'].copy()
    q[4] = PUMA.upper[4] - 0.3  # 0.3 rad from the limit
    margin = stream.controller.config.position_margin
    twist = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # a tip rotation that turns joint 5 up: found from the Jacobian's column
    J = PUMA.jacobian(q)
    twist = J[:, 4] / np.linalg.norm(J[3:, 4]) * 2.0
    v, qs = drive(stream, q, [(0, 1)] + [])
    speeds = []
    for _ in range(1500):
        out = stream.update(q, twist, 'base', 0.0)
        speeds.append(out.qdot[4])
        q = q + out.qdot * T
        assert q[4] <= PUMA.upper[4] - margin + 1e-9
    assert max(speeds) > 0.5, 'the joint moved fast towards its limit'
    assert abs(speeds[-1]) < 1e-3, 'and came to rest at the band'
    # it braked: its speed fell by at most the stream's deceleration per cycle
    B, _ = stream.limits.step_bounds()
    assert (np.abs(np.diff(speeds)) <= B[4] * (1 + 1e-9)).all()


def test_from_rest_a_key_moves_the_tip_along_the_command():
    """At the home pose a key press ramps up with the tip within 1° of the command."""
    for key in range(1, len(KEYS)):
        stream = make()
        q = POSES['home'].copy()
        for _ in range(200):
            out = stream.update(q, KEYS[key], 'base', 0.0)
            x = PUMA.jacobian(q) @ out.qdot
            command = KEYS[key]
            cos = x @ command / (np.linalg.norm(x) * np.linalg.norm(command))
            assert cos >= math.cos(math.radians(1.0)), (key, math.degrees(math.acos(cos)))
            q = q + out.qdot * T


def test_stopping_time_bounds_the_ramp():
    stream = make()
    q = POSES['home'].copy()
    for _ in range(300):
        q = q + stream.update(q, KEYS[3], 'base', 0.0).qdot * T
    bound = stream.stopping_time()
    cycles = 0
    while not stream.at_rest:
        stream.brake()
        cycles += 1
    assert cycles * T <= bound


@pytest.mark.parametrize('sampling', [HOLD, INTERPOLATE])
@pytest.mark.parametrize('old,new', [(1, 3), (3, 2), (5, 6), (1, 7)])
def test_a_change_of_command_keeps_the_tip_in_the_span_of_the_two(sampling, old, new):
    """From speed along one key to another: the tip moves within 1° of their span."""
    stream = make(sampling)
    q = POSES['home'].copy()
    for _ in range(200):
        q = q + stream.update(q, KEYS[old], 'base', 0.0).qdot * T
    # the span of the two commanded twists, in task units (angular rows times L)
    L = stream.controller.config.task.characteristic_length
    weight = np.r_[np.ones(3), np.full(3, L)]
    basis = np.linalg.qr(np.c_[weight * KEYS[old], weight * KEYS[new]])[0]
    for _ in range(300):
        out = stream.update(q, KEYS[new], 'base', 0.0)
        x = weight * (PUMA.jacobian(q) @ out.qdot)
        if np.linalg.norm(x) > 0.1 * 0.05:  # a direction to judge (a reversal passes 0)
            inside = basis @ (basis.T @ x)
            cos = inside @ x / (np.linalg.norm(inside) * np.linalg.norm(x))
            assert cos >= math.cos(math.radians(1.0))
        q = q + out.qdot * T
    assert out.on_target and out.ramp == 1.0, 'and it reaches the new command'


@pytest.mark.parametrize('old,new', [(1, 3), (3, 2), (5, 6)])
def test_the_cycle_a_new_command_arrives_in_already_moves_towards_it(old, new):
    """A change is not a cycle late: the first command after it gains along the new twist."""
    stream = make()
    q = POSES['home'].copy()
    for _ in range(200):
        last = stream.update(q, KEYS[old], 'base', 0.0)
        q = q + last.qdot * T
    assert last.on_target
    J = PUMA.jacobian(q)
    first = stream.update(q, KEYS[new], 'base', 0.0)
    gain = KEYS[new] @ (J @ (first.qdot - last.qdot))
    assert gain > 0.0


def test_a_change_within_one_step_of_the_limits_lands_in_that_cycle():
    """With limits far above the change, the first command after it makes the new twist."""
    settings_ = StreamSettings((1e4,) * 6, (1e9,) * 6)
    stream = CommandStream(PUMA, build_config({}, PUMA), settings_, T)
    q = POSES['home'].copy()
    for _ in range(5):
        stream.update(q, KEYS[1], 'base', 0.0)
    first = stream.update(q, KEYS[2], 'base', 0.0)  # the reversal
    assert first.on_target
    # at home nothing is damped: the tip moves exactly as the new twist says
    np.testing.assert_allclose(PUMA.jacobian(q) @ first.qdot, KEYS[2], atol=1e-12)
