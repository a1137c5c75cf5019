"""ClockWatch: the ROS clock judged from steady time (core/clock_watch.py)."""

import pytest
from singular_filter.core.clock_watch import ClockState, ClockWatch


def test_system_clock_running_is_fine_and_never_judged_stopped():
    """Without use_sim_time a clock that does not move in a check interval is not 'stopped'."""
    watch = ClockWatch(0.5)
    assert watch.check(0.0, 100.0, simulated=False).state is ClockState.RUNNING
    assert watch.check(10.0, 100.0, simulated=False).state is ClockState.RUNNING


def test_sim_time_at_zero_is_not_started_from_the_first_check():
    """use_sim_time with ROS time 0 (no /clock yet) is unusable at once, not after a timeout."""
    verdict = ClockWatch(0.5).check(0.0, 0.0, simulated=True)
    assert verdict.state is ClockState.NOT_STARTED and '/clock' in verdict.reason


def test_sim_clock_standing_longer_than_the_timeout_is_stopped_and_recovers():
    """A simulated clock that stands still for more than timeout [steady s] is stopped."""
    watch = ClockWatch(0.5)
    assert watch.check(0.0, 5.0, simulated=True).state is ClockState.RUNNING
    assert watch.check(0.5, 5.0, simulated=True).state is ClockState.RUNNING  # not yet over
    verdict = watch.check(0.51, 5.0, simulated=True)
    assert verdict.state is ClockState.STOPPED and '0.510 s' in verdict.reason
    assert watch.check(0.52, 5.001, simulated=True).state is ClockState.RUNNING


def test_slow_sim_clock_that_advances_is_running():
    """A clock slower than real time (real-time factor 0.1) still counts as running."""
    watch = ClockWatch(0.5)
    for i in range(100):
        assert watch.check(0.1 * i, 5.0 + 0.01 * i, simulated=True).state is ClockState.RUNNING


@pytest.mark.parametrize('simulated', [True, False])
def test_clock_going_back_is_a_jump_once_then_judged_afresh(simulated):
    """A reading earlier than the previous one is JUMPED_BACK, with the size of the jump."""
    watch = ClockWatch(0.5)
    watch.check(0.0, 1000.0, simulated)
    verdict = watch.check(0.01, 10.0, simulated)
    assert verdict.state is ClockState.JUMPED_BACK and '990.000 s' in verdict.reason
    assert watch.check(0.02, 10.01, simulated).state is ClockState.RUNNING


def test_timeout_must_be_positive():
    """A timeout of 0 or less is refused with its value."""
    with pytest.raises(ValueError, match='timeout=0'):
        ClockWatch(0.0)
