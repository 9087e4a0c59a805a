"""Realtime timing helpers of the nodes: placing a control timer, counting latencies.

- :class:`TickPlacer`: the controller's fixed-rate timer (trigger ``timer``) ticks a short lag
  after the plant's states usually arrive;
- :class:`LatencyStats`: the plant's histogram of state-to-command latencies, in 10 us bins.

No ROS here: integer nanoseconds in, numbers out.
"""

from __future__ import annotations

import numpy as np

__all__ = ['TickPlacer', 'LatencyStats']


class TickPlacer:
    """Places the ticks of a fixed-rate timer a short lag after a periodic stream of stamps.

    Plant and controller tick at fixed rates on the same clock, so a phase, once set, holds.
    From the first states (a start-up backlog left out): the median stamp phase and the
    arrival delay that 3 in 4 states beat, plus a margin (at most half a period). Then, as a
    timer starts a little late, a few checks of the age of the state at each tick shift the
    ticks by the measured error (an integrator on the lead of the start-up timer).

    Args:
        period_ns: Control period [ns].
    """

    SAMPLES = 40
    MARGIN_NS = 150_000
    CHECKS = 6

    def __init__(self, period_ns: int):
        self.period = period_ns
        self._samples: list[tuple[int, int]] = []  # (stamp, arrival delay) [ns]
        self._ages: list[int] = []
        self._tick_ns: int | None = None  # a wanted tick time; the grid is tick + k period
        self._lead_ns = 0
        self._checks = 0
        self.lag_ns = 0

    def add_state(self, stamp_ns: int, now_ns: int) -> int | None:
        """Record a state; once enough are seen, the delay to the first tick [ns]."""
        self._samples.append((stamp_ns, now_ns - stamp_ns))
        if len(self._samples) < self.SAMPLES:
            return None
        samples = self._samples[self.SAMPLES // 4 :]
        ref, half = samples[0][0], self.period // 2
        offsets = sorted((t - ref + half) % self.period - half for t, _ in samples)
        delays = sorted(d for _, d in samples)
        self.lag_ns = min(delays[3 * len(delays) // 4] + self.MARGIN_NS, half)
        self._tick_ns = ref + offsets[len(offsets) // 2] + self.lag_ns
        return self.delay(now_ns)

    def delay(self, now_ns: int) -> int:
        """[ns] from ``now_ns`` to the next wanted tick, started early by the learnt lead."""
        return max((self._tick_ns - self._lead_ns - now_ns) % self.period, 1)

    def check(self, age_ns: int, now_ns: int) -> int | None:
        """Age of a fresh state at a tick; a new start delay [ns] when the ticks are off."""
        if self._checks >= self.CHECKS:
            return None
        self._ages.append(age_ns)
        if len(self._ages) < self.SAMPLES // 2:
            return None
        error = sorted(self._ages)[len(self._ages) // 2] - self.lag_ns
        self._ages.clear()
        self._checks += 1
        if abs(error) <= self.period // 20:
            self._checks = self.CHECKS  # placed: stop checking
            return None
        self._lead_ns += error
        return self.delay(now_ns)


class LatencyStats:
    """Histogram of latencies [ns] in 10 us bins up to 100 ms (larger ones in the last bin)."""

    BIN_NS = 10_000
    BINS = 10_000

    def __init__(self) -> None:
        self.counts = np.zeros(self.BINS, dtype=np.int64)
        self.max_ns = 0

    def add(self, latency_ns: int) -> None:
        """Count one latency."""
        self.counts[min(max(latency_ns, 0) // self.BIN_NS, self.BINS - 1)] += 1
        self.max_ns = max(self.max_ns, latency_ns)

    @property
    def count(self) -> int:
        """Number of latencies counted."""
        return int(self.counts.sum())

    def sparse(self) -> str:
        """The histogram as ``'bin:count'`` pairs (bins of 10 us), for diagnostics."""
        return ' '.join(f'{i}:{self.counts[i]}' for i in np.flatnonzero(self.counts))

    def percentile_us(self, p: float) -> float:
        """Upper edge of the bin holding the p-th percentile [us] (NaN when empty)."""
        return self.percentiles_us(p)[0]

    def percentiles_us(self, *ps: float) -> tuple[float, ...]:
        """:meth:`percentile_us` of each of ``ps``, from one pass over the bins."""
        cumulative = np.cumsum(self.counts)
        n = int(cumulative[-1])
        if n == 0:
            return tuple(float('nan') for _ in ps)
        ks = np.searchsorted(cumulative, [p / 100.0 * n for p in ps])
        return tuple((int(k) + 1) * self.BIN_NS * 1e-3 for k in ks)
