"""rclpy-compatible ``Node`` over Cyclone DDS: publishers, subscriptions, timers, parameters.

ROS conventions as rmw_cyclonedds: a ROS topic ``/arm/joint_states`` is the DDS topic
``rt/arm/joint_states`` with type ``sensor_msgs::msg::dds_::JointState_``; QoS maps as in
:mod:`.qos`. Names are expanded and remapped by :mod:`.arguments` (``--ros-args -r``, ``__node``,
``__ns``); parameter overrides come from ``-p`` / ``--params-file``. With parameter
``use_sim_time`` true, the node's ROS clock follows ``/clock`` and its timers run on that time.

Graph citizenship as rclpy on rmw_cyclonedds: the node and the GIDs of its readers and writers
are announced on ``ros_discovery_info`` (:mod:`.graph`), so ``ros2 node list`` / ``ros2 node
info`` show it, and it serves rclpy's six parameter services (:mod:`.parameter_service`) unless
``start_parameter_services=False``, so ``ros2 param list/get/describe/set`` work, and
``~/get_type_description`` for the message types of its topics (:mod:`.type_description`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
import dataclasses
from typing import Any

from cyclonedds._clayer import ddspy_take, ddspy_write
from cyclonedds.core import DDSException, InstanceState, ReadCondition, SampleState, ViewState
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration as dds_duration

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds import arguments, interfaces
from collidability_ros.runtime.dds import logging as ros_logging
from collidability_ros.runtime.dds.clock import ClockType, Duration, ROSClock, Time
from collidability_ros.runtime.dds.context import Context, get_default_context
from collidability_ros.runtime.dds.graph import entity_gid
from collidability_ros.runtime.dds.parameters import (
    Parameter,
    ParameterDescriptor,
    ParameterNotDeclaredException,
    ParameterStore,
    SetParametersResult,
)
from collidability_ros.runtime.dds.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    as_profile,
    qos_profile_clock,
    qos_profile_parameter_events,
    qos_profile_services_default,
    to_dds_qos,
)
from collidability_ros.runtime.dds.services import Service

__all__ = [
    'Node',
    'Publisher',
    'Subscription',
    'Service',
    'Timer',
    'ROS_TOPIC_PREFIX',
    'dds_topic_name',
]

ROS_TOPIC_PREFIX = 'rt'
_ANY = SampleState.Any | ViewState.Any | InstanceState.Any
_TAKE_MAX = 256
#: rclpy's default timeout of ``wait_for_all_acked``: negative, wait forever.
_FOREVER = Duration(seconds=-1)
#: ``rcl_qos_profile_rosout_default`` (``rcl/include/rcl/logging_rosout.h``): keep last 1000,
#: reliable, transient local, lifespan 10 s.
ROSOUT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    lifespan=Duration(seconds=10),
)
#: rclpy's ``type_description_service.START_TYPE_DESCRIPTION_SERVICE_PARAM``.
START_TYPE_DESCRIPTION_SERVICE_PARAM = 'start_type_description_service'


def dds_topic_name(fq_name: str) -> str:
    """DDS topic of a fully qualified ROS topic: ``'/arm/js'`` -> ``'rt/arm/js'``."""
    return ROS_TOPIC_PREFIX + fq_name


def _pad(data: bytes) -> bytes:
    """Pad a CDR payload to a multiple of 4 bytes, noting the padding in the header options."""
    pad = -len(data) % 4
    if not pad:
        return data
    return data[:3] + bytes([pad]) + data[4:] + bytes(pad)


class Publisher:
    """Writes messages of one type to one topic (``rclpy.publisher.Publisher`` subset)."""

    def __init__(self, node: Node, msg_type: type, topic: str, writer: DataWriter, qos):
        self.msg_type = msg_type
        self.topic_name = topic
        self.qos_profile = qos
        self._node = node
        self._writer = writer
        self._ref = writer._ref
        self._serialize = interfaces.serializer(msg_type)

    @property
    def topic(self) -> str:
        """Fully qualified ROS topic name."""
        return self.topic_name

    def publish(self, msg: Any) -> None:
        """Publish a message instance, or already serialized CDR bytes (as rclpy allows)."""
        raw = isinstance(msg, (bytes, bytearray, memoryview))
        if not raw and type(msg) is not self.msg_type:
            raise TypeError(f'expected {self.msg_type.__ros_type__}, got {type(msg).__name__}')
        context = self._node._context
        if context.intra_process and self._hand_over(context, msg, raw):
            return
        data = bytes(msg) if raw else self._serialize(msg)
        ret = ddspy_write(self._ref, _pad(data))
        if ret < 0:
            raise RuntimeError(f'DDS write failed on {self.topic_name} (code {ret})')

    def _hand_over(self, context, msg: Any, raw: bool) -> bool:
        """Intra-process: queue ``msg`` at this context's subscriptions of the topic.

        True if no other DDS reader is matched (the write can be skipped: nobody else reads).
        """
        subs = context.intra_subscriptions.get(self.topic_name)
        if subs:
            if raw:
                msg = interfaces.deserialize_message(bytes(msg), self.msg_type)
            for sub in subs:
                if sub.msg_type is self.msg_type:
                    sub._intra.append(msg)
        # intra readers ignore this participant: only other readers are counted
        return self._writer.get_publication_matched_status().current_count == 0

    @property
    def dds_topic_name(self) -> str:
        """DDS topic name, e.g. ``'rt/arm/joint_states'``."""
        return dds_topic_name(self.topic_name)

    def get_subscription_count(self) -> int:
        """Number of matched DDS readers."""
        return len(self._writer.get_matched_subscriptions())

    def wait_for_all_acked(self, timeout: Duration = _FOREVER) -> bool:
        """Wait until every matched reliable reader acknowledged what was written.

        As rclpy's ``Publisher.wait_for_all_acked``: a negative ``timeout`` waits forever, 0
        only checks; True if all was acknowledged (always, without reliable readers).
        rmw_cyclonedds_cpp answers it with ``dds_wait_for_acks`` (rmw_node.cpp,
        ``rmw_publisher_wait_for_all_acked``), as here.
        """
        ns = timeout.nanoseconds if timeout.nanoseconds >= 0 else dds_duration(infinite=True)
        # DataWriter.wait_for_acks of cyclonedds 11.0.1 raises AttributeError on a timeout (it
        # reads the code from the builtin Exception): its C call is used, with its return codes.
        ret = self._writer._wait_for_acks(self._ref, ns)
        if ret == 0:
            return True
        if ret == DDSException.DDS_RETCODE_TIMEOUT:
            return False
        # rclpy raises RCLError, a RuntimeError
        raise RuntimeError(f'wait for acknowledgements on {self.topic_name}: DDS error {ret}')

    def destroy(self) -> None:
        """Remove the publisher from its node."""
        self._node.destroy_publisher(self)


class Subscription:
    """Calls ``callback(msg)`` (or ``callback(bytes)`` if ``raw``) for each received sample."""

    def __init__(self, node, msg_type, topic, reader, callback, qos, raw):
        self.msg_type = msg_type
        self.topic_name = topic
        self.qos_profile = qos
        self.callback = callback
        self.raw = raw
        self._node = node
        self._reader = reader
        self._ref = reader._ref
        self.read_condition = ReadCondition(reader, _ANY)
        self._deserialize = interfaces.deserializer(msg_type)
        #: Intra-process: message objects handed over by publishers of the same context.
        self._intra: deque | None = None

    @property
    def topic(self) -> str:
        """Fully qualified ROS topic name."""
        return self.topic_name

    @property
    def dds_topic_name(self) -> str:
        """DDS topic name, e.g. ``'rt/arm/joint_states'``."""
        return dds_topic_name(self.topic_name)

    def get_publisher_count(self) -> int:
        """Number of matched DDS writers."""
        return len(self._reader.get_matched_publications())

    @property
    def _intra_pending(self) -> bool:
        """True if intra-process messages wait for dispatch."""
        return bool(self._intra)

    def _take_and_dispatch(self) -> int:
        handed = len(self._intra) if self._intra else 0
        for _ in range(handed):  # in publish order; what a callback publishes waits a round
            self.callback(self._intra.popleft())
        samples = ddspy_take(self._ref, _ANY, _TAKE_MAX)
        if isinstance(samples, int):
            raise RuntimeError(f'DDS take failed on {self.topic_name} (code {samples})')
        for data, info in samples:
            if not info.valid_data:
                continue
            if self.raw:
                self.callback(data)
            elif data[1] == 1:
                self.callback(self._deserialize(data, 4)[0])
            else:
                self.callback(interfaces.deserialize_message(data, self.msg_type))
        return handed + len(samples)

    def destroy(self) -> None:
        """Remove the subscription from its node."""
        self._node.destroy_subscription(self)


class Timer:
    """Calls ``callback()`` every ``period`` on the node's clock, drift-free (rcl semantics).

    Deadlines advance by whole periods (``next += period``); missed periods are skipped, not
    replayed. On ROS time with ``use_sim_time``, the period is measured in simulated time.
    """

    def __init__(self, callback: Callable[[], Any], period_ns: int, clock: ROSClock):
        if period_ns <= 0:
            raise ConfigError('timer_period_sec', period_ns / 1e9, '> 0')
        self.callback = callback
        self._period = int(period_ns)
        self._clock = clock
        self._canceled = False
        self._last_ns = clock.now_ns()
        self._next_ns = self._last_ns + self._period

    @property
    def uses_sim_time(self) -> bool:
        """True if the deadline is in simulated time."""
        return self._clock.ros_time_is_active

    @property
    def timer_period_ns(self) -> int:
        """Period [ns]."""
        return self._period

    @property
    def clock(self) -> ROSClock:
        """The clock the timer runs on."""
        return self._clock

    def _fire_if_due(self) -> None:
        if self._canceled:
            return
        now = self._clock.now_ns()
        if now < self._last_ns:  # time jumped back (sim time reset): restart the period
            self._last_ns, self._next_ns = now, now + self._period
            return
        if now < self._next_ns:
            return
        nxt = self._next_ns + self._period
        if nxt <= now:
            nxt += ((now - nxt) // self._period + 1) * self._period
        self._next_ns, self._last_ns = nxt, now
        self.callback()

    def is_ready(self) -> bool:
        """True if the deadline has passed."""
        return not self._canceled and self._clock.now_ns() >= self._next_ns

    def cancel(self) -> None:
        """Stop firing until :meth:`reset`."""
        self._canceled = True

    def is_canceled(self) -> bool:
        """True after :meth:`cancel`."""
        return self._canceled

    def reset(self) -> None:
        """Restart the period from now (and un-cancel)."""
        self._canceled = False
        self._last_ns = self._clock.now_ns()
        self._next_ns = self._last_ns + self._period

    def time_since_last_call(self) -> int:
        """[ns] since the last call (or creation)."""
        return self._clock.now_ns() - self._last_ns

    def time_until_next_call(self) -> int | None:
        """[ns] until the next deadline, None if canceled."""
        return None if self._canceled else self._next_ns - self._clock.now_ns()

    def destroy(self) -> None:
        """Cancel for good."""
        self._canceled = True


def _delete_entity(entity) -> None:
    """Delete a cyclonedds entity now (cyclonedds only offers deletion on garbage collection)."""
    entity.__del__()


def _merge_args(global_args, local_args):
    if global_args is None:
        return local_args
    if local_args is None:
        return global_args
    return dataclasses.replace(
        global_args,
        remap_rules=local_args.remap_rules + global_args.remap_rules,
        parameters=global_args.parameters + local_args.parameters,
    )


class Node:
    """A ROS node (``rclpy.node.Node`` subset); see the module docstring."""

    def __init__(
        self,
        node_name: str,
        *,
        context: Context | None = None,
        cli_args: list[str] | None = None,
        namespace: str | None = None,
        use_global_arguments: bool = True,
        enable_rosout: bool = True,
        start_parameter_services: bool = True,
        parameter_overrides: list | None = None,
        allow_undeclared_parameters: bool = False,
        automatically_declare_parameters_from_overrides: bool = False,
    ):
        self._context = context or get_default_context()
        if not self._context.ok():
            raise RuntimeError('rclpy.init() has not been called or the context is shut down')
        local = arguments.parse_ros_args(['--ros-args', *cli_args]) if cli_args else None
        self._args = _merge_args(self._context.args if use_global_arguments else None, local)
        if self._args is None:
            self._args = arguments.parse_ros_args([])
        ident = arguments.resolve_node_identity(self._args, node_name, namespace or '')
        self._name, self._namespace = ident.name, ident.namespace
        self._fqn = ident.fully_qualified_name
        self._participant = self._context.participant
        self._graph = self._context.graph
        self._graph.add_node(id(self), self._namespace, self._name)
        self.publishers: list[Publisher] = []
        self.subscriptions: list[Subscription] = []
        self.services: list[Service] = []
        self.timers: list[Timer] = []
        self.executor = None
        self.generation = 0  # counts changes of subscriptions and timers (executors cache them)
        self._topics: dict[tuple[str, type], Topic] = {}
        self._logger = ros_logging.get_logger(self._fqn.lstrip('/').replace('/', '.'))
        self._clock = ROSClock()
        self._clock_sub: Subscription | None = None
        overrides: dict[str, Any] = dict(
            arguments.resolve_parameter_overrides(self._args, self._fqn)
        )
        for p in parameter_overrides or []:
            overrides[p.name] = p
        self._params = ParameterStore(
            overrides, allow_undeclared_parameters=allow_undeclared_parameters
        )
        # rcl_node_init: the node's /rosout writer (rcl_logging_rosout_init_publisher_for_node,
        # QoS rcl_qos_profile_rosout_default); rclpy's Node: the /parameter_events writer before
        # the first parameter is declared.
        self._rosout_pub = None
        if enable_rosout:
            self._rosout_pub = self.create_publisher(
                interfaces.get_message('rcl_interfaces/msg/Log'), '/rosout', ROSOUT_QOS
            )
            ros_logging.add_rosout_sink(self._logger.name, self._publish_log)
        self._parameter_event_pub = self.create_publisher(
            interfaces.get_message('rcl_interfaces/msg/ParameterEvent'),
            '/parameter_events',
            qos_profile_parameter_events,
        )
        self._params.on_event = self._publish_parameter_event
        self.declare_parameter('use_sim_time', False)
        if automatically_declare_parameters_from_overrides:
            for name, ov in self._params.undeclared_overrides().items():
                self.declare_parameter(name, ov.value)
        if start_parameter_services:
            from collidability_ros.runtime.dds.parameter_service import ParameterService

            self._parameter_service = ParameterService(self)
        # rclpy/type_description_service.py (Jazzy): a read-only bool, default true, that
        # starts ~/get_type_description; declared by every node, so a dump lists it
        if not self.has_parameter(START_TYPE_DESCRIPTION_SERVICE_PARAM):
            self.declare_parameter(
                START_TYPE_DESCRIPTION_SERVICE_PARAM,
                True,
                ParameterDescriptor(
                    name=START_TYPE_DESCRIPTION_SERVICE_PARAM,
                    type=Parameter.Type.BOOL.value,
                    description='If enabled, start the ~/get_type_description service.',
                    read_only=True,
                ),
            )
        self._type_description_service = None
        if self.get_parameter(START_TYPE_DESCRIPTION_SERVICE_PARAM).value is True:
            from collidability_ros.runtime.dds.type_description import TypeDescriptionService

            self._type_description_service = TypeDescriptionService(self)

    # -- identity -------------------------------------------------------------------------------

    def get_name(self) -> str:
        """Node name (after ``__node`` remapping)."""
        return self._name

    def get_namespace(self) -> str:
        """Namespace (after ``__ns`` remapping), e.g. ``'/'`` or ``'/arm'``."""
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        """``namespace/name``, e.g. ``'/arm/controller'``."""
        return self._fqn

    def get_logger(self):
        """The node's logger (name ``ns.node``)."""
        return self._logger

    def get_clock(self) -> ROSClock:
        """The node's ROS clock (follows ``/clock`` when ``use_sim_time`` is true)."""
        return self._clock

    @property
    def context(self) -> Context:
        """The node's context."""
        return self._context

    def resolve_topic_name(self, topic: str, *, only_expand: bool = False) -> str:
        """Expand and remap a topic name for this node (as rcl)."""
        return arguments.resolve_topic_name(
            self._args, topic, self._name, self._namespace, only_expand=only_expand
        )

    # -- entities -------------------------------------------------------------------------------

    def _topic(self, fq_name: str, msg_type: type) -> Topic:
        key = (fq_name, msg_type)
        if key not in self._topics:
            interfaces.ros_type_of(msg_type)
            self._topics[key] = Topic(self._participant, dds_topic_name(fq_name), msg_type)
        return self._topics[key]

    @staticmethod
    def _user_data(msg_type: type) -> bytes:
        return f'typehash={interfaces.type_hash(msg_type.__ros_type__)};'.encode()

    def create_publisher(
        self, msg_type: type, topic: str, qos_profile: QoSProfile | int, **kwargs
    ) -> Publisher:
        """Publisher of ``msg_type`` on ``topic`` (relative, absolute or ``~/``)."""
        qos = as_profile(qos_profile)
        fq_name = self.resolve_topic_name(topic)
        writer = DataWriter(
            self._participant,
            self._topic(fq_name, msg_type),
            to_dds_qos(qos, self._user_data(msg_type)),
        )
        pub = Publisher(self, msg_type, fq_name, writer, qos)
        self.publishers.append(pub)
        self._graph.add_endpoints(id(self), writers=(entity_gid(writer),))
        return pub

    def create_subscription(
        self,
        msg_type: type,
        topic: str,
        callback: Callable[[Any], Any],
        qos_profile: QoSProfile | int,
        *,
        raw: bool = False,
        **kwargs,
    ) -> Subscription:
        """Subscription calling ``callback(msg)`` in the spin thread (``raw``: CDR bytes)."""
        qos = as_profile(qos_profile)
        fq_name = self.resolve_topic_name(topic)
        dds_qos = to_dds_qos(qos, self._user_data(msg_type))
        intra = self._context.intra_process and not raw
        if intra:  # this participant's writers hand their messages over instead
            dds_qos = dds_qos + Qos(Policy.IgnoreLocal.Participant)
        reader = DataReader(self._participant, self._topic(fq_name, msg_type), dds_qos)
        sub = Subscription(self, msg_type, fq_name, reader, callback, qos, raw)
        if intra:
            keep_all = qos.history == HistoryPolicy.KEEP_ALL
            sub._intra = deque(maxlen=None if keep_all else max(1, qos.depth))
            self._context.intra_subscriptions.setdefault(fq_name, []).append(sub)
        self.subscriptions.append(sub)
        self._graph.add_endpoints(id(self), readers=(entity_gid(reader),))
        self.generation += 1
        self._context.wake()
        return sub

    def create_service(
        self,
        srv_type,
        srv_name: str,
        callback: Callable[[Any, Any], Any],
        *,
        qos_profile: QoSProfile = qos_profile_services_default,
        **kwargs,
    ) -> Service:
        """Service server calling ``callback(request, response) -> response`` in the spin thread.

        ``srv_type`` is a :class:`~.interfaces.ServiceTypes` (:func:`.interfaces.get_service`).
        """
        fq_name = self.resolve_topic_name(srv_name)
        service = Service(self, srv_type, fq_name, callback, as_profile(qos_profile))
        self.services.append(service)
        self._graph.add_endpoints(
            id(self), readers=(entity_gid(service.reader),), writers=(entity_gid(service.writer),)
        )
        self.generation += 1
        self._context.wake()
        return service

    def create_timer(self, timer_period_sec: float, callback: Callable[[], Any], **kwargs):
        """Timer calling ``callback()`` every ``timer_period_sec`` [s] on the node's clock."""
        timer = Timer(callback, int(round(timer_period_sec * 1e9)), self._clock)
        self.timers.append(timer)
        self.generation += 1
        self._context.wake()
        return timer

    def create_rate(self, *args, **kwargs):
        """Not supported by this runtime (rclpy Rate needs a second spinning thread)."""
        raise NotImplementedError('create_rate is not supported by the DDS runtime')

    def destroy_publisher(self, publisher: Publisher) -> bool:
        """Delete a publisher's DDS writer."""
        if publisher not in self.publishers:
            return False
        self.publishers.remove(publisher)
        self._graph.remove_endpoints(id(self), writers=(entity_gid(publisher._writer),))
        _delete_entity(publisher._writer)
        return True

    def destroy_subscription(self, subscription: Subscription) -> bool:
        """Delete a subscription's DDS reader."""
        if subscription not in self.subscriptions:
            return False
        self.subscriptions.remove(subscription)
        intra = self._context.intra_subscriptions.get(subscription.topic_name, [])
        if subscription in intra:
            intra.remove(subscription)
        self._graph.remove_endpoints(id(self), readers=(entity_gid(subscription._reader),))
        self.generation += 1
        if self.executor is not None:
            self.executor._detach(subscription)
        _delete_entity(subscription.read_condition)
        _delete_entity(subscription._reader)
        self._context.wake()
        return True

    def destroy_service(self, service: Service) -> bool:
        """Delete a service's DDS reader and writer."""
        if service not in self.services:
            return False
        self.services.remove(service)
        self._graph.remove_endpoints(
            id(self), readers=(entity_gid(service.reader),), writers=(entity_gid(service.writer),)
        )
        self.generation += 1
        if self.executor is not None:
            self.executor._detach(service)
        _delete_entity(service.read_condition)
        _delete_entity(service.reader)
        _delete_entity(service.writer)
        self._context.wake()
        return True

    def destroy_timer(self, timer: Timer) -> bool:
        """Stop and forget a timer."""
        if timer not in self.timers:
            return False
        timer.destroy()
        self.timers.remove(timer)
        self.generation += 1
        return True

    def _publish_log(
        self, stamp_ns: int, level: int, name: str, msg: str, file: str, function: str, line: int
    ) -> None:
        """One ``rcl_interfaces/msg/Log`` on /rosout (rcl_logging_rosout_output_handler)."""
        pub = self._rosout_pub
        if pub is None:
            return
        log = interfaces.get_message('rcl_interfaces/msg/Log')
        stamp = Time(nanoseconds=stamp_ns).to_msg()
        pub.publish(
            log(
                stamp=stamp,
                level=level,
                name=name,
                msg=msg,
                file=file,
                function=function,
                line=line,
            )
        )

    def _publish_parameter_event(self, new: list, changed: list, deleted: list) -> None:
        """One ``rcl_interfaces/msg/ParameterEvent`` (rclpy ``Node._set_parameters``)."""
        from collidability_ros.runtime.dds.parameter_service import value_to_msg

        param = interfaces.get_message('rcl_interfaces/msg/Parameter')

        def msgs(parameters: list) -> list:
            return [param(name=p.name, value=value_to_msg(p)) for p in parameters]

        event = interfaces.get_message('rcl_interfaces/msg/ParameterEvent')(
            stamp=self._clock.now().to_msg(),
            node=self._fqn,
            new_parameters=msgs(new),
            changed_parameters=msgs(changed),
            deleted_parameters=msgs(deleted),
        )
        try:
            self._parameter_event_pub.publish(event)
        except DDSException as err:
            self._logger.warning(f'/parameter_events: {err}')

    def destroy_node(self) -> None:
        """Delete all entities of the node."""
        if self._rosout_pub is not None:
            ros_logging.remove_rosout_sink(self._logger.name, self._publish_log)
            self._rosout_pub = None
        for pub in list(self.publishers):
            self.destroy_publisher(pub)
        for sub in list(self.subscriptions):
            self.destroy_subscription(sub)
        for service in list(self.services):
            self.destroy_service(service)
        self._graph.remove_node(id(self))
        for timer in list(self.timers):
            self.destroy_timer(timer)
        if self.executor is not None:
            self.executor.remove_node(self)
        self._context.wake()

    # -- parameters (semantics: :class:`.parameters.ParameterStore`) ----------------------------

    def declare_parameter(
        self,
        name: str,
        value: Any = None,
        descriptor: ParameterDescriptor | None = None,
        ignore_override: bool = False,
    ) -> Parameter:
        """Declare a parameter; an override from the command line wins unless ignored."""
        param = self._params.declare(name, value, descriptor, ignore_override)
        self._on_parameter(param)
        return param

    def declare_parameters(
        self, namespace: str, parameters: list[tuple], ignore_override: bool = False
    ) -> list[Parameter]:
        """Declare ``(name[, value[, descriptor]])`` tuples under ``namespace.``."""
        out = self._params.declare_parameters(namespace, parameters, ignore_override)
        for param in out:
            self._on_parameter(param)
        return out

    def undeclare_parameter(self, name: str) -> None:
        """Undeclare a (not read-only) parameter."""
        self._params.undeclare(name)

    def has_parameter(self, name: str) -> bool:
        """True if declared."""
        return self._params.has(name)

    def get_parameter(self, name: str) -> Parameter:
        """The declared parameter (raises ParameterNotDeclaredException otherwise)."""
        return self._params.get(name)

    def get_parameters(self, names: list[str]) -> list[Parameter]:
        """Several parameters."""
        return [self._params.get(n) for n in names]

    def get_parameter_or(self, name: str, alternative_value: Parameter | None = None):
        """The parameter, or ``alternative_value`` if undeclared or unset."""
        return self._params.get_or(name, alternative_value)

    def get_parameters_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        """Parameters under ``prefix.`` keyed by the rest of their name."""
        return self._params.get_by_prefix(prefix)

    def get_parameter_type(self, name: str) -> int:
        """``Parameter.Type`` value of a parameter (NOT_SET if undeclared ones are allowed)."""
        if self._params.has(name):
            return self._params.get_or(name).type_.value
        if self._params._allow_undeclared:
            return Parameter.Type.NOT_SET.value
        raise ParameterNotDeclaredException(name)

    def get_parameter_types(self, names: list[str]) -> list[int]:
        """Type values of several parameters."""
        return [self.get_parameter_type(n) for n in names]

    def list_parameters(self, prefixes: list[str], depth: int):
        """``rcl_interfaces/msg/ListParametersResult`` of the declared names (rclpy rules)."""
        from collidability_ros.runtime.dds.parameter_service import list_parameters

        result = interfaces.get_message('rcl_interfaces/msg/ListParametersResult')()
        result.names, result.prefixes = list_parameters(self._params.names(), prefixes, depth)
        return result

    def describe_parameter(self, name: str) -> ParameterDescriptor:
        """Descriptor of a declared parameter."""
        return self._params.describe(name)

    def describe_parameters(self, names: list[str]) -> list[ParameterDescriptor]:
        """Descriptors of several parameters."""
        return [self._params.describe(n) for n in names]

    def add_on_set_parameters_callback(self, callback: Callable[[list], SetParametersResult]):
        """Register ``callback(params) -> SetParametersResult`` run before values change."""
        self._params.add_on_set_parameters_callback(callback)

    def remove_on_set_parameters_callback(self, callback) -> None:
        """Unregister a callback added with :meth:`add_on_set_parameters_callback`."""
        self._params.remove_on_set_parameters_callback(callback)

    def set_parameters(self, parameter_list: list[Parameter]) -> list[SetParametersResult]:
        """Set parameters one by one; each result says whether it was accepted."""
        results = self._params.set(parameter_list)
        for param, result in zip(parameter_list, results, strict=True):
            if result.successful:
                self._on_parameter(param)
        return results

    def set_parameters_atomically(self, parameter_list: list[Parameter]) -> SetParametersResult:
        """Set all or none."""
        result = self._params.set_atomically(parameter_list)
        if result.successful:
            for param in parameter_list:
                self._on_parameter(param)
        return result

    def _on_parameter(self, param: Parameter) -> None:
        if param.name == 'use_sim_time':
            self._set_use_sim_time(bool(param.value))

    # -- simulated time -------------------------------------------------------------------------

    def _set_use_sim_time(self, enabled: bool) -> None:
        if enabled == self._clock.ros_time_is_active:
            return
        if enabled and self._clock_sub is None:
            clock_type = interfaces.get_message('rosgraph_msgs/msg/Clock')
            clock = self._clock

            # A closure, not a method: a node subclass may define a method of any name
            # (rclpy keeps this in its TimeSource, outside the Node namespace).
            def follow_clock(msg) -> None:
                clock.set_ros_time_override(Time.from_msg(msg.clock))

            self._clock_sub = self.create_subscription(
                clock_type, '/clock', follow_clock, qos_profile_clock
            )
        self._clock.set_ros_time_override(Time(clock_type=ClockType.ROS_TIME))
        self._clock._set_ros_time_is_active(enabled)
        for timer in self.timers:
            timer.reset()

    def __repr__(self):
        return f'Node({self._fqn!r})'
