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
import sys
import time

from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.nodes import playback
from collidability_ros.nodes.timing import REPUBLISH, TIMEOUT, LockstepWait, PlaybackSchedule
from collidability_ros.recording import inspect_recording
from collidability_ros.recording.wire import clock_msg, header_stamp_ns
from collidability_ros.runtime import (
    ExternalShutdownException,
    Node,
    QoSProfile,
    ReliabilityPolicy,
    create_raw_subscription,
    get_message_class,
    rclpy,
)
from collidability_ros.runtime.msgs import Clock, JointState

__all__ = ['Replay', 'build_parser', 'main']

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
        self.publishers_by_topic = {}
        channels = playback.played_channels(
            self.info, args.topics, clock=not args.no_clock, path=args.recording
        )
        for channel in channels:
            cls = get_message_class(channel.type_name)
            pub = self.create_publisher(cls, channel.topic, playback.qos_profile(channel.qos))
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
        wait = LockstepWait(_REPUBLISH_S)
        wait.start(stamp, time.monotonic(), self._options.lockstep_timeout)
        while rclpy.ok() and stamp not in self._answered:
            event = wait.poll(time.monotonic())
            if event == TIMEOUT:
                self.lockstep_timeouts += 1
                self.get_logger().warning(
                    f'lockstep: no joint_command for {record.topic} stamped {stamp} ns within '
                    f'{self._options.lockstep_timeout:g} s; going on'
                )
                return True
            if event == REPUBLISH:
                pub.publish(record.data)
            rclpy.spin_once(self, timeout_sec=playback.TICK_S / 5)
        return rclpy.ok()

    def wait_for_subscribers(self) -> None:
        """Return once every publisher has a matched subscription (or on shutdown)."""
        pubs = list(self.publishers_by_topic.values())
        while rclpy.ok() and not all(p.get_subscription_count() > 0 for p in pubs):
            rclpy.spin_once(self, timeout_sec=playback.TICK_S)

    def play_once(self) -> bool:
        """Publish the recording once; False if interrupted by shutdown."""
        args = self._options
        start_ns = (self.info.start_ns or 0) + round(args.start_offset * 1e9)
        topics = set(self.publishers_by_topic)
        with playback.ReadAhead(args.recording, topics, start_ns, _READ_AHEAD) as records:
            return records.wait_filled() and self._play(records)

    def _play(self, records: playback.ReadAhead) -> bool:
        # The schedule starts when the first message has gone out. Anchored before the file was
        # read, reading the first chunks (15-50 ms, more under load: the cause of a flaky replay
        # test) made the first messages late, then sent them in a burst: a shorter span.
        args = self._options
        schedule = PlaybackSchedule(args.rate)
        while (record := records.get()) is not None:
            due_ns = None if args.lockstep else schedule.due_ns(record.log_time_ns)
            if due_ns is not None and not playback.sleep_until(due_ns):
                return False
            if self.clock_pub is not None and schedule.clock_due(record.log_time_ns):
                self.clock_pub.publish(clock_msg(record.log_time_ns))
            pub = self.publishers_by_topic[record.topic]
            pub.publish(record.data)
            self.published += 1
            schedule.sent(record.log_time_ns, time.monotonic_ns())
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
            playback.sleep_until(time.monotonic_ns() + round(self._options.delay * 1e9))
        self.get_logger().info(
            f'replaying {len(self.publishers_by_topic)} topics of {self._options.recording} '
            f'at rate {self._options.rate:g}'
        )
        while self.play_once() and self._options.loop:
            pass
        timeouts = (
            f', {self.lockstep_timeouts} lockstep timeouts' if self._options.lockstep else ''
        )
        self.get_logger().info(f'published {self.published} messages{timeouts}')
        playback.sleep_until(time.monotonic_ns() + round(self._options.linger * 1e9))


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
