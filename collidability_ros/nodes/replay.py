"""``replay FILE.mcap [options] [--ros-args ...]``: publish a recording with its original timing.

Each recorded topic gets a publisher of its type with the first recorded offered QoS profile;
messages are published as recorded (raw CDR) at ``log_time`` spacing divided by ``--rate``,
scheduled from the moment the first one went out.
``/clock`` is published from the recording's log time (before each message whose log time is
new), so that nodes with ``use_sim_time`` follow the recording; the recorded ``/clock`` channel
itself is not re-published (for a lockstep recording both are the same times). ``--no-clock``
turns that off. An unfinished recording (killed recorder) is replayed up to its last complete
chunk, with a warning saying how much was recovered.

Options: ``--rate R`` (speed factor), ``--loop``, ``--start-offset S`` (skip the first S seconds
[s] of the recording), ``--topics T [T ...]`` (only these; relative names are taken from
``/``), ``--wait-subscribers`` (start once every publisher has a matched subscriber),
``--delay S`` (wall seconds to wait before the first message, for discovery), ``--linger S``
(wall seconds before exiting, so that reliable subscribers get the last messages),
``--lockstep`` (no pacing: after each ``joint_states`` wait for the ``joint_command`` with its
stamp, re-publishing it every 50 ms meanwhile, as the lockstep plant does; for replaying a
recorded trajectory into a controller in lockstep mode) and ``--lockstep-timeout S``.
"""

from __future__ import annotations

import argparse
import queue
import sys
import threading
import time
import warnings

from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.recording import inspect_recording, read_recording
from collidability_ros.recording.qos import QosProfile
from collidability_ros.recording.wire import clock_msg, header_stamp_ns
from collidability_ros.runtime import (
    DurabilityPolicy,
    ExternalShutdownException,
    HistoryPolicy,
    Node,
    QoSProfile,
    ReliabilityPolicy,
    create_raw_subscription,
    get_message_class,
    rclpy,
)
from collidability_ros.runtime.msgs import Clock, JointState

__all__ = ['Replay', 'build_parser', 'main']

_TICK_S = 0.05  # longest uninterrupted wait [s]: shutdown is noticed at least this often
_REPUBLISH_S = 0.05  # lockstep: re-publish an unanswered joint state this often [s]
_STATE_TYPE = 'sensor_msgs/msg/JointState'
# Messages read before playback starts and then kept ahead of it (rosbag2's default).
_READ_AHEAD = 1000


def build_parser() -> argparse.ArgumentParser:
    """The command line (ROS arguments are removed before parsing)."""
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n')[0])
    parser.add_argument('recording', help='the .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--start-offset', type=float, default=0.0, help='skip the first S [s]')
    parser.add_argument('--topics', nargs='+', help='only these topics')
    parser.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    parser.add_argument(
        '--wait-subscribers', action='store_true', help='wait for a subscriber on every topic'
    )
    parser.add_argument('--delay', type=float, default=0.0, help='wall delay before start [s]')
    parser.add_argument(
        '--linger', type=float, default=0.5, help='wall time to let the last messages go [s]'
    )
    parser.add_argument(
        '--lockstep',
        action='store_true',
        help='after each joint_states, wait for the joint_command with its stamp (no pacing)',
    )
    parser.add_argument(
        '--lockstep-timeout', type=float, default=5.0, help='wait per joint_states [s]'
    )
    return parser


def _qos(profiles: tuple[QosProfile, ...]) -> QoSProfile:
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


class _ReadAhead:
    """The records to play, read on a thread of their own up to ``size`` messages ahead.

    As rosbag2's player does (``rosbag2_transport/src/rosbag2_transport/player.cpp``: a
    storage-loading thread fills a message queue of ``read_ahead_queue_size``, 1000 by default,
    and playback starts once it is full or the file is read): decompressing and parsing a chunk
    then happens while the player sleeps, not at the moment its messages are due.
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
                self._queue.put(item, timeout=_TICK_S)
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
            if self._filled.wait(_TICK_S):
                return True
        return False

    def get(self):
        """The next record, or None at the end of the file or on shutdown."""
        while rclpy.ok():
            try:
                item = self._queue.get(timeout=_TICK_S)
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


class Replay(Node):
    """Publishers for the selected channels of a recording, and the replay loop."""

    def __init__(self, args: argparse.Namespace):
        super().__init__('replay')
        self._options = args
        if not args.rate > 0.0:
            raise CollidabilityError(f'--rate must be > 0 (got {args.rate})')
        self.info = inspect_recording(args.recording)
        if self.info.recovery is not None:
            self.get_logger().warning(str(self.info.recovery))
        wanted = None
        if args.topics:
            wanted = {t if t.startswith('/') else '/' + t for t in args.topics}
            unknown = sorted(wanted - set(self.info.topics))
            if unknown:
                raise CollidabilityError(
                    f'{args.recording}: no topic {", ".join(unknown)} in the recording '
                    f'(it has {", ".join(self.info.topics)})'
                )
        self.publishers_by_topic = {}
        for channel in self.info.channels:
            if (wanted is not None and channel.topic not in wanted) or (
                channel.topic == '/clock' and not args.no_clock
            ):
                continue
            cls = get_message_class(channel.type_name)
            pub = self.create_publisher(cls, channel.topic, _qos(channel.qos))
            self.publishers_by_topic[channel.topic] = pub
        self.clock_pub = None
        if not args.no_clock:
            clock_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.clock_pub = self.create_publisher(Clock, '/clock', clock_qos)
            # Build one /clock message now: its first build imports the message conversions
            # (tens to hundreds of ms), which must not fall inside the paced playback.
            clock_msg(0)
        self.published = 0
        self._answered: set[int] = set()
        self.lockstep_timeouts = 0
        if args.lockstep:
            create_raw_subscription(
                self, JointState, 'joint_command', self._on_command, QoSProfile(depth=100)
            )

    def _on_command(self, data: bytes, _receive_ns: int) -> None:
        # Only the stamp matters: read it from the CDR bytes, as for the recorded states.
        self._answered.add(header_stamp_ns(_STATE_TYPE, data))

    def _await_answer(self, pub, record) -> bool:
        """Lockstep: re-publish ``record`` every 50 ms until its command arrives (or timeout)."""
        stamp = header_stamp_ns(record.type_name, record.data)
        start = last = time.monotonic()
        while rclpy.ok() and stamp not in self._answered:
            now = time.monotonic()
            if now - start > self._options.lockstep_timeout:
                self.lockstep_timeouts += 1
                self.get_logger().warning(
                    f'lockstep: no joint_command for {record.topic} stamped {stamp} ns within '
                    f'{self._options.lockstep_timeout:g} s; going on'
                )
                return True
            if now - last >= _REPUBLISH_S:
                pub.publish(record.data)
                last = now
            rclpy.spin_once(self, timeout_sec=_TICK_S / 5)
        return rclpy.ok()

    def wait_for_subscribers(self) -> None:
        """Return once every publisher has a matched subscription (or on shutdown)."""
        pubs = list(self.publishers_by_topic.values())
        while rclpy.ok() and not all(p.get_subscription_count() > 0 for p in pubs):
            rclpy.spin_once(self, timeout_sec=_TICK_S)

    def _sleep_until(self, deadline_ns: int) -> bool:
        while rclpy.ok():
            remaining = deadline_ns - time.monotonic_ns()
            if remaining <= 0:
                return True
            time.sleep(min(remaining * 1e-9, _TICK_S))
        return False

    def play_once(self) -> bool:
        """Publish the recording once; False if interrupted by shutdown."""
        args = self._options
        start_ns = (self.info.start_ns or 0) + round(args.start_offset * 1e9)
        topics = set(self.publishers_by_topic)
        records = _ReadAhead(args.recording, topics, start_ns, _READ_AHEAD)
        try:
            if not records.wait_filled():
                return False
            return self._play(records)
        finally:
            records.close()

    def _play(self, records: _ReadAhead) -> bool:
        # The schedule starts when the first message has gone out. Anchored before the file was
        # read, reading the first chunks (15-50 ms, more under load: the cause of a flaky replay
        # test) made the first messages late, then sent them in a burst: a shorter span.
        args = self._options
        wall0_ns = first_ns = last_clock = None
        while (record := records.get()) is not None:
            if wall0_ns is not None and not args.lockstep:
                due = wall0_ns + round((record.log_time_ns - first_ns) / args.rate)
                if not self._sleep_until(due):
                    return False
            if self.clock_pub is not None and record.log_time_ns != last_clock:
                self.clock_pub.publish(clock_msg(record.log_time_ns))
                last_clock = record.log_time_ns
            pub = self.publishers_by_topic[record.topic]
            pub.publish(record.data)
            self.published += 1
            if wall0_ns is None:
                wall0_ns, first_ns = time.monotonic_ns(), record.log_time_ns
            lockstep = args.lockstep and record.type_name == _STATE_TYPE
            if lockstep and record.topic.endswith('/joint_states'):
                if not self._await_answer(pub, record):
                    return False
        return rclpy.ok()

    def run(self) -> None:
        """Wait (``--wait-subscribers``, ``--delay``), then play (``--loop``: until shutdown)."""
        if self._options.wait_subscribers:
            self.wait_for_subscribers()
        if self._options.delay > 0.0:
            self._sleep_until(time.monotonic_ns() + round(self._options.delay * 1e9))
        self.get_logger().info(
            f'replaying {len(self.publishers_by_topic)} topics of {self._options.recording} '
            f'at rate {self._options.rate:g}'
        )
        while self.play_once() and self._options.loop:
            pass
        timeouts = ''
        if self._options.lockstep:
            timeouts = f', {self.lockstep_timeouts} lockstep timeouts'
        self.get_logger().info(f'published {self.published} messages{timeouts}')
        self._sleep_until(time.monotonic_ns() + round(self._options.linger * 1e9))


def main(argv: list[str] | None = None) -> int:
    """Replay; exit 0 at the end or on SIGINT/SIGTERM, 2 on a bad file or option."""
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = None
    try:
        node = Replay(args)
        node.run()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CollidabilityError as err:
        print(f'replay: error: {err}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
