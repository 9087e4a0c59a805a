"""The system's topics (names, types, offered QoS) and the scenario metadata of a recording.

Topic names are relative (resolved in the recording node's namespace), except ``/clock``.
The ``collidability_ros`` MCAP metadata record holds the parameter file of the run, so that the
report can rebuild the robot model, the limits and the run info from the recording alone.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import tempfile

import yaml

from collidability_ros.core.config.scenario import Scenario, load_scenario
from collidability_ros.core.exceptions import CollidabilityError, ConfigError
from collidability_ros.recording.errors import RecordingError
from collidability_ros.recording.qos import QOS_DEFAULT, QosProfile

__all__ = [
    'TopicSpec',
    'SYSTEM_TOPICS',
    'DEFAULT_TOPICS',
    'SCENARIO_METADATA',
    'parse_topic_spec',
    'scenario_metadata',
    'scenario_from_metadata',
]


@dataclass(frozen=True)
class TopicSpec:
    """A recorded topic: name (relative or absolute), ``pkg/msg/Type`` and offered QoS."""

    name: str
    type_name: str
    qos: QosProfile = QOS_DEFAULT


# The nodes offer states, commands, obstacles and telemetry as reliable keep-last 100
# (``nodes.common.RELIABLE``); the rest with the default keep-last 10.
_STREAM = QosProfile(depth=100)
_TOPICS = (
    TopicSpec('joint_states', 'sensor_msgs/msg/JointState', _STREAM),
    TopicSpec('joint_command', 'sensor_msgs/msg/JointState', _STREAM),
    TopicSpec('obstacles', 'visualization_msgs/msg/MarkerArray', _STREAM),
    TopicSpec('ee_target', 'geometry_msgs/msg/PointStamped', _STREAM),
    TopicSpec('redundancy_controller/telemetry', 'std_msgs/msg/Float64MultiArray', _STREAM),
    TopicSpec('robot_markers', 'visualization_msgs/msg/MarkerArray'),
    TopicSpec('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
    TopicSpec('external_wrench', 'geometry_msgs/msg/WrenchStamped'),
    TopicSpec('/clock', 'rosgraph_msgs/msg/Clock', _STREAM),
    TopicSpec('obstacle_detections', 'visualization_msgs/msg/MarkerArray'),
)
SYSTEM_TOPICS: dict[str, TopicSpec] = {t.name: t for t in _TOPICS}
"""Known topics of the system by (relative) name."""
DEFAULT_TOPICS: tuple[str, ...] = tuple(t.name for t in _TOPICS if t.name != 'obstacle_detections')
"""What the recorder records by default: every topic the nodes publish, ``/clock`` included."""

SCENARIO_METADATA = 'collidability_ros'
"""Name of the MCAP metadata record with the run's parameter file."""


def parse_topic_spec(spec: str) -> TopicSpec:
    """``name`` (a system topic) or ``name:pkg/msg/Type`` (any other topic).

    Raises:
        ConfigError: Unknown topic without a type, or a malformed entry.
    """
    name, sep, type_name = spec.strip().partition(':')
    name = name.strip()
    if not name:
        raise ConfigError('topics', spec, "'name' or 'name:pkg/msg/Type'")
    known = SYSTEM_TOPICS.get(name) or SYSTEM_TOPICS.get(name.lstrip('/'))
    if not sep:
        if known is None:
            known_names = ', '.join(SYSTEM_TOPICS)
            raise ConfigError('topics', spec, f"one of {known_names}, or 'name:pkg/msg/Type'")
        return TopicSpec(name, known.type_name, known.qos)
    type_name = type_name.strip()
    if type_name.count('/') not in (1, 2):
        raise ConfigError('topics', spec, "'name:pkg/msg/Type'")
    return TopicSpec(name, type_name, known.qos if known else QOS_DEFAULT)


def scenario_metadata(
    scenario_file: str | os.PathLike[str],
    *,
    source: str,
    overrides: dict | None = None,
    duration_s: float | None = None,
) -> dict[str, str]:
    """The ``collidability_ros`` metadata of a run of ``scenario_file``.

    Keys: ``format`` (1), ``source`` (who wrote the file), ``scenario_name`` (file stem),
    ``scenario_path`` (absolute), ``scenario_yaml`` (the file's text), ``overrides_yaml``
    (per-node overrides applied on top, YAML) and ``duration_s`` ('' = the file's duration).

    Raises:
        ConfigError: The file cannot be read.
    """
    path = Path(scenario_file).expanduser()
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError('scenario_file', str(scenario_file), f'a readable file ({err})') from err
    return {
        'format': '1',
        'source': source,
        'scenario_name': path.stem,
        'scenario_path': str(path.resolve()),
        'scenario_yaml': text,
        'overrides_yaml': yaml.safe_dump(overrides or {}, sort_keys=True),
        'duration_s': '' if duration_s is None else repr(float(duration_s)),
    }


def scenario_from_metadata(metadata: dict[str, str], path: str | None = None) -> Scenario:
    """Load the scenario stored by :func:`scenario_metadata` (``path``: the recording, for errors).

    The original file is used if it still exists with the same text (relative URDF paths keep
    working); otherwise the stored text is loaded from a temporary file of the same name.

    Raises:
        RecordingError: Missing keys, or a parameter file that does not load.
    """
    try:
        text, name = metadata['scenario_yaml'], metadata['scenario_name']
        overrides = yaml.safe_load(metadata.get('overrides_yaml', '') or '{}') or {}
    except (KeyError, yaml.YAMLError) as err:
        raise RecordingError(f'invalid {SCENARIO_METADATA!r} metadata ({err})', path) from None
    original = Path(metadata.get('scenario_path', ''))
    try:
        if original.is_file() and original.read_text() == text:
            return load_scenario(original, overrides)
        with tempfile.TemporaryDirectory(prefix='collidability_scenario_') as tmp:
            copy = Path(tmp) / f'{name}.yaml'
            copy.write_text(text)
            return load_scenario(copy, overrides)
    except (CollidabilityError, OSError) as err:
        raise RecordingError(f'the recorded parameter file does not load: {err}', path) from None
