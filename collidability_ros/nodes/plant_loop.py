"""The simulated plant's two timing modes, no messages: which command acts when, what is reported.

:mod:`.simulated_plant` converts the messages and publishes; :class:`PlantLoop` decides. Stamps
and ROS time are integer nanoseconds [ns], wall time is monotonic seconds [s].

- lockstep: tick ``k`` is stamped ``k tick_ns``. Once its state is out, :meth:`~PlantLoop.
  lockstep_wait` starts the wait for its command; :meth:`~PlantLoop.lockstep_command` applies
  the command with that stamp; :meth:`~PlantLoop.lockstep_poll` says when to re-publish (every
  ``REPUBLISH_S``) and, after ``lockstep_timeout_s`` (at least ``FIRST_COMMAND_TIMEOUT_S`` for
  the first command), reports it and applies the safe command. A tick applied, the next is due.
- realtime: :meth:`~PlantLoop.realtime_tick` starts a tick; a state still unanswered then is a
  missed period, integrated with the latest command. :meth:`~PlantLoop.realtime_command` takes
  a command and integrates at once when it answers the pending state. A command older than
  ``command_timeout_s`` (or none) is replaced by the safe command, reported once per episode.

A bounded run (``duration_s`` > 0: simulated time in lockstep, wall time from the first tick in
realtime) logs a summary and raises :class:`~.common.RunComplete` when done. Counts and latencies:
:class:`~.timing.PlantAccounting`; ticks and the safe command:
:class:`~collidability_ros.core.simulation.plant_ticks.PlantTicks`.
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Any

import numpy as np

from collidability_ros.core.config.scenario import PlantSettings
from collidability_ros.core.simulation.plant_ticks import PlantTicks
from collidability_ros.messages.conversions import format_value
from collidability_ros.nodes.common import RunComplete, Warnings
from collidability_ros.nodes.timing import (
    TIMEOUT,
    CommandWatchdog,
    LockstepWait,
    PlantAccounting,
)

__all__ = ['PlantLoop', 'PlantStatus', 'REPUBLISH_S', 'FIRST_COMMAND_TIMEOUT_S']

#: Lockstep: re-publish an unanswered state this often [s, wall].
REPUBLISH_S = 0.05
#: Lockstep: the shortest wait [s, wall] for the first command (the controller starts up).
FIRST_COMMAND_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class PlantStatus:
    """The plant's diagnostics: ``level`` (``'OK'`` or ``'ERROR'``), message and values."""

    level: str
    message: str
    values: dict[str, object]


class PlantLoop:
    """The plant node's decisions in either timing mode (see the module docstring).

    Args:
        settings: The plant node's settings.
        logger: Where reports go (``info``, ``warning`` and ``error`` methods: the node's).
    """

    def __init__(self, settings: PlantSettings, logger: Any):
        self.settings = settings
        self.lockstep = settings.timing_mode == 'lockstep'
        self.ticks = PlantTicks(settings)
        self.wait = LockstepWait(REPUBLISH_S)
        self.watchdog = CommandWatchdog(settings.command_timeout_s)
        self.account = PlantAccounting()
        self.warnings = Warnings(logger)
        self._logger = logger
        self._errors: list[str] = []  # reported since the last diagnostics
        self._start_wall: float | None = None  # [s]: the first tick (a run counts from it)

    # -- lockstep --------------------------------------------------------------------------------

    def lockstep_wait(self, wall_s: float) -> None:
        """The state of tick ``k`` went out at ``wall_s`` [s]: wait for its command."""
        limit = self.settings.lockstep_timeout_s
        if self.ticks.k == 0:
            limit = max(limit, FIRST_COMMAND_TIMEOUT_S)
        self.wait.start(self.ticks.t_ns, wall_s, limit)

    def lockstep_command(self, t_ns: int, command: np.ndarray) -> bool:
        """A command stamped ``t_ns`` [ns]: True if it was awaited, and is applied."""
        if not self.wait.answer(t_ns):
            return False
        self._advance(command)
        return True

    def lockstep_poll(self, wall_s: float) -> str | None:
        """At ``wall_s`` [s]: :data:`~.timing.REPUBLISH`, :data:`~.timing.TIMEOUT` or None.

        On a timeout the safe command has been applied: the next tick is due.
        """
        wait = self.wait
        event = wait.poll(wall_s)
        if event == TIMEOUT:
            self.account.counts['lockstep_timeouts'] += 1
            self._report(
                f'lockstep: no joint_command for t = {wait.stamp_ns * 1e-9:.3f} s within '
                f'{wait.timeout_s:g} s; applying the safe command'
            )
            wait.stop()
            self._advance(self.ticks.safe_command())
        return event

    def _advance(self, command: np.ndarray) -> None:
        if self._start_wall is None:
            self._start_wall = time.monotonic()  # the real-time factor counts from here
        self._step(command)
        if self.ticks.finished:
            self._finish(self.ticks.t_ns * 1e-9)

    # -- realtime --------------------------------------------------------------------------------

    def realtime_tick(self, now_ns: int) -> None:
        """A tick begins at ``now_ns`` [ns]: integrate now if the last state went unanswered."""
        if self._start_wall is None:
            self._start_wall = time.monotonic()  # a bounded run's wall time counts from here
        if self.account.tick():
            self._realtime_step(now_ns)

    def realtime_published(self, t_ns: int) -> None:
        """The tick's state stamped ``t_ns`` [ns] is out; the end of a bounded run is checked."""
        self.account.published(t_ns)
        elapsed_s = time.monotonic() - self._start_wall
        if self.settings.duration_s > 0.0 and elapsed_s >= self.settings.duration_s:
            self._finish(self.ticks.t_ns * 1e-9)  # integrated: below the wall time if ticks lag

    def realtime_command(self, t_ns: int, command: np.ndarray, now_ns: int) -> None:
        """A command stamped ``t_ns`` arrived at ``now_ns`` [ns].

        The newest by stamp is kept; one answering the pending state is in time: integrated
        now, its state goes out at the next tick.
        """
        answers = self.account.command(t_ns, now_ns)
        self.watchdog.offer(t_ns, command)
        if answers:
            self._realtime_step(now_ns)

    def _realtime_step(self, now_ns: int) -> None:
        """Integrate one state period with the latest command, or the safe one if it is stale."""
        check = self.watchdog.check(now_ns)
        self.account.stepped(check)
        if check.tripped:
            age = 'no command yet' if check.age_s is None else f'{check.age_s:.3f} s'
            self._report(
                'watchdog: joint_command older than command_timeout_s '
                f'{self.settings.command_timeout_s} ({age}); applying the safe command'
            )
        elif check.resumed:
            self._logger.info('watchdog: fresh joint_command, control resumed')
        self._step(self.ticks.safe_command() if check.stale else check.command)

    # -- both ------------------------------------------------------------------------------------

    def _step(self, command: np.ndarray) -> None:
        for text in self.ticks.advance(command):  # bounds the controller left to the plant
            self.warnings.warn('clipped', text)

    def _report(self, text: str) -> None:
        self._logger.error(text)
        self._errors.append(text)

    def values(self) -> dict[str, object]:
        """The totals for diagnostics and the final summary."""
        return self.account.values(self.ticks.k, self.ticks.t_ns * 1e-9)

    def diagnostics(self) -> PlantStatus:
        """The status since the last call (realtime: with the ``window_*`` values)."""
        if self._errors or self.watchdog.active:
            level = 'ERROR'
            message = self._errors[-1] if self._errors else 'watchdog: safe command applied'
        else:
            level, message = 'OK', 'running'
        values = self.values()
        if not self.lockstep:  # the period since the last diagnostics, for benchmarks
            values.update(self.account.take_window())
        self._errors.clear()
        return PlantStatus(level, message, values)

    def _finish(self, sim_s: float) -> None:
        wall_s = time.monotonic() - self._start_wall  # set by the first tick, always before
        summary = ', '.join(f'{k}={format_value(v)}' for k, v in self.values().items())
        self._logger.info(
            f'finished: {self.ticks.k} ticks, {sim_s:.3f} s simulated in {wall_s:.3f} s wall '
            f'(real-time factor {sim_s / wall_s:.3f}); {summary}'
        )
        raise RunComplete()
