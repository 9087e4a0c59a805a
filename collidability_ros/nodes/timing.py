"""Timing helpers of the nodes: timer placement, latencies, waits, watchdogs, playback pace.

- :class:`TickPlacer`: the controller's fixed-rate timer (trigger ``timer``) ticks a short lag
  after the plant's states usually arrive;
- :class:`LatencyStats`: the plant's histogram of state-to-command latencies, in 10 us bins;
- :class:`PlantAccounting`: the realtime plant's account of its states, the commands answering
  them (latencies, missed periods) and its watchdog, in total and per diagnostics window;
- :class:`CommandWatchdog`: the latest command and whether it is too old to apply;
- :class:`LockstepWait`: a lockstep handshake's wait for the answer to one state (re-publish,
  time out), shared by the lockstep plant and ``replay --lockstep``;
- :class:`PlaybackSchedule`: when ``replay`` publishes each recorded message.

No ROS here: integer nanoseconds (stamps, ROS or monotonic time) or monotonic seconds of wall
time in, numbers and decisions out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    'TickPlacer',
    'LatencyStats',
    'PlantAccounting',
    'CommandWatchdog',
    'WatchdogCheck',
    'LockstepWait',
    'TIMEOUT',
    'REPUBLISH',
    'PlaybackSchedule',
]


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


class PlantAccounting:
    """The plant's counts for diagnostics: in total, and over the window since the last report.

    Realtime: each published state (stamp [ns]) awaits its command; the first command with a
    recent state's stamp times it (latency: arrival minus stamp, late ones included). A state
    still unanswered at the next tick is a missed period. Only the last ``KEPT`` states are
    remembered for timing.
    """

    KEPT = 1000
    _WINDOW = ('ticks', 'missed_periods', 'watchdog_ticks')

    def __init__(self) -> None:
        self.pending_ns: int | None = None  # realtime: stamp of the state awaiting its command
        self._unanswered: dict[int, bool] = {}  # recent state stamps, oldest first
        self.latency = LatencyStats()
        self._window = LatencyStats()
        self._window_counts = dict.fromkeys(self._WINDOW, 0)
        self.counts = {'missed_periods': 0, 'watchdog_episodes': 0, 'lockstep_timeouts': 0}

    def tick(self) -> bool:
        """A realtime tick begins: True when the last state went unanswered (a missed period)."""
        self._window_counts['ticks'] += 1
        if self.pending_ns is None:
            return False
        self.counts['missed_periods'] += 1
        self._window_counts['missed_periods'] += 1
        self.pending_ns = None
        return True

    def published(self, t_ns: int) -> None:
        """A realtime state stamped ``t_ns`` [ns] is out: it awaits its command."""
        self.pending_ns = t_ns
        self._unanswered[t_ns] = True
        if len(self._unanswered) > self.KEPT:
            del self._unanswered[next(iter(self._unanswered))]

    def command(self, t_ns: int, now_ns: int) -> bool:
        """A command stamped ``t_ns`` arrived at ``now_ns`` [ns]: times it if it is the first.

        Returns:
            True if it answers the pending state (which is then no longer pending).
        """
        if self._unanswered.pop(t_ns, False):  # the first answer to a state of ours
            self.latency.add(now_ns - t_ns)
            self._window.add(now_ns - t_ns)
        if t_ns != self.pending_ns:
            return False
        self.pending_ns = None
        return True

    def stepped(self, check: WatchdogCheck) -> None:
        """A realtime tick was integrated after ``check``."""
        self.counts['watchdog_episodes'] += int(check.tripped)
        self._window_counts['watchdog_ticks'] += int(check.stale)

    def values(self, ticks: int, sim_time_s: float) -> dict[str, object]:
        """Totals: the counts, ``ticks``, ``sim_time_s`` [s] and the latencies [us]."""
        lat = self.latency
        p50_us, p99_us = lat.percentiles_us(50.0, 99.0)
        return dict(
            self.counts,
            ticks=ticks,
            sim_time_s=sim_time_s,
            commands_timed=lat.count,
            latency_p50_us=p50_us,
            latency_p99_us=p99_us,
            latency_max_us=lat.max_ns * 1e-3,
        )

    def take_window(self) -> dict[str, object]:
        """The ``window_*`` values since the last call; the next window starts now.

        The histogram is ``window_latency_histogram_10us``, as ``bin:count`` pairs.
        """
        win = self._window
        p50_us, p99_us = win.percentiles_us(50.0, 99.0)
        values: dict[str, object] = {f'window_{k}': v for k, v in self._window_counts.items()}
        values.update(
            window_latency_p50_us=p50_us,
            window_latency_p99_us=p99_us,
            window_latency_max_us=win.max_ns * 1e-3,
            window_latency_histogram_10us=win.sparse(),
        )
        self._window = LatencyStats()
        self._window_counts = dict.fromkeys(self._WINDOW, 0)
        return values


@dataclass(frozen=True)
class WatchdogCheck:
    """What :meth:`CommandWatchdog.check` found.

    Attributes:
        stale: No command, or the latest is older than the timeout: apply the safe command.
        command: The latest command (None when stale).
        age_s: Age of the latest command [s], or None if there is none.
        tripped: ``stale`` begins an episode (the last check was fresh).
        resumed: A fresh command ends an episode.
    """

    stale: bool
    command: np.ndarray | None
    age_s: float | None
    tripped: bool
    resumed: bool


class CommandWatchdog:
    """The newest command by stamp, and whether it is too old to apply.

    Args:
        timeout_s: Age [s] beyond which a command is stale (strictly more).
    """

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.latest: tuple[int, np.ndarray] | None = None  # (stamp [ns], command)
        self.active = False  # the last check found no fresh command

    def offer(self, t_ns: int, command: np.ndarray) -> None:
        """A command stamped ``t_ns`` [ns]: kept unless an older stamp than the latest."""
        if self.latest is None or t_ns >= self.latest[0]:
            self.latest = (t_ns, command)

    def check(self, now_ns: int) -> WatchdogCheck:
        """Judge the latest command at ``now_ns`` [ns]."""
        latest = self.latest
        age_s = None if latest is None else (now_ns - latest[0]) * 1e-9
        stale = age_s is None or age_s > self.timeout_s
        check = WatchdogCheck(
            stale,
            None if stale else latest[1],
            age_s,
            stale and not self.active,
            not stale and self.active,
        )
        self.active = stale
        return check


#: :meth:`LockstepWait.poll`: the wait timed out / the state is due to be re-published.
TIMEOUT = 'timeout'
REPUBLISH = 'republish'


class LockstepWait:
    """A lockstep handshake's wait for the answer to one published state.

    After :meth:`start`, :meth:`poll` says when to re-publish the state (every
    ``republish_s`` of wall time) and when to give up (more than the wait's ``timeout_s``
    since the start). Wall times are monotonic seconds [s].

    Args:
        republish_s: Interval between re-publications [s].
    """

    def __init__(self, republish_s: float):
        self.republish_s = republish_s
        self.stamp_ns: int | None = None  # the state awaiting its answer, None: no wait
        self.timeout_s = float('inf')
        self._start_s = self._sent_s = 0.0

    def start(self, stamp_ns: int, wall_s: float, timeout_s: float) -> None:
        """The state stamped ``stamp_ns`` [ns] was published at ``wall_s`` [s]."""
        self.stamp_ns, self.timeout_s = stamp_ns, timeout_s
        self._start_s = self._sent_s = wall_s

    def answer(self, stamp_ns: int) -> bool:
        """True (and the wait ends) if ``stamp_ns`` is the awaited state's stamp."""
        if self.stamp_ns is None or stamp_ns != self.stamp_ns:
            return False
        self.stamp_ns = None
        return True

    def stop(self) -> None:
        """End the wait without an answer."""
        self.stamp_ns = None

    def poll(self, wall_s: float) -> str | None:
        """At ``wall_s`` [s]: :data:`TIMEOUT`, :data:`REPUBLISH` (counted as sent) or None."""
        if self.stamp_ns is None:
            return None
        if wall_s - self._start_s > self.timeout_s:
            return TIMEOUT
        if wall_s - self._sent_s >= self.republish_s:
            self._sent_s = wall_s
            return REPUBLISH
        return None


class PlaybackSchedule:
    """When ``replay`` publishes each message, and before which ones it publishes ``/clock``.

    The schedule starts when the first message has gone out (:meth:`sent`): a message logged
    ``dt`` [ns] after the first is due ``dt / rate`` [ns] of monotonic time after it went out.

    Args:
        rate: Speed factor > 0.
    """

    def __init__(self, rate: float):
        self.rate = rate
        self._wall0_ns: int | None = None
        self._first_ns = 0
        self._last_clock_ns: int | None = None

    def due_ns(self, log_time_ns: int) -> int | None:
        """Monotonic time [ns] the message logged at ``log_time_ns`` is due; None: at once."""
        if self._wall0_ns is None:
            return None
        return self._wall0_ns + round((log_time_ns - self._first_ns) / self.rate)

    def clock_due(self, log_time_ns: int) -> bool:
        """True (once per log time in a row) if ``/clock`` is due before this message."""
        if log_time_ns == self._last_clock_ns:
            return False
        self._last_clock_ns = log_time_ns
        return True

    def sent(self, log_time_ns: int, wall_ns: int) -> None:
        """The message logged at ``log_time_ns`` went out at monotonic ``wall_ns`` [ns]."""
        if self._wall0_ns is None:
            self._wall0_ns, self._first_ns = wall_ns, log_time_ns
