"""read_recording / inspect_recording: order, filters, progress, truncation recovery, errors."""

from __future__ import annotations

import random
import struct
import warnings

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer
import numpy as np
import pytest
from recording_helpers import SYSTEM_TOPICS, TS, cdr

from collidability_ros.recording import (
    McapWriter,
    RecordingError,
    RecoveryWarning,
    deserialize,
    inspect_recording,
    read_recording,
    recording_typestore,
)

JS = 'sensor_msgs/msg/JointState'


def records_of(path, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RecoveryWarning)
        return list(read_recording(path, **kwargs))


def test_log_time_order_filter_and_inspect(mcap_path):
    rng = random.Random(1)
    times = [i * 1_000_000 + rng.randrange(0, 3_000_000) for i in range(600)]  # out of order
    with McapWriter(mcap_path, flush_interval_s=0.05) as w:
        for i, t in enumerate(times):
            topic, type_name = SYSTEM_TOPICS[i % len(SYSTEM_TOPICS)]
            w.write(topic, type_name, cdr(type_name, i, t), t, t + 7)
        writer_count = w.message_count
    recs = records_of(mcap_path)
    assert [r.log_time_ns for r in recs] == sorted(times)
    assert all(r.publish_time_ns == r.log_time_ns + 7 for r in recs)
    only = records_of(mcap_path, topics=['/clock', '/wrench'])
    assert {r.topic for r in only} == {'/clock', '/wrench'}
    assert len(only) == sum(1 for r in recs if r.topic in ('/clock', '/wrench'))
    info = inspect_recording(mcap_path)
    assert info.complete and info.message_count == writer_count == 600
    assert info.start_ns == min(times) and info.end_ns == max(times)
    assert info.duration_s == pytest.approx((max(times) - min(times)) * 1e-9)
    assert {c.topic: c.type_name for c in info.channels} == dict(SYSTEM_TOPICS)
    assert sum(c.message_count for c in info.channels) == 600
    # Same order from the sequential (unindexed) path: cut off the summary.
    data = mcap_path.read_bytes()
    cut = mcap_path.with_name('cut.mcap')
    data_end = next(s for s, _, op in top_level_boundaries(data) if op == 0x0F)
    cut.write_bytes(data[:data_end])  # no DataEnd, no summary: read sequentially
    assert [r.log_time_ns for r in records_of(cut)] == sorted(times)


def test_deserialize_gives_message_objects(mcap_path):
    with McapWriter(mcap_path) as w:
        for i, (topic, type_name) in enumerate(SYSTEM_TOPICS):
            w.write(topic, type_name, cdr(type_name, i, 1000 + i), 1000 + i)
    for rec in records_of(mcap_path):
        msg = deserialize(rec)
        assert bytes(TS.serialize_cdr(msg, rec.type_name)) == rec.data
    js = next(r for r in records_of(mcap_path) if r.topic == '/joint_states')
    np.testing.assert_array_equal(deserialize(js).position, np.arange(7.0))


def test_progress_is_monotonic_and_ends_at_one(mcap_path):
    with McapWriter(mcap_path, flush_interval_s=0.01) as w:
        for i in range(5000):
            w.write('/joint_states', JS, cdr(JS, i, i * 10**6), i * 10**6)
    for path in (mcap_path, truncated_copy(mcap_path, 0.6)):
        seen = []
        assert len(records_of(path, progress=seen.append)) > 0
        assert seen == sorted(seen) and seen[-1] == 1.0 and 0 <= seen[0]
        assert 5 < len(seen) <= 102


def truncated_copy(path, fraction):
    data = path.read_bytes()
    out = path.with_name(f'cut{fraction}.mcap')
    out.write_bytes(data[: int(len(data) * fraction)])
    return out


# -- truncation ---------------------------------------------------------------------------------


def top_level_boundaries(data: bytes) -> list[tuple[int, int, int]]:
    """(start, end, opcode) of every top-level record, parsed from the spec's framing."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        out.append((pos, pos + 9 + length, opcode))
        pos += 9 + length
        if opcode == 0x02:  # footer
            break
    return out


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """A complete multi-chunk recording and, per top-level record, the messages it holds."""
    path = tmp_path_factory.mktemp('ref') / 'ref.mcap'
    with McapWriter(path, flush_interval_s=0.02, compression='zstd') as w:
        for i in range(400):
            for topic, type_name in SYSTEM_TOPICS[:4]:
                t = 10**9 + i * 10**6
                w.write(topic, type_name, cdr(type_name, i, t), t)
    data = path.read_bytes()
    bounds = top_level_boundaries(data)
    times = []  # log times contained in each top-level record
    for start, end, opcode in bounds:
        ts = []
        if opcode == 0x06:
            chunk = Chunk.read(_Stream(data[start + 9 : end]))
            ts = [r.log_time for r in breakup_chunk(chunk) if hasattr(r, 'log_time')]
        times.append(ts)
    return _Reference(data, bounds, times)


class _Reference(tuple):
    """(data, bounds, times) with a short repr for hypothesis' failure reports."""

    def __new__(cls, *items):
        return super().__new__(cls, items)

    def __repr__(self) -> str:
        return f'<reference recording of {len(self[0])} bytes>'


class _Stream:
    def __init__(self, data):
        import io

        from mcap.data_stream import ReadDataStream

        self._s = ReadDataStream(io.BytesIO(data))

    def __getattr__(self, name):
        return getattr(self._s, name)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(fraction=st.floats(0.0, 1.0, exclude_max=True))
@example(fraction=0.0)
def test_truncated_file_reads_up_to_last_complete_record(reference, tmp_path, fraction):
    data, bounds, times = reference
    k = int(fraction * len(data))
    path = tmp_path / f'cut_{k}.mcap'
    path.write_bytes(data[:k])
    complete = [(s, e, ts) for (s, e, _), ts in zip(bounds, times, strict=True) if e <= k]
    want_times = sorted(t for _, _, ts in complete for t in ts)
    want_bytes = complete[-1][1] if complete else (8 if k >= 8 else 0)

    reports = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        got = [r.log_time_ns for r in read_recording(path, on_recovery=reports.append)]
    assert got == want_times
    (report,) = reports
    assert any(issubclass(w.category, RecoveryWarning) for w in caught)
    assert report.messages == len(want_times)
    assert report.recovered_bytes == want_bytes and report.file_bytes == k
    assert report.start_ns == (want_times[0] if want_times else None)
    assert report.end_ns == (want_times[-1] if want_times else None)
    info = inspect_recording(path)
    assert info.recovery == report and info.message_count == len(want_times)


def test_truncation_at_every_record_boundary(reference, tmp_path):
    data, bounds, times = reference
    for i, (_, end, _) in enumerate(bounds[:-1]):
        path = tmp_path / 'b.mcap'
        path.write_bytes(data[:end])
        info = inspect_recording(path)
        assert info.recovery.recovered_bytes == end
        assert info.message_count == sum(len(ts) for ts in times[: i + 1])
        assert 'no footer' in info.recovery.problem


# -- errors -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    'content', [b'hello, this is not an mcap file\n' * 4, bytes(range(256)), b'\x89MCAP1\r\nxx']
)
def test_not_mcap_raises_recording_error_naming_file(tmp_path, content):
    path = tmp_path / 'bogus.mcap'
    path.write_bytes(content)
    for call in (lambda: list(read_recording(path)), lambda: inspect_recording(path)):
        with pytest.raises(RecordingError, match='not an MCAP file') as err:
            call()
        assert str(path) in str(err.value)
    with pytest.raises(RecordingError, match='cannot open'):
        inspect_recording(tmp_path / 'missing.mcap')


def raw_mcap(
    path, schema_name, schema_encoding, message_encoding, text=b'float64 x\n', finish=True
):
    with open(path, 'wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        sid = w.register_schema(schema_name, schema_encoding, text)
        cid = w.register_channel('/x', message_encoding, sid, {})
        w.add_message(cid, 5, b'\x00\x01\x00\x00' + struct.pack('<d', 2.5), 5)
        if finish:
            w.finish()
        else:
            w.flush()


@pytest.mark.parametrize('finish', [True, False])
@pytest.mark.parametrize(
    ('schema_name', 'schema_encoding', 'message_encoding', 'text', 'problem'),
    [
        ('geometry_msgs/msg/Point', 'protobuf', 'cdr', b'', 'encoding'),
        ('geometry_msgs/msg/Point', 'ros2msg', 'json', b'', 'message encoding'),
        ('my_pkg/msg/Thing', 'ros2msg', 'cdr', b'float64 x\n{{{\n', 'does not parse'),
        ('my_pkg/msg/Thing', 'ros2msg', 'cdr', b'other_pkg/Missing y\n', 'undefined type'),
        ('not a type', 'ros2msg', 'cdr', b'float64 x\n', 'schema name'),
    ],
)
def test_unsupported_channels_raise(
    tmp_path, finish, schema_name, schema_encoding, message_encoding, text, problem
):
    path = tmp_path / 'odd.mcap'
    raw_mcap(path, schema_name, schema_encoding, message_encoding, text, finish)
    for call in (lambda: list(read_recording(path)), lambda: inspect_recording(path)):
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RecoveryWarning)
            with pytest.raises(RecordingError, match=problem) as err:
                call()
        assert str(path) in str(err.value)


def test_type_missing_from_jazzy_decodes_from_file_schema(tmp_path):
    path = tmp_path / 'custom.mcap'
    raw_mcap(path, 'my_pkg/msg/Thing', 'ros2msg', 'cdr', b'float64 x\n')
    (rec,) = records_of(path)
    with pytest.raises(RecordingError, match='not in the type store'):
        deserialize(rec)
    assert deserialize(rec, recording_typestore(inspect_recording(path))).x == 2.5


def test_corrupt_complete_file_raises_recording_error(tmp_path):
    path = tmp_path / 'corrupt.mcap'
    with McapWriter(path, compression='none') as w:
        for i in range(100):
            w.write('/joint_states', JS, cdr(JS, i, i), i)
    data = bytearray(path.read_bytes())
    chunk_start = next(s for s, _, op in top_level_boundaries(bytes(data)) if op == 0x06)
    data[chunk_start + 200 : chunk_start + 208] = b'\xff' * 8  # inside the chunk payload
    path.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match='corrupt') as err:
        list(read_recording(path))
    assert str(path) in str(err.value)
