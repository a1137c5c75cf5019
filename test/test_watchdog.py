"""Joint-state watchdog: staleness by listening time, on synthetic timelines (no ROS)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from singular_filter.core.watchdog import Freshness, JointStateWatchdog

TIMEOUT = 0.1
PERIOD = 0.004  # a 250 Hz node
SOURCE = 0.004  # a 250 Hz joint_state_broadcaster


def _run(events, timeout=TIMEOUT, period=PERIOD):
    """
    Replay a timeline of ('state', t) and ('tick', t) events through the watchdog.

    Return the verdict of every tick as (t, verdict).
    """
    w = JointStateWatchdog(timeout, period)
    arrival = None
    out = []
    for kind, t in sorted(events, key=lambda e: (e[1], e[0] == 'tick')):
        if kind == 'state':
            arrival = t
            w.heard(t, stamp=t)
        elif arrival is not None:
            out.append((t, w.judge(t, arrival)))
    return out


def _ticks(t0, t1, period=PERIOD, jitter=0.0, rng=None):
    ts = np.arange(t0, t1, period)
    if jitter and rng is not None:
        ts = ts + rng.uniform(0.0, jitter, len(ts))
    return [('tick', float(t)) for t in ts]


def _states(t0, t1, period=SOURCE):
    return [('state', float(t)) for t in np.arange(t0, t1, period)]


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), jitter=st.floats(0.0, 0.9 * PERIOD))
def test_a_continuous_stream_is_never_stale(seed, jitter):
    """States every 4 ms and ticks with up to 0.9 periods of jitter: always FRESH."""
    rng = np.random.default_rng(seed)
    verdicts = _run(_states(0.0, 5.0) + _ticks(0.001, 5.0, jitter=jitter, rng=rng))
    assert verdicts and all(v.freshness is Freshness.FRESH for _, v in verdicts)


@pytest.mark.parametrize('pause', [0.12, 0.3, 2.0])
def test_a_pause_of_the_node_defers_once_instead_of_going_stale(pause):
    """
    Defer once, never go stale, when the node pauses for `pause` s while the stream goes on.

    Its overdue tick runs before it takes the queued states: that tick is DEFER (nothing
    published), never STALE, and the state taken right after makes the next cycle FRESH.
    """
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    t = 0.0
    for _ in range(50):  # normal operation
        w.heard(t, stamp=t)
        assert w.judge(t + 0.001, t).freshness is Freshness.FRESH
        t += PERIOD
    last = t - PERIOD
    resumed = last + pause  # the overdue tick, before the queued states are taken
    assert w.judge(resumed, last).freshness is Freshness.DEFER
    w.heard(resumed + 1e-4, stamp=resumed - 0.001)  # the newest queued state
    assert w.judge(resumed + PERIOD, resumed + 1e-4).freshness is Freshness.FRESH


@settings(max_examples=50, deadline=None)
@given(
    stop=st.floats(0.5, 2.0),
    phase=st.floats(0.0, PERIOD),
    timeout=st.floats(0.02, 0.5),
)
def test_a_real_stop_is_stale_after_the_timeout_and_within_one_more_cycle(stop, phase, timeout):
    """
    Go stale after `timeout` of silence and at most one period later, the node on time.

    The source stops at `stop`; no STALE before `timeout` of silence.
    """
    events = _states(0.0, stop) + _ticks(phase, stop + timeout + 0.1)
    last_state = max(t for kind, t in events if kind == 'state')
    verdicts = _run(events, timeout=timeout)
    stale = [t for t, v in verdicts if v.freshness is Freshness.STALE]
    assert stale, 'a stopped source must be declared stale'
    assert all(v.freshness is not Freshness.STALE for t, v in verdicts if t < stale[0])
    assert stale[0] - last_state > timeout - 1e-9
    assert stale[0] - last_state <= timeout + PERIOD + 1e-9
    assert all(v.freshness is not Freshness.DEFER for _, v in verdicts)


def test_a_stop_during_a_pause_is_stale_at_the_next_tick():
    """The source stops and the node pauses: one DEFER, then STALE on the next (on-time) tick."""
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    w.heard(0.0, stamp=0.0)
    assert w.judge(0.003, 0.0).freshness is Freshness.FRESH
    assert w.judge(0.5, 0.0).freshness is Freshness.DEFER  # nothing was queued
    assert w.judge(0.5 + PERIOD, 0.0).freshness is Freshness.STALE


@pytest.mark.parametrize('credit', [None, 2 * PERIOD])
def test_listening_time_is_credited_at_most_max_credit_per_check(credit):
    """A long gap between checks adds max_credit (default half the timeout), a short one all."""
    w = JointStateWatchdog(TIMEOUT, PERIOD, max_credit=credit)
    cap = TIMEOUT / 2 if credit is None else credit
    w.heard(0.0)
    assert w.judge(0.003, 0.0).unheard == pytest.approx(0.003)
    assert w.judge(1.0, 0.0).unheard == pytest.approx(0.003 + cap)


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_late_cycles_under_load_still_stop_one_cycle_after_the_timeout(seed):
    """
    Go stale right after the timeout on a loaded machine, where cycles come 1-10 periods late.

    Every interval is credited in full (each is below half the timeout), so the first STALE
    comes at the first cycle after `timeout` of silence.
    """
    rng = np.random.default_rng(seed)
    ticks = np.cumsum(rng.uniform(PERIOD, 10 * PERIOD, 400))
    events = _states(0.0, 1.0) + [('tick', float(t)) for t in ticks]
    verdicts = _run(events)
    stale = [t for t, v in verdicts if v.freshness is Freshness.STALE]
    last_state = max(t for kind, t in events if kind == 'state')
    first_after = min(t for t, _ in verdicts if t - last_state > TIMEOUT + 1e-9)
    assert stale and stale[0] == first_after


def test_a_clock_jumping_back_makes_the_state_stale():
    """A state that arrived 'in the future' of the clock is of unknown age: STALE."""
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    w.heard(100.0, stamp=100.0)
    assert w.judge(1.0, 100.0).freshness is Freshness.STALE


def test_missed_states_and_source_gaps_come_from_the_stamps():
    """The source period is learnt from stamps; missed = listening time / period; gaps counted."""
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    t = 0.0
    for _ in range(100):
        w.heard(t, stamp=1000.0 + t)
        t += SOURCE
    last = t - SOURCE
    for k in range(1, 26):  # 25 on-time ticks of silence: 0.1 s
        v = w.judge(last + k * PERIOD, last)
    assert v.missed == pytest.approx(25, abs=1)
    assert w.source_gaps == 0
    w.heard(last + 0.5, stamp=1000.0 + last + 0.5)  # the source itself was silent 0.5 s
    assert w.source_gaps == 1


def test_without_stamps_missed_is_unknown():
    """No usable stamp: the verdict says -1 missed, and judges by listening time alone."""
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    w.heard(0.0)
    v = w.judge(0.001, 0.0)
    assert v.missed == -1 and v.freshness is Freshness.FRESH


@pytest.mark.parametrize(
    'timeout, period, credit',
    [(0.0, PERIOD, None), (TIMEOUT, -1.0, None), (TIMEOUT, PERIOD, PERIOD / 2)],
)
def test_bad_settings_are_refused(timeout, period, credit):
    """Timeout and period must be > 0 and a check must credit at least one period."""
    with pytest.raises(ValueError):
        JointStateWatchdog(timeout, period, credit)


def test_reconfigure_keeps_the_listening_time():
    """A new timeout applies to the silence already counted."""
    w = JointStateWatchdog(TIMEOUT, PERIOD)
    w.heard(0.0)
    for k in range(1, 16):
        v = w.judge(k * PERIOD, 0.0)
    assert v.freshness is Freshness.FRESH and math.isclose(v.unheard, 15 * PERIOD)
    w.configure(0.05, PERIOD)
    assert w.judge(16 * PERIOD, 0.0).freshness is Freshness.STALE
