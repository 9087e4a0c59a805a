"""Messages to and from core types, with the validation the nodes need.

Every parser raises :class:`~collidability_ros.core.exceptions.InputError` naming the field and
the problem (unknown joint names, missing joints, wrong lengths, NaN/Inf, empty arrays, stamps
from the future); the nodes log it and fall back to a safe command, never crash.

Times are integer nanoseconds (``stamp_ns``) everywhere here, so that seconds derived from them
(``ns * 1e-9``) are exactly those of the in-process simulator.

Obstacle states on the wire (``visualization_msgs/MarkerArray``): per sphere j a SPHERE marker
(ns ``obstacles``, id j, stamp = time of the state, ``pose.position`` = centre, scale =
diameter, ``text`` = name) and an ARROW marker (ns ``obstacle_velocities``, id j, points =
[centre, centre + velocity x 1 s]). A MarkerArray with a single stamped DELETEALL marker means
"no obstacles at that time"; a MarkerArray without markers carries no time and is rejected.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
import math

import numpy as np
import pinocchio as pin

from collidability_ros.core.control.controller import ControllerOutput
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.model.joint_space import (
    configuration,
    has_continuous_joints,
    positions,
)
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.robot import EllipsoidKinematics
from collidability_ros.messages import telemetry
from collidability_ros.runtime.msgs import (
    ColorRGBA,
    DiagnosticArray,
    DiagnosticStatus,
    Float64MultiArray,
    JointState,
    KeyValue,
    Marker,
    MarkerArray,
    MultiArrayDimension,
    MultiArrayLayout,
    Point,
    PointStamped,
    Time,
)

__all__ = [
    'OBSTACLE_NS',
    'VELOCITY_NS',
    'LINK_NS',
    'WORLD_FRAME',
    'stamp_ns',
    'time_msg',
    'JointOrder',
    'joint_state_msg',
    'parse_joint_state',
    'command_msg',
    'parse_command',
    'markers_to_spheres',
    'spheres_to_markers',
    'ellipsoid_markers',
    'ee_target_msg',
    'telemetry_msg',
    'diagnostic_status',
    'diagnostic_array',
    'format_value',
    'check_stamp',
]

OBSTACLE_NS = 'obstacles'
VELOCITY_NS = 'obstacle_velocities'
LINK_NS = 'links'
WORLD_FRAME = 'world'
_NS_PER_S = 1_000_000_000


def stamp_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def time_msg(t_ns: int) -> Time:
    """Integer nanoseconds as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(t_ns, _NS_PER_S)
    return Time(sec=int(sec), nanosec=int(nanosec))


def check_stamp(field: str, t_ns: int, now_ns: int | None, tolerance_s: float) -> None:
    """InputError if ``t_ns`` is more than ``tolerance_s`` ahead of ``now_ns`` (None: no check)."""
    if now_ns is None:
        return
    ahead_s = (t_ns - now_ns) * 1e-9
    if ahead_s > tolerance_s:
        raise InputError(
            field,
            t_ns * 1e-9,
            f'stamp in the future by {ahead_s:.3f} s (tolerance {tolerance_s} s)',
        )


def _finite(field: str, values: Sequence[float], count: int) -> np.ndarray:
    if len(values) != count:
        raise InputError(field, len(values), f'expected {count} values, one per name')
    x = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(x)):
        raise InputError(field, x.tolist(), 'NaN or Inf')
    return x


def _all_finite(values: Iterable[float]) -> bool:
    return all(map(math.isfinite, values))


def _finite_or_none(values: Sequence[float], count: int) -> np.ndarray | None:
    """``values`` as a new float array if there are ``count`` of them, all finite; else None.

    The check of :func:`_finite` without its per-call numpy overhead; None leaves the raising to
    :func:`_finite`. A conversion error propagates as it would from :func:`_finite`.
    """
    if len(values) != count:
        return None
    x = np.array(values, dtype=float)
    if x.ndim != 1 or not _all_finite(x.tolist()):
        return None
    return x


class JointOrder:
    """Maps named joint arrays to the model's joint order, and angles to Pinocchio's q.

    On the wire every joint has one position: its angle [rad] (or displacement [m]), as ROS
    carries it, continuous joints included. With a ``model``, :meth:`positions` and
    :meth:`configuration` convert to and from Pinocchio's configuration, where a continuous
    joint is the pair ``(cos, sin)``; without one, positions are the configuration.

    Args:
        names: The model's joint names in velocity order (one per DoF).
        model: The Pinocchio model of those joints (only needed for continuous joints).
    """

    def __init__(self, names: Sequence[str], model: pin.Model | None = None):
        self.names = tuple(names)
        self._model = model if model is not None and has_continuous_joints(model) else None
        self._index = {n: i for i, n in enumerate(self.names)}
        # Names that arrive exactly in this order (the usual case) need neither the name checks
        # nor the reordering. Only a non-empty model with unique names qualifies: the general
        # path rejects an empty or duplicated name array.
        unique = bool(self.names) and len(self._index) == len(self.names)
        self._model_order = list(self.names) if unique else None

    def positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions per DoF (angles) of a configuration q."""
        return q if self._model is None else positions(self._model, q)

    def configuration(self, x: np.ndarray) -> np.ndarray:
        """The configuration q of joint positions per DoF (angles)."""
        return x if self._model is None else configuration(self._model, x)

    def reorder(
        self,
        topic: str,
        names: Sequence[str],
        arrays: dict[str, Sequence[float]],
        ignore_extra: bool = False,
    ):
        """Arrays by field name, each reordered to the model's order.

        With ``ignore_extra``, names the model does not have (a real robot's fingers, a second
        arm) and their values are dropped; otherwise they are an error.

        Raises:
            InputError: empty, duplicate, unknown (unless ignored) or missing names; wrong
                lengths; NaN/Inf.
        """
        if isinstance(names, list) and names == self._model_order:
            out = {}
            for field, values in arrays.items():
                x = _finite_or_none(values, len(names))
                if x is None:
                    break  # the general path raises the error
                out[field] = x
            else:
                return out
        return self._reorder_checked(topic, names, arrays, ignore_extra)

    def _reorder_checked(
        self,
        topic: str,
        names: Sequence[str],
        arrays: dict[str, Sequence[float]],
        ignore_extra: bool = False,
    ) -> dict[str, np.ndarray]:
        """:meth:`reorder` for names in any order, with every check and its error."""
        names = list(names)
        if not names:
            raise InputError(f'{topic}.name', names, 'empty joint name array')
        if len(set(names)) != len(names):
            raise InputError(f'{topic}.name', names, 'duplicate joint names')
        unknown = [n for n in names if n not in self._index]
        if unknown and not ignore_extra:
            raise InputError(
                f'{topic}.name', unknown, f'unknown joint names; the model has {list(self.names)}'
            )
        missing = [n for n in self.names if n not in names]
        if missing:
            raise InputError(
                f'{topic}.name', names, f'missing joints {missing} of the model {list(self.names)}'
            )
        order = [names.index(n) for n in self.names]
        out = {}
        for field, values in arrays.items():
            x = _finite(f'{topic}.{field}', values, len(names))
            out[field] = x[order]
        return out


def joint_state_msg(
    order: JointOrder,
    t_ns: int,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    fixed: Mapping[str, float] | None = None,
) -> JointState:
    """``sensor_msgs/JointState`` of the plant: position, velocity and effort in model order.

    ``q`` is Pinocchio's configuration; the message carries one angle per joint. ``fixed``:
    joints the model carries welded (locked fingers: name -> position), after the others, at
    rest, as a robot's driver publishes every joint it has.
    """
    position = order.positions(q).tolist()
    names, velocity, effort = list(order.names), v.tolist(), tau.tolist()
    if fixed:
        names += list(fixed)
        position += [float(x) for x in fixed.values()]
        velocity += [0.0] * len(fixed)
        effort += [0.0] * len(fixed)
    msg = JointState(name=names, position=position, velocity=velocity, effort=effort)
    msg.header.stamp = time_msg(t_ns)
    return msg


def parse_joint_state(
    order: JointOrder, msg: JointState, now_ns: int | None, tolerance_s: float
) -> tuple[int, np.ndarray, np.ndarray]:
    """``(stamp_ns, q, v)`` of a ``joint_states`` message, validated (see :class:`JointOrder`).

    Joints are read by name, in any order; names the model does not have (a real robot's
    fingers or other arms) are ignored; a missing joint is an InputError naming it. ``q`` is
    Pinocchio's configuration of the joint angles.
    """
    t_ns = stamp_ns(msg.header.stamp)
    check_stamp('joint_states.header.stamp', t_ns, now_ns, tolerance_s)
    arrays = order.reorder(
        'joint_states',
        msg.name,
        {'position': msg.position, 'velocity': msg.velocity},
        ignore_extra=True,
    )
    return t_ns, order.configuration(arrays['position']), arrays['velocity']


def command_msg(order: JointOrder, t_ns: int, command: np.ndarray, law: str) -> JointState:
    """``joint_command``: ``velocity`` (kinematic law) or ``effort`` (dynamic), stamped ``t_ns``.

    ``t_ns`` is the stamp of the ``joint_states`` the command answers.
    """
    msg = JointState(name=list(order.names))
    if law == 'kinematic':
        msg.velocity = command.tolist()
    else:
        msg.effort = command.tolist()
    msg.header.stamp = time_msg(t_ns)
    return msg


def parse_command(order: JointOrder, msg: JointState, mode: str) -> tuple[int, np.ndarray]:
    """``(stamp_ns, command)`` of a ``joint_command``: velocity or effort by plant mode."""
    field = 'velocity' if mode == 'velocity' else 'effort'
    arrays = order.reorder('joint_command', msg.name, {field: getattr(msg, field)})
    return stamp_ns(msg.header.stamp), arrays[field]


def _color(r: float, g: float, b: float, a: float) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _point(p: Iterable[float]) -> Point:
    if isinstance(p, np.ndarray) and p.ndim == 1:
        p = p.tolist()  # iterating the array itself would make a numpy scalar per component
    x, y, z = map(float, p)
    return Point(x=x, y=y, z=z)


def spheres_to_markers(obstacles: SphereObstacles, t_ns: int, frame_id: str) -> MarkerArray:
    """Obstacle states at ``t_ns`` as SPHERE + ARROW marker pairs (see the module docstring)."""
    stamp = time_msg(t_ns)
    markers = []
    if obstacles.count == 0:
        marker = Marker(ns=OBSTACLE_NS, action=Marker.DELETEALL)
        marker.header.stamp, marker.header.frame_id = stamp, frame_id
        return MarkerArray(markers=[marker])
    # Plain floats: per-row numpy indexing and arithmetic would dominate at a few spheres.
    centres, velocities = obstacles.p_WO.tolist(), obstacles.v_WO.tolist()
    radii = obstacles.radius.tolist()
    for j in range(obstacles.count):
        p, v, r = centres[j], velocities[j], float(radii[j])
        sphere = Marker(ns=OBSTACLE_NS, id=j, type=Marker.SPHERE, action=Marker.ADD)
        sphere.header.stamp, sphere.header.frame_id = stamp, frame_id
        sphere.pose.position = _point(p)
        sphere.scale.x = sphere.scale.y = sphere.scale.z = 2.0 * r
        sphere.color = _color(0.9, 0.3, 0.2, 0.6)
        sphere.text = obstacles.names[j]
        arrow = Marker(ns=VELOCITY_NS, id=j, type=Marker.ARROW, action=Marker.ADD)
        arrow.header.stamp, arrow.header.frame_id = stamp, frame_id
        arrow.points = [_point(p), _point([pk + vk for pk, vk in zip(p, v, strict=True)])]
        arrow.scale.x, arrow.scale.y = 0.02, 0.05
        arrow.color = _color(0.9, 0.6, 0.1, 0.9)
        markers += [sphere, arrow]
    return MarkerArray(markers=markers)


def _xyz(p) -> list[float]:
    return [float(p.x), float(p.y), float(p.z)]


# Tolerances of the obstacle markers; as in np.isclose, |a - b| <= atol + rtol * |b|.
_DIAMETER_RTOL = 1e-9  # the three scales of a SPHERE are one diameter
_ARROW_START_ATOL = 1e-9  # [m] an ARROW starts at its sphere's centre


def markers_to_spheres(
    msg: MarkerArray,
    now_ns: int | None,
    tolerance_s: float,
    *,
    topic: str = 'obstacles',
    frame_id: str = WORLD_FRAME,
    require_velocity: bool = True,
) -> tuple[int, SphereObstacles]:
    """``(stamp_ns, spheres)`` of an obstacle MarkerArray; ``spheres.stamp_s`` is 0.

    All spheres are brought to the newest stamp among them by uniform motion. With
    ``require_velocity`` False (detections), ARROW markers are ignored and velocities are 0.

    Raises:
        InputError: no markers, wrong frame, bad scale, NaN/Inf, a sphere without its arrow,
            an arrow not starting at its centre, a stamp from the future.
    """
    if not msg.markers:
        raise InputError(f'{topic}.markers', [], 'empty MarkerArray (no obstacles and no stamp)')
    spheres: dict[int, Marker] = {}
    arrows: dict[int, Marker] = {}
    clear_ns = None
    add, deleteall, sphere, arrow = Marker.ADD, Marker.DELETEALL, Marker.SPHERE, Marker.ARROW
    for m in msg.markers:
        if m.header.frame_id not in (frame_id, ''):
            raise InputError(
                f'{topic}.header.frame_id', m.header.frame_id, f'expected {frame_id!r}'
            )
        if m.action == deleteall:
            clear_ns = stamp_ns(m.header.stamp)
        elif m.action == add and m.type == sphere:
            spheres[m.id] = m
        elif m.action == add and m.type == arrow and m.ns == VELOCITY_NS:
            arrows[m.id] = m
    if not spheres:
        if clear_ns is None:
            raise InputError(f'{topic}.markers', len(msg.markers), 'no SPHERE marker')
        check_stamp(f'{topic}.header.stamp', clear_ns, now_ns, tolerance_s)
        return clear_ns, SphereObstacles.empty()
    ids = sorted(spheres)
    stamps = [stamp_ns(spheres[j].header.stamp) for j in ids]
    t_ns = max(stamps)
    check_stamp(f'{topic}.header.stamp', t_ns, now_ns, tolerance_s)
    # Plain Python floats throughout: numpy's per-call overhead on 3-vectors would be most of
    # the cost. SphereObstacles makes the arrays once, from the lists.
    p, v, r, names = [], [], [], []
    for j, s_ns in zip(ids, stamps, strict=True):
        m = spheres[j]
        centre, scale = _xyz(m.pose.position), _xyz(m.scale)
        if not _all_finite(centre + scale):
            raise InputError(f'{topic}[{m.ns}/{j}].pose/scale', (centre, scale), 'NaN/Inf')
        # One diameter: the other two scales match the first within _DIAMETER_RTOL.
        d, sy, sz = scale
        if not (
            d > 0.0 and abs(sy - d) <= _DIAMETER_RTOL * d and abs(sz - d) <= _DIAMETER_RTOL * d
        ):
            raise InputError(f'{topic}[{m.ns}/{j}].scale', scale, 'expected equal diameters > 0')
        if require_velocity:
            vx, vy, vz = _arrow_velocity(arrows.get(j), centre, topic, m.ns, j)
        else:
            vx = vy = vz = 0.0
        # Bring every sphere to the newest stamp (uniform motion).
        dt_s = (t_ns - s_ns) * 1e-9
        cx, cy, cz = centre
        p.append([cx + dt_s * vx, cy + dt_s * vy, cz + dt_s * vz])
        v.append([vx, vy, vz])
        r.append(0.5 * d)
        names.append(m.text or f'{m.ns}/{j}')
    return t_ns, SphereObstacles(p, v, r, 0.0, tuple(names))


def _arrow_velocity(
    arrow: Marker | None, centre: list[float], topic: str, ns: str, j: int
) -> tuple[float, float, float]:
    """Velocity of sphere ``ns/j`` from its ARROW marker (end - start over 1 s), validated."""
    if arrow is None:
        raise InputError(
            f'{topic}[{ns}/{j}]', j, f'no ARROW marker (ns {VELOCITY_NS!r}) with this id'
        )
    points = arrow.points
    if len(points) != 2:
        raise InputError(f'{topic}[{VELOCITY_NS}/{j}].points', len(points), 'expected 2 points')
    start, end = _xyz(points[0]), _xyz(points[1])
    if not _all_finite(start + end):
        raise InputError(f'{topic}[{VELOCITY_NS}/{j}].points', end, 'NaN/Inf')
    (ax, ay, az), (cx, cy, cz) = start, centre
    tol = _ARROW_START_ATOL
    if not (abs(ax - cx) <= tol and abs(ay - cy) <= tol and abs(az - cz) <= tol):
        raise InputError(
            f'{topic}[{VELOCITY_NS}/{j}].points[0]',
            start,
            f'arrow does not start at the sphere centre {centre}',
        )
    bx, by, bz = end
    return bx - ax, by - ay, bz - az


def ellipsoid_markers(kin: EllipsoidKinematics, t_ns: int, names: Sequence[str]) -> MarkerArray:
    """Link ellipsoids as SPHERE markers scaled (2a, 2b, 2b), oriented by ``R_WE``, in world."""
    stamp = time_msg(t_ns)
    markers = []
    for i in range(len(kin.a)):
        m = Marker(ns=LINK_NS, id=i, type=Marker.SPHERE, action=Marker.ADD, text=names[i])
        m.header.stamp, m.header.frame_id = stamp, WORLD_FRAME
        m.pose.position = _point(kin.p_WC[i])
        quat = pin.Quaternion(kin.R_WE[i])
        o = m.pose.orientation
        o.x, o.y, o.z, o.w = float(quat.x), float(quat.y), float(quat.z), float(quat.w)
        m.scale.x, m.scale.y, m.scale.z = 2.0 * kin.a[i], 2.0 * kin.b[i], 2.0 * kin.b[i]
        m.color = _color(0.3, 0.5, 0.9, 0.7)
        markers.append(m)
    return MarkerArray(markers=markers)


def ee_target_msg(out: ControllerOutput, t_ns: int) -> PointStamped:
    """Desired end-effector position ``x_d`` in world at ``t_ns``."""
    msg = PointStamped(point=_point(out.x_d))
    msg.header.stamp, msg.header.frame_id = time_msg(t_ns), WORLD_FRAME
    return msg


def telemetry_msg(out: ControllerOutput, step_us: float, n_links: int) -> Float64MultiArray:
    """Telemetry of one step, in the layout of :mod:`collidability_ros.telemetry`."""
    dims, data = telemetry.pack(out, step_us, n_links)
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=lb, size=sz, stride=st) for lb, sz, st in dims],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=data)


_LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN}
_LEVELS.update(ERROR=DiagnosticStatus.ERROR, STALE=DiagnosticStatus.STALE)


def diagnostic_status(
    name: str, level: str, message: str, values: dict[str, object], hardware_id: str = ''
) -> DiagnosticStatus:
    """One status; ``level`` is ``'OK'``, ``'WARN'``, ``'ERROR'`` or ``'STALE'``."""
    pairs = [KeyValue(key=k, value=format_value(v)) for k, v in values.items()]
    return DiagnosticStatus(
        level=_LEVELS[level], name=name, message=message, hardware_id=hardware_id, values=pairs
    )


def diagnostic_array(t_ns: int, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """A ``diagnostic_msgs/DiagnosticArray`` stamped ``t_ns``."""
    msg = DiagnosticArray(status=statuses)
    msg.header.stamp = time_msg(t_ns)
    return msg


def format_value(value: object) -> str:
    """A diagnostics value as text (floats with 6 significant digits)."""
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    return str(value)
