"""McapWriter: rosbag2 layout, independent read-back, flushing and SIGKILL durability."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
import pytest
from recording_helpers import SYSTEM_TOPICS, TS, cdr, make_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos
import yaml

from collidability_ros.core.exceptions import InputError
from collidability_ros.recording import (
    QOS_LATCHED,
    QOS_SENSOR_DATA,
    McapWriter,
    RecordingError,
    inspect_recording,
)

REPO = Path(__file__).resolve().parents[2]


def write_system(path, n=50, **kwargs):
    """N messages on every system topic, 1 ms apart; returns {topic: [(t_ns, cdr)]}."""
    sent = {topic: [] for topic, _ in SYSTEM_TOPICS}
    with McapWriter(path, **kwargs) as w:
        for i in range(n):
            for topic, type_name in SYSTEM_TOPICS:
                t = 1_700_000_000_000_000_000 + i * 1_000_000
                data = cdr(type_name, i, t)
                qos = QOS_LATCHED if topic == '/obstacles' else None
                w.write(topic, type_name, data, t, t - 1000, qos=qos)
                sent[topic].append((t, data))
    return sent


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_rosbags_reads_every_message_of_every_channel(mcap_path, compression):
    sent = write_system(mcap_path, compression=compression)
    got = {topic: [] for topic in sent}
    with AnyReader([mcap_path]) as reader:  # rosbags' own MCAP reader, schema from the file
        assert {c.topic: c.msgtype for c in reader.connections} == dict(SYSTEM_TOPICS)
        for connection, t, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            again = bytes(TS.serialize_cdr(msg, connection.msgtype))
            got[connection.topic].append((t, again))
    assert got == sent


def test_mcap_layout_is_rosbag2s(mcap_path):
    write_system(mcap_path, n=10)
    with open(mcap_path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert header.library.startswith('collidability_ros')
    schemas = {s.id: s for s in summary.schemas.values()}
    assert {s.encoding for s in schemas.values()} == {'ros2msg'}
    assert len(schemas) == len({t for _, t in SYSTEM_TOPICS})  # one schema per type
    for channel in summary.channels.values():
        type_name = schemas[channel.schema_id].name
        assert channel.message_encoding == 'cdr'
        assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert channel.metadata['topic_type_hash'] == TS.hash_rihs01(type_name)
        qos_text = channel.metadata['offered_qos_profiles']
        # yaml-cpp YAML::Dump style: block sequence, no trailing newline, string enums (v9).
        assert qos_text.startswith('- history: ') and not qos_text.endswith('\n')
        (qos,) = parse_qos(qos_text)  # rosbags' rosbag2 v9 QoS parser
        expected = QOS_LATCHED if channel.topic == '/obstacles' else None
        assert qos.durability.name.lower() == ('transient_local' if expected else 'volatile')
        assert qos.depth == (1 if expected else 10)
        assert list(yaml.safe_load(qos_text)[0]) == [
            'history',
            'depth',
            'reliability',
            'durability',
            'deadline',
            'lifespan',
            'liveliness',
            'liveliness_lease_duration',
            'avoid_ros_namespace_conventions',
        ]
    (bag,) = [m for m in metadata if m.name == 'rosbag2']
    meta = yaml.safe_load(bag.metadata['serialized_metadata'])
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy'
    assert meta['message_count'] == summary.statistics.message_count == 10 * len(SYSTEM_TOPICS)
    assert meta['duration']['nanoseconds'] == 9_000_000
    assert meta['relative_file_paths'] == [mcap_path.name]
    counts = {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    }
    assert counts == {topic: 10 for topic, _ in SYSTEM_TOPICS}
    for t in meta['topics_with_message_count']:
        assert t['topic_metadata']['type_description_hash'].startswith('RIHS01_')
        assert parse_qos(t['topic_metadata']['offered_qos_profiles'])


def test_close_is_idempotent_and_final(mcap_path):
    w = McapWriter(mcap_path)
    w.write('/clock', 'rosgraph_msgs/msg/Clock', cdr('rosgraph_msgs/msg/Clock', 0, 5), 5)
    w.close()
    size = mcap_path.stat().st_size
    w.close()
    assert mcap_path.stat().st_size == size and w.closed
    with pytest.raises(RecordingError, match='after close'):
        w.write('/clock', 'rosgraph_msgs/msg/Clock', cdr('rosgraph_msgs/msg/Clock', 0, 6), 6)
    assert inspect_recording(mcap_path).complete


def test_exception_in_block_still_leaves_complete_file(mcap_path):
    with pytest.raises(ZeroDivisionError), McapWriter(mcap_path) as w:
        w.write('/clock', 'rosgraph_msgs/msg/Clock', cdr('rosgraph_msgs/msg/Clock', 0, 1), 1)
        _ = 1 / 0
    info = inspect_recording(mcap_path)
    assert info.complete and info.message_count == 1


def test_invalid_inputs_are_rejected(mcap_path):
    good = cdr('rosgraph_msgs/msg/Clock', 0, 1)
    with pytest.raises(RecordingError, match='exists'):
        mcap_path.write_bytes(b'')
        McapWriter(mcap_path)
    mcap_path.unlink()
    with McapWriter(mcap_path) as w:
        with pytest.raises(InputError, match='topic'):
            w.write('no_slash', 'rosgraph_msgs/msg/Clock', good, 1)
        with pytest.raises(InputError, match='encapsulation'):
            w.write('/clock', 'rosgraph_msgs/msg/Clock', b'\x07\x07\x00\x00abcd', 1)
        with pytest.raises(RecordingError, match='unknown ROS message type'):
            w.write('/x', 'nope_msgs/msg/Nothing', good, 1)
        w.write('/clock', 'rosgraph_msgs/msg/Clock', good, 1)
        with pytest.raises(InputError, match='recorded as'):
            w.write('/clock', 'std_msgs/msg/Float64MultiArray', good, 2)
        with pytest.raises(InputError, match='compression'):
            McapWriter(mcap_path.with_suffix('.b.mcap'), compression='bz2')


def test_log_time_flush_bounds_unflushed_data(mcap_path):
    """Without closing, the file on disk holds everything but the last flush_interval_s."""
    interval = 0.2
    w = McapWriter(mcap_path, flush_interval_s=interval, fsync=True)
    try:
        last = 0
        for i in range(2000):  # 2 s of 1 kHz data, written much faster than real time
            last = i * 1_000_000
            type_name = 'sensor_msgs/msg/JointState'
            w.write('/joint_states', type_name, cdr(type_name, i, last), last, qos=QOS_SENSOR_DATA)
        info = inspect_recording(mcap_path)
        assert not info.complete
        assert info.recovery.end_ns >= last - interval * 1e9
        assert info.channels[0].qos == (QOS_SENSOR_DATA,)
    finally:
        w.close()
    assert inspect_recording(mcap_path).message_count == 2000


def test_background_flush_when_idle(mcap_path):
    """One message then silence: the flush thread still gets it to the file within the interval."""
    with McapWriter(mcap_path, flush_interval_s=0.1) as w:
        w.write('/clock', 'rosgraph_msgs/msg/Clock', cdr('rosgraph_msgs/msg/Clock', 0, 1), 1)
        deadline = time.monotonic() + 5.0
        while inspect_recording(mcap_path).message_count == 0:
            assert time.monotonic() < deadline, 'message never reached the file'


CHILD = """
import sys, time
sys.path.insert(0, {test_dir!r})
from recording_helpers import cdr
from collidability_ros.recording import McapWriter
type_name = 'sensor_msgs/msg/JointState'
with McapWriter({path!r}, flush_interval_s=0.5) as w:
    i = 0
    while True:  # 1 kHz, log time = wall time; killed by the test
        t = time.time_ns()
        w.write('/joint_states', type_name, cdr(type_name, i, t), t)
        w.write('/clock', 'rosgraph_msgs/msg/Clock', cdr('rosgraph_msgs/msg/Clock', i, t), t)
        i += 1
        time.sleep(0.001)
"""


def test_sigkill_loses_at_most_one_second(mcap_path):
    code = CHILD.format(test_dir=str(Path(__file__).parent), path=str(mcap_path))
    env = dict(os.environ, PYTHONPATH=str(REPO))
    child = subprocess.Popen([sys.executable, '-c', code], env=env, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30.0
        while True:  # wait until at least ~1.5 s of data is on disk
            assert child.poll() is None, child.stderr.read().decode()
            assert time.monotonic() < deadline, 'writer produced no data'
            if mcap_path.exists() and mcap_path.stat().st_size > 0:
                info = inspect_recording(mcap_path)
                if info.recovery.messages and info.recovery.span_s > 1.5:
                    break
        # Data just became visible, i.e. a flush just happened: killing ~0.45 s later is the
        # worst case (just before the next flush), not a synchronisation.
        time.sleep(0.45)
        kill_ns = time.time_ns()
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
        child.stderr.close()
    info = inspect_recording(mcap_path)
    assert not info.complete
    assert info.recovery.messages == info.message_count > 0
    gap_s = (kill_ns - info.end_ns) * 1e-9
    print(f'SIGKILL: recovered {info.message_count} messages, gap {gap_s:.3f} s')
    assert 0 <= gap_s <= 1.0
    assert {c.topic for c in info.channels} == {'/joint_states', '/clock'}


def test_make_message_roundtrip_sanity():
    """The fixtures produce real messages: CDR decodes back to equal content."""
    for _, type_name in SYSTEM_TOPICS:
        data = cdr(type_name, 4, 10)
        back = TS.deserialize_cdr(data, type_name)
        assert bytes(TS.serialize_cdr(back, type_name)) == data
        assert type(back) is type(make_message(type_name, 4, 10))
