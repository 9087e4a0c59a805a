"""The DDS runtime over real Cyclone DDS on loopback, across processes.

Node processes run ``test/runtime/dds_test_node.py``; the test process reads with plain
cyclonedds (hand-written IdlStructs, not our bindings) or with our runtime where noted. Each
test uses its own ROS_DOMAIN_ID. All waits are on messages/conditions with timeouts.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import queue
import signal
import subprocess
import sys
import threading
import time

from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import domain_ids
import pytest

from collidability_ros.runtime import create_raw_subscription, deserialize_message
from collidability_ros.runtime.dds import rclpy
from collidability_ros.runtime.dds.clock import Duration
from collidability_ros.runtime.dds.discovery import loopback_environment
from collidability_ros.runtime.dds.interfaces import get_message
from collidability_ros.runtime.dds.node import Node
from collidability_ros.runtime.dds.qos import DurabilityPolicy, QoSProfile

NODE_SCRIPT = str(Path(__file__).with_name('dds_test_node.py'))
REPO = str(Path(__file__).resolve().parents[2])
os.environ.update(loopback_environment())  # LOCALHOST on lo (also set by test/conftest.py)


# -- hand-written DDS types (what a non-ROS DDS program would write) --------------------------


@dataclass
class Time_(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):  # noqa: N801
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename='std_msgs::msg::dds_::Header_'):  # noqa: N801
    stamp: Time_
    frame_id: str


@dataclass
class JointState_(IdlStruct, typename='sensor_msgs::msg::dds_::JointState_'):  # noqa: N801
    header: Header_
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


# -- helpers ----------------------------------------------------------------------------------


@pytest.fixture
def domain_id():
    return domain_ids.new_domain()


class NodeProcess:
    """A node subprocess whose stdout lines are queued (to wait for READY)."""

    def __init__(self, mode: str, domain: int, *ros_args: str):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONPATH=REPO)
        args = [sys.executable, NODE_SCRIPT, mode]
        if ros_args:
            args += ['--ros-args', *ros_args]
        self.proc = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self):
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line.strip())

    def wait_ready(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if self.lines.get(timeout=deadline - time.monotonic()) == 'READY':
                    return
            except queue.Empty:
                break
        raise AssertionError(f'node not ready: {"".join(self.output)}')

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def spawn():
    procs = []

    def _spawn(mode, domain, *ros_args):
        proc = NodeProcess(mode, domain, *ros_args)
        procs.append(proc)
        return proc

    yield _spawn
    for proc in procs:
        proc.stop()


def take_one(participant, dds_topic: str, data_type, timeout: float = 20.0):
    """First sample on ``dds_topic`` read by a plain cyclonedds reader (reliable, depth 10)."""
    topic = Topic(participant, dds_topic, data_type)
    qos = Qos(Policy.Reliability.Reliable(0), Policy.History.KeepLast(10))
    reader = DataReader(participant, topic, qos=qos)
    condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
    waitset = WaitSet(participant)
    waitset.attach(condition)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        waitset.wait(int((deadline - time.monotonic()) * 1e9))
        samples = [s for s in reader.take(N=10) if isinstance(s, data_type)]
        if samples:
            return samples[0], topic
    raise AssertionError(f'no sample on {dds_topic}')


@pytest.fixture
def ros(domain_id):
    """Our runtime initialised in the test process on the test's domain."""
    rclpy.init(args=['test'], domain_id=domain_id)
    yield rclpy
    rclpy.try_shutdown()


# -- (b) wire compatibility ---------------------------------------------------------------------


def test_plain_cyclone_reader_receives_joint_states(domain_id, spawn):
    node = spawn('talker', domain_id)
    node.wait_ready()
    participant = DomainParticipant(domain_id)
    msg, topic = take_one(participant, 'rt/joint_states', JointState_)
    assert topic.typename == 'sensor_msgs::msg::dds_::JointState_'
    assert msg.name == ['j1', 'j2'] and msg.position[0] == 0.5
    assert msg.header.frame_id == '/test_node' and msg.header.stamp.sec > 1_600_000_000


# -- (c) names ----------------------------------------------------------------------------------


def test_remapped_process_topic(domain_id, spawn):
    node = spawn('talker', domain_id, '-r', '__ns:=/arm', '-r', 'joint_states:=js')
    node.wait_ready()
    msg, _ = take_one(DomainParticipant(domain_id), 'rt/arm/js', JointState_)
    assert msg.header.frame_id == '/arm/test_node'


@pytest.mark.parametrize(
    ('args', 'namespace', 'topic', 'dds_topic'),
    [
        ([], None, 'joint_states', 'rt/joint_states'),
        ([], '/arm', 'joint_states', 'rt/arm/joint_states'),
        ([], 'arm', '~/telemetry', 'rt/arm/ctrl/telemetry'),
        ([], None, '~/telemetry', 'rt/ctrl/telemetry'),
        ([], '/arm', '/clock', 'rt/clock'),
        (['-r', '__node:=renamed'], '/arm', '~/telemetry', 'rt/arm/renamed/telemetry'),
        (['-r', '__ns:=/left'], '/arm', 'joint_states', 'rt/left/joint_states'),
        (['-r', 'joint_states:=/robot/js'], '/arm', 'joint_states', 'rt/robot/js'),
        (['-r', 'ctrl:joint_states:=js2'], None, 'joint_states', 'rt/js2'),
        (['-r', 'other:joint_states:=js2'], None, 'joint_states', 'rt/joint_states'),
        (['-r', '__ns:=/x', '-r', '~/telemetry:=t'], None, '~/telemetry', 'rt/x/t'),
    ],
)
def test_names_follow_rcl(domain_id, args, namespace, topic, dds_topic):
    rclpy.init(args=['test', '--ros-args', *args], domain_id=domain_id)
    try:
        node = Node('ctrl', namespace=namespace)
        pub = node.create_publisher(get_message('std_msgs/msg/String'), topic, 1)
        sub = node.create_subscription(get_message('std_msgs/msg/String'), topic, print, 1)
        assert pub.dds_topic_name == dds_topic == sub.dds_topic_name
        assert pub._writer.topic.name == dds_topic
        node.destroy_node()
    finally:
        rclpy.shutdown()


# -- (d) use_sim_time -----------------------------------------------------------------------------


def test_timer_follows_clock_of_another_process(ros, domain_id, spawn):
    ticker = spawn('sim_ticker', domain_id, '-p', 'use_sim_time:=true')
    ticker.wait_ready()
    Clock = get_message('rosgraph_msgs/msg/Clock')
    String = get_message('std_msgs/msg/String')
    node = Node('clock_source')
    clock_pub = node.create_publisher(Clock, '/clock', 10)
    ticks: list[int] = []
    tick_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    tick_sub = node.create_subscription(
        String, 'tick', lambda m: ticks.append(int(m.data)), tick_qos
    )

    def spin_until(pred, timeout=20.0):
        deadline = time.monotonic() + timeout
        while not pred() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        return pred()

    assert spin_until(lambda: clock_pub.get_subscription_count() > 0)
    assert spin_until(lambda: tick_sub.get_publisher_count() > 0)

    def publish_sim(ns: int) -> None:
        clock_pub.publish(
            Clock(
                clock=get_message('builtin_interfaces/msg/Time')(
                    sec=ns // 10**9, nanosec=ns % 10**9
                )
            )
        )

    def publish_until(ns: int, pred, timeout: float = 20.0) -> bool:
        """Publish sim time ``ns`` until ``pred`` holds (or the timeout passes).

        /clock is best effort, as in rclpy, so a message may be dropped (e.g. before the reader
        has matched the writer); publishing the same time again is idempotent.
        """
        deadline = time.monotonic() + timeout
        while not pred() and time.monotonic() < deadline:
            publish_sim(ns)
            rclpy.spin_once(node, timeout_sec=0.05)
        return pred()

    step = 50_000_000  # 0.05 s of simulated time per /clock message
    base = 100 * 10**9  # simulated start at 100 s
    # the jump from 0 to 100 s passes the first deadline (0.1 s): one tick, missed ones skipped
    assert publish_until(base, lambda: len(ticks) == 1)
    # sim time frozen: no further tick within 0.5 s of wall time although the period is 0.1 s
    assert not publish_until(base, lambda: len(ticks) > 1, timeout=0.5)
    for k in range(1, 11):
        if k % 2 == 0:
            assert publish_until(base + k * step, lambda k=k: len(ticks) >= 1 + k // 2), k
        else:  # half a period: no tick is due
            assert not publish_until(base + k * step, lambda k=k: len(ticks) > 1 + k // 2, 0.2)
    assert ticks == [base] + [base + k * step for k in range(2, 11, 2)]


# -- (e) signals --------------------------------------------------------------------------------


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_exits_cleanly(domain_id, spawn, signum):
    node = spawn('spinner', domain_id)
    node.wait_ready()
    node.proc.send_signal(signum)
    assert node.proc.wait(timeout=10) == 0, ''.join(node.output)


# -- in-process API behaviour ---------------------------------------------------------------------


def test_pub_sub_timer_and_parameters_in_process(ros, domain_id):
    JointState = get_message('sensor_msgs/msg/JointState')
    node = Node('worker', namespace='/arm', parameter_overrides=[])
    assert node.get_parameter('use_sim_time').value is False
    assert node.declare_parameter('rate_hz', 100.0).value == 100.0
    assert node.has_parameter('rate_hz') and not node.has_parameter('nope')
    received, raw, stamped = [], [], []
    node.create_subscription(JointState, 'joint_states', received.append, 10)
    node.create_subscription(JointState, 'joint_states', raw.append, 10, raw=True)
    create_raw_subscription(
        node, JointState, 'joint_states', lambda data, t: stamped.append((data, t)), 10
    )
    pub = node.create_publisher(JointState, 'joint_states', 10)
    fired = []
    timer = node.create_timer(0.01, lambda: fired.append(time.monotonic_ns()))
    deadline = time.monotonic() + 10
    msg = JointState(name=['a'], position=[1.0])
    while (len(received) < 3 or len(fired) < 5) and time.monotonic() < deadline:
        pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.05)
    assert received[0] == msg and raw[0][:2] == b'\x00\x01'
    data, t_recv = stamped[0]
    assert deserialize_message(data, JointState) == msg and t_recv > 1_600_000_000 * 10**9
    assert len(fired) >= 5
    node.destroy_timer(timer)
    assert node.get_clock().now().nanoseconds > 1_600_000_000 * 10**9


def test_wait_for_all_acked_waits_for_a_reader_that_cannot_answer(ros, domain_id, spawn):
    # rclpy's Publisher.wait_for_all_acked, answered as rmw_cyclonedds_cpp does (rmw_node.cpp,
    # rmw_publisher_wait_for_all_acked: dds_wait_for_acks): True without readers; with a
    # reliable reader in a stopped process, False until that process runs again.
    JointState = get_message('sensor_msgs/msg/JointState')
    node = Node('writer')
    pub = node.create_publisher(JointState, 'joint_states', 10)
    assert pub.wait_for_all_acked(Duration(seconds=0))
    listener = spawn('listener', domain_id)
    listener.wait_ready()
    msg = JointState(name=['a'], position=[1.0])
    msg.header.frame_id = 'writer'
    deadline = time.monotonic() + 20
    while 'HEARD writer\n' not in listener.output:  # the listener has matched this writer
        assert time.monotonic() < deadline, ''.join(listener.output)
        pub.publish(msg)
        rclpy.spin_once(node, timeout_sec=0.05)
    listener.proc.send_signal(signal.SIGSTOP)
    try:
        pub.publish(msg)
        assert not pub.wait_for_all_acked(Duration(seconds=0.3))
    finally:
        listener.proc.send_signal(signal.SIGCONT)
    assert pub.wait_for_all_acked(Duration(seconds=20))
