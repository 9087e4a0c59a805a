"""What ``replay`` plays, read off its node: the records read ahead, their topics and QoS, waits.

- :class:`ReadAhead`: the records to play, read on a thread of their own up to a number of
  messages ahead, as rosbag2's player does;
- :func:`played_channels`: the recorded channels to re-publish (``--topics``, ``/clock``);
- :func:`qos_profile`: a publisher profile from the first recorded offered QoS profile;
- :func:`sleep_until`: sleep until a monotonic deadline [ns], waking at least every
  ``TICK_S`` [s] to notice a shutdown.
"""

from __future__ import annotations

from collections.abc import Iterable
import queue
import threading
import time
import warnings

from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.recording import read_recording
from collidability_ros.recording.qos import QosProfile
from collidability_ros.recording.reader import ChannelInfo, RecordingInfo
from collidability_ros.runtime import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    rclpy,
)

__all__ = ['TICK_S', 'ReadAhead', 'played_channels', 'qos_profile', 'sleep_until']

#: Longest uninterrupted wait [s]: shutdown is noticed at least this often.
TICK_S = 0.05


def played_channels(
    info: RecordingInfo, requested: Iterable[str] | None, clock: bool, path: str
) -> list[ChannelInfo]:
    """The channels of ``requested`` topics (relative names from ``/``; None or empty: all).

    With ``clock`` (``/clock`` is published from the log times) the recorded ``/clock`` channel
    is left out.

    Raises:
        CollidabilityError: A requested topic is not in the recording at ``path``.
    """
    wanted = None
    if requested:
        wanted = {t if t.startswith('/') else '/' + t for t in requested}
        unknown = sorted(wanted - set(info.topics))
        if unknown:
            raise CollidabilityError(
                f'{path}: no topic {", ".join(unknown)} in the recording '
                f'(it has {", ".join(info.topics)})'
            )
    return [
        c
        for c in info.channels
        if (wanted is None or c.topic in wanted) and not (c.topic == '/clock' and clock)
    ]


def qos_profile(profiles: tuple[QosProfile, ...]) -> QoSProfile:
    """The publisher profile of a channel: its first recorded offered profile (or defaults)."""
    p = profiles[0] if profiles else QosProfile()
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if p.history == 'keep_all' else HistoryPolicy.KEEP_LAST,
        depth=max(p.depth, 1),
        reliability=ReliabilityPolicy.BEST_EFFORT
        if p.reliability == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if p.durability == 'transient_local'
        else DurabilityPolicy.VOLATILE,
    )


def sleep_until(deadline_ns: int) -> bool:
    """Sleep until monotonic ``deadline_ns`` [ns]; False if shut down first."""
    while rclpy.ok():
        remaining = deadline_ns - time.monotonic_ns()
        if remaining <= 0:
            return True
        time.sleep(min(remaining * 1e-9, TICK_S))
    return False


class ReadAhead:
    """The records to play, read on a thread of their own up to ``size`` messages ahead.

    As rosbag2's player does (``rosbag2_transport/src/rosbag2_transport/player.cpp``: a
    storage-loading thread fills a message queue of ``read_ahead_queue_size``, 1000 by default,
    and playback starts once it is full or the file is read): decompressing and parsing a chunk
    then happens while the player sleeps, not at the moment its messages are due.

    A context manager: leaving it closes the reader (:meth:`close`).

    Args:
        path: The recording.
        topics: The topics to play.
        start_ns: Log time [ns] of the first record to play.
        size: Records read ahead.
    """

    _END = object()

    def __init__(self, path: str, topics: set[str], start_ns: int, size: int):
        self._queue: queue.Queue = queue.Queue(maxsize=size)
        self._filled = threading.Event()
        self._stop = threading.Event()
        self._error: Exception | None = None
        self._thread = threading.Thread(
            target=self._fill, args=(path, topics, start_ns), name='replay-read', daemon=True
        )
        self._thread.start()

    def _put(self, item) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=TICK_S)
            except queue.Full:
                self._filled.set()
                continue
            if self._queue.full():
                self._filled.set()
            return True
        return False

    def _fill(self, path: str, topics: set[str], start_ns: int) -> None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')  # the recovery was logged at start
                for record in read_recording(path, topics=sorted(topics) or None):
                    if record.log_time_ns >= start_ns and record.topic in topics:
                        if not self._put(record):
                            return
        except Exception as exc:  # handed to the player thread, which raises it
            self._error = exc
        self._put(self._END)
        self._filled.set()

    def wait_filled(self) -> bool:
        """Wait until ``size`` messages are read or the file is; False on shutdown."""
        while rclpy.ok():
            if self._filled.wait(TICK_S):
                return True
        return False

    def get(self):
        """The next record, or None at the end of the file or on shutdown."""
        while rclpy.ok():
            try:
                item = self._queue.get(timeout=TICK_S)
            except queue.Empty:
                continue
            if item is self._END:
                if self._error is not None:
                    raise self._error
                return None
            return item
        return None

    def close(self) -> None:
        """Stop the reading thread (it may be blocked on a full queue) and wait for it."""
        self._stop.set()
        self._thread.join()

    def __enter__(self) -> ReadAhead:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
