"""``recorder``: records topics (raw CDR) into one rosbag2-compatible MCAP file.

Parameters: ``output_path`` (required; never overwritten), ``topics`` (``name`` of a system
topic, or ``name:pkg/msg/Type``; default every system topic, ``/clock`` included),
``scenario_file`` (the run's parameter file, stored in the ``collidability_ros`` metadata for
the report) and ``scenario_overrides`` (the ``-p`` overrides the nodes ran with, as
``node.name:=value`` items like ``collidability_sim -p``), ``queue_depth``, ``compression``,
``chunk_size_bytes``, ``flush_interval_s``, ``fsync``, ``batch_period_s``. log_time = receive
time on the node clock (simulated with ``use_sim_time``), publish_time = header stamp when the
message has one. On the DDS runtime messages are taken in batches every ``batch_period_s``
(for CPU), which is then the resolution of log_time. SIGINT/SIGTERM finish the file (summary,
indexes) and exit 0; a SIGKILL loses at most ``flush_interval_s`` of data.
"""

from __future__ import annotations

import signal
import sys
import time

from collidability_ros.core.exceptions import CollidabilityError, ConfigError
from collidability_ros.nodes.common import SIGNAL_POLL_S, init
from collidability_ros.recording import McapWriter, QosProfile
from collidability_ros.recording.system import (
    DEFAULT_TOPICS,
    SCENARIO_METADATA,
    parse_topic_spec,
    scenario_metadata,
)
from collidability_ros.recording.wire import header_stamp_ns
from collidability_ros.runtime import (
    RUNTIME,
    ExternalShutdownException,
    Node,
    ParameterDescriptor,
    QoSProfile,
    ReliabilityPolicy,
    SingleThreadedExecutor,
    create_raw_subscription,
    get_message_class,
    rclpy,
)

__all__ = ['Recorder', 'main']

#: Most ``spin_once`` rounds that take what arrived before the signal (rclpy: one each).
_DRAIN_ROUNDS = 100_000

_PARAMS = (
    ('output_path', '', 'Output .mcap file (required; must not exist).'),
    ('topics', list(DEFAULT_TOPICS), "Topics: 'name' (system topic) or 'name:pkg/msg/Type'."),
    ('scenario_file', '', 'Parameter file of the run, stored in the recording (optional).'),
    (
        'scenario_overrides',
        [''],
        "Overrides the nodes ran with on top of scenario_file: 'node.name:=value' items.",
    ),
    ('queue_depth', 1000, 'Subscription history depth per topic [messages].'),
    ('compression', 'zstd', "Chunk compression: 'zstd', 'lz4' or 'none'."),
    ('chunk_size_bytes', 1024 * 1024, 'Close a chunk above this uncompressed size [bytes].'),
    ('flush_interval_s', 0.5, 'Flush at least this often [s]: the SIGKILL loss bound.'),
    ('fsync', False, 'fsync at each flush (survive OS crashes, not only a killed recorder).'),
    ('batch_period_s', 0.005, 'Take arrived messages at most this often [s] (0: on arrival).'),
)


def _checked_metadata(scenario_file: str, overrides: list[str]) -> dict[str, str]:
    """The scenario metadata, once the file with its overrides has loaded (fail early)."""
    from collidability_ros.core.config.scenario import load_scenario, parse_overrides

    values = parse_overrides(overrides)
    load_scenario(scenario_file, values)
    return scenario_metadata(scenario_file, source='recorder', overrides=values)


class Recorder(Node):
    """Subscribes raw to each topic and appends what arrives to a :class:`McapWriter`."""

    def __init__(self):
        super().__init__('recorder')
        p = {
            name: self.declare_parameter(
                name, default, ParameterDescriptor(description=text, read_only=True)
            ).value
            for name, default, text in _PARAMS
        }
        if not p['output_path']:
            raise ConfigError('recorder.output_path', '', 'a path of a new .mcap file')
        if p['queue_depth'] < 1:
            raise ConfigError('recorder.queue_depth', p['queue_depth'], 'an integer >= 1')
        if not 0.0 <= p['batch_period_s'] <= 0.1:
            raise ConfigError('recorder.batch_period_s', p['batch_period_s'], '0 to 0.1 [s]')
        self.batch_period_s = p['batch_period_s']
        specs = [parse_topic_spec(t) for t in p['topics']]
        meta = None
        overrides = [item for item in p['scenario_overrides'] if item.strip()]
        if p['scenario_file']:
            meta = _checked_metadata(p['scenario_file'], overrides)
        elif overrides:
            raise ConfigError('recorder.scenario_overrides', overrides, 'a scenario_file too')
        self.writer = McapWriter(
            p['output_path'],
            compression=p['compression'],
            chunk_size=p['chunk_size_bytes'],
            flush_interval_s=p['flush_interval_s'],
            fsync=p['fsync'],
        )
        if meta is not None:
            self.writer.add_metadata(SCENARIO_METADATA, meta)
        for spec in specs:
            topic = self.resolve_topic_name(spec.name)
            self.writer.add_topic(topic, spec.type_name, spec.qos)
            best_effort = spec.qos.reliability == 'best_effort'
            qos = QoSProfile(
                depth=p['queue_depth'],
                reliability=ReliabilityPolicy.BEST_EFFORT
                if best_effort
                else ReliabilityPolicy.RELIABLE,
            )
            callback = self._writer_for(topic, spec.type_name, spec.qos)
            cls = get_message_class(spec.type_name)
            create_raw_subscription(self, cls, topic, callback, qos)
        self.get_logger().info(f'recording {len(specs)} topics to {p["output_path"]}')

    def _writer_for(self, topic: str, type_name: str, qos: QosProfile):
        write = self.writer.write

        def on_message(data: bytes, recv_ns: int) -> None:
            stamp = header_stamp_ns(type_name, data)
            write(topic, type_name, data, recv_ns, stamp if stamp else recv_ns, qos)

        return on_message

    def spin(self) -> None:
        """Spin until SIGINT/SIGTERM, taking what arrived every ``batch_period_s``.

        On the DDS runtime one ``spin_once`` takes every sample that has arrived, so waking up
        once per batch instead of once per message costs far less CPU (messages wait in the
        reader history, ``queue_depth`` deep). rclpy's ``spin_once`` runs a single callback, so
        there (and with ``batch_period_s`` 0) the node spins with a bounded wait
        (``SIGNAL_POLL_S``): an unbounded ``rcl_wait`` kept the recorder from acting on SIGINT
        (issue 20, item 5). Either way the signals only end the loop, and what arrived before
        them is taken before the file is finished.
        """
        # The handlers only append to a list: Event.set() in a handler can deadlock on the
        # Event's own lock when the signal lands while this thread holds it in Event.wait().
        stopped: list[int] = []
        signals = (signal.SIGINT, signal.SIGTERM)
        handlers = {sig: signal.signal(sig, lambda sig, _: stopped.append(sig)) for sig in signals}
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        batched = RUNTIME == 'dds' and self.batch_period_s > 0.0
        try:
            while not stopped and rclpy.ok():
                if batched:
                    executor.spin_once(timeout_sec=0.0)
                    time.sleep(self.batch_period_s)
                else:
                    executor.spin_once(timeout_sec=SIGNAL_POLL_S)
            for _ in range(_DRAIN_ROUNDS):  # what arrived before the signal
                count = self.writer.message_count
                if not rclpy.ok():
                    break
                executor.spin_once(timeout_sec=0.0)
                if self.writer.message_count == count:
                    break
        finally:
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            executor.shutdown()

    def close(self) -> None:
        """Finish the file (idempotent)."""
        if not self.writer.closed:
            self.writer.close()
            self.get_logger().info(
                f'wrote {self.writer.message_count} messages to {self.writer.path}'
            )


def main(args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM; exit 0, or 2 on an invalid parameter."""
    init(args)  # as the other nodes: on rclpy, its handlers off (the context stays up)
    node = None
    try:
        node = Recorder()
        node.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CollidabilityError as err:
        print(f'[FATAL] [recorder]: {err}', file=sys.stderr, flush=True)
        return 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
