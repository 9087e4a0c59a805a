"""Realtime timing helpers: tick placement after the plant's states, latency histograms."""

from hypothesis import given
from hypothesis import strategies as st

from collidability_ros.nodes.timing import LatencyStats, TickPlacer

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
