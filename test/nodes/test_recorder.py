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
