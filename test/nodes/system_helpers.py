"""Helpers of the multi-process tests of the three nodes (tracker, controller, plant).

- :class:`NodeProc`: one node executable (from a colcon install's ament index, the console
  script in the venv, or ``python -m`` when neither is there) with its output lines queued;
- :class:`Observer`: a node of our runtime in the test process that records topics and
  publishes test input; ``spin_until`` waits on a condition with a timeout (never a sleep);
- :func:`system_domain`: a ROS_DOMAIN_ID per test.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
import os
from pathlib import Path
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Any

import domain_ids

from collidability_ros.runtime import HistoryPolicy, Node, QoSProfile, ReliabilityPolicy, rclpy
from collidability_ros.runtime.dds.discovery import loopback_environment

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / 'config'
KINEMATIC = CONFIG_DIR / 'paper_kinematic.yaml'
DYNAMIC = CONFIG_DIR / 'paper_dynamic.yaml'
PACKAGE = 'collidability_ros'
MODULES = {
    'obstacle_tracker': 'collidability_ros.nodes.obstacle_tracker',
    'redundancy_controller': 'collidability_ros.nodes.redundancy_controller',
    'simulated_plant': 'collidability_ros.nodes.simulated_plant',
    'recorder': 'collidability_ros.nodes.recorder',
    'replay': 'collidability_ros.nodes.replay',
    'target_sequencer': 'collidability_ros.nodes.target_sequencer',
    'collidability_system': 'collidability_ros.nodes.system',
}
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def system_domain() -> int:
    """A ROS_DOMAIN_ID of its own for one test (:mod:`domain_ids`)."""
    return domain_ids.new_domain()


def ament_executable(name: str) -> Path | None:
    """The file ``ros2 run collidability_ros NAME`` starts, in a colcon install.

    ``PREFIX/lib/collidability_ros/NAME`` of the first prefix on ``AMENT_PREFIX_PATH`` that
    holds the package's ament index marker; None outside such an install.
    """
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        marker = Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', PACKAGE)
        script = Path(prefix, 'lib', PACKAGE, name)
        if marker.is_file() and os.access(script, os.X_OK):
            return script
    return None


def executable(name: str) -> list[str]:
    """Command of a node.

    As ``ros2 run`` finds it (ament index), else its console script next to this Python (the
    .venv), else ``python -m`` its module.
    """
    script = ament_executable(name) or Path(sys.executable).with_name(name)
    if script.is_file():
        return [str(script)]
    return [sys.executable, '-m', MODULES[name]]


class NodeProc:
    """A node subprocess: ``NodeProc(name, domain, params_file, '-p', 'x:=1', ...)``."""

    def __init__(self, name: str, domain: int, *ros_args: str | Path, env: dict | None = None):
        self.name = name
        args = executable(name) + ['--ros-args', *(str(a) for a in ros_args)]
        # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on the lo interface, a domain per test
        environment = dict(
            loopback_environment(domain),
            PYTHONUNBUFFERED='1',
            **(env or {}),
        )
        self.proc = subprocess.Popen(
            args, env=environment, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line.rstrip('\n'))

    @property
    def text(self) -> str:
        """Everything the process printed so far."""
        return ''.join(self.output)

    def wait_line(self, pattern: str, timeout: float = 30.0) -> str:
        """The next output line matching the regex ``pattern``."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            try:
                line = self.lines.get(timeout=max(remaining, 0.001))
            except queue.Empty:
                raise AssertionError(
                    f'{self.name}: no line matching {pattern!r} within {timeout} s; output:\n'
                    f'{self.text}'
                ) from None
            if re.search(pattern, line):
                return line

    def wait(self, timeout: float = 60.0) -> int:
        """Exit status (waits up to ``timeout``)."""
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{self.name} still running; output:\n{self.text}') from None

    def signal(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> int:
        """Send ``sig`` and return the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def kill(self) -> None:
        """SIGKILL if still running (teardown)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def stamp_ns(stamp) -> int:
    """A header stamp (builtin_interfaces/Time) [ns]."""
    return stamp.sec * 10**9 + stamp.nanosec


def lockstep_stamps(duration_s: float) -> list[int]:
    """The lockstep stamps [ns] of a run of ``duration_s`` at 1 kHz (t = 0 included)."""
    return [k * 1_000_000 for k in range(int(round(duration_s * 1e9)) // 1_000_000 + 1)]


class Observer:
    """Our runtime in the test process: records topics, publishes test input.

    ``received[topic]`` lists the messages in arrival order.
    """

    def __init__(self, domain: int, name: str = 'observer'):
        rclpy.init(args=[name], domain_id=domain)
        self.node = Node(name)
        self.received: dict[str, list[Any]] = defaultdict(list)

    def record(self, msg_type: type, topic: str, qos: QoSProfile | int = KEEP_ALL) -> list:
        """Start recording ``topic``; returns its (live) list of messages."""
        store = self.received[topic]
        self.node.create_subscription(msg_type, topic, store.append, qos)
        return store

    def publisher(self, msg_type: type, topic: str, qos: QoSProfile | int = 10):
        """A publisher of the observer node."""
        return self.node.create_publisher(msg_type, topic, qos)

    def spin_until(
        self,
        condition: Callable[[], Any],
        timeout: float = 30.0,
        what: str = 'condition',
        seen: Callable[[], str] | None = None,
    ):
        """Spin until ``condition()`` is truthy; return its value (AssertionError on timeout).

        ``seen``: what the timeout's message should add (a node's output, a count).
        """
        deadline = time.monotonic() + timeout
        while True:
            value = condition()
            if value:
                return value
            if time.monotonic() > deadline:
                extra = f'; {seen()}' if seen is not None else ''
                raise AssertionError(f'timed out after {timeout} s waiting for {what}{extra}')
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def spin_until_stamps(self, topics: list[str], count: int, timeout: float = 10.0) -> None:
        """Spin until each recorded topic holds messages of ``count`` distinct header stamps.

        A publisher's process having exited says nothing of what is still queued in the
        observer's readers: a test that checks every tick of several topics waits for each.
        """
        for topic in topics:
            store = self.received[topic]
            self.spin_until(
                lambda store=store: len({stamp_ns(m.header.stamp) for m in store}) >= count,
                timeout,
                f'{count} stamps on {topic}',
            )

    def close(self) -> None:
        """Destroy the node and shut the runtime down."""
        self.node.destroy_node()
        rclpy.try_shutdown()
