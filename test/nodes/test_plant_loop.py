"""The plant's timing modes without DDS: lockstep waits and timeouts, realtime watchdog."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.nodes.common import RunComplete
from collidability_ros.nodes.plant_loop import FIRST_COMMAND_TIMEOUT_S, REPUBLISH_S, PlantLoop
from collidability_ros.nodes.timing import REPUBLISH, TIMEOUT

CONFIG = Path(__file__).parents[2] / 'config'
SETTINGS = load_scenario(CONFIG / 'paper_kinematic.yaml').plant  # velocity, 1 kHz states
TICK_NS = 1_000_000
T0 = 1_797_000_000 * 10**9
ZERO = np.zeros(4)


class Logger:
    """The calls a ROS logger gets, as (level, text)."""

    def __init__(self):
        self.lines: list[tuple[str, str]] = []

    def info(self, text):
        self.lines.append(('info', text))

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


def loop_of(**changes):
    logger = Logger()
    return PlantLoop(replace(SETTINGS, **changes), logger), logger


def test_lockstep_applies_only_the_command_with_the_awaited_stamp():
    loop, _ = loop_of(timing_mode='lockstep', duration_s=0.0)
    loop.lockstep_wait(0.0)
    assert loop.lockstep_command(TICK_NS, ZERO) is False  # not tick 0's stamp
    assert loop.lockstep_command(0, ZERO) is True and loop.ticks.k == 1
    assert loop.lockstep_command(0, ZERO) is False  # answered already
    loop.lockstep_wait(0.0)
    assert loop.wait.stamp_ns == TICK_NS


def test_lockstep_timeout_applies_the_safe_command_and_is_reported_once():
    limit = SETTINGS.lockstep_timeout_s
    loop, logger = loop_of(timing_mode='lockstep', duration_s=0.0)
    loop.lockstep_wait(0.0)
    # The first command gets at least FIRST_COMMAND_TIMEOUT_S.
    assert loop.lockstep_poll(max(limit, REPUBLISH_S) + 0.01) == REPUBLISH
    assert loop.lockstep_poll(FIRST_COMMAND_TIMEOUT_S + 0.01) == TIMEOUT
    assert loop.ticks.k == 1 and loop.account.counts['lockstep_timeouts'] == 1
    assert (
        logger.lines[-1][0] == 'error'
        and 'no joint_command for t = 0.000 s' in logger.lines[-1][1]
    )
    loop.lockstep_wait(100.0)  # later ticks wait lockstep_timeout_s
    assert loop.lockstep_poll(100.0 + limit + 0.01) == TIMEOUT
    status = loop.diagnostics()
    assert status.level == 'ERROR' and 'no joint_command for t = 0.001 s' in status.message
    assert status.values['lockstep_timeouts'] == 2 and status.values['ticks'] == 2
    assert 'window_ticks' not in status.values  # realtime only
    assert loop.diagnostics().level == 'OK'  # reported once


def test_a_bounded_lockstep_run_ends_with_its_summary():
    loop, logger = loop_of(timing_mode='lockstep', duration_s=0.002)  # ticks at 0, 1, 2 ms
    for k in range(2):
        loop.lockstep_wait(0.0)
        loop.lockstep_command(k * TICK_NS, ZERO)
    loop.lockstep_wait(0.0)
    with pytest.raises(RunComplete):
        loop.lockstep_command(2 * TICK_NS, ZERO)
    level, text = logger.lines[-1]
    assert level == 'info' and text.startswith('finished: 3 ticks, 0.003 s simulated')
    assert 'lockstep_timeouts=0' in text and 'ticks=3' in text


def test_realtime_watchdog_trips_once_per_episode_and_reports_the_resume():
    loop, logger = loop_of(timing_mode='realtime', duration_s=0.0)
    loop.realtime_tick(T0)
    loop.realtime_published(T0)
    loop.realtime_tick(T0 + TICK_NS)  # unanswered: a missed period, no command yet
    assert loop.watchdog.active and loop.ticks.k == 1
    assert 'no command yet' in logger.lines[-1][1]
    loop.realtime_published(T0 + TICK_NS)
    loop.realtime_tick(T0 + 2 * TICK_NS)  # the same episode: not reported again
    errors = [text for level, text in logger.lines if level == 'error']
    assert len(errors) == 1
    loop.realtime_published(T0 + 2 * TICK_NS)
    loop.realtime_command(T0 + 2 * TICK_NS, ZERO, T0 + 2 * TICK_NS + 80_000)  # in time
    assert loop.ticks.k == 3 and not loop.watchdog.active
    assert logger.lines[-1] == ('info', 'watchdog: fresh joint_command, control resumed')
    status = loop.diagnostics()
    assert status.level == 'ERROR' and status.message.startswith('watchdog: joint_command older')
    values = status.values
    assert values['missed_periods'] == 2 and values['watchdog_episodes'] == 1
    assert values['window_watchdog_ticks'] == 2 and values['window_ticks'] == 3
    assert values['commands_timed'] == 1 and values['latency_max_us'] == 80.0
    assert loop.diagnostics().level == 'OK'


def test_a_late_command_is_timed_but_integrated_at_the_next_tick():
    loop, _ = loop_of(timing_mode='realtime', duration_s=0.0)
    loop.realtime_tick(T0)
    loop.realtime_published(T0)
    loop.realtime_tick(T0 + TICK_NS)  # missed: integrated with the safe command
    loop.realtime_published(T0 + TICK_NS)
    loop.realtime_command(T0, ZERO, T0 + TICK_NS + 5_000)  # answers the older state: late
    assert loop.ticks.k == 1 and loop.account.latency.count == 1
    loop.realtime_tick(T0 + 2 * TICK_NS)  # missed again, now with that command
    assert loop.ticks.k == 2 and not loop.watchdog.active


def test_a_bounded_realtime_run_counts_its_wall_time_from_the_first_tick(monkeypatch):
    # A node's start-up (loading kernels, a loaded machine) must not eat into the run: a plant
    # whose first tick came late finished at that tick, after 0 ticks (seen in CI).
    wall_s = [100.0]
    monkeypatch.setattr('collidability_ros.nodes.plant_loop.time.monotonic', lambda: wall_s[0])
    loop, logger = loop_of(timing_mode='realtime', duration_s=0.5)
    wall_s[0] += 10.0  # the start-up
    loop.realtime_tick(T0)
    loop.realtime_published(T0)
    wall_s[0] += 0.4
    loop.realtime_tick(T0 + TICK_NS)
    loop.realtime_published(T0 + TICK_NS)  # 0.4 s after the first tick: still running
    wall_s[0] += 0.1
    loop.realtime_tick(T0 + 2 * TICK_NS)
    with pytest.raises(RunComplete):
        loop.realtime_published(T0 + 2 * TICK_NS)
    level, text = logger.lines[-1]
    assert level == 'info' and text.startswith('finished: 2 ticks, 0.002 s simulated in 0.500 s')
    assert 'real-time factor 0.004' in text  # what was integrated, against the wall time
