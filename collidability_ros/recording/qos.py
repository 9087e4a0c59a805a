"""QoS profiles of recorded topics, serialised as rosbag2 Jazzy does (metadata version 9).

rosbag2 stores, per topic, the list of QoS profiles offered by its publishers: in the MCAP
channel metadata key ``offered_qos_profiles`` as the text of ``YAML::Dump`` of that list, and in
the bag metadata as the same list (``rosbag2_storage/qos.cpp``). Policies are the lowercase rmw
names (``keep_last``, ``reliable``, ``transient_local``, ``automatic``...); durations are
``{sec, nsec}``, infinite being ``{sec: 9223372036, nsec: 854775807}`` (RMW_DURATION_INFINITE).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import yaml

from collidability_ros.recording import _yamlcpp
from collidability_ros.recording.errors import RecordingError

__all__ = [
    'DURATION_INFINITE',
    'QosProfile',
    'QOS_DEFAULT',
    'QOS_SENSOR_DATA',
    'QOS_LATCHED',
    'qos_profiles_to_list',
    'qos_profiles_to_yaml',
    'qos_profiles_from_yaml',
]

DURATION_INFINITE = (9223372036, 854775807)
"""RMW_DURATION_INFINITE as (sec [s], nsec [ns])."""

_HISTORY = ('keep_last', 'keep_all', 'system_default', 'unknown')
_RELIABILITY = ('reliable', 'best_effort', 'system_default', 'best_available', 'unknown')
_DURABILITY = ('volatile', 'transient_local', 'system_default', 'best_available', 'unknown')
_LIVELINESS = ('automatic', 'manual_by_topic', 'system_default', 'best_available', 'unknown')


@dataclass(frozen=True, slots=True)
class QosProfile:
    """One offered QoS profile; durations are (sec [s], nsec [ns]) pairs."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: tuple[int, int] = DURATION_INFINITE
    lifespan: tuple[int, int] = DURATION_INFINITE
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple[int, int] = DURATION_INFINITE
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for field, allowed in (
            ('history', _HISTORY),
            ('reliability', _RELIABILITY),
            ('durability', _DURABILITY),
            ('liveliness', _LIVELINESS),
        ):
            if getattr(self, field) not in allowed:
                raise RecordingError(
                    f'QoS {field} {getattr(self, field)!r} invalid; allowed: {", ".join(allowed)}'
                )

    def to_dict(self) -> dict:
        """The profile as rosbag2 Jazzy serialises it (key order matters for yaml-cpp)."""
        d = asdict(self)
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            sec, nsec = d[key]
            d[key] = {'sec': int(sec), 'nsec': int(nsec)}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> QosProfile:
        """Parse one profile of rosbag2 metadata version 9 (string policies)."""

        def duration(key: str) -> tuple[int, int]:
            return (int(d[key]['sec']), int(d[key]['nsec']))

        return cls(
            history=str(d['history']),
            depth=int(d['depth']),
            reliability=str(d['reliability']),
            durability=str(d['durability']),
            deadline=duration('deadline'),
            lifespan=duration('lifespan'),
            liveliness=str(d['liveliness']),
            liveliness_lease_duration=duration('liveliness_lease_duration'),
            avoid_ros_namespace_conventions=bool(d['avoid_ros_namespace_conventions']),
        )


QOS_DEFAULT = QosProfile()
"""rclcpp/rclpy default publisher QoS: keep_last 10, reliable, volatile."""
QOS_SENSOR_DATA = QosProfile(depth=5, reliability='best_effort')
"""rmw_qos_profile_sensor_data: keep_last 5, best_effort, volatile."""
QOS_LATCHED = QosProfile(depth=1, durability='transient_local')
"""Latched topic (robot description, static markers): keep_last 1, transient_local."""


def qos_profiles_to_list(profiles: Sequence[QosProfile]) -> list[dict]:
    """Profiles as the list of dicts of rosbag2's metadata ``offered_qos_profiles``."""
    return [p.to_dict() for p in profiles]


def qos_profiles_to_yaml(profiles: Sequence[QosProfile]) -> str:
    """Text of the MCAP channel metadata ``offered_qos_profiles`` (``YAML::Dump`` format)."""
    return _yamlcpp.dump(qos_profiles_to_list(profiles))


def qos_profiles_from_yaml(text: str) -> tuple[QosProfile, ...]:
    """Parse ``offered_qos_profiles``; integer rmw enums (metadata <= 8) are mapped too."""
    _BA = 'best_available'
    if not text.strip():
        return ()
    try:
        items = yaml.safe_load(text)
        profiles = []
        for item in items:
            item = dict(item)
            for key, names in (
                ('history', ('system_default', 'keep_last', 'keep_all', 'unknown')),
                ('reliability', ('system_default', 'reliable', 'best_effort', 'unknown', _BA)),
                ('durability', ('system_default', 'transient_local', 'volatile', 'unknown', _BA)),
                (
                    'liveliness',
                    ('system_default', 'automatic', 'unknown', 'manual_by_topic', 'unknown', _BA),
                ),
            ):
                if isinstance(item[key], int):
                    item[key] = names[item[key]] if 0 <= item[key] < len(names) else 'unknown'
            profiles.append(QosProfile.from_dict(item))
        return tuple(profiles)
    except (yaml.YAMLError, TypeError, KeyError, ValueError, RecordingError) as exc:
        raise RecordingError(f'invalid offered_qos_profiles {text[:80]!r}: {exc}') from None
