"""``replay FILE.mcap [options] [--ros-args ...]``: publish a recording with its original timing.

Each recorded topic gets a publisher of its type with the first recorded offered QoS profile;
messages are published as recorded (raw CDR) at ``log_time`` spacing divided by ``--rate``.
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
        wall0_ns = time.monotonic_ns()
        last_clock = None
        topics = list(self.publishers_by_topic)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # recovery was logged at start
            for record in read_recording(args.recording, topics=topics or None):
                if record.log_time_ns < start_ns or record.topic not in self.publishers_by_topic:
                    continue
                due = wall0_ns + round((record.log_time_ns - start_ns) / args.rate)
                if not args.lockstep and not self._sleep_until(due):
                    return False
                if self.clock_pub is not None and record.log_time_ns != last_clock:
                    self.clock_pub.publish(clock_msg(record.log_time_ns))
                    last_clock = record.log_time_ns
                pub = self.publishers_by_topic[record.topic]
                pub.publish(record.data)
                self.published += 1
                lockstep = args.lockstep and record.type_name == _STATE_TYPE
                if lockstep and record.topic.endswith('/joint_states'):
                    if not self._await_answer(pub, record):
                        return False
        return True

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
