"""Shared helpers of the recording tests: real ROS messages of the system's topics as CDR."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from collidability_ros.recording import McapWriter, inspect_recording
from collidability_ros.recording.schemas import jazzy_typestore

TS = jazzy_typestore()
T = TS.types

# (topic, type) of every topic the system records.
SYSTEM_TOPICS = (
    ('/joint_states', 'sensor_msgs/msg/JointState'),
    ('/joint_command', 'std_msgs/msg/Float64MultiArray'),
    ('/telemetry', 'std_msgs/msg/Float64MultiArray'),
    ('/wrench', 'geometry_msgs/msg/WrenchStamped'),
    ('/ee_target', 'geometry_msgs/msg/PointStamped'),
    ('/obstacles', 'visualization_msgs/msg/MarkerArray'),
    ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
    ('/clock', 'rosgraph_msgs/msg/Clock'),
)


def stamp(t_ns: int):
    return T['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def header(t_ns: int, frame: str = 'world'):
    return T['std_msgs/msg/Header'](stamp=stamp(t_ns), frame_id=frame)


def make_message(type_name: str, i: int, t_ns: int):
    """A real message object of ``type_name`` whose content depends on ``i`` and ``t_ns``."""
    x = float(i)
    if type_name == 'sensor_msgs/msg/JointState':
        return T[type_name](
            header=header(t_ns, ''),
            name=[f'joint{k}' for k in range(7)],
            position=np.arange(7, dtype=np.float64) + x,
            velocity=np.full(7, 0.5 * x),
            effort=np.zeros(0, dtype=np.float64),
        )
    if type_name == 'std_msgs/msg/Float64MultiArray':
        dim = T['std_msgs/msg/MultiArrayDimension'](label='q', size=7, stride=7)
        layout = T['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0)
        return T[type_name](layout=layout, data=np.linspace(0.0, x, 7))
    if type_name == 'geometry_msgs/msg/WrenchStamped':
        v = T['geometry_msgs/msg/Vector3']
        wrench = T['geometry_msgs/msg/Wrench'](force=v(x=x, y=1.0, z=-x), torque=v(x=0, y=x, z=0))
        return T[type_name](header=header(t_ns), wrench=wrench)
    if type_name == 'geometry_msgs/msg/PointStamped':
        return T[type_name](
            header=header(t_ns), point=T['geometry_msgs/msg/Point'](x=x, y=-x, z=1)
        )
    if type_name == 'visualization_msgs/msg/MarkerArray':
        return T[type_name](markers=[make_marker(k, t_ns) for k in range(1 + i % 3)])
    if type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        kv = T['diagnostic_msgs/msg/KeyValue'](key='rate_hz', value=str(1000 + i))
        status = T['diagnostic_msgs/msg/DiagnosticStatus'](
            level=i % 3, name='controller', message='ok', hardware_id='sim', values=[kv]
        )
        return T[type_name](header=header(t_ns), status=[status])
    if type_name == 'rosgraph_msgs/msg/Clock':
        return T[type_name](clock=stamp(t_ns))
    raise KeyError(type_name)


def make_marker(k: int, t_ns: int):
    m = T['visualization_msgs/msg/Marker']
    g = T
    return m(
        header=header(t_ns),
        ns='obstacles',
        id=k,
        type=m.SPHERE,
        action=m.ADD,
        pose=g['geometry_msgs/msg/Pose'](
            position=g['geometry_msgs/msg/Point'](x=0.1 * k, y=0.0, z=0.5),
            orientation=g['geometry_msgs/msg/Quaternion'](x=0, y=0, z=0, w=1),
        ),
        scale=g['geometry_msgs/msg/Vector3'](x=0.2, y=0.2, z=0.2),
        color=g['std_msgs/msg/ColorRGBA'](r=1.0, g=0.0, b=0.0, a=0.8),
        lifetime=g['builtin_interfaces/msg/Duration'](sec=0, nanosec=0),
        frame_locked=False,
        points=[],
        colors=[],
        texture_resource='',
        texture=g['sensor_msgs/msg/CompressedImage'](
            header=header(t_ns), format='', data=np.zeros(0, dtype=np.uint8)
        ),
        uv_coordinates=[],
        text='',
        mesh_resource='',
        mesh_file=g['visualization_msgs/msg/MeshFile'](filename='', data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )


def cdr(type_name: str, i: int, t_ns: int) -> bytes:
    """CDR bytes (with encapsulation header) of :func:`make_message`."""
    return bytes(TS.serialize_cdr(make_message(type_name, i, t_ns), type_name))


@contextmanager
def recording_copy(src: Path, dst: Path) -> Iterator[McapWriter]:
    """A writer of ``dst`` holding ``src``'s metadata but rosbag2's (the writer makes its own).

    The caller writes the records, changed as its test needs.
    """
    with McapWriter(dst) as out:
        for name, meta in inspect_recording(src).metadata.items():
            if name != 'rosbag2':
                out.add_metadata(name, meta)
        yield out
