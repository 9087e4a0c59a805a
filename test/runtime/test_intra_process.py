"""Intra-process delivery of the DDS runtime (``Context.intra_process``, off by default).

Two nodes of one context on one executor: with the option, the subscriber is handed the very
object that was published, once, in publish order; a raw subscription of the same process (the
recorder's kind) and a reader of another participant still get every message over DDS. Without
it, the subscriber gets an equal copy (serialised and taken). Real Cyclone DDS on loopback.
"""

from __future__ import annotations

import os
import time

from cyclonedds.core import WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import domain_ids
import pytest

from collidability_ros.runtime.dds import rclpy
from collidability_ros.runtime.dds.context import get_default_context
from collidability_ros.runtime.dds.discovery import loopback_environment
from collidability_ros.runtime.dds.executor import SingleThreadedExecutor
from collidability_ros.runtime.dds.interfaces import deserialize_message, get_message
from collidability_ros.runtime.dds.node import Node
from collidability_ros.runtime.dds.qos import HistoryPolicy, QoSProfile

os.environ.update(loopback_environment())  # LOCALHOST on lo (also set by test/conftest.py)
JointState = get_message('sensor_msgs/msg/JointState')
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL)
COUNT = 5


def _spin_until(executor, condition, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError('timed out waiting for the messages')
        executor.spin_once(timeout_sec=0.05)


def _run(intra: bool, domain: int):
    """Publish COUNT states; what a subscription, a raw one and another participant got."""
    context = get_default_context()
    rclpy.init(args=['intra'], domain_id=domain)
    context.intra_process = intra
    talker = listener = None
    try:
        talker, listener = Node('talker'), Node('listener')
        got, raw = [], []
        listener.create_subscription(JointState, 'chatter', got.append, KEEP_ALL)
        listener.create_subscription(JointState, 'chatter', raw.append, KEEP_ALL, raw=True)
        pub = talker.create_publisher(JointState, 'chatter', KEEP_ALL)
        other = DomainParticipant(domain)
        topic = Topic(other, 'rt/chatter', JointState)
        qos = Qos(Policy.Reliability.Reliable(0), Policy.History.KeepAll)
        reader = DataReader(other, topic, qos=qos)
        executor = SingleThreadedExecutor()
        executor.add_node(talker)
        executor.add_node(listener)
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() < 2:  # the raw reader and the other participant's
            if time.monotonic() > deadline:
                raise AssertionError('the readers were never matched')
            executor.spin_once(timeout_sec=0.05)
        sent = [JointState(name=['j'], position=[float(k)]) for k in range(COUNT)]
        for msg in sent:
            pub.publish(msg)
        _spin_until(executor, lambda: len(got) >= COUNT and len(raw) >= COUNT)
        waitset = WaitSet(other)
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState

        waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        elsewhere = []
        while len(elsewhere) < COUNT:
            if waitset.wait(20 * 10**9) == 0:
                break
            elsewhere += reader.take(N=100)
        executor.spin_once(timeout_sec=0.1)  # nothing more may arrive (no duplicates)
        executor.shutdown()
        return sent, got, [deserialize_message(bytes(d), JointState) for d in raw], elsewhere
    finally:
        context.intra_process = False
        for node in (talker, listener):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def domain() -> int:
    return domain_ids.new_domain()


def test_intra_process_hands_the_object_over_and_dds_readers_still_get_everything(domain):
    sent, got, raw, elsewhere = _run(True, domain)
    assert len(got) == COUNT and all(a is b for a, b in zip(got, sent, strict=True))
    assert raw == sent  # the recorder's kind: CDR over DDS, every message
    assert [m.position for m in elsewhere] == [m.position for m in sent]


def test_without_the_option_the_subscriber_gets_equal_copies(domain):
    sent, got, raw, elsewhere = _run(False, domain + 1)
    assert got == sent and not any(a is b for a, b in zip(got, sent, strict=True))
    assert raw == sent
    assert len(elsewhere) == COUNT
