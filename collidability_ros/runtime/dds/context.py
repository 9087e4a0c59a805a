"""Process-wide state of the DDS runtime: init/shutdown, the DDS participant, signals.

One :class:`Context` holds one Cyclone DDS participant on domain ``ROS_DOMAIN_ID`` (default
0), shared by every node of the process (as rmw_cyclonedds does). The domain is created with the
configuration rmw_cyclonedds_cpp generates from ``ROS_AUTOMATIC_DISCOVERY_RANGE`` and
``ROS_STATIC_PEERS``, followed by ``CYCLONEDDS_URI`` (:mod:`.discovery`), so our processes and
stock ROS 2 tools with the same environment discover each other. The participant announces its
nodes and endpoints on ``ros_discovery_info`` (:mod:`.graph`).

Signals (as rclpy Jazzy): SIGINT and SIGTERM shut the context down; a spinning executor then
raises ``KeyboardInterrupt`` (SIGINT) or ``ExternalShutdownException`` (SIGTERM). The handler
itself raises nothing: a Python signal handler can run inside a cyclonedds call (its take
builds each sample info with Python code), and an exception there makes it dereference NULL.
A helper thread reading the signal wake-up fd triggers the context's guard condition, so an
executor blocked in a DDS WaitSet wakes at once; loops that do not spin see ``ok()`` turn
false.
"""

from __future__ import annotations

from collections.abc import Callable
import os
import select
import signal
import sys
import threading
from typing import Any

from cyclonedds.core import DDSException, GuardCondition
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.qos import Policy, Qos

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.discovery import (
    DiscoveryOptions,
    discovery_options_from_env,
    domain_config,
)

__all__ = ['Context', 'get_default_context', 'domain_id_from_env']


def domain_id_from_env() -> int:
    """``ROS_DOMAIN_ID`` (0..232), default 0."""
    raw = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if not raw:
        return 0
    try:
        value = int(raw)
    except ValueError:
        raise ConfigError('ROS_DOMAIN_ID', raw, 'an integer in [0, 232]') from None
    if not 0 <= value <= 232:
        raise ConfigError('ROS_DOMAIN_ID', raw, 'an integer in [0, 232]')
    return value


class Context:
    """Initialization state of the runtime (as ``rclpy.context.Context``)."""

    def __init__(self):
        self._lock = threading.RLock()
        self._initialized = False
        self._shutdown = False
        self._signal: int | None = None
        self._participant: DomainParticipant | None = None
        self._domain: Domain | None = None
        self._graph = None
        self._guard: GuardCondition | None = None
        self.discovery_options: DiscoveryOptions | None = None
        self._callbacks: list[Callable[[], None]] = []
        self.domain_id = 0
        self.args: Any = None
        self.argv: list[str] = []
        #: Intra-process delivery (an explicit option, off by default; set before the nodes are
        #: made): a publisher hands its message object to the subscriptions of this context on
        #: the same topic and type (their readers ignore this participant's writers) and writes
        #: to DDS only for the other readers (other processes, raw subscriptions such as the
        #: recorder's). As rclcpp's intra-process communication; rclpy has no such option.
        self.intra_process = False
        #: Intra-process subscriptions by fully qualified topic name.
        self.intra_subscriptions: dict[str, list] = {}

    def init(self, args: list[str] | None = None, *, domain_id: int | None = None) -> None:
        """Parse ``--ros-args`` of ``args`` (default ``sys.argv``) and mark the context live."""
        from collidability_ros.runtime.dds import logging as ros_logging
        from collidability_ros.runtime.dds.arguments import parse_ros_args

        with self._lock:
            if self._initialized and not self._shutdown:
                raise RuntimeError('Context.init() must only be called once')
            self.argv = list(sys.argv if args is None else args)
            self.args = parse_ros_args(self.argv)
            ros_logging.initialize(self.args.log_level, self.args.logger_levels)
            self.domain_id = domain_id_from_env() if domain_id is None else int(domain_id)
            self._participant = None  # a new participant (maybe another domain) per init
            self._graph = None
            self._domain = None
            self._guard = None
            self._initialized = True
            self._shutdown = False
            self._signal = None

    def ok(self) -> bool:
        """True between :meth:`init` and :meth:`shutdown`."""
        return self._initialized and not self._shutdown

    @property
    def participant(self) -> DomainParticipant:
        """The process's DDS participant (created on first use)."""
        with self._lock:
            if self._participant is None:
                if not self.ok():
                    raise RuntimeError('the context is not initialized or already shut down')
                from collidability_ros.runtime.dds.graph import GraphPublisher

                self.discovery_options = discovery_options_from_env()
                try:
                    # rmw_cyclonedds' check_create_domain: dds_create_domain(id, fragment + URI)
                    self._domain = Domain(self.domain_id, domain_config(self.discovery_options))
                except DDSException:
                    # the domain already exists in this process (other DDS code made it):
                    # join it with the configuration it was made with
                    self._domain = None
                # rmw_context_impl_s::init: participant user data "enclave=<enclave>;"
                self._participant = DomainParticipant(
                    self.domain_id, qos=Qos(Policy.Userdata(b'enclave=/;'))
                )
                self._guard = GuardCondition(self._participant)
                self._graph = GraphPublisher(self._participant)
            return self._participant

    @property
    def graph(self):
        """The :class:`~.graph.GraphPublisher` of the participant (``ros_discovery_info``)."""
        _ = self.participant
        return self._graph

    @property
    def guard(self) -> GuardCondition:
        """Guard condition triggered on shutdown and signals (wakes executors)."""
        _ = self.participant
        return self._guard

    def wake(self) -> None:
        """Trigger the guard condition (wakes a waiting executor)."""
        guard = self._guard
        if guard is not None:
            try:
                guard.set(True)
            except DDSException:  # deleted together with its participant
                pass

    def on_shutdown(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` once when the context shuts down."""
        self._callbacks.append(callback)

    def shutdown(self, *, signum: int | None = None) -> None:
        """Shut down (``signum``: by that signal); RuntimeError if not initialized or done."""
        with self._lock:
            if not self.ok():
                raise RuntimeError('Context must be initialized before it can be shutdown')
            self._shutdown = True
            self._signal = signum
            callbacks, self._callbacks = self._callbacks, []
        for callback in callbacks:
            callback()
        self.wake()

    def try_shutdown(self) -> None:
        """Shut down if still live; no error otherwise."""
        if self.ok():
            self.shutdown()

    @property
    def shut_down_externally(self) -> bool:
        """True if a signal (SIGTERM/SIGINT) shut the context down."""
        return self._signal is not None

    @property
    def shutdown_signal(self) -> int | None:
        """The signal that shut the context down, if one did."""
        return self._signal


_default = Context()


def get_default_context() -> Context:
    """The process's default context."""
    return _default


_signals_installed = False


def _signal_handler(signum, frame):
    if _default.ok():
        _default.shutdown(signum=signum)


def _wakeup_thread(rfd: int) -> None:
    while True:
        try:
            select.select([rfd], [], [])
            os.read(rfd, 512)
        except (OSError, ValueError):
            return
        _default.wake()


def install_signal_handlers() -> None:
    """Install SIGINT/SIGTERM handlers (main thread only; no-op elsewhere or if done)."""
    global _signals_installed
    if _signals_installed or threading.current_thread() is not threading.main_thread():
        return
    rfd, wfd = os.pipe()
    os.set_blocking(wfd, False)
    try:
        signal.set_wakeup_fd(wfd, warn_on_full_buffer=False)
    except ValueError:
        os.close(rfd)
        os.close(wfd)
        return
    signal.signal(signal.SIGINT, _signal_handler)
    signal.signal(signal.SIGTERM, _signal_handler)
    thread = threading.Thread(target=_wakeup_thread, args=(rfd,), name='dds-signal', daemon=True)
    thread.start()
    _signals_installed = True
