"""What the three nodes share: QoS profiles, the Jazzy ``main`` skeleton, a clock helper.

:func:`run` is ``main`` as in ros2/examples on Jazzy: ``rclpy.init(args=args)``, construct,
spin (with a bounded wait: :func:`spin_bounded`), and ``destroy_node()`` +
``rclpy.try_shutdown()`` in ``finally``. KeyboardInterrupt
(SIGINT), ExternalShutdownException (SIGTERM) and a finished run exit 0; an invalid
configuration exits 2 after one fatal log line.

Two latency measures of :func:`run`, for nodes on a fixed-rate loop: the objects made at start
(models, compiled kernels, the loaded modules) are moved out of the garbage collector's reach
(``gc.freeze``), so that a full collection no longer walks them mid-run; and a node whose
settings ask for ``busy_wait`` is spun with ``spin_once(timeout_sec=0)`` in a loop, which is
rclpy API too: it never sleeps, so a message or timer is served without the wake-up delay of
a sleeping CPU, at the cost of one full core. A node whose settings name a ``cpu`` has all its
threads (the DDS ones too) pinned there, as ``taskset -c`` would.
"""

from __future__ import annotations

from collections.abc import Callable
import gc
import os
from pathlib import Path
import signal
import time
from typing import Any

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.nodes.parameters import FatalConfigError
from collidability_ros.runtime import (
    RUNTIME,
    DurabilityPolicy,
    Duration,
    ExternalShutdownException,
    Node,
    QoSProfile,
    ReliabilityPolicy,
    SingleThreadedExecutor,
    rclpy,
)

__all__ = [
    'RELIABLE',
    'LATEST',
    'CLOCK_QOS',
    'RunComplete',
    'Warnings',
    'input_kind',
    'now_ns',
    'init',
    'run',
    'spin_busy',
    'spin_bounded',
    'SIGNAL_POLL_S',
    'pin_to_cpu',
    'EXIT_CONFIG',
]

#: Commands, states and telemetry: reliable, volatile, keep last 100 (0.1 s at 1 kHz), so that a
#: reader that falls behind for a moment (the recorder on a loaded machine) loses nothing.
RELIABLE = QoSProfile(
    depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)
#: Realtime inputs (states, commands, obstacles): only the newest message matters, so the reader
#: keeps one and a late or lost one is never waited for ("latest message wins").
LATEST = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE
)
#: ``/clock`` as rclpy's TimeSource subscribes to it (a reliable writer matches it too).
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: Exit status of a node with an invalid configuration.
EXIT_CONFIG = 2
#: How long [s] a stopping node waits for its reliable readers to acknowledge its last messages.
FLUSH_TIMEOUT_S = 1.0
#: The longest single wait of a spinning node [s]: how late, at most, a signal is acted on.
SIGNAL_POLL_S = 0.1


class RunComplete(Exception):  # noqa: N818 - a signal, not an error
    """Raised from a callback when a node has finished its run (e.g. the plant's duration)."""


class Warnings:
    """Warn at once about a new kind of problem, then at most once a period while it lasts.

    Args:
        logger: The node's logger.
        period_s: Shortest interval between two warnings of the same kind [s, wall clock].
    """

    def __init__(self, logger: Any, period_s: float = 1.0):
        self._logger = logger
        self._period_s = period_s
        self._last: dict[str, float] = {}

    def warn(self, kind: str, text: str) -> None:
        """Log ``text`` unless a warning of ``kind`` was logged less than a period ago."""
        now = time.monotonic()
        if now - self._last.get(kind, -float('inf')) >= self._period_s:
            self._last[kind] = now
            self._logger.warning(text)


def input_kind(topic: str, err: Any) -> str:
    """Kind of an InputError for :class:`Warnings`: topic, field and the problem's start."""
    return f'{topic}:{err.field}:{err.problem[:24]}'


def now_ns(node: Node) -> int:
    """The node clock's time [ns] (ROS time: ``/clock`` with ``use_sim_time``)."""
    return node.get_clock().now().nanoseconds


def pin_to_cpu(cpu: int, field: str) -> None:
    """Pin every thread of this process (and the threads they start later) to ``cpu``.

    Raises:
        ConfigError: ``cpu`` is not one of the CPUs this process may run on.
    """
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        raise ConfigError(field, cpu, f'-1 or one of the CPUs this process may use {allowed}')
    tasks = Path('/proc/self/task')
    for tid in sorted(int(t.name) for t in tasks.iterdir()) if tasks.is_dir() else [0]:
        try:
            os.sched_setaffinity(tid, {cpu})
        except ProcessLookupError:  # a thread that ended meanwhile
            continue


def spin_busy(node: Node) -> None:
    """Serve ``node``'s callbacks until shutdown without ever blocking (one full core)."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.0)
    finally:
        executor.shutdown()


def spin_bounded(node: Node, timeout_s: float = SIGNAL_POLL_S) -> None:
    """Serve ``node``'s callbacks until shutdown, never waiting longer than ``timeout_s``.

    ``rclpy.spin`` waits in ``rcl_wait`` without a timeout while nothing is due, and a Python
    signal handler runs only once the main thread is back in the interpreter: a node with no
    message and no timer due (the recorder between runs) did not act on SIGINT (issue 20, item
    5: caught, not pending, the main thread in ``rcl_wait``). Waiting at most ``timeout_s`` at
    a time bounds that delay whatever C handler is installed (ours, rclpy's
    ``signal_handler.cpp``, which only wakes the executors whose guard condition it knows).
    Our DDS runtime's executor also wakes at once on a signal (``runtime/dds/context.py``).
    """
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=timeout_s)
    finally:
        executor.shutdown()


def _before_exit(node: Node) -> None:
    """The node's last words (``before_exit()``, e.g. zero velocities), then a flush.

    On the DDS runtime the publishers still work after a signal shut the context down; on
    rclpy the context is still up (see :func:`init`); a publish that fails anyway raises
    RuntimeError (RCLError), logged and skipped. The flush waits (up to ``FLUSH_TIMEOUT_S``
    for all publishers together) until the reliable readers acknowledged everything: a sample
    lost on the wire is resent only while its writer exists, and a reader holds back all that
    followed a gap, so a writer gone too early loses the tail of the run for its readers.
    """
    log = rclpy.logging.get_logger(node.get_name())
    hook = getattr(node, 'before_exit', None)
    try:
        if hook is not None:
            hook()
    except RuntimeError as err:
        log.warning(f'before exit: {err}')
    deadline_s = time.monotonic() + FLUSH_TIMEOUT_S
    for publisher in list(node.publishers):
        left_s = max(0.0, deadline_s - time.monotonic())
        try:
            acked = publisher.wait_for_all_acked(Duration(seconds=left_s))
        except RuntimeError as err:
            log.warning(f'before exit: {publisher.topic_name}: {err}')
            continue
        if not acked:
            log.warning(
                f'before exit: not every reader of {publisher.topic_name} acknowledged the last '
                f'messages within {FLUSH_TIMEOUT_S} s'
            )


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def init(args: list[str] | None = None) -> None:
    """``rclpy.init``, with SIGINT and SIGTERM leaving the context up for the last words.

    rclpy's own handlers shut the context down at the signal, after which a node can no
    longer publish its zero command (a forward velocity controller would keep the last one).
    So on rclpy its handlers are off (``SignalHandlerOptions.NO``) and both signals raise
    KeyboardInterrupt in the spinning thread; the context is shut down after
    ``before_exit()``. Our DDS runtime's publishers keep working after its signal shutdown.
    """
    if RUNTIME != 'rclpy':
        rclpy.init(args=args)
        return
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


def run(node_class: Callable[[], Node], name: str, args: list[str] | None = None) -> int:
    """Init, construct ``node_class()``, spin until shutdown; the process exit status."""
    init(args)
    node = None
    try:
        node = node_class()
        settings = getattr(node, 'settings', None)
        if getattr(settings, 'cpu', -1) >= 0:
            pin_to_cpu(settings.cpu, f'{node.get_name()}.timing.cpu')
        gc.collect()
        gc.freeze()
        if getattr(settings, 'busy_wait', False):
            spin_busy(node)
        else:
            spin_bounded(node)
    except FatalConfigError:
        return EXIT_CONFIG
    except ConfigError as err:  # raised before the node could log it (e.g. by the runtime)
        rclpy.logging.get_logger(name).fatal(str(err))
        return EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException, RunComplete):
        pass
    finally:
        gc.unfreeze()  # frozen objects would be finalized in no order at exit: DDS entities too
        if node is not None:
            _before_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
