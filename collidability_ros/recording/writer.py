"""MCAP writer producing files in rosbag2's (Jazzy) ``mcap`` storage layout.

Layout, as ``rosbag2_storage_mcap`` writes it: header profile ``ros2``; one schema per type
(``pkg/msg/Type``, encoding ``ros2msg``, full text with dependencies, see
:mod:`collidability_ros.recording.schemas`); one channel per topic (message encoding ``cdr``,
metadata ``offered_qos_profiles`` and ``topic_type_hash``); on close a metadata record ``rosbag2``
whose key ``serialized_metadata`` holds the bag metadata (version 9) as ``YAML::Dump`` text; then
the summary (schemas, channels, statistics, chunk/metadata indexes, summary offsets).

Durability: messages go into chunks (compressed, indexed). A chunk is closed and handed to the
OS (``flush``; plus ``fsync`` if ``fsync=True``) when it exceeds ``chunk_size`` bytes or when
``flush_interval_s`` has passed in wall time or in log time since the last flush, whichever comes
first; a background thread does the wall-time flush while no message arrives. A SIGKILL therefore
loses at most ``flush_interval_s`` of data (plus the write in progress); :meth:`McapWriter.close`
writes everything and the summary. Compression is per chunk (zstd default, see ``compression``).
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
import os
from pathlib import Path
import re
import threading
import time

from mcap.writer import CompressionType, Writer

from collidability_ros.core.exceptions import InputError
from collidability_ros.recording import _yamlcpp
from collidability_ros.recording.errors import RecordingError
from collidability_ros.recording.qos import (
    QOS_DEFAULT,
    QosProfile,
    qos_profiles_to_list,
    qos_profiles_to_yaml,
)
from collidability_ros.recording.schemas import (
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    message_definition,
    normalize_type_name,
    type_description_hash,
)

__all__ = [
    'METADATA_VERSION',
    'DEFAULT_CHUNK_SIZE',
    'DEFAULT_FLUSH_INTERVAL_S',
    'library_string',
    'McapWriter',
]

METADATA_VERSION = 9
"""rosbag2 bag metadata version written by Jazzy."""
DEFAULT_CHUNK_SIZE = 1024 * 1024
"""Upper bound of an uncompressed chunk [bytes]; usually the time-based flush closes it first."""
DEFAULT_FLUSH_INTERVAL_S = 0.5
"""Maximum age of unflushed data [s] (wall or log time): the SIGKILL loss bound."""

_COMPRESSION = {
    'zstd': CompressionType.ZSTD,
    'lz4': CompressionType.LZ4,
    'none': CompressionType.NONE,
}
_TOPIC = re.compile(r'^/[A-Za-z0-9_~{}]?[A-Za-z0-9_/{}]*$')
_CDR_HEADERS = (b'\x00\x00', b'\x00\x01', b'\x00\x02', b'\x00\x03')  # (PL_)CDR_BE/LE


def library_string() -> str:
    """Text of the MCAP header ``library`` field."""

    def ver(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return 'unknown'

    return f'collidability_ros {ver("collidability_ros")}; mcap-python {ver("mcap")}'


class McapWriter:
    """Write one rosbag2-compatible MCAP file; a context manager.

    Thread-safe (one internal lock). Example::

        with McapWriter('run.mcap') as rec:
            rec.write('/joint_states', 'sensor_msgs/msg/JointState', cdr, t_ns, t_ns)

    Args:
        path: Output ``.mcap`` file; must not exist (never overwrites a recording).
        compression: ``'zstd'`` (default), ``'lz4'`` or ``'none'``; per chunk.
        chunk_size: Close a chunk when its uncompressed size exceeds this [bytes].
        flush_interval_s: Close the chunk and flush the file when this much wall time or log
            time [s] has passed since the last flush; bounds the data lost on SIGKILL. ``None``
            disables time-based flushing (size-based chunks only).
        fsync: Also ``os.fsync`` at each time-based flush (survives an OS crash or power loss,
            not only a killed process; costs a disk sync every ``flush_interval_s``).
        ros_distro: Value of ``ros_distro`` in the bag metadata.
        custom_data: ``custom_data`` of the bag metadata (str -> str).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = 'zstd',
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_interval_s: float | None = DEFAULT_FLUSH_INTERVAL_S,
        fsync: bool = False,
        ros_distro: str = 'jazzy',
        custom_data: dict[str, str] | None = None,
    ):
        if compression not in _COMPRESSION:
            raise InputError('compression', compression, f'must be one of {sorted(_COMPRESSION)}')
        if chunk_size <= 0:
            raise InputError('chunk_size', chunk_size, 'must be > 0 bytes')
        if flush_interval_s is not None and not flush_interval_s > 0:
            raise InputError('flush_interval_s', flush_interval_s, 'must be > 0 s or None')
        self.path = Path(path)
        self.compression = compression
        self.flush_interval_s = flush_interval_s
        self.fsync = fsync
        self._ros_distro = ros_distro
        self._custom_data = dict(custom_data) if custom_data else None
        try:
            self._file = open(self.path, 'xb')  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f'cannot create recording: {exc.strerror}', self.path) from None
        self._mcap = Writer(
            self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression]
        )
        self._mcap.start(profile='ros2', library=library_string())
        self._file.flush()  # a killed recorder leaves at least a valid MCAP header
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str, tuple[QosProfile, ...]]] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._pending = 0  # messages written since the last flush
        self._bytes = 0
        self._last_flush_wall = time.monotonic()
        self._last_flush_log_ns: int | None = None
        self._closed = False
        self._stop = threading.Event()
        self._flusher = None
        if flush_interval_s is not None:
            self._flusher = threading.Thread(
                target=self._flush_loop, name=f'mcap-flush:{self.path.name}', daemon=True
            )
            self._flusher.start()

    # -- writing -------------------------------------------------------------------------------

    def add_topic(
        self, topic: str, type_name: str, qos: QosProfile | Sequence[QosProfile] | None = None
    ) -> None:
        """Declare a topic (done implicitly by the first :meth:`write`); idempotent.

        Raises:
            InputError: Invalid topic name, or the topic was declared with another type.
            RecordingError: Unknown ROS type, or the writer is closed.
        """
        with self._lock:
            self._channel(topic, type_name, qos)

    def write(
        self,
        topic: str,
        type_name: str,
        cdr_bytes: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        qos: QosProfile | Sequence[QosProfile] | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialised message.

        Args:
            topic: Absolute topic name, e.g. ``/joint_states``.
            type_name: ``pkg/msg/Type``.
            cdr_bytes: CDR serialisation including the 4-byte encapsulation header.
            log_time_ns: Receive/record time [ns] (rosbag2 ``recv_timestamp``).
            publish_time_ns: Publish time [ns] (rosbag2 ``send_timestamp``); default log time.
            qos: Offered QoS of the topic, used on its first message only; default
                :data:`~collidability_ros.recording.qos.QOS_DEFAULT`.
            sequence: Publisher sequence number (MCAP ``sequence``), 0 if unknown.
        """
        if len(cdr_bytes) < 4 or bytes(cdr_bytes[:2]) not in _CDR_HEADERS:
            raise InputError(
                'cdr_bytes', bytes(cdr_bytes[:8]), 'must start with a CDR encapsulation header'
            )
        if log_time_ns < 0:
            raise InputError('log_time_ns', log_time_ns, 'must be >= 0 ns')
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        with self._lock:
            channel_id = self._channel(topic, type_name, qos)[0]
            self._mcap.add_message(channel_id, log_time_ns, cdr_bytes, publish, sequence)
            self._counts[topic] += 1
            self._bytes += len(cdr_bytes)
            self._pending += 1
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns
            if self._last_flush_log_ns is None:
                self._last_flush_log_ns = log_time_ns
            if self.flush_interval_s is not None:
                interval_ns = self.flush_interval_s * 1e9
                if (
                    log_time_ns - self._last_flush_log_ns >= interval_ns
                    or time.monotonic() - self._last_flush_wall >= self.flush_interval_s
                ):
                    self._flush_locked(log_time_ns)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write an MCAP metadata record ``name`` (str -> str) now, and flush the file.

        Written outside chunks, so a killed recorder keeps it; ``rosbag2`` is reserved for the
        bag metadata that :meth:`close` writes.

        Raises:
            InputError: Reserved or empty name, or non-string keys/values.
            RecordingError: The writer is closed.
        """
        if not isinstance(name, str) or not name or name == 'rosbag2':
            raise InputError('name', name, "must be a non-empty string other than 'rosbag2'")
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()):
            raise InputError('data', data, 'must map str to str')
        with self._lock:
            if self._closed:
                raise RecordingError('add_metadata after close()', self.path)
            self._mcap.add_metadata(name, dict(data))
            self._file.flush()

    def flush(self, fsync: bool | None = None) -> None:
        """Close the current chunk and hand everything written so far to the OS.

        Args:
            fsync: Also sync to disk; default the writer's ``fsync`` setting.
        """
        with self._lock:
            if not self._closed:
                self._flush_locked(self._end_ns, fsync)

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata and the summary, and close the file.

        Idempotent; also called by ``__exit__`` (even when the block raised).
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._stop.set()
            try:
                self._mcap.flush()  # finish the last chunk before the metadata record
                self._mcap.add_metadata(
                    'rosbag2', {'serialized_metadata': _yamlcpp.dump(self.bag_metadata())}
                )
                self._mcap.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
            finally:
                self._file.close()
        if self._flusher is not None and self._flusher is not threading.current_thread():
            self._flusher.join()

    def __enter__(self) -> McapWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- introspection -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(self._counts.values())

    @property
    def payload_bytes(self) -> int:
        """Sum of the CDR payload sizes written so far [bytes]."""
        return self._bytes

    def bag_metadata(self) -> dict:
        """The rosbag2 (Jazzy, version 9) bag metadata of what was written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        count = self.message_count
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': topic,
                        'type': type_name,
                        'serialization_format': MESSAGE_ENCODING,
                        'offered_qos_profiles': qos_profiles_to_list(qos),
                        'type_description_hash': type_description_hash(type_name),
                    },
                    'message_count': self._counts[topic],
                }
                for topic, (_, type_name, qos) in self._channels.items()
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [
                {
                    'path': self.path.name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': count,
                }
            ],
            'custom_data': self._custom_data,
            'ros_distro': self._ros_distro,
        }

    # -- internals -----------------------------------------------------------------------------

    def _channel(self, topic, type_name, qos) -> tuple[int, str, tuple[QosProfile, ...]]:
        if self._closed:
            raise RecordingError('write after close()', self.path)
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != type_name and known[1] != normalize_type_name(type_name):
                raise InputError(
                    'type_name', type_name, f'topic {topic} was recorded as {known[1]}'
                )
            return known
        if not isinstance(topic, str) or not _TOPIC.match(topic) or '//' in topic:
            raise InputError('topic', topic, 'must be an absolute ROS topic name like /a/b')
        name = normalize_type_name(type_name)
        profiles = (qos,) if isinstance(qos, QosProfile) else tuple(qos or (QOS_DEFAULT,))
        schema_id = self._schemas.get(name)
        if schema_id is None:
            text = message_definition(name)
            schema_id = self._mcap.register_schema(name, SCHEMA_ENCODING, text.encode())
            self._schemas[name] = schema_id
        channel_id = self._mcap.register_channel(
            topic,
            MESSAGE_ENCODING,
            schema_id,
            {
                'offered_qos_profiles': qos_profiles_to_yaml(profiles),
                'topic_type_hash': type_description_hash(name),
            },
        )
        self._channels[topic] = (channel_id, name, profiles)
        self._counts[topic] = 0
        return self._channels[topic]

    def _flush_locked(self, log_time_ns: int | None, fsync: bool | None = None) -> None:
        self._mcap.flush()
        if self.fsync if fsync is None else fsync:
            os.fsync(self._file.fileno())
        self._pending = 0
        self._last_flush_wall = time.monotonic()
        self._last_flush_log_ns = log_time_ns

    def _flush_loop(self) -> None:
        """Background wall-time flush while no message arrives (the write path does the rest)."""
        interval = self.flush_interval_s
        while not self._stop.wait(interval / 4):
            with self._lock:
                if (
                    not self._closed
                    and self._pending
                    and time.monotonic() - self._last_flush_wall >= interval
                ):
                    self._flush_locked(self._end_ns)
