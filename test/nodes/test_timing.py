"""Timing helpers: tick placement, latency histograms, plant accounting, watchdog, waits, pace."""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np

from collidability_ros.nodes.timing import (
    REPUBLISH,
    TIMEOUT,
    CommandWatchdog,
    LatencyStats,
    LockstepWait,
    PlantAccounting,
    PlaybackSchedule,
    TickPlacer,
)

PERIOD = 1_000_000  # [ns]
PHASE = 123_000  # the plant's stamps are k * PERIOD + PHASE [ns]
T0 = 1_797_000_000 * 10**9


def test_ticks_land_a_lag_after_the_median_stamp_phase_despite_a_backlog():
    placer = TickPlacer(PERIOD)
    delay = None
    for k in range(TickPlacer.SAMPLES):
        stamp = T0 + k * PERIOD + PHASE + (40_000 if k % 3 else 0)  # jitter
        arrival = stamp + (5 * PERIOD if k < 5 else 200_000)  # a start-up backlog, then 0.2 ms
        delay = placer.add_state(stamp, arrival)
    assert delay is not None and placer.lag_ns == 200_000 + TickPlacer.MARGIN_NS
    tick = arrival + delay
    assert (tick - PHASE - placer.lag_ns) % PERIOD in (0, 40_000)  # on the median phase


def test_a_late_timer_is_corrected_by_the_checks():
    placer = TickPlacer(PERIOD)
    for k in range(TickPlacer.SAMPLES):
        stamp = T0 + k * PERIOD + PHASE
        first = placer.add_state(stamp, stamp + 100_000)
    now = stamp + 100_000
    late = 300_000  # the timer started this much after its wanted time
    ages = [placer.lag_ns + late] * (TickPlacer.SAMPLES // 2)
    results = [placer.check(age, now) for age in ages]
    assert results[:-1] == [None] * (len(ages) - 1)
    assert (first - results[-1]) % PERIOD == late  # started earlier by the error
    # once on its place the checks stop
    assert all(placer.check(placer.lag_ns, now) is None for _ in range(TickPlacer.SAMPLES))
    assert placer.check(placer.lag_ns + late, now) is None


_LATENCIES = st.lists(st.integers(-1_000, 2 * 10**9), min_size=1, max_size=300)  # [ns]


@given(_LATENCIES, st.sampled_from([1.0, 50.0, 90.0, 99.0, 99.9, 100.0]))
def test_latency_percentile_is_the_upper_edge_of_the_bin_reaching_that_share(latencies, p):
    stats = LatencyStats()
    for latency in latencies:
        stats.add(latency)
    assert stats.count == len(latencies)
    assert stats.max_ns == max(max(latencies), 0)
    # The first bin whose cumulative count reaches p % of all, counted by hand.
    bins = sorted(min(max(x, 0) // LatencyStats.BIN_NS, LatencyStats.BINS - 1) for x in latencies)
    need = p / 100.0 * len(latencies)
    reached = next(b for i, b in enumerate(bins) if i + 1 >= need)
    assert stats.percentile_us(p) == (reached + 1) * LatencyStats.BIN_NS * 1e-3


@given(_LATENCIES)
def test_sparse_histogram_lists_every_count_once(latencies):
    stats = LatencyStats()
    for latency in latencies:
        stats.add(latency)
    pairs = [tuple(map(int, pair.split(':'))) for pair in stats.sparse().split()]
    assert sum(c for _, c in pairs) == len(latencies)
    assert all(stats.counts[i] == c > 0 for i, c in pairs)
    assert [i for i, _ in pairs] == sorted({i for i, _ in pairs})


def test_empty_latency_stats_report_nan():
    stats = LatencyStats()
    assert stats.count == 0 and stats.sparse() == ''
    assert stats.percentile_us(50.0) != stats.percentile_us(50.0)  # NaN


def test_a_state_unanswered_at_the_next_tick_is_one_missed_period():
    account = PlantAccounting()
    assert account.tick() is False  # nothing published yet
    account.published(T0)
    assert account.tick() is True and account.pending_ns is None
    assert account.tick() is False  # counted once
    assert account.counts['missed_periods'] == 1
    assert account.take_window()['window_missed_periods'] == 1


def test_only_the_first_answer_to_a_state_is_timed_and_only_the_pending_one_is_in_time():
    account = PlantAccounting()
    account.published(T0)
    account.tick()  # missed: T0 is no longer pending but still unanswered
    account.published(T0 + PERIOD)
    assert account.command(T0, T0 + PERIOD + 300_000) is False  # late, timed at 1.3 ms
    assert account.command(T0 + PERIOD, T0 + PERIOD + 70_000) is True
    assert account.command(T0 + PERIOD, T0 + PERIOD + 90_000) is False  # a repeat: not timed
    assert account.latency.count == 2 and account.latency.max_ns == PERIOD + 300_000
    values = account.values(ticks=2, sim_time_s=0.002)
    assert values['commands_timed'] == 2 and values['latency_max_us'] == 1300.0
    assert values['latency_p50_us'] == 80.0  # upper edge of the 70 us sample's 10 us bin


def test_states_beyond_the_kept_ones_are_no_longer_timed():
    account = PlantAccounting()
    for k in range(PlantAccounting.KEPT + 1):
        account.published(T0 + k * PERIOD)
    account.command(T0, T0 + 10 * PERIOD)  # the oldest was forgotten
    account.command(T0 + PERIOD, T0 + 10 * PERIOD)
    assert account.latency.count == 1


def test_the_window_restarts_at_each_report_and_the_totals_do_not():
    account = PlantAccounting()
    for k in range(3):
        account.tick()
        account.published(T0 + k * PERIOD)
        account.command(T0 + k * PERIOD, T0 + k * PERIOD + 20_000)
    first = account.take_window()
    assert first['window_ticks'] == 3 and first['window_latency_histogram_10us'] == '2:3'
    second = account.take_window()
    assert second['window_ticks'] == 0 and second['window_latency_histogram_10us'] == ''
    assert account.values(3, 0.003)['commands_timed'] == 3
    assert list(account.values(3, 0.003))[:5] == [
        'missed_periods',
        'watchdog_episodes',
        'lockstep_timeouts',
        'ticks',
        'sim_time_s',
    ]


def test_the_watchdog_trips_once_per_episode_and_keeps_the_newest_command():
    watchdog = CommandWatchdog(timeout_s=0.05)
    first = watchdog.check(T0)
    assert first.stale and first.tripped and first.age_s is None and first.command is None
    assert not watchdog.check(T0 + PERIOD).tripped  # the same episode
    watchdog.offer(T0, np.array([1.0]))
    watchdog.offer(T0 - PERIOD, np.array([2.0]))  # older: ignored
    fresh = watchdog.check(T0 + 50_000_000)  # exactly the timeout old: still fresh
    assert fresh.resumed and not fresh.stale and fresh.command.tolist() == [1.0]
    assert fresh.age_s == 0.05
    stale = watchdog.check(T0 + 50_000_001)
    assert stale.stale and stale.tripped and stale.command is None


def test_a_lockstep_wait_republishes_each_interval_and_times_out_after_its_limit():
    wait = LockstepWait(republish_s=0.25)  # times in binary fractions of a second: exact
    assert wait.poll(0.0) is None  # no wait started
    wait.start(T0, wall_s=8.0, timeout_s=1.0)
    assert wait.poll(8.125) is None
    assert wait.poll(8.25) == REPUBLISH
    assert wait.poll(8.375) is None  # counted from the re-publication
    assert wait.poll(8.5) == REPUBLISH
    assert wait.poll(9.0) == REPUBLISH  # at the limit: not yet a timeout
    assert wait.poll(9.0625) == TIMEOUT
    assert wait.poll(9.125) == TIMEOUT  # until the wait is stopped or answered
    assert wait.answer(T0 + 1) is False and wait.answer(T0) is True
    assert wait.poll(10.0) is None and wait.answer(T0) is False


@given(st.floats(0.01, 100.0), st.lists(st.integers(0, 10**10), min_size=1, max_size=20))
def test_playback_is_due_at_the_log_time_offsets_divided_by_the_rate(rate, offsets):
    schedule = PlaybackSchedule(rate)
    log_times = [T0 + offset for offset in sorted(offsets)]
    assert schedule.due_ns(log_times[0]) is None  # the first goes at once
    schedule.sent(log_times[0], wall_ns=5_000)
    for t in log_times[1:]:
        due = schedule.due_ns(t)
        assert abs(due - 5_000 - (t - log_times[0]) / rate) <= 0.5
        schedule.sent(t, wall_ns=due + 123)  # later sends do not move the schedule
    assert schedule.due_ns(log_times[0]) == 5_000


def test_clock_is_due_once_per_new_log_time():
    schedule = PlaybackSchedule(1.0)
    assert [schedule.clock_due(t) for t in (5, 5, 7, 7, 5)] == [True, False, True, False, True]
