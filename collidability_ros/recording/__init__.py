"""MCAP recording layer (pure Python: no DDS, no rclpy).

Every run leaves one ``.mcap`` file in rosbag2's (Jazzy) MCAP layout, readable by
``ros2 bag play``/``ros2 bag info`` and Foxglove. :class:`McapWriter` writes it (durable against
SIGKILL up to ``flush_interval_s``), :func:`read_recording` / :func:`inspect_recording` read it
back, recovering what is readable from an unfinished file, and :func:`deserialize` decodes a
record into a Python message object.
"""

from collidability_ros.recording.errors import RecordingError, RecoveryWarning
from collidability_ros.recording.qos import (
    QOS_DEFAULT,
    QOS_LATCHED,
    QOS_SENSOR_DATA,
    QosProfile,
)
from collidability_ros.recording.reader import (
    ChannelInfo,
    Record,
    RecordingInfo,
    RecoveryInfo,
    deserialize,
    inspect_recording,
    read_recording,
    recording_typestore,
)
from collidability_ros.recording.schemas import (
    jazzy_typestore,
    message_definition,
    type_description_hash,
)
from collidability_ros.recording.writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL_S,
    McapWriter,
)

__all__ = [
    'RecordingError',
    'RecoveryWarning',
    'QosProfile',
    'QOS_DEFAULT',
    'QOS_LATCHED',
    'QOS_SENSOR_DATA',
    'Record',
    'ChannelInfo',
    'RecordingInfo',
    'RecoveryInfo',
    'read_recording',
    'inspect_recording',
    'recording_typestore',
    'deserialize',
    'jazzy_typestore',
    'message_definition',
    'type_description_hash',
    'McapWriter',
    'DEFAULT_CHUNK_SIZE',
    'DEFAULT_FLUSH_INTERVAL_S',
]
