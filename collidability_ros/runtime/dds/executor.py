"""Single-threaded executor over a Cyclone DDS WaitSet (``rclpy.executors`` subset).

One WaitSet holds a ReadCondition per subscription and service and the context's guard
condition; it waits
until data arrives, the next wall-clock timer deadline, the spin timeout, or a wake-up
(shutdown, signal). Callbacks run in the spinning thread. Timers on simulated time (ROS time
with ``use_sim_time``) are checked after ``/clock`` data is dispatched.
"""

from __future__ import annotations

import signal
import time

from cyclonedds.core import WaitSet

from collidability_ros.runtime.dds.context import Context, get_default_context

__all__ = [
    'Executor',
    'SingleThreadedExecutor',
    'ExternalShutdownException',
    'ShutdownException',
    'TimeoutException',
]

_INFINITY_NS = 2**63 - 1


class ExternalShutdownException(Exception):  # noqa: N818 - rclpy's name
    """The context was shut down from outside the executor (e.g. SIGTERM), as in rclpy."""


class ShutdownException(Exception):  # noqa: N818 - rclpy's name
    """Executor was shut down (rclpy name)."""


class TimeoutException(Exception):  # noqa: N818 - rclpy's name
    """A timeout expired (rclpy name)."""


class SingleThreadedExecutor:
    """Runs the callbacks of its nodes in the calling thread."""

    def __init__(self, *, context: Context | None = None):
        self._context = context or get_default_context()
        self._nodes: list = []
        self._waitset: WaitSet | None = None
        self._participant = None
        self._guard = None  # the context's guard condition, attached to the WaitSet
        self._attached: dict[int, object] = {}
        self._is_shutdown = False
        # The nodes' subscriptions and timers, rebuilt when a node or the participant changes.
        self._work_key: tuple | None = None
        self._subs: list = []
        self._services: list = []
        self._timers: list = []

    @property
    def context(self) -> Context:
        """The context this executor belongs to."""
        return self._context

    def add_node(self, node) -> bool:
        """Add a node; False if it was already added."""
        if node in self._nodes:
            return False
        self._nodes.append(node)
        node.executor = self
        return True

    def remove_node(self, node) -> None:
        """Stop executing a node's callbacks."""
        if node in self._nodes:
            self._nodes.remove(node)

    def get_nodes(self) -> list:
        """Nodes of this executor."""
        return list(self._nodes)

    def wake(self) -> None:
        """Wake a waiting :meth:`spin_once`."""
        self._context.wake()

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop spinning and detach all nodes."""
        self._is_shutdown = True
        self._nodes.clear()
        self.wake()
        return True

    def _detach(self, subscription) -> None:
        """Detach a subscription's ReadCondition before its reader is deleted."""
        if self._attached.pop(id(subscription), None) is not None and self._waitset is not None:
            self._waitset.detach(subscription.read_condition)

    def _work(self) -> tuple[list, list, list]:
        """The nodes' subscriptions, services (ReadConditions attached) and timers."""
        participant = self._context.participant
        key = (id(participant), tuple((id(n), n.generation) for n in self._nodes))
        if key != self._work_key:
            self._subs = self._sync(participant)
            self._services = [s for node in self._nodes for s in getattr(node, 'services', ())]
            self._timers = [t for node in self._nodes for t in node.timers]
            self._work_key = key
        return self._subs, self._services, self._timers

    def _sync(self, participant) -> list:
        """Attach the ReadConditions of all current subscriptions; return the subscriptions."""
        if self._waitset is None or self._participant is not participant:
            # first use, or the context was re-initialized with a new participant
            self._waitset, self._participant = WaitSet(participant), participant
            self._guard = self._context.guard
            self._waitset.attach(self._guard)
            self._attached = {}
        subs = [s for node in self._nodes for s in node.subscriptions]
        services = [s for node in self._nodes for s in getattr(node, 'services', ())]
        wanted = {id(s): s for s in subs + services}
        for key in list(self._attached):
            if key not in wanted:
                self._waitset.detach(self._attached.pop(key).read_condition)
        for key, sub in wanted.items():
            if key not in self._attached:
                self._waitset.attach(sub.read_condition)
                self._attached[key] = sub
        return subs

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` [s] (None: forever) for work, then run all ready work."""
        if not self._context.ok() or self._is_shutdown:
            self._raise_if_signalled()
            return
        subs, services, timers = self._work()
        now = time.time_ns()
        wall = [t._next_ns for t in timers if not t._canceled and not t.uses_sim_time]
        wait_ns = _INFINITY_NS if timeout_sec is None else max(0, int(timeout_sec * 1e9))
        if wall:
            wait_ns = min(wait_ns, max(0, min(wall) - now))
        if self._context.intra_process and any(s._intra_pending for s in subs):
            wait_ns = 0  # messages handed over in this process wait: no DDS event will come
        self._waitset.wait(wait_ns)
        self._guard.take()
        if not self._context.ok():
            self._raise_if_signalled()
            return
        for sub in subs:
            sub._take_and_dispatch()
        for service in services:  # rarely used: take only when a request is waiting
            if service.pending:
                service._take_and_dispatch()
        for timer in timers:
            timer._fire_if_due()

    def spin(self) -> None:
        """Run callbacks until shutdown (SIGINT: KeyboardInterrupt; SIGTERM: as rclpy)."""
        while self._context.ok() and not self._is_shutdown:
            self.spin_once()
        self._raise_if_signalled()

    def _raise_if_signalled(self) -> None:
        """After a signal: KeyboardInterrupt (SIGINT) or ExternalShutdownException (SIGTERM)."""
        if self._context.shutdown_signal == signal.SIGINT:
            raise KeyboardInterrupt
        if self._context.shut_down_externally:
            raise ExternalShutdownException()


Executor = SingleThreadedExecutor
