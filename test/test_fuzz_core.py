"""
Adversarial fuzzing of the ROS-free core: validation, limits and the composed controller.

Inputs mix sane values with NaN, +-Inf, huge (1e300) and tiny (5e-324) numbers in every
position, exactly singular PUMA configurations (wrist theta5 = 0, elbow fully extended,
shoulder), zero commands and controllers whose state persists across examples. Each check
states the contract: either the documented exception is raised, and only for a bad input, or
every output is finite and within the velocity limits. Run with ``-s`` to see the count.
"""

from collections import Counter
import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.controller import ControllerConfig, TeleopController
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limits import guard_position_limits, scale_to_velocity_limits
from singular_filter.core.models.dh import PUMA_DH
from singular_filter.core.solver import SolverConfig
from singular_filter.core.status import Status
from singular_filter.core.task_space import TaskSpace
from singular_filter.core.validation import (
    check_stamp,
    check_twist,
    map_joint_state,
    resolve_frame,
)

TRIED: Counter = Counter()
BAD: Counter = Counter()
REJECTED: Counter = Counter()  # inputs correctly refused with the documented exception
FUZZ = settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)

NASTY = [
    math.nan,
    math.inf,
    -math.inf,
    1e300,
    -1e300,
    1.7976931348623157e308,
    5e-324,
    -5e-324,
    1e-300,
    0.0,
    -0.0,
]
nasty = st.sampled_from(NASTY)
any_float = st.floats(allow_nan=True, allow_infinity=True)
# mostly sane with a good share of adversarial values, so both branches are exercised
mixed = st.one_of(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), nasty, any_float)


@pytest.fixture(scope='module', autouse=True)
def _report():
    yield
    total, bad = sum(TRIED.values()), sum(BAD.values())
    detail = ', '.join(f'{k} {v} ({REJECTED[k]} rejected)' for k, v in sorted(TRIED.items()))
    print(
        f'\nfuzz_core: {total} adversarial inputs, {sum(REJECTED.values())} correctly '
        f'rejected, {bad} bad outputs; {detail}'
    )


def _expect(name: str, ok: bool, what: str) -> None:
    """Count a bad output and fail with a description of it."""
    if not ok:
        BAD[name] += 1
        pytest.fail(f'{name}: {what}')


def _finite(*values) -> bool:
    return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in values)


# ---------------------------------------------------------------- validation


def triple(elements):
    return st.lists(elements, min_size=3, max_size=3)


vec3 = st.one_of(triple(st.floats(-1.0, 1.0)), triple(mixed))


@FUZZ
@given(
    vec3,
    vec3,
    st.sampled_from([1e-3, 1.0, 5.0, 1e300]),
    st.sampled_from([1e-3, 1.0, 10.0, math.inf]),
)
def test_fuzz_check_twist(linear, angular, max_linear, max_angular):
    """check_twist returns a finite twist within the thresholds, or InputError iff bad."""
    TRIED['check_twist'] += 1
    bad = (
        not _finite(linear, angular)
        or math.hypot(*linear) > max_linear
        or math.hypot(*angular) > max_angular
    )
    try:
        out = check_twist(linear, angular, max_linear, max_angular)
    except InputError:
        _expect('check_twist', bad, f'rejected a good twist {linear} {angular}')
        REJECTED['check_twist'] += 1
        return
    _expect(
        'check_twist',
        not bad and _finite(out) and out.shape == (6,),
        f'accepted {linear} {angular} -> {out}',
    )


NAMES = ['a', 'b', 'c', 'd']


@st.composite
def joint_state(draw):
    """Draw a JointState-like (names, positions, velocities): well-formed, or with one defect."""
    extras = draw(st.permutations(NAMES[2:]))[: draw(st.integers(0, 2))]
    names = draw(st.permutations(['a', 'b'] + extras))
    positions = draw(st.lists(st.floats(-3.0, 3.0), min_size=len(names), max_size=len(names)))
    velocities = draw(st.sampled_from([[], [0.5] * len(names)]))
    defect = draw(
        st.sampled_from(
            ['none', 'none', 'missing', 'dup', 'short', 'poison', 'poison_v', 'random']
        )
    )
    if defect == 'missing':
        gone = draw(st.sampled_from('ab'))
        keep = [i for i, name in enumerate(names) if name != gone]
        names, positions = [names[i] for i in keep], [positions[i] for i in keep]
        velocities = [velocities[i] for i in keep] if velocities else []
    elif defect == 'dup' and names:
        names, positions = names + names[:1], positions + positions[:1]
    elif defect == 'short' and positions:
        positions = positions[:-1]
    elif defect == 'poison' and positions:
        positions[draw(st.integers(0, len(positions) - 1))] = draw(nasty)
    elif defect == 'poison_v' and velocities:
        velocities[draw(st.integers(0, len(velocities) - 1))] = draw(nasty)
    elif defect == 'random':
        names = draw(st.lists(st.sampled_from(NAMES), max_size=6))
        positions = draw(st.lists(mixed, max_size=6))
        velocities = draw(st.lists(mixed, max_size=6))
    return names, positions, velocities


@FUZZ
@given(joint_state())
def test_fuzz_map_joint_state(message):
    """map_joint_state maps by name or raises InputError, never returns a non-finite q."""
    TRIED['map_joint_state'] += 1
    names, positions, velocities = message
    required = ['a', 'b']
    try:
        q, qdot = map_joint_state(names, positions, velocities, required)
    except InputError:
        good = (
            len(set(names)) == len(names)
            and len(positions) == len(names)
            and len(velocities) in (0, len(names))
            and set(required) <= set(names)
            and _finite([positions[names.index(r)] for r in required])
        )
        _expect('map_joint_state', not good, f'rejected good {names} {positions} {velocities}')
        REJECTED['map_joint_state'] += 1
        return
    expect = [positions[names.index(r)] for r in required]
    _expect(
        'map_joint_state',
        _finite(q) and np.array_equal(q, expect) and (qdot is None or _finite(qdot)),
        f'{names} {positions} -> {q}, {qdot}',
    )


@FUZZ
@given(
    st.one_of(any_float, st.just(0.0)),
    st.one_of(any_float, st.floats(0, 2e9)),
    st.sampled_from([0.1, 1.0]),
    st.sampled_from([0.0, 0.05]),
)
def test_fuzz_check_stamp(stamp, now, max_age, max_future):
    """check_stamp accepts only stamps within [now - max_age, now + max_future] (or 0)."""
    TRIED['check_stamp'] += 1
    try:
        res = check_stamp(stamp, now, max_age, max_future)
    except InputError:
        _expect(
            'check_stamp',
            not (_finite(stamp, now) and (stamp == 0.0 or -max_future <= now - stamp <= max_age)),
            f'rejected {stamp} at {now}',
        )
        REJECTED['check_stamp'] += 1
        return
    _expect(
        'check_stamp',
        math.isfinite(res.age) and -max_future <= res.age <= max_age,
        f'accepted {stamp} at {now}: {res}',
    )


@FUZZ
@given(
    st.one_of(
        st.sampled_from(
            ['', 'base_link', '/base_link', '/tool', 'tool', '/', '//tool', 'world', 'tool0']
        ),
        st.text(max_size=12),
    )
)
def test_fuzz_resolve_frame(frame):
    """resolve_frame answers 'base' or 'tip', or raises InputError."""
    TRIED['resolve_frame'] += 1
    try:
        out = resolve_frame(frame, 'base_link', 'tool')
    except InputError:
        name = frame[1:] if frame.startswith('/') else frame
        _expect('resolve_frame', name not in ('', 'base_link', 'tool'), f'rejected {frame!r}')
        REJECTED['resolve_frame'] += 1
        return
    _expect('resolve_frame', out in ('base', 'tip'), f'{frame!r} -> {out!r}')


# ---------------------------------------------------------------- limits


@FUZZ
@given(
    st.one_of(
        st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
        st.lists(mixed, min_size=4, max_size=4),
    ),
    st.one_of(
        st.lists(st.one_of(st.floats(1e-6, 10.0), st.just(math.inf)), min_size=4, max_size=4),
        st.lists(st.one_of(st.floats(1e-6, 10.0), nasty, st.just(-1.0)), min_size=4, max_size=4),
    ),
)
def test_fuzz_velocity_scaling(qdot, limits):
    """Scaling returns finite speeds within the limits, or ConfigError / InputError iff bad."""
    TRIED['scale_to_velocity_limits'] += 1
    lim = np.array(limits)
    try:
        res = scale_to_velocity_limits(qdot, lim)
    except ConfigError:
        _expect('scale', bool(np.any(np.isnan(lim)) or np.any(lim <= 0)), f'limits {limits}')
        REJECTED['scale_to_velocity_limits'] += 1
        return
    except InputError:
        _expect('scale', not _finite(qdot), f'rejected finite {qdot}')
        REJECTED['scale_to_velocity_limits'] += 1
        return
    _expect(
        'scale',
        _finite(res.qdot) and bool(np.all(np.abs(res.qdot) <= lim)) and 0.0 <= res.scale <= 1.0,
        f'{qdot} / {limits} -> {res}',
    )


@FUZZ
@given(
    st.lists(mixed, min_size=3, max_size=3),
    st.lists(mixed, min_size=3, max_size=3),
    st.sampled_from([0.0, 0.02, 0.5]),
)
def test_fuzz_position_guard(q, qdot, margin):
    """The guard blocks every finite motion into a limit, or raises InputError on bad state."""
    TRIED['guard_position_limits'] += 1
    lower, upper = np.array([-1.0, -math.inf, -1.0]), np.array([1.0, math.inf, 1.0])
    try:
        guard = guard_position_limits(q, qdot, lower, upper, margin)
    except InputError:
        _expect('guard', not _finite(q, qdot), f'rejected finite {q} {qdot}')
        REJECTED['guard_position_limits'] += 1
        return
    q, v = np.array(q), np.where(guard.blocked, 0.0, qdot)
    _expect(
        'guard',
        bool(np.all(v[q >= upper - margin] <= 0) and np.all(v[q <= lower + margin] >= 0)),
        f'{q} {qdot} -> {guard.blocked}',
    )


# ---------------------------------------------------------------- controller

PUMA = ArmKinematics.from_builtin('puma560')
PLANAR = ArmKinematics.from_builtin('planar_2link')
ELBOW = math.atan2(PUMA_DH[3].d, PUMA_DH[2].a)  # wrist centre on the line of link 2
SINGULAR_PUMA = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # wrist theta5 = 0 (and more)
    [0.3, -0.8, 2.2, 0.4, 0.0, -0.2],  # wrist theta5 = 0 at a generic arm pose
    [0.3, -0.8, ELBOW, 0.4, 0.9, -0.2],  # elbow fully extended
    [0.3, -0.8, ELBOW, 0.4, 0.0, -0.2],  # elbow and wrist together
    [0.3, PUMA.upper[1], 2.2, 0.4, 0.9, 0.0],  # at a position limit
    [0.3, PUMA.upper[1] + 1.0, 2.2, 0.4, 0.9, 0.0],  # far beyond a limit
]
FORMULATIONS = ('pseudoinverse', 'constant', 'variable', 'filtered', 'filtered_exact')
# One controller per (arm, formulation, task), kept across examples: the solver state is
# fuzzed as well (a NaN-free history of singular and absurd inputs).
CONTROLLERS = {}
for form in FORMULATIONS:
    solver = SolverConfig(formulation=form, same_cycle_correction=(form == 'filtered'))
    CONTROLLERS[('puma', form)] = TeleopController(
        PUMA, ControllerConfig(solver=solver, velocity_limits=(1.0,) * 6)
    )
    CONTROLLERS[('puma-xyz', form)] = TeleopController(
        PUMA, ControllerConfig(solver=solver, task=TaskSpace(('vx', 'vy', 'vz'), 0.2))
    )
    CONTROLLERS[('planar', form)] = TeleopController(
        PLANAR, ControllerConfig(solver=solver, task=TaskSpace(('vx', 'vy')))
    )
    for first in ('position', 'orientation'):  # core.priority's two solvers and its fit
        CONTROLLERS[(f'puma-{first}-first', form)] = TeleopController(
            PUMA, ControllerConfig(solver=solver, velocity_limits=(1.0,) * 6,
                                   task_priority=first)
        )


@st.composite
def joint_vector(draw, kin):
    n = kin.n
    if kin is PUMA and draw(st.booleans()):
        q = np.array(draw(st.sampled_from(SINGULAR_PUMA)), dtype=float)
        q += draw(st.sampled_from([0.0, 1e-12, -1e-9, 1e-6]))
    elif kin is PLANAR and draw(st.booleans()):
        q = np.array(
            [draw(st.floats(-3, 3)), draw(st.sampled_from([0.0, math.pi, -math.pi, 1e-15]))]
        )
    else:
        q = np.array(draw(st.lists(st.floats(-4.0, 4.0), min_size=n, max_size=n)))
    if draw(st.integers(0, 4)) == 0:  # sometimes poison one entry
        q[draw(st.integers(0, n - 1))] = draw(nasty)
    return q


@st.composite
def command(draw):
    kind = draw(st.sampled_from(['sane', 'zero', 'tiny', 'big', 'poisoned']))
    if kind == 'zero':
        twist = np.zeros(6)
    elif kind == 'tiny':
        twist = np.array(
            draw(st.lists(st.sampled_from([5e-324, -1e-300, 1e-200, 0.0]), min_size=6, max_size=6))
        )
    else:
        twist = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6)))
        if kind == 'big':
            twist *= draw(st.sampled_from([4.9, 9.9, 1e3, 1e300]))
        if kind == 'poisoned':
            twist[draw(st.integers(0, 5))] = draw(st.one_of(nasty, any_float))
    return twist


def _bad_command(twist, frame, cfg) -> bool:
    return (
        not _finite(twist)
        or frame not in ('base', 'tip')
        or math.hypot(*twist[:3]) > cfg.max_linear_speed
        or math.hypot(*twist[3:]) > cfg.max_angular_speed
    )


@settings(FUZZ, max_examples=400)
@given(st.data())
def test_fuzz_controller(data):
    """Every cycle is finite and within the velocity limits, or raises the documented error."""
    key = data.draw(st.sampled_from(sorted(CONTROLLERS)))
    ctl = CONTROLLERS[key]
    kin = ctl.kinematics
    for _ in range(data.draw(st.integers(1, 4))):
        q = data.draw(joint_vector(kin))
        twist = data.draw(command())
        frame = data.draw(st.sampled_from(['base', 'tip', 'base', 'tip', 'world']))
        TRIED['controller'] += 1
        bad = _bad_command(twist, frame, ctl.config) or not _finite(q)
        try:
            out = ctl.update(q, twist, frame)
        except (InputError, ShapeError) as exc:
            _expect('controller', bad, f'{key} rejected good q={q} twist={twist}: {exc}')
            REJECTED['controller'] += 1
            continue
        limits = ctl.velocity_limits
        ok = (
            not bad
            and out.qdot.shape == (kin.n,)
            and _finite(out.qdot, out.tracking_error, out.velocity_scale)
            and bool(np.all(np.abs(out.qdot) <= limits))
            and 0.0 < out.velocity_scale <= 1.0
            and isinstance(out.status, Status)
            and isinstance(out.message, str)
        )
        _expect('controller', ok, f'{key} q={q} twist={twist} frame={frame} -> {out}')
        if np.any(out.blocked):
            _expect(
                'controller',
                bool(np.all(out.qdot[out.blocked] == 0.0)),
                f'{key} blocked joint moves: {out}',
            )
