"""Messages of the system's topics from core types, and back (shared by recorder, sim and report).

Builders return message objects of the active runtime (:mod:`collidability_ros.runtime.msgs`:
rclpy classes or the DDS bindings); parsers accept any object with the ROS field names (rclpy,
DDS bindings or ``rosbags`` dataclasses), so the report can decode recordings without DDS.

Conventions (issue 3): ``joint_states`` carries position [rad], velocity [rad/s] and effort =
applied torque [N m]; ``joint_command`` is a JointState with ``velocity`` (kinematic law) or
``effort`` (dynamic law), stamped with the joint-state stamp it answers; ``obstacles`` is a
MarkerArray with, per obstacle j, a SPHERE (ns ``obstacles``, id j, pose = centre, scale =
diameter) and an ARROW (ns ``obstacle_velocities``, id j, points = [centre, centre + v x 1 s]).
"""

from __future__ import annotations

from collections.abc import Sequence
import struct

import numpy as np

from collidability_ros import telemetry
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.obstacles import SphereObstacles

__all__ = [
    'OBSTACLE_NS',
    'VELOCITY_NS',
    'LINK_NS',
    'stamp_to_ns',
    'header_stamp_ns',
    'time_msg',
    'clock_msg',
    'joint_state_msg',
    'joint_command_msg',
    'obstacle_markers_msg',
    'ee_target_msg',
    'telemetry_msg',
    'robot_markers_msg',
    'diagnostics_msg',
    'obstacles_from_markers',
    'telemetry_from_msg',
]

OBSTACLE_NS = 'obstacles'
VELOCITY_NS = 'obstacle_velocities'
LINK_NS = 'links'

# Types whose CDR payload starts with a std_msgs/Header (stamp first), or with a Time.
_STAMP_FIRST = frozenset(
    {
        'sensor_msgs/msg/JointState',
        'geometry_msgs/msg/PointStamped',
        'geometry_msgs/msg/WrenchStamped',
        'diagnostic_msgs/msg/DiagnosticArray',
        'visualization_msgs/msg/Marker',
        'rosgraph_msgs/msg/Clock',
        'std_msgs/msg/Header',
    }
)


def _msgs():
    from collidability_ros.runtime import msgs  # deferred: parsers need no runtime

    return msgs


def stamp_to_ns(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header_stamp_ns(type_name: str, cdr: bytes) -> int | None:
    """Header stamp [ns] read from the CDR bytes without decoding, None if the type has none.

    MarkerArray gives its first marker's stamp (None when empty).
    """
    offset = 4
    if type_name == 'visualization_msgs/msg/MarkerArray':
        if len(cdr) < 16:
            return None
        offset = 8
    elif type_name not in _STAMP_FIRST or len(cdr) < 12:
        return None
    fmt = '<iI' if cdr[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, cdr, offset)
    return sec * 1_000_000_000 + nanosec


def time_msg(t_ns: int):
    """builtin_interfaces/Time of ``t_ns`` [ns]."""
    t_ns = int(t_ns)
    return _msgs().Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def clock_msg(t_ns: int):
    """rosgraph_msgs/Clock at ``t_ns`` [ns]."""
    return _msgs().Clock(clock=time_msg(t_ns))


def _header(t_ns: int, frame_id: str = ''):
    return _msgs().Header(stamp=time_msg(t_ns), frame_id=frame_id)


def _floats(values) -> list[float]:
    return [float(x) for x in np.asarray(values, dtype=float).reshape(-1)]


def joint_state_msg(t_ns: int, names: Sequence[str], q, v, effort):
    """sensor_msgs/JointState: position [rad], velocity [rad/s], effort (applied) [N m]."""
    return _msgs().JointState(
        header=_header(t_ns),
        name=list(names),
        position=_floats(q),
        velocity=_floats(v),
        effort=_floats(effort),
    )


def joint_command_msg(t_ns: int, names: Sequence[str], command, law: str):
    """joint_command: velocity [rad/s] (kinematic law) or effort [N m] (dynamic law)."""
    if law not in ('kinematic', 'dynamic'):
        raise InputError('law', law, "'kinematic' or 'dynamic'")
    field = 'velocity' if law == 'kinematic' else 'effort'
    return _msgs().JointState(header=_header(t_ns), name=list(names), **{field: _floats(command)})


def _point(p):
    return _msgs().Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def obstacle_markers_msg(obstacles: SphereObstacles, t_ns: int, frame_id: str = 'world'):
    """MarkerArray of the sphere states (SPHERE + velocity ARROW per obstacle), stamped t_ns."""
    m = _msgs()
    markers = []
    for j in range(obstacles.count):
        p = obstacles.p_WO[j]
        d = 2.0 * float(obstacles.radius[j])
        sphere = m.Marker(header=_header(t_ns, frame_id), ns=OBSTACLE_NS, id=j)
        sphere.type, sphere.action = m.Marker.SPHERE, m.Marker.ADD
        sphere.pose.position = _point(p)
        sphere.pose.orientation.w = 1.0
        sphere.scale = m.Vector3(x=d, y=d, z=d)
        sphere.color = m.ColorRGBA(r=0.9, g=0.2, b=0.1, a=0.6)
        sphere.text = obstacles.names[j]
        arrow = m.Marker(header=_header(t_ns, frame_id), ns=VELOCITY_NS, id=j)
        arrow.type, arrow.action = m.Marker.ARROW, m.Marker.ADD
        arrow.pose.orientation.w = 1.0
        arrow.points = [_point(p), _point(p + obstacles.v_WO[j])]
        arrow.scale = m.Vector3(x=0.02, y=0.04, z=0.06)
        arrow.color = m.ColorRGBA(r=0.9, g=0.6, b=0.1, a=0.9)
        markers.extend([sphere, arrow])
    return m.MarkerArray(markers=markers)


def ee_target_msg(t_ns: int, x_d, frame_id: str = 'world'):
    """geometry_msgs/PointStamped of the desired end-effector position [m]."""
    return _msgs().PointStamped(header=_header(t_ns, frame_id), point=_point(x_d))


def telemetry_msg(output, step_us: float, n_links: int):
    """std_msgs/Float64MultiArray in the layout of :mod:`collidability_ros.telemetry`."""
    m = _msgs()
    dims, data = telemetry.pack(output, step_us, n_links)
    layout = m.MultiArrayLayout(
        dim=[m.MultiArrayDimension(label=lbl, size=n, stride=s) for lbl, n, s in dims],
        data_offset=0,
    )
    return m.Float64MultiArray(layout=layout, data=data)


def _quaternion(R: np.ndarray):
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, dtype=float)).normalized()
    return _msgs().Quaternion(x=float(q.x), y=float(q.y), z=float(q.z), w=float(q.w))


def robot_markers_msg(kin, t_ns: int, frame_id: str = 'world'):
    """MarkerArray of the link ellipsoids (SPHERE markers scaled 2a x 2b x 2b, axis x = long)."""
    m = _msgs()
    markers = []
    for i in range(len(kin.a)):
        e = m.Marker(header=_header(t_ns, frame_id), ns=LINK_NS, id=i)
        e.type, e.action = m.Marker.SPHERE, m.Marker.ADD
        e.pose.position = _point(kin.p_WC[i])
        e.pose.orientation = _quaternion(kin.R_WE[i])
        a, b = 2.0 * float(kin.a[i]), 2.0 * float(kin.b[i])
        e.scale = m.Vector3(x=a, y=b, z=b)
        e.color = m.ColorRGBA(r=0.2, g=0.4, b=0.9, a=0.5)
        markers.append(e)
    return m.MarkerArray(markers=markers)


def diagnostics_msg(t_ns: int, name: str, level: int, message: str, values: dict[str, str]):
    """diagnostic_msgs/DiagnosticArray with one status (level 0 OK, 1 WARN, 2 ERROR)."""
    m = _msgs()
    status = m.DiagnosticStatus(
        level=bytes([level]) if isinstance(m.DiagnosticStatus().level, bytes) else level,
        name=name,
        message=message,
        hardware_id='',
        values=[m.KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
    return m.DiagnosticArray(header=_header(t_ns), status=[status])


# -- parsing ----------------------------------------------------------------------------------


def obstacles_from_markers(msg, names: Sequence[str] = ()) -> SphereObstacles | None:
    """Sphere states of an ``obstacles`` MarkerArray, stamped with the SPHERE stamps.

    Velocity is ``points[1] - points[0]`` of the ARROW with the same id (zero if absent).
    Returns None when the array has no SPHERE marker of ns ``obstacles``.
    """
    spheres, arrows = {}, {}
    for marker in msg.markers:
        if marker.ns == OBSTACLE_NS and marker.type == 2 and marker.action == 0:
            spheres[int(marker.id)] = marker
        elif marker.ns == VELOCITY_NS and marker.type == 0 and len(marker.points) >= 2:
            arrows[int(marker.id)] = marker
    if not spheres:
        return None
    ids = sorted(spheres)
    p = np.array([[spheres[j].pose.position.x, spheres[j].pose.position.y,
                   spheres[j].pose.position.z] for j in ids])  # fmt: skip
    v = np.zeros_like(p)
    for k, j in enumerate(ids):
        if j in arrows:
            a, b = arrows[j].points[0], arrows[j].points[1]
            v[k] = (b.x - a.x, b.y - a.y, b.z - a.z)
    r = np.array([spheres[j].scale.x for j in ids]) / 2.0
    stamp_s = stamp_to_ns(spheres[ids[0]].header.stamp) * 1e-9
    labels = tuple(names) if len(names) == len(ids) else tuple(spheres[j].text or '' for j in ids)
    if not all(labels):
        labels = ()
    return SphereObstacles(p, v, r, stamp_s, labels)


def telemetry_from_msg(msg) -> telemetry.Telemetry:
    """Decode a ``~/telemetry`` Float64MultiArray (InputError on a wrong layout)."""
    dims = [(d.label, int(d.size), int(d.stride)) for d in msg.layout.dim]
    return telemetry.unpack(dims, list(np.asarray(msg.data, dtype=float)))
