"""The simulated driver: strict faults, driver-mode following, stops, interfaces, lag, limits."""

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.controller import TeleopController
from singular_filter.core.driver_limits import DriverLimits, resolve_driver_limits
from singular_filter.core.driver_model import brake_step, DriverModel
from singular_filter.core.errors import ConfigError, InputError, ShapeError
from singular_filter.core.joint_limits_file import read_joint_limits
from singular_filter.core.joint_trajectory import TrajectoryPoints
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.limit_judge import LimitJudge
from singular_filter.core.models import HOME_POSES
from singular_filter.ros import filter_config

V, A, J = 2.0, 10.0, 5000.0
LIMITS = DriverLimits(np.full(2, V), np.full(2, A), np.full(2, J))
FREE = (np.full(2, -np.inf), np.full(2, np.inf))
RATE = 1000.0
DT = 1.0 / RATE
PUMA = ArmKinematics.from_builtin('puma560')
LIMITS_DIR = Path(__file__).resolve().parents[1] / 'config' / 'limits'


def _model(interface='velocity', mode='strict', q0=(0.0, 0.0), **kwargs):
    model = DriverModel(*FREE, q0, LIMITS, RATE, interface, mode, **kwargs)
    model.advance(0.0)
    return model


def _run(model, seconds, send=None):
    """
    Run sample by sample from the model's time; return measured positions and speeds.

    ``send(model, k, t)`` may command before sample k (k = 1, 2, ...; t half a period before).
    """
    start = model.time
    q, qdot = [], []
    for k in range(1, int(round(seconds * RATE)) + 1):
        t = start + k * DT
        if send is not None:
            send(model, k, t - DT / 2)
        model.advance(t)
        q.append(model.q)
        qdot.append(model.qdot)
    return np.array(q), np.array(qdot)


def _rates(qdot):
    """Return acceleration and jerk of measured speeds from rest, by finite differences."""
    acc = np.diff(np.vstack([np.zeros((1, qdot.shape[1])), qdot]), axis=0) / DT
    jerk = np.diff(np.vstack([np.zeros((1, acc.shape[1])), acc]), axis=0) / DT
    return acc, jerk


def _profile(v_final, t):
    """
    Return (p - p0, v, a) at ``t`` of a smoothstep speed ramp from rest to ``v_final``.

    v = v_final s(t / T), s = 10 x^3 - 15 x^4 + 6 x^5, whose peak acceleration
    1.875 |v_final| / T and jerk 60 |v_final| / T^2 are set to at most half of A and J.
    """
    v_final = np.asarray(v_final, dtype=float)
    peak = np.abs(v_final).max()
    T = max(1.875 * peak / (A / 2), np.sqrt(60 * peak / (J / 2)))
    x = min(t / T, 1.0)
    p = v_final * T * (2.5 * x**4 - 3 * x**5 + x**6) + v_final * max(t - T, 0.0)
    v = v_final * (10 * x**3 - 15 * x**4 + 6 * x**5)
    a = v_final / T * (30 * x**2 - 60 * x**3 + 30 * x**4)
    return p, v, a


def _smooth_speed(v_final, k):
    """Return the ramp's speed at sample k."""
    return _profile(v_final, k * DT)[1]


def test_strict_a_step_faults_and_the_arm_stops_where_it_is_until_reset():
    """A step faults at its sample; the arm holds still at speed 0, ignores commands; reset."""
    model = _model(command_timeout=10.0)
    q, qdot = _run(model, 0.05, lambda m, k, t: m.set_velocity([0.05, 0.0], t))
    assert model.faulted and model.faults == 1 and model.violations == 1
    assert model.fault.quantity == 'acceleration' and model.fault.sample == 1
    assert model.fault.value == pytest.approx(0.05 / DT)
    assert not np.any(q) and not np.any(qdot)  # faulted before it moved
    assert model.ignored_while_faulted > 40
    assert model.reset_fault() and not model.faulted and not model.reset_fault()
    q, qdot = _run(model, 0.02, lambda m, k, t: m.set_velocity(_smooth_speed([0.1, 0], k), t))
    assert not model.faulted and q[-1, 0] > 0


def test_strict_follows_a_stream_within_the_limits_exactly():
    """A jerk- and acceleration-limited ramp: no fault, q = the sum of commanded v dt."""
    model = _model()
    sent = []

    def send(m, k, t):
        sent.append(_smooth_speed(np.array([1.5, -0.7]), k))
        m.set_velocity(sent[-1], t)

    q, qdot = _run(model, 0.5, send)
    assert model.violations == 0
    np.testing.assert_array_equal(qdot, np.array(sent))
    np.testing.assert_allclose(q, np.cumsum(sent, axis=0) * DT, atol=1e-12)


def test_driver_mode_follows_a_step_within_the_acceleration_limit():
    """Driver mode: a step reaches its speed at A (finite differences), in ceil(v/(A dt)) steps."""
    model = _model(mode='driver')
    _, qdot = _run(model, 0.3, lambda m, k, t: m.set_velocity([1.0, -0.4], t))
    acc, _ = _rates(qdot)
    assert np.all(np.abs(acc) <= A * (1 + 1e-9))
    reached = np.flatnonzero(np.all(qdot == [1.0, -0.4], axis=1))
    assert reached[0] + 1 == int(np.ceil(1.0 / (A * DT)))
    assert not model.faulted and model.violations == 2  # the step's onset and its end


@pytest.mark.parametrize('mode', ['strict', 'driver'])
def test_the_timeout_stop_is_a_ramp_within_the_limits_ending_on_zeros(mode):
    """After the timeout, the speed ramps to exactly 0 within A and J, no fault, in time."""
    model = _model(mode=mode, command_timeout=0.05)
    cruise = np.array([1.2, -0.5])

    def send(m, k, t):
        if k <= 600:  # at cruise from 0.45 s on: the held speed then has no acceleration
            m.set_velocity(_smooth_speed(cruise, k), t)

    _, qdot = _run(model, 1.0, send)
    acc, jerk = _rates(qdot)
    assert model.violations == 0 and not model.faulted
    assert np.all(np.abs(acc) <= A * (1 + 1e-9)) and np.all(np.abs(jerk) <= J * (1 + 1e-9))
    stopped = np.flatnonzero(np.all(qdot == 0.0, axis=1))
    stopped = stopped[stopped > 600]
    expected = 0.6 + 0.05 + 1.2 / A + A / J  # last command, timeout, ramp down
    assert stopped[0] * DT <= expected + 5 * DT
    assert np.all(qdot[stopped[0]:] == 0.0)


@settings(max_examples=100, deadline=None)
@given(
    v=st.lists(st.floats(-V, V), min_size=2, max_size=2),
    a=st.lists(st.floats(-A, A), min_size=2, max_size=2),
    jerk=st.sampled_from([J, 100.0, np.inf]),
)
def test_brake_step_stops_within_the_limits_from_any_state(v, a, jerk):
    """From any (v, a) within the limits: |a| <= A, |j| <= J at every sample, then exact 0."""
    limits = DriverLimits(np.full(2, V), np.full(2, A), np.full(2, jerk))
    v, a = np.array(v), np.array(a)
    judge = LimitJudge(limits, DT, np.zeros(2))
    judge.restart(np.zeros(2), v, a)
    bound = int((2 * V / A + 2 * A / jerk) / DT) + 10
    for _ in range(bound):
        v, a = brake_step(v, a, limits, DT)
        found = judge.judge_velocity(v)
        assert found is None or found.quantity == 'velocity', found
        if not v.any() and not a.any():
            break
    assert not v.any() and not a.any()


def test_position_interface_follows_positions_and_a_position_step_faults():
    """Strict, position: a smooth position stream is followed exactly; a jump faults."""
    model = _model('position', q0=(0.2, 0.1))
    speeds = np.array([_smooth_speed(np.array([0.5, 0.2]), k) for k in range(1, 201)])
    positions = np.array([0.2, 0.1]) + np.cumsum(speeds, axis=0) * DT
    q, _ = _run(model, 0.2, lambda m, k, t: m.set_position(positions[k - 1], t))
    assert model.violations == 0
    np.testing.assert_array_equal(q, positions)
    _run(model, 0.01, lambda m, k, t: m.set_position(positions[-1] + [0.01, 0.0], t))
    assert model.faulted and model.fault.joint == 0


def test_driver_mode_reaches_a_position_step_within_the_acceleration_limit():
    """Driver, position: a 0.3 rad step is reached within A (no overshoot beyond 1e-5 rad)."""
    model = _model('position', mode='driver')
    q, qdot = _run(model, 1.0, lambda m, k, t: m.set_position([0.3, -0.1], t))
    acc, _ = _rates(qdot)
    assert np.all(np.abs(acc) <= A * (1 + 1e-9))
    np.testing.assert_allclose(q[-1], [0.3, -0.1], atol=1e-12)
    assert q[:, 0].max() <= 0.3 + 1e-5 and q[:, 1].min() >= -0.1 - 1e-5


def test_trajectory_splines_sampled_at_the_driver_rate_pass_and_a_jump_faults():
    """
    Quintic points of a ramp with a braking tail, sent every 4 ms, pass; a linear jump faults.

    After the last trajectory its tail brings the arm to rest at its end.
    """
    model = _model('trajectory')
    horizon, cruise = 0.02, np.array([0.4, -0.2])
    brake = 0.4 / (A / 4)  # the tail's duration: a quintic stop at about A / 4

    def send(m, k, t):
        if k % 4 == 1 and k < 400:  # a 250 Hz sender, the horizon ahead of the ramp
            p, v, a = _profile(cruise, t + horizon)
            points = TrajectoryPoints(
                [horizon, horizon + brake],
                [p, p + v * brake / 2],
                [v, np.zeros(2)],
                [a, np.zeros(2)],
            )
            m.set_trajectory(points, t)

    q, qdot = _run(model, 1.0, send)
    assert model.violations == 0, model.first_violation
    p_last, v_last, _ = _profile(cruise, 396.5 * DT + horizon)  # the last one sent
    np.testing.assert_allclose(q[-1], p_last + v_last * brake / 2, atol=1e-12)
    assert not qdot[-1].any()

    def jump(m, k, t):
        if k == 1:
            m.set_trajectory(TrajectoryPoints([DT], [m.q + 0.01]), t)

    _run(model, 0.01, jump)
    assert model.faulted


def test_position_lag_follows_the_first_order_law():
    """With a lag tau > 0, at a constant speed q trails by (1 - alpha) v dt / alpha."""
    tau = 0.02
    model = _model(position_lag=tau, mode='driver', command_timeout=10.0)
    _run(model, 0.5, lambda m, k, t: m.set_velocity([0.3, 0.0], t))
    reference = model._r  # the driver's own reference: what the lagging arm follows
    alpha = 1 - np.exp(-DT / tau)
    assert reference[0] - model.q[0] == pytest.approx((1 - alpha) * 0.3 * DT / alpha, rel=1e-6)
    assert model.qdot[0] == pytest.approx(0.3, rel=1e-6)


def test_position_limits_clamp_with_speed_zero():
    """A joint driven into its limit stops on it, speed 0, counted (driver mode)."""
    model = DriverModel([-1.0, -1.0], [0.01, 1.0], [0.0, 0.0], LIMITS, RATE, mode='driver')
    model.advance(0.0)
    q, qdot = _run(model, 0.3, lambda m, k, t: m.set_velocity([0.5, 0.1], t))
    assert q[-1, 0] == 0.01 and qdot[-1, 0] == 0.0 and qdot[-1, 1] == pytest.approx(0.1)
    assert model.clamp_events > 0 and np.all(q[:, 0] <= 0.01)


def test_strict_faults_on_the_puma_filters_unshaped_key_press():
    """Today's filter output for a 5 cm/s key press at home, a 250 Hz step stream: a fault."""
    config = filter_config.build_config({'robot_model': 'puma560'}, PUMA)
    q0 = np.array(HOME_POSES['puma560'])
    qdot = TeleopController(PUMA, config).update(q0, [0.05, 0, 0, 0, 0, 0], 'base').qdot
    file = read_joint_limits(str(LIMITS_DIR / 'puma560.yaml'), PUMA.joint_names)
    limits = resolve_driver_limits(PUMA.velocity_limits, file).limits
    model = DriverModel(PUMA.lower, PUMA.upper, q0, limits, RATE, command_timeout=1.0)
    model.advance(0.0)
    for k in range(1, 101):  # the filter publishes every 4 ms; the driver reads every 1 ms
        if k % 4 == 1:
            model.set_velocity(qdot, k * DT - DT / 2)
        model.advance(k * DT)
    assert model.faulted and model.fault.quantity == 'acceleration'
    worst = int(np.argmax(np.abs(qdot) / limits.acceleration))
    assert model.fault.joint == worst and model.fault.value == pytest.approx(qdot[worst] / DT)


@pytest.mark.parametrize(
    'kwargs',
    [{'interface': 'effort'}, {'mode': 'ideal'}, {'rate_hz': 0.0}, {'position_lag': -1.0},
     {'command_timeout': 0.0}, {'q0': [5.0, 0.0]}],
)
def test_bad_settings_are_config_errors(kwargs):
    """Unknown interface or mode, a non-positive rate or timeout, a negative lag, q0 outside."""
    settings_ = {'q0': [0.0, 0.0], 'rate_hz': RATE, **kwargs}
    with pytest.raises(ConfigError):
        DriverModel([-1.0, -1.0], [1.0, 1.0], settings_.pop('q0'), LIMITS, **settings_)


def test_bad_commands_are_refused_and_never_followed():
    """Non-finite, wrong length, or the wrong interface: InputError, the arm stays at rest."""
    model = _model()
    for bad in ([np.nan, 0.0], [0.1]):
        with pytest.raises((InputError, ShapeError)):
            model.set_velocity(bad, 0.0)
    with pytest.raises(InputError, match='interface'):
        model.set_position([0.0, 0.0], 0.0)
    q, _ = _run(model, 0.05)
    assert not q.any() and model.violations == 0


@settings(max_examples=50, deadline=None)
@given(
    sent=st.lists(st.lists(st.floats(-0.02, 0.02), min_size=2, max_size=2),
                  min_size=1, max_size=30),
    offset=st.floats(0.05, 0.95),
)
def test_strict_judges_the_zero_order_hold_of_a_250_hz_stream_at_its_own_1_khz(sent, offset):
    """
    The fault is at the first over-limit sample of the held stream, read every 1 ms.

    Reference: command i arrives at (4 i + offset) ms; sample k holds the last one arrived by
    k ms; from rest, np.diff of those samples gives acceleration and jerk.
    """
    sent = np.array(sent)
    arrivals = (4 * np.arange(len(sent)) + offset) * DT
    samples = 4 * len(sent) + 10
    held = np.zeros((samples, 2))
    for k in range(samples):
        arrived = np.flatnonzero(arrivals <= k * DT)
        held[k] = sent[arrived[-1]] if arrived.size else 0.0
    acc = np.diff(np.vstack([np.zeros((1, 2)), held]), axis=0) / DT
    jerk = np.diff(np.vstack([np.zeros((1, 2)), acc]), axis=0) / DT
    over = (np.abs(acc) > A * (1 + 1e-9)) | (np.abs(jerk) > J * (1 + 1e-9))
    bad = np.flatnonzero(over.any(axis=1))

    model = DriverModel(*FREE, [0.0, 0.0], LIMITS, RATE, command_timeout=1.0)
    for k in range(samples):
        for i in np.flatnonzero((arrivals > (k - 1) * DT) & (arrivals <= k * DT)):
            model.set_velocity(sent[i], arrivals[i])
        model.advance(k * DT)
    if bad.size == 0:
        assert not model.faulted
    else:
        assert model.faulted and model.fault.sample == bad[0]
