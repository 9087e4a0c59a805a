"""ROS facade: the product's nodes import ROS through this module only.

``COLLIDABILITY_RUNTIME=rclpy|dds`` forces a runtime; by default rclpy is used if it imports,
else the standalone Cyclone DDS runtime (:mod:`collidability_ros.runtime.dds`), which follows
ROS 2 wire conventions (``rt/`` topics, ``pkg::msg::dds_::T_`` types, XCDR1, ROS_DOMAIN_ID) and
its graph conventions: discovery from ``ROS_AUTOMATIC_DISCOVERY_RANGE`` / ``ROS_STATIC_PEERS`` as
rmw_cyclonedds configures it, ``ros_discovery_info``, parameter and type description services.

Typical use::

    from collidability_ros.runtime import ExternalShutdownException, Node, rclpy
    from collidability_ros.runtime.msgs import JointState

Also: :func:`serialize_message` / :func:`deserialize_message` (CDR with the 4-byte
encapsulation header, both runtimes), :func:`create_raw_subscription` (CDR bytes plus receive
time, for the recorder), :func:`get_message_class` (class from ``'pkg/msg/Type'``) and
:func:`ros_type_name`.
"""

from __future__ import annotations

from collections.abc import Callable
import importlib
import os
from typing import Any

from collidability_ros.core.exceptions import ConfigError

__all__ = [
    'RUNTIME',
    'rclpy',
    'Node',
    'QoSProfile',
    'ReliabilityPolicy',
    'DurabilityPolicy',
    'HistoryPolicy',
    'LivelinessPolicy',
    'qos_profile_sensor_data',
    'qos_profile_system_default',
    'Time',
    'Duration',
    'Clock',
    'ClockType',
    'Parameter',
    'ParameterDescriptor',
    'FloatingPointRange',
    'IntegerRange',
    'SetParametersResult',
    'SingleThreadedExecutor',
    'ExternalShutdownException',
    'serialize_message',
    'deserialize_message',
    'get_message_class',
    'ros_type_name',
    'create_raw_subscription',
]


def _choose() -> str:
    wanted = os.environ.get('COLLIDABILITY_RUNTIME', '').strip().lower()
    if wanted not in ('', 'rclpy', 'dds'):
        raise ConfigError('COLLIDABILITY_RUNTIME', wanted, "'rclpy', 'dds' or unset")
    if wanted:
        return wanted
    try:
        importlib.import_module('rclpy')
    except ImportError:
        return 'dds'
    return 'rclpy'


#: The runtime in use: ``'rclpy'`` or ``'dds'``.
RUNTIME = _choose()

if RUNTIME == 'rclpy':
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
        qos_profile_sensor_data,
        qos_profile_system_default,
    )
    from rclpy.serialization import deserialize_message, serialize_message
    from rclpy.time import Time

    def get_message_class(ros_type: str) -> type:
        """Message class from ``'pkg/msg/Type'`` (rosidl_runtime_py)."""
        from rosidl_runtime_py.utilities import get_message

        return get_message(ros_type)

    def ros_type_name(msg_type: Any) -> str:
        """``'pkg/msg/Type'`` of a message class or instance."""
        cls = msg_type if isinstance(msg_type, type) else type(msg_type)
        return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'

else:
    from collidability_ros.runtime.dds import rclpy
    from collidability_ros.runtime.dds.clock import Clock, ClockType, Duration, Time
    from collidability_ros.runtime.dds.executor import (
        ExternalShutdownException,
        SingleThreadedExecutor,
    )
    from collidability_ros.runtime.dds.interfaces import (
        deserialize_message,
        serialize_message,
    )
    from collidability_ros.runtime.dds.interfaces import get_message as get_message_class
    from collidability_ros.runtime.dds.interfaces import ros_type_of as ros_type_name
    from collidability_ros.runtime.dds.node import Node
    from collidability_ros.runtime.dds.parameters import (
        FloatingPointRange,
        IntegerRange,
        Parameter,
        ParameterDescriptor,
        SetParametersResult,
    )
    from collidability_ros.runtime.dds.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
        qos_profile_sensor_data,
        qos_profile_system_default,
    )


def create_raw_subscription(
    node: Any,
    msg_type: type,
    topic: str,
    callback: Callable[[bytes, int], Any],
    qos_profile: Any,
) -> Any:
    """Subscribe to raw CDR: ``callback(data, receive_time_ns)`` with the node clock's time."""
    clock = node.get_clock()

    def _on_raw(data: bytes) -> None:
        callback(bytes(data), clock.now().nanoseconds)

    return node.create_subscription(msg_type, topic, _on_raw, qos_profile, raw=True)
