"""Read recordings written by :class:`~collidability_ros.recording.writer.McapWriter` (or rosbag2).

* :func:`read_recording` yields :class:`Record` s (raw CDR plus topic, type, times, QoS) in
  log-time order; :func:`deserialize` turns one into a Python message object (``rosbags``).
* :func:`inspect_recording` lists channels, types, counts and the time span.

A complete file (footer and summary present) is read through its indexes, in exact log-time
order. A file whose recorder was killed has no summary and may end inside a record: it is read
sequentially (non-seeking) up to its last complete top-level record (for chunked files: the last
complete chunk), in log-time order within a reordering window, and a :class:`RecoveryInfo` says
what was recovered (also issued as a :class:`~collidability_ros.recording.errors.RecoveryWarning`).
Files that are not MCAP, or whose channels are not ``ros2msg``/``cdr`` ROS 2 types, raise
:class:`~collidability_ros.recording.errors.RecordingError` naming the file and the problem.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
import heapq
import os
from pathlib import Path
import struct
from typing import Any
import warnings

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk
from mcap.summary import Summary
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore
import yaml

from collidability_ros.recording.errors import RecordingError, RecoveryWarning
from collidability_ros.recording.qos import QosProfile, qos_profiles_from_yaml
from collidability_ros.recording.schemas import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    jazzy_typestore,
    normalize_type_name,
)

__all__ = [
    'Record',
    'ChannelInfo',
    'RecoveryInfo',
    'RecordingInfo',
    'ProgressCallback',
    'read_recording',
    'inspect_recording',
    'recording_typestore',
    'deserialize',
]

MCAP_MAGIC = b'\x89MCAP0\r\n'
ProgressCallback = Callable[[float], None]
"""Called with the fraction [0, 1] of the file processed (at most ~100 times, last with 1.0)."""

# Everything the mcap/zstd/lz4/rosbags libraries raise on malformed input.
_DECODE_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,
    UnicodeDecodeError,
    KeyError,
    IndexError,
    RuntimeError,
    EOFError,
    MemoryError,
)
try:
    import zstandard

    _DECODE_ERRORS += (zstandard.ZstdError,)
except ImportError:  # pragma: no cover - mcap depends on zstandard
    pass


@dataclass(frozen=True, slots=True)
class Record:
    """One recorded message.

    Attributes:
        topic: Topic name.
        type_name: ``pkg/msg/Type``.
        data: CDR bytes including the 4-byte encapsulation header.
        log_time_ns: Receive/record time [ns].
        publish_time_ns: Publish time [ns].
        qos: Offered QoS profiles of the topic.
        sequence: MCAP sequence number (0 if unknown).
    """

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    qos: tuple[QosProfile, ...]
    sequence: int = 0


@dataclass(frozen=True, slots=True)
class ChannelInfo:
    """One topic of a recording: its type, message count [1] and QoS."""

    topic: str
    type_name: str
    message_count: int
    qos: tuple[QosProfile, ...]
    type_hash: str
    schema_text: str


@dataclass(frozen=True, slots=True)
class RecoveryInfo:
    """What could be read from an unfinished or truncated recording.

    Attributes:
        path: The file.
        messages: Messages recovered [1].
        start_ns: Earliest recovered log time [ns] (None if nothing recovered).
        end_ns: Latest recovered log time [ns] (None if nothing recovered).
        recovered_bytes: Length of the readable prefix (up to the last complete record) [bytes].
        file_bytes: File size [bytes].
        problem: Why the rest is unreadable (no footer, cut inside a record, corrupt chunk).
    """

    path: str
    messages: int
    start_ns: int | None
    end_ns: int | None
    recovered_bytes: int
    file_bytes: int
    problem: str

    @property
    def span_s(self) -> float:
        """Time span of the recovered messages [s]."""
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) * 1e-9

    @property
    def lost_bytes(self) -> int:
        """Bytes after the last complete record [bytes]."""
        return self.file_bytes - self.recovered_bytes

    def __str__(self) -> str:
        return (
            f'{self.path}: recording incomplete ({self.problem}); recovered {self.messages} '
            f'messages spanning {self.span_s:.3f} s from the first {self.recovered_bytes} of '
            f'{self.file_bytes} bytes'
        )


@dataclass(frozen=True, slots=True)
class RecordingInfo:
    """Summary of a recording.

    Attributes:
        path: The file.
        channels: One entry per topic, in channel order.
        message_count: Total messages [1].
        start_ns: Earliest log time [ns] (None if empty).
        end_ns: Latest log time [ns] (None if empty).
        file_bytes: File size [bytes].
        library: MCAP header ``library`` string.
        bag_metadata: The rosbag2 ``serialized_metadata`` (parsed YAML), None if absent.
        recovery: None for a complete file, else what could be recovered.
        metadata: Every MCAP metadata record, by name (str -> str; the last one of a name wins).
    """

    path: str
    channels: tuple[ChannelInfo, ...]
    message_count: int
    start_ns: int | None
    end_ns: int | None
    file_bytes: int
    library: str
    bag_metadata: dict | None
    recovery: RecoveryInfo | None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """True if the recorder closed the file properly."""
        return self.recovery is None

    @property
    def duration_s(self) -> float:
        """Log-time span between first and last message [s]."""
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) * 1e-9

    @property
    def topics(self) -> dict[str, ChannelInfo]:
        """Channels by topic name."""
        return {c.topic: c for c in self.channels}


# -- channel validation -----------------------------------------------------------------------


@lru_cache(maxsize=256)
def _check_schema(name: str, encoding: str, text: str) -> str | None:
    """Problem with a schema, or None if it is a usable ROS 2 message definition."""
    if encoding != SCHEMA_ENCODING:
        return f'schema {name!r} has encoding {encoding!r}; only {SCHEMA_ENCODING!r} is supported'
    try:
        type_name = normalize_type_name(name)
    except RecordingError as exc:
        return f'schema name: {exc.problem}'
    if type_name in jazzy_typestore().fielddefs:
        return None
    try:
        types = get_types_from_msg(text, type_name)
    except Exception as exc:  # noqa: BLE001 - rosbags raises various parser errors
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return f'schema {name!r} is not in the Jazzy type store and does not parse ({first})'
    known = set(types) | set(jazzy_typestore().fielddefs)
    for _, fields in types.values():
        for field_name, (node, arg) in fields:
            if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                node, arg = arg[0]
            if node == Nodetype.NAME and arg not in known:
                return f'schema {name!r}: field {field_name!r} has undefined type {arg!r}'
    return None


class _Channels:
    """Schemas and channels seen so far, validated, with per-channel decoded metadata."""

    def __init__(self, path: str):
        self.path = path
        self.schemas: dict[int, Schema] = {}
        self.info: dict[int, tuple[str, str, tuple[QosProfile, ...], str, str]] = {}
        self.order: list[int] = []

    def add_schema(self, schema: Schema) -> None:
        self.schemas[schema.id] = schema

    def add_channel(self, channel: Channel) -> None:
        if channel.id in self.info:
            return
        schema = self.schemas.get(channel.schema_id)
        if schema is None:
            raise RecordingError(
                f'channel {channel.topic!r} refers to missing schema {channel.schema_id}',
                self.path,
            )
        if channel.message_encoding != MESSAGE_ENCODING:
            raise RecordingError(
                f'channel {channel.topic!r} has message encoding {channel.message_encoding!r}; '
                f'only {MESSAGE_ENCODING!r} is supported',
                self.path,
            )
        text = schema.data.decode('utf-8', errors='replace')
        problem = _check_schema(schema.name, schema.encoding, text)
        if problem is not None:
            raise RecordingError(f'channel {channel.topic!r}: {problem}', self.path)
        try:
            qos = qos_profiles_from_yaml(channel.metadata.get('offered_qos_profiles', ''))
        except RecordingError:
            qos = ()  # QoS is informative only; a foreign writer's odd text is not fatal
        self.info[channel.id] = (
            channel.topic,
            normalize_type_name(schema.name),
            qos,
            channel.metadata.get('topic_type_hash', ''),
            text,
        )
        self.order.append(channel.id)

    def record(self, message: Message) -> Record:
        try:
            topic, type_name, qos, _, _ = self.info[message.channel_id]
        except KeyError:
            raise RecordingError(
                f'message refers to unknown channel {message.channel_id}', self.path
            ) from None
        return Record(
            topic,
            type_name,
            message.data,
            message.log_time,
            message.publish_time,
            qos,
            message.sequence,
        )

    def channel_infos(self, counts: dict[int, int]) -> tuple[ChannelInfo, ...]:
        return tuple(
            ChannelInfo(topic, type_name, counts.get(cid, 0), qos, type_hash, text)
            for cid in self.order
            for topic, type_name, qos, type_hash, text in [self.info[cid]]
        )


# -- low-level file access ----------------------------------------------------------------------


class _TruncatedError(Exception):
    """The file ended inside a record."""


class _ExactReader:
    """File wrapper: ``read(n)`` returns exactly n bytes or raises :class:`_TruncatedError`."""

    def __init__(self, f):
        self._f = f
        self.offset = 0

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        self.offset += len(data)
        if n > 0 and len(data) < n:
            raise _TruncatedError()
        return data


class _Progress:
    def __init__(self, callback: ProgressCallback | None):
        self._callback = callback
        self._last = -1.0

    def __call__(self, fraction: float) -> None:
        if self._callback is not None and (fraction >= self._last + 0.01 or fraction >= 1.0):
            if fraction >= 1.0 and self._last >= 1.0:
                return
            self._last = min(fraction, 1.0)
            self._callback(self._last)


def _open(path: Path):
    try:
        return open(path, 'rb')  # noqa: SIM115 - closed by the callers
    except OSError as exc:
        raise RecordingError(f'cannot open recording: {exc.strerror}', path) from None


def _check_magic(f, path: Path, size: int) -> None:
    """Raise unless the file starts with the MCAP magic or is a (possibly empty) prefix of it.

    A prefix is left to :class:`_StreamScan`, which reports it as ending inside the magic.
    """
    head = f.read(MAGIC_SIZE)
    f.seek(0)
    if head == MCAP_MAGIC or (MCAP_MAGIC.startswith(head) and size < MAGIC_SIZE):
        return
    raise RecordingError(f'not an MCAP file (starts with {head!r}, expected {MCAP_MAGIC!r})', path)


def _summary_reader(f, size: int) -> SeekingReader | None:
    """A SeekingReader if the file is complete (end magic, footer, summary, statistics).

    None for a file too short to hold both magics, a header and a footer.
    """
    if size < 2 * MAGIC_SIZE + 9 + 20:
        return None
    f.seek(size - MAGIC_SIZE)
    tail = f.read(MAGIC_SIZE)
    f.seek(0)
    if tail != MCAP_MAGIC:
        return None
    try:
        reader = SeekingReader(f, validate_crcs=True)
        summary = reader.get_summary()
    except _DECODE_ERRORS:
        return None
    finally:
        f.seek(0)
    if summary is None or summary.statistics is None:
        return None
    return reader


def _summary_channels(path: Path, summary: Summary) -> _Channels:
    """The validated schemas and channels of a complete file's summary, in channel-id order.

    Callers wrap this in their own ``try`` so that a decode error gets their message.
    """
    channels = _Channels(str(path))
    for schema in summary.schemas.values():
        channels.add_schema(schema)
    for cid in sorted(summary.channels):
        channels.add_channel(summary.channels[cid])
    return channels


def _parse_bag_metadata(record: Metadata) -> dict | None:
    if record.name != 'rosbag2' or 'serialized_metadata' not in record.metadata:
        return None
    try:
        parsed = yaml.safe_load(record.metadata['serialized_metadata'])
    except yaml.YAMLError:
        return None
    return parsed if isinstance(parsed, dict) else None


class _StreamScan:
    """Sequential read of all top-level records, stopping cleanly at truncation/corruption.

    Iterating yields ``Message`` records of complete chunks only; afterwards ``recovery``, the
    counts and time span describe what was read.
    """

    def __init__(self, path: Path, f, size: int, progress: _Progress):
        self.path = path
        self.size = size
        self.channels = _Channels(str(path))
        self.counts: dict[int, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.library = ''
        self.bag_metadata: dict | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.complete = False
        self.good_offset = 0
        self.problem = ''
        self._f = f
        self._progress = progress

    def _messages_of(self, records) -> Iterator[Message]:
        for rec in records:
            if isinstance(rec, Message):
                yield rec
            elif isinstance(rec, Schema):
                self.channels.add_schema(rec)
            elif isinstance(rec, Channel):
                self.channels.add_channel(rec)
            elif isinstance(rec, Metadata):
                self.bag_metadata = _parse_bag_metadata(rec) or self.bag_metadata
                self.metadata[rec.name] = dict(rec.metadata)
            elif hasattr(rec, 'library'):
                self.library = rec.library

    def _note(self, message: Message) -> None:
        self.counts[message.channel_id] = self.counts.get(message.channel_id, 0) + 1
        t = message.log_time
        if self.start_ns is None or t < self.start_ns:
            self.start_ns = t
        if self.end_ns is None or t > self.end_ns:
            self.end_ns = t

    def __iter__(self) -> Iterator[Message]:
        raw = _ExactReader(self._f)
        try:
            raw.read(MAGIC_SIZE)  # content checked by _check_magic, length not
        except _TruncatedError:
            self.problem = 'file ends inside the MCAP magic'
            return
        self.good_offset = raw.offset
        records = StreamReader(raw, skip_magic=True, emit_chunks=True).records
        footer = False
        while True:
            try:
                rec = next(records)
                batch = breakup_chunk(rec, validate_crc=True) if isinstance(rec, Chunk) else [rec]
                messages = list(self._messages_of(batch))
            except StopIteration:  # after the footer
                break
            except _TruncatedError:
                at = self.good_offset
                self.problem = (
                    'no footer: the recorder did not close the file'
                    if at == self.size
                    else f'file ends inside a record starting at byte {at}'
                )
                return
            except RecordingError:
                raise
            except _DECODE_ERRORS as exc:
                self.problem = f'corrupt record after byte {self.good_offset}: {exc}'
                return
            self.good_offset = raw.offset
            footer = footer or isinstance(rec, Footer)
            for message in messages:
                self._note(message)
                yield message
            self._progress(raw.offset / max(self.size, 1))
        try:
            self.complete = footer and raw.read(MAGIC_SIZE) == MCAP_MAGIC
        except _TruncatedError:
            pass
        if not self.complete:
            self.problem = 'file ends inside the closing MCAP magic'

    def recovery(self) -> RecoveryInfo | None:
        if self.complete:
            return None
        return RecoveryInfo(
            str(self.path),
            sum(self.counts.values()),
            self.start_ns,
            self.end_ns,
            self.good_offset,
            self.size,
            self.problem,
        )


# -- public API -------------------------------------------------------------------------------


def inspect_recording(
    path: str | os.PathLike[str], progress: ProgressCallback | None = None
) -> RecordingInfo:
    """Channels, types, counts and time span of a recording.

    Fast for a complete file (reads the summary); an unfinished one is scanned, and the result's
    ``recovery`` says how much of it is readable.

    Raises:
        RecordingError: Not an MCAP file, unsupported encodings/types, corrupt summary.
    """
    path = Path(path)
    prog = _Progress(progress)
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        _check_magic(f, path, size)
        reader = _summary_reader(f, size)
        if reader is not None:
            try:
                summary = reader.get_summary()
                channels = _summary_channels(path, summary)
                bag = None
                metadata: dict[str, dict[str, str]] = {}
                for record in reader.iter_metadata():
                    bag = _parse_bag_metadata(record) or bag
                    metadata[record.name] = dict(record.metadata)
                library = reader.get_header().library
            except _DECODE_ERRORS as exc:
                raise RecordingError(f'corrupt MCAP summary: {exc}', path) from None
            stats = summary.statistics
            prog(1.0)
            count = stats.message_count
            return RecordingInfo(
                str(path),
                channels.channel_infos(dict(stats.channel_message_counts)),
                count,
                stats.message_start_time if count else None,
                stats.message_end_time if count else None,
                size,
                library,
                bag,
                None,
                metadata,
            )
        scan = _StreamScan(path, f, size, prog)
        for _ in scan:
            pass
        prog(1.0)
        return RecordingInfo(
            str(path),
            scan.channels.channel_infos(scan.counts),
            sum(scan.counts.values()),
            scan.start_ns,
            scan.end_ns,
            size,
            scan.library,
            scan.bag_metadata,
            scan.recovery(),
            scan.metadata,
        )


def read_recording(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    progress: ProgressCallback | None = None,
    *,
    on_recovery: Callable[[RecoveryInfo], None] | None = None,
    reorder_window_s: float = 10.0,
) -> Iterator[Record]:
    """Yield the recorded messages in log-time order.

    Args:
        path: The ``.mcap`` file.
        topics: Only these topics (default all).
        progress: Called with the fraction [0, 1] of the file read.
        on_recovery: For an unfinished/truncated file, called once at the end with what was
            recovered (a :class:`~collidability_ros.recording.errors.RecoveryWarning` is issued
            too).
        reorder_window_s: Unfinished files only (no index): messages are sorted within this
            log-time window [s]; a message later than that relative to its successors in the
            file keeps file order.

    Raises:
        RecordingError: Not an MCAP file, unsupported encodings or types, corrupt complete file.
    """
    path = Path(path)
    wanted = None if topics is None else frozenset(topics)
    prog = _Progress(progress)
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        _check_magic(f, path, size)
        reader = _summary_reader(f, size)
        if reader is not None:
            yield from _read_indexed(path, reader, wanted, prog)
            return
        scan = _StreamScan(path, f, size, prog)
        window_ns = int(reorder_window_s * 1e9)
        heap: list[tuple[int, int, Record]] = []
        newest = None
        for n, message in enumerate(scan):
            record = scan.channels.record(message)
            if wanted is not None and record.topic not in wanted:
                continue
            heapq.heappush(heap, (record.log_time_ns, n, record))
            newest = record.log_time_ns if newest is None else max(newest, record.log_time_ns)
            while heap and heap[0][0] <= newest - window_ns:
                yield heapq.heappop(heap)[2]
        while heap:
            yield heapq.heappop(heap)[2]
        prog(1.0)
        info = scan.recovery()
        if info is not None:
            warnings.warn(RecoveryWarning(str(info)), stacklevel=2)
            if on_recovery is not None:
                on_recovery(info)


def _read_indexed(
    path: Path, reader: SeekingReader, wanted: frozenset[str] | None, prog: _Progress
) -> Iterator[Record]:
    try:
        summary = reader.get_summary()
        channels = _summary_channels(path, summary)
        counts = summary.statistics.channel_message_counts
        total = sum(
            n for cid, n in counts.items() if wanted is None or channels.info[cid][0] in wanted
        )
        messages = reader.iter_messages(topics=wanted, log_time_order=True)
        done, step = 0, max(1, total // 100)
        for _, _, message in messages:
            done += 1
            yield channels.record(message)
            if done % step == 0:
                prog(done / max(total, 1))
    except RecordingError:
        raise
    except _DECODE_ERRORS as exc:
        raise RecordingError(f'corrupt MCAP data: {exc}', path) from None
    prog(1.0)


def recording_typestore(info: RecordingInfo) -> Typestore:
    """Jazzy type store plus the types of ``info`` that Jazzy lacks (from the file's schemas)."""
    store = jazzy_typestore()
    extra: dict[str, Any] = {}
    for channel in info.channels:
        if channel.type_name not in store.fielddefs:
            extra.update(get_types_from_msg(channel.schema_text, channel.type_name))
    if not extra:
        return store
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(extra)
    return store


def deserialize(
    record: Record, store: Typestore | None = None, path: str | os.PathLike[str] | None = None
) -> Any:
    """The message object of a record (``rosbags`` dataclass, e.g. ``msg.position``).

    Args:
        record: A record of :func:`read_recording`.
        store: Type store (see :func:`recording_typestore`); default ROS 2 Jazzy.
        path: The recording the record comes from, named in the error (default: none named).

    Raises:
        RecordingError: Unknown type or bytes that do not decode as that type.
    """
    store = jazzy_typestore() if store is None else store
    if record.type_name not in store.fielddefs:
        raise RecordingError(
            f'type {record.type_name!r} of topic {record.topic} is not in the type store', path
        )
    try:
        return store.deserialize_cdr(record.data, record.type_name)
    except Exception as exc:  # noqa: BLE001 - rosbags/numpy raise assorted errors on bad bytes
        raise RecordingError(
            f'message on {record.topic} at {record.log_time_ns} ns does not decode as '
            f'{record.type_name}: {exc}',
            path,
        ) from None
