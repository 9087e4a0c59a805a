"""Placement of the realtime controller's ticks after the plant's states (pure arithmetic)."""

from collidability_ros.nodes.redundancy_controller import TickPlacer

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
