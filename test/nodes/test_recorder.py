"""The ``recorder`` node over real Cyclone DDS on loopback, against a system-traffic publisher.

Processes: the ``recorder`` console module and ``test/nodes/system_publisher.py`` (our runtime
publishing every system topic), on a ROS_DOMAIN_ID of their own per test. Waits are on process
output, matched subscriptions and file contents, with timeouts; never on sleeps.
"""

from __future__ import annotations

import json
import signal
import time

from node_helpers import CONFIG, counts, publisher, recorder, wait_for
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg

from collidability_ros.recording import (
    RecoveryWarning,
    deserialize,
    inspect_recording,
    read_recording,
)
from collidability_ros.recording.system import DEFAULT_TOPICS
from collidability_ros.recording.wire import header_stamp_ns

#: system_publisher.py's schedule: a topic is published at the ticks k with k % every == 0.
EVERY = {
    '/clock': 1,
    '/joint_states': 1,
    '/redundancy_controller/telemetry': 1,
    '/ee_target': 1,
    '/joint_command': 1,
    '/obstacles': 10,
    '/robot_markers': 33,
    '/external_wrench': 100,
    '/diagnostics': 1000,
}
RATE_HZ = 200
#: The publisher's tick k carried in a message's content (topics that carry it).
TICK = {
    '/clock': lambda m: (m.clock.sec * 10**9 + m.clock.nanosec) // (10**9 // RATE_HZ),
    '/joint_states': lambda m: m.position[0],
    '/redundancy_controller/telemetry': lambda m: m.data[0],
    '/ee_target': lambda m: m.point.z,
    '/joint_command': lambda m: m.velocity[0],
    '/external_wrench': lambda m: m.wrench.force.x,
    '/diagnostics': lambda m: m.status[0].values[0].value,
}


def test_sigterm_leaves_a_complete_file_that_rosbags_reads_entirely(procs, domain, tmp_path):
    path = tmp_path / 'run.mcap'
    rec = recorder(procs, domain, path, f'scenario_file:={CONFIG}')
    rec.wait_line(lambda line: 'recording' in line)
    pub = publisher(procs, domain, '--rate', '200', '--seconds', '2', '--report', '0')
    sent = json.loads(pub.wait_line(lambda line: line.startswith('{'), timeout=60))['sent']
    assert pub.proc.wait(timeout=30) == 0
    # Everything sent reaches the file (the writer flushes every 0.5 s): then stop it.
    wait_for(lambda: all(counts(path).get(t, 0) == n for t, n in sent.items()), what='all')
    assert rec.signal(signal.SIGTERM) == 0, ''.join(rec.output)

    info = inspect_recording(path)
    assert info.complete and info.bag_metadata is not None
    assert {c.topic for c in info.channels} == {
        t if t.startswith('/') else '/' + t for t in DEFAULT_TOPICS
    }
    assert {c.topic: c.message_count for c in info.channels if c.message_count} == sent
    assert info.metadata['collidability_ros']['scenario_yaml'] == CONFIG.read_text()
    for channel in info.channels:  # every schema parses as a ROS 2 message definition
        assert channel.type_name in get_types_from_msg(channel.schema_text, channel.type_name)

    decoded: dict[str, int] = {}
    with AnyReader([path]) as reader:  # an independent reader deserialises every message
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            assert msg is not None
            decoded[connection.topic] = decoded.get(connection.topic, 0) + 1
    assert decoded == sent

    for record in read_recording(path):
        stamp = header_stamp_ns(record.type_name, record.data)
        assert record.publish_time_ns == (stamp or record.log_time_ns)


def test_sigkill_loses_at_most_the_last_second(procs, domain, tmp_path):
    path = tmp_path / 'killed.mcap'
    rec = recorder(procs, domain, path)
    rec.wait_line(lambda line: 'recording' in line)
    pub = publisher(procs, domain, '--rate', '200', '--report', '100')
    pub.wait_line(lambda line: line == 'SENT 600', timeout=60)  # 3 s of traffic
    rec.proc.send_signal(signal.SIGKILL)
    killed_ns = time.time_ns()
    assert rec.proc.wait(timeout=10) == -signal.SIGKILL
    assert pub.signal(signal.SIGINT) == 0

    with pytest.warns(RecoveryWarning, match='recording incomplete'):
        records = list(read_recording(path, topics=['/joint_states']))
    ticks = sorted(int(deserialize(r).position[0]) for r in records)  # position[0] = tick
    assert ticks == list(range(len(ticks))), 'recovered messages have gaps'
    last_stamp_ns = max(r.publish_time_ns for r in records)
    lost_s = (killed_ns - last_stamp_ns) * 1e-9
    print(f'SIGKILL: {len(records)} joint states recovered, last {lost_s:.3f} s lost')
    assert lost_s <= 1.0


@pytest.mark.parametrize('trial', [1, 2, 3])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_while_every_topic_is_sending_loses_nothing_sent_before_it(
    procs, domain, tmp_path, sig, trial
):
    """Stopped mid-stream, the file holds every message sent before the signal, on every topic.

    The recorder takes what arrived every ``batch_period_s``, here its longest (0.1 s): at the
    signal up to 0.1 s of traffic (about 20 messages per 200 Hz topic) waits in the reader
    history for the last pickup. The publisher keeps sending until the recorder has exited.
    Counted per topic against what the publisher sent: every message of the ticks before
    ``seen`` (printed at least ``margin_s`` before the signal: a delivery allowance on
    loopback) is in the file, the file holds each topic's ticks from 0 without a gap or a
    repeat, and never more than was sent. The last pickup happens after the signal: something
    is logged at a time after it (the 200 Hz traffic never pauses for 0.1 s).

    A recorder that skips the last pickup passes only when its last batch began within about
    the margin before the signal (it then loses only what was sent after the seen tick or
    while the batch was taken): about a third of the trials on this loaded 2-core machine (2 of
    6 measured). Three trials per signal, each at a random phase of the batch loop, so that all
    six miss it about once in a thousand runs.
    """
    seen, margin_s = 400, 0.03  # 2 s of traffic: every topic has sent (diagnostics at tick 0)
    path = tmp_path / 'stopped.mcap'
    rec = recorder(procs, domain, path, 'batch_period_s:=0.1')
    rec.wait_line(lambda line: 'recording' in line)
    pub = publisher(procs, domain, '--rate', str(RATE_HZ), '--report', '1')
    pub.wait_line(lambda line: line == f'SENT {seen}', timeout=60)
    seen_at = time.monotonic()
    # Every tick below `seen` was published before seen_at; let the traffic go on past it.
    pub.wait_line(lambda line: time.monotonic() - seen_at >= margin_s, timeout=30)
    signal_ns = time.time_ns()
    assert rec.signal(sig) == 0, ''.join(rec.output)
    assert pub.proc.poll() is None, 'the publisher stopped before the recorder'
    pub.proc.send_signal(signal.SIGINT)
    sent = json.loads(pub.wait_line(lambda line: line.startswith('{'), timeout=30))['sent']
    assert pub.proc.wait(timeout=30) == 0

    assert set(sent) == set(EVERY)
    info = inspect_recording(path)
    assert info.complete
    held = {c.topic: c.message_count for c in info.channels}
    ticks: dict[str, list[int]] = {topic: [] for topic in TICK}
    last_log_ns = 0
    for record in read_recording(path):
        last_log_ns = max(last_log_ns, record.log_time_ns)
        if record.topic in TICK:
            ticks[record.topic].append(int(float(TICK[record.topic](deserialize(record)))))
    for topic, every in EVERY.items():
        before = len(range(0, seen, every))  # the topic's messages of the ticks below `seen`
        assert before <= held.get(topic, 0) <= sent[topic], (topic, before, held, sent)
        if topic in ticks:
            assert sorted(ticks[topic]) == list(range(0, every * held[topic], every)), topic
    assert last_log_ns > signal_ns, 'no pickup after the signal'
