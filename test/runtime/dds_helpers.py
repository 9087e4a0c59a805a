"""Helpers of the ROS-graph tests: node subprocesses, domains, plain Cyclone DDS endpoints.

Nothing here uses our runtime's node code: the plain endpoints are stock cyclonedds readers and
writers of hand-written IdlStructs (what another DDS program, or rmw_cyclonedds, would use).
"""

from __future__ import annotations

from pathlib import Path
import queue
import signal
import struct
import subprocess
import sys
import threading
import time

from cyclonedds.core import InstanceState, Listener, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import domain_ids

__all__ = [
    'NODE_SCRIPT',
    'REPO',
    'LO_ONLY',
    'new_domain',
    'Proc',
    'Matched',
    'take_until',
    'SERVICE_QOS',
    'PlainClient',
]

NODE_SCRIPT = str(Path(__file__).with_name('dds_test_node.py'))
REPO = str(Path(__file__).resolve().parents[2])
_ANY = SampleState.Any | ViewState.Any | InstanceState.Any
#: ``CYCLONEDDS_URI`` that pins a process to ``lo`` and nothing else (multicast is then
#: impossible: ``lo`` is not multicast-capable); discovery comes from the generated fragment.
LO_ONLY = (
    '<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/>'
    '</Interfaces><AllowMulticast>false</AllowMulticast></General></Domain></CycloneDDS>'
)


def new_domain() -> int:
    """A ROS_DOMAIN_ID of its own for one test (:mod:`domain_ids`)."""
    return domain_ids.new_domain()


class Proc:
    """A subprocess whose stdout lines are queued; ``env`` replaces the whole environment."""

    def __init__(self, args: list[str], env: dict[str, str]):
        env = dict(env, PYTHONPATH=REPO, PYTHONUNBUFFERED='1')
        self.proc = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    @classmethod
    def node(cls, mode: str, env: dict[str, str], *ros_args: str) -> Proc:
        """``dds_test_node.py MODE [--ros-args ...]``."""
        args = [sys.executable, NODE_SCRIPT, mode]
        return cls(args + (['--ros-args', *ros_args] if ros_args else []), env)

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line.strip())

    @property
    def text(self) -> str:
        """Everything printed so far."""
        return ''.join(self.output)

    def wait_line(self, prefix: str, timeout: float = 30.0) -> str | None:
        """The first (further) line starting with ``prefix``, or None after ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                line = self.lines.get(timeout=remaining)
            except queue.Empty:
                return None
            if line.startswith(prefix):
                return line

    def stop(self) -> None:
        """SIGINT, then kill if it does not exit."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Matched:
    """Listener counting publication/subscription matches, with a wait on a predicate."""

    def __init__(self):
        self._cond = threading.Condition()
        self.listener = Listener(
            on_publication_matched=self._on_match, on_subscription_matched=self._on_match
        )

    def _on_match(self, entity, status) -> None:
        with self._cond:
            self._cond.notify_all()

    def wait(self, predicate, timeout: float = 30.0) -> bool:
        """Wait until ``predicate()`` is true (re-checked on every match event)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 1.0))
            return True


def take_until(participant, reader, accept, timeout: float = 30.0):
    """Take samples from ``reader`` until ``accept(sample)`` returns a value; that value."""
    waitset = WaitSet(participant)
    condition = ReadCondition(reader, _ANY)
    waitset.attach(condition)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            waitset.wait(int(max(0.0, deadline - time.monotonic()) * 1e9))
            for sample in reader.take(N=100):
                result = accept(sample)
                if result is not None:
                    return result
        return None
    finally:
        waitset.detach(condition)


# rmw_qos_profile_services_default / qos_profile_parameters: reliable, volatile, keep last
SERVICE_QOS = Qos(
    Policy.Reliability.Reliable(10**9),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(1000),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)


class PlainClient:
    """A service client as rmw_cyclonedds_cpp makes one, on plain cyclonedds."""

    def __init__(self, participant, service: str, request_type, reply_type):
        self.participant = participant
        self.request_type = request_type
        self.matched = Matched()
        self.writer = DataWriter(
            participant,
            Topic(participant, f'rq{service}Request', request_type),
            qos=SERVICE_QOS,
            listener=self.matched.listener,
        )
        self.reader = DataReader(
            participant,
            Topic(participant, f'rr{service}Reply', reply_type),
            qos=SERVICE_QOS,
            listener=self.matched.listener,
        )
        self.guid = self.writer.instance_handle % 2**64  # rmw_send_request: pub->pubiid
        self.seq = 0

    def call(self, **fields):
        # rmw_service_server_is_available (no serviceid match needed): both sides matched
        assert self.matched.wait(
            lambda: (
                self.writer.get_matched_subscriptions() and self.reader.get_matched_publications()
            ),
            timeout=90,
        ), 'service not available'
        self.seq += 1
        request = self.request_type(guid=self.guid, seq=self.seq, **fields)
        data = request.serialize(use_version_2=False)
        assert data[:2] == b'\x00\x01'  # XCDR1 little endian, as ROS 2
        assert data[4:20] == struct.pack('<Qq', self.guid, self.seq)  # the request header
        self.writer.write(request)
        reply = take_until(
            self.participant,
            self.reader,
            lambda s: s if (s.guid, s.seq) == (self.guid, self.seq) else None,
        )
        assert reply is not None, 'no reply'
        return reply
