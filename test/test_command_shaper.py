"""The command shaper: the stream holds its limits as the driver samples it, keeps direction."""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from singular_filter.core.command_shaper import (
    CommandShaper,
    HOLD,
    INTERPOLATE,
    StreamLimits,
)
from singular_filter.core.errors import ConfigError
from singular_filter.core.limits import braking_reach, braking_speed

VEL = np.array([2.0, 2.0, 2.0, 4.0, 4.0, 4.0])
ACC = np.full(6, 10.0)
JERK = np.full(6, 5000.0)

#: (sampling, driver period, jitter margin, jerk): the cases the node offers
CASES = [
    (HOLD, 0.004, 2.0, JERK),  # the demo: driver at the node's rate, the default margin
    (HOLD, 0.004, 1.0, JERK),  # no margin: the step-change box binds
    (HOLD, 0.001, 2.0, JERK),  # a 1 kHz driver fed at 250 Hz
    (HOLD, 0.004, 2.0, np.full(6, np.inf)),  # jerk limiting off
    (INTERPOLATE, 0.004, 1.0, JERK),  # a joint_trajectory_controller
]


def driver_samples(commands: np.ndarray, period: float, driver_period: float) -> np.ndarray:
    """Return what a zero-order-hold driver reads at its own rate from a stream of messages."""
    m = int(round(period / driver_period))
    return np.repeat(commands, m, axis=0)


def judge(samples: np.ndarray, dt: float) -> tuple[float, float, float]:
    """Return the largest |v|, |a| and |j| of samples at period dt, by finite differences."""
    a = np.diff(samples, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return (np.abs(samples).max(axis=0), np.abs(a).max(axis=0, initial=0.0),
            np.abs(j).max(axis=0, initial=0.0))


def run(shaper, targets):
    return np.array([np.zeros(shaper.limits.n)] + [shaper.step(t).qdot for t in targets])


targets_strategy = st.lists(
    st.tuples(st.integers(1, 60), st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6)),
    min_size=1, max_size=6,
)


@pytest.mark.parametrize('sampling,driver_period,margin,jerk', CASES)
@settings(max_examples=40, deadline=None)
@given(plan=targets_strategy)
def test_stream_holds_every_limit_at_the_drivers_samples(sampling, driver_period, margin,
                                                         jerk, plan):
    """Random target sequences, a stop at the end: v, a, j within limits as the driver sees."""
    limits = StreamLimits.build(VEL, ACC, jerk, 0.004, driver_period, sampling, margin)
    shaper = CommandShaper(limits)
    targets = []
    for steps, frac in plan:
        targets += [np.asarray(frac) * VEL] * steps
    targets += [np.zeros(6)] * 400
    v = run(shaper, targets)
    if sampling == HOLD:
        samples, dt = driver_samples(v, 0.004, driver_period), driver_period
        # and the worst jitter the margin covers: `margin` messages landing in one sample
        bunched = v[:: int(margin)] if margin >= 2 else v
        _, a_b, j_b = judge(driver_samples(bunched, 0.004, driver_period), dt)
        assert (a_b <= ACC * (1 + 1e-9)).all()
        if np.isfinite(jerk).all():
            assert (j_b <= jerk * (1 + 1e-9)).all()
    else:
        samples, dt = v, 0.004
    vmax, amax, jmax = judge(samples, dt)
    assert (vmax <= VEL).all()
    assert (amax <= ACC * (1 + 1e-9)).all(), amax
    if np.isfinite(jerk).all():
        assert (jmax <= jerk * (1 + 1e-9)).all(), jmax
    assert shaper.at_rest and not v[-1].any()  # the stop ends in exact zeros
    assert shaper.clips == 0


@pytest.mark.parametrize('sampling,driver_period,margin,jerk', CASES)
def test_from_rest_the_command_stays_on_the_line_and_arrives_in_the_optimal_time(
    sampling, driver_period, margin, jerk
):
    limits = StreamLimits.build(VEL, ACC, jerk, 0.004, driver_period, sampling, margin)
    shaper = CommandShaper(limits)
    target = np.array([0.5, -1.0, 1.5, 3.0, -2.0, 0.1])
    steps = 0
    while True:
        out = shaper.step(target)
        steps += 1
        cos = out.qdot @ target / (np.linalg.norm(out.qdot) * np.linalg.norm(target))
        assert cos > math.cos(math.radians(1e-4))
        if out.on_target:
            break
        assert steps < 10000
    # the limit-optimal time along the line: the slowest joint at the box's acceleration
    # (plus the jerk ramp where the step-change box binds), within one cycle
    B, C = limits.step_bounds()
    share_steps = np.max(np.abs(target) / B)  # steps at full box
    ramp = np.max(np.where(np.isfinite(C), B / C, 0.0))  # extra steps of the jerk ramps
    assert steps <= math.ceil(share_steps + ramp) + 1
    assert steps >= math.floor(share_steps)


def test_a_turning_target_blends_in_the_span_of_the_old_and_new_motion():
    limits = StreamLimits.build(VEL, ACC, JERK, 0.004, None, INTERPOLATE)
    shaper = CommandShaper(limits)
    old = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    new = np.array([0.0, 0.5, 1.0, 0.0, 0.0, 0.0])
    while not shaper.step(old).on_target:
        pass
    basis = np.linalg.qr(np.c_[old, new])[0]
    for _ in range(300):
        v = shaper.step(new).qdot
        off = v - basis @ (basis.T @ v)
        assert np.linalg.norm(off) <= 1e-12 * max(1.0, np.linalg.norm(v))


def test_stop_now_forgets_the_motion():
    shaper = CommandShaper(StreamLimits.build(VEL, ACC, JERK, 0.004))
    for _ in range(20):
        shaper.step(VEL * 0.5)
    shaper.stop_now()
    assert shaper.at_rest
    assert np.abs(shaper.step(np.zeros(6)).qdot).max() == 0.0


def test_bad_limits_are_refused():
    with pytest.raises(ConfigError, match='acceleration'):
        StreamLimits.build(VEL, np.zeros(6), JERK, 0.004)
    with pytest.raises(ConfigError, match='driver period'):
        StreamLimits.build(VEL, ACC, JERK, 0.004, 0.01)
    with pytest.raises(ConfigError, match='jitter_margin'):
        StreamLimits.build(VEL, ACC, JERK, 0.004, None, HOLD, 0.5)


@settings(max_examples=50, deadline=None)
@given(d=st.floats(0.0, 2.0), a=st.floats(0.5, 50.0), lag=st.floats(0.0, 0.05))
def test_braking_speed_stops_within_the_distance(d, a, lag):
    """A joint at the braking speed that waits `lag`, then decelerates at `a`, stops within d."""
    v = float(braking_speed(d, a, lag))
    assert v >= 0.0
    assert braking_reach(v, a, lag) <= d * (1 + 1e-9) + 1e-12
    # and it is the largest such speed: a little faster overshoots
    assert braking_reach(v * 1.001 + 1e-9, a, lag) > d
