"""rclpy-compatible QoS profiles (``rclpy.qos``) and their mapping to Cyclone DDS QoS.

The mapping follows rmw_cyclonedds: reliability, durability, history/depth, deadline, lifespan
and liveliness map one to one; data representation is pinned to XCDR1 (plain CDR) as ROS 2
uses; the endpoint user data carries ``typehash=RIHS01_...;`` as Jazzy announces it.
"""

from __future__ import annotations

from enum import IntEnum

from cyclonedds.qos import Policy, Qos

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.clock import Duration

__all__ = [
    'HistoryPolicy',
    'ReliabilityPolicy',
    'DurabilityPolicy',
    'LivelinessPolicy',
    'QoSProfile',
    'InvalidQoSProfileException',
    'qos_profile_system_default',
    'qos_profile_sensor_data',
    'qos_profile_services_default',
    'qos_profile_parameters',
    'qos_profile_parameter_events',
    'qos_profile_clock',
    'QoSHistoryPolicy',
    'QoSReliabilityPolicy',
    'QoSDurabilityPolicy',
    'QoSLivelinessPolicy',
    'to_dds_qos',
    'as_profile',
]


class HistoryPolicy(IntEnum):
    """History kind (values as rmw/types.h)."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class ReliabilityPolicy(IntEnum):
    """Reliability kind (values as rmw/types.h)."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(IntEnum):
    """Durability kind (values as rmw/types.h)."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class LivelinessPolicy(IntEnum):
    """Liveliness kind (values as rmw/types.h)."""

    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


QoSHistoryPolicy = HistoryPolicy
QoSReliabilityPolicy = ReliabilityPolicy
QoSDurabilityPolicy = DurabilityPolicy
QoSLivelinessPolicy = LivelinessPolicy


class InvalidQoSProfileException(ConfigError):  # noqa: N818 - rclpy name
    """Raised when a QoSProfile is constructed with invalid arguments."""

    def __init__(self, problem: str, value=None):
        super().__init__('qos', value, problem)


_FIELDS = (
    'history',
    'depth',
    'reliability',
    'durability',
    'lifespan',
    'deadline',
    'liveliness',
    'liveliness_lease_duration',
    'avoid_ros_namespace_conventions',
)


class QoSProfile:
    """Quality-of-service settings, as ``rclpy.qos.QoSProfile`` (``history`` and/or ``depth``).

    Durations (``lifespan``, ``deadline``, ``liveliness_lease_duration``) are
    :class:`~collidability_ros.runtime.dds.clock.Duration`; zero means "not set" (infinite).
    """

    __slots__ = tuple('_' + f for f in _FIELDS)

    def __init__(self, **kwargs):
        unknown = set(kwargs) - set(_FIELDS)
        if unknown:
            raise InvalidQoSProfileException(f'unknown QoS settings {sorted(unknown)}', kwargs)
        if 'history' not in kwargs:
            if 'depth' not in kwargs:
                raise InvalidQoSProfileException('History and/or depth settings are required.')
            kwargs['history'] = HistoryPolicy.KEEP_LAST
        history = HistoryPolicy(kwargs['history'])
        if history == HistoryPolicy.KEEP_LAST and 'depth' not in kwargs:
            raise InvalidQoSProfileException('History set to KEEP_LAST without a depth setting.')
        self._history = history
        self._depth = int(kwargs.get('depth', 0))
        self._reliability = ReliabilityPolicy(
            kwargs.get('reliability', ReliabilityPolicy.RELIABLE)
        )
        self._durability = DurabilityPolicy(kwargs.get('durability', DurabilityPolicy.VOLATILE))
        self._lifespan = kwargs.get('lifespan', Duration())
        self._deadline = kwargs.get('deadline', Duration())
        self._liveliness = LivelinessPolicy(
            kwargs.get('liveliness', LivelinessPolicy.SYSTEM_DEFAULT)
        )
        self._liveliness_lease_duration = kwargs.get('liveliness_lease_duration', Duration())
        self._avoid_ros_namespace_conventions = bool(
            kwargs.get('avoid_ros_namespace_conventions', False)
        )

    def __getattr__(self, name):
        if name in _FIELDS:
            return object.__getattribute__(self, '_' + name)
        raise AttributeError(name)

    def __setattr__(self, name, value):
        if name in _FIELDS:
            name = '_' + name
        object.__setattr__(self, name, value)

    def __eq__(self, other):
        if not isinstance(other, QoSProfile):
            return NotImplemented
        return all(getattr(self, f) == getattr(other, f) for f in _FIELDS)

    def __repr__(self):
        fields = ', '.join(f'{f}={getattr(self, f)!r}' for f in _FIELDS[:4])
        return f'QoSProfile({fields})'


qos_profile_system_default = QoSProfile(
    history=HistoryPolicy.SYSTEM_DEFAULT,
    depth=0,
    reliability=ReliabilityPolicy.SYSTEM_DEFAULT,
    durability=DurabilityPolicy.SYSTEM_DEFAULT,
)
qos_profile_sensor_data = QoSProfile(
    depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE
)
qos_profile_services_default = QoSProfile(depth=10)
qos_profile_parameters = QoSProfile(depth=1000)
qos_profile_parameter_events = QoSProfile(depth=1000)
#: QoS of the ``/clock`` subscription of a node with ``use_sim_time`` (as rclpy's TimeSource).
qos_profile_clock = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def as_profile(qos_or_depth: QoSProfile | int) -> QoSProfile:
    """Accept a :class:`QoSProfile` or a history depth (KEEP_LAST, as rclpy does)."""
    if isinstance(qos_or_depth, QoSProfile):
        return qos_or_depth
    if isinstance(qos_or_depth, int) and not isinstance(qos_or_depth, bool):
        if qos_or_depth < 0:
            raise InvalidQoSProfileException('depth must be >= 0', qos_or_depth)
        return QoSProfile(depth=qos_or_depth)
    raise InvalidQoSProfileException('expected a QoSProfile or an int depth', qos_or_depth)


def _ns(duration) -> int:
    return int(getattr(duration, 'nanoseconds', duration))


def to_dds_qos(profile: QoSProfile, user_data: bytes | None = None) -> Qos:
    """Cyclone DDS QoS for ``profile`` (SYSTEM_DEFAULT -> RELIABLE, VOLATILE, KEEP_LAST 1)."""
    policies = []
    if profile.reliability == ReliabilityPolicy.BEST_EFFORT:
        policies.append(Policy.Reliability.BestEffort)
    else:
        policies.append(Policy.Reliability.Reliable(max_blocking_time=100_000_000))
    if profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        policies.append(Policy.Durability.TransientLocal)
    else:
        policies.append(Policy.Durability.Volatile)
    if profile.history == HistoryPolicy.KEEP_ALL:
        policies.append(Policy.History.KeepAll)
    else:
        policies.append(Policy.History.KeepLast(max(1, profile.depth)))
    if _ns(profile.deadline) > 0:
        policies.append(Policy.Deadline(_ns(profile.deadline)))
    if _ns(profile.lifespan) > 0:
        policies.append(Policy.Lifespan(_ns(profile.lifespan)))
    lease = _ns(profile.liveliness_lease_duration)
    if profile.liveliness == LivelinessPolicy.MANUAL_BY_TOPIC:
        policies.append(Policy.Liveliness.ManualByTopic(lease if lease > 0 else 2**63 - 1))
    elif lease > 0:
        policies.append(Policy.Liveliness.Automatic(lease))
    policies.append(Policy.DataRepresentation(use_cdrv0_representation=True))
    if user_data:
        policies.append(Policy.Userdata(user_data))
    return Qos(*policies)
