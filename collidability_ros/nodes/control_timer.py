"""The controller's realtime control timer, ticking a short lag after the plant's states arrive.

Trigger ``timer``: the fixed-rate timer starts once :class:`~.timing.TickPlacer` has seen
enough states (:meth:`ControlTimer.add_state`): a one-shot timer waits until the placed phase,
then starts it (and runs its first tick at once). At the first ticks, the age of each fresh
state (:meth:`ControlTimer.check`) may show the ticks off their place: the timer is then
restarted there the same way. Trigger ``joint_states`` (each state answered on arrival): the
timer runs from the start, unplaced, and only finds stale states. Lockstep has no timer.
"""

from __future__ import annotations

from collections.abc import Callable

from collidability_ros.nodes.timing import TickPlacer
from collidability_ros.runtime import Node

__all__ = ['ControlTimer']


class ControlTimer:
    """A node's fixed-rate control timer, placed after the states (see the module docstring).

    Args:
        node: The node that owns the timers.
        rate_hz: Control rate [Hz].
        on_tick: The control callback.
        placed: Place the ticks after the states (trigger ``timer``); False: start now.
    """

    def __init__(self, node: Node, rate_hz: float, on_tick: Callable[[], None], placed: bool):
        self._node = node
        self._rate_hz = rate_hz
        self._on_tick = on_tick
        self._placed = placed
        self._placer = TickPlacer(int(round(1e9 / rate_hz)))
        self._align = self._timer = None
        if not placed:
            self._timer = node.create_timer(1.0 / rate_hz, on_tick)

    def add_state(self, t_ns: int, now_ns: int) -> None:
        """A state stamped ``t_ns`` arrived at ``now_ns`` [ns]; used until the timer starts."""
        if self._align is not None or self._timer is not None:
            return
        delay_ns = self._placer.add_state(t_ns, now_ns)
        if delay_ns is not None:
            self._align = self._node.create_timer(delay_ns * 1e-9, self._start)
            lag_us = self._placer.lag_ns * 1e-3
            self._node.get_logger().info(f'control ticks {lag_us:.0f} us after the state stamps')

    def check(self, t_ns: int, now_ns: int) -> None:
        """A fresh state stamped ``t_ns`` at a tick at ``now_ns`` [ns]: restart if off place."""
        if not self._placed:
            return
        delay_ns = self._placer.check(now_ns - t_ns, now_ns)
        if delay_ns is not None:  # ticks off their place: restart the timer there
            self._node.destroy_timer(self._timer)
            self._timer = None
            self._align = self._node.create_timer(delay_ns * 1e-9, self._start)

    def _start(self) -> None:
        self._node.destroy_timer(self._align)
        self._align = None
        self._timer = self._node.create_timer(1.0 / self._rate_hz, self._on_tick)
        self._on_tick()
