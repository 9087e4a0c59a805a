"""ROS 2 Jazzy message classes for the Cyclone DDS runtime, generated at import time.

Why this design: the field definitions come from the Jazzy type store of PyPI ``rosbags``
(``get_typestore(Stores.ROS2_JAZZY).fielddefs``), which carries the exact Jazzy ``.msg``
definitions (e.g. ``visualization_msgs/Marker`` with ``texture``, ``uv_coordinates``,
``mesh_file``) and the RIHS01 type hashes, so nothing is copied by hand. Each type becomes a
cyclonedds :class:`~cyclonedds.idl.IdlStruct` dataclass named with rmw_cyclonedds' DDS type name
``<pkg>::msg::dds_::<Type>_``, so a plain cyclonedds reader/writer (and real ROS 2 nodes) match
our topics. cyclonedds' own per-element serializer is replaced by a generated plain-CDR codec
(:mod:`._cdr`, XCDR1 little endian, as ROS 2 uses): it is several times faster, accepts numpy
arrays, and keeps rclpy's value conventions (``byte`` fields are length-1 ``bytes``).
``ros2-pyterfaces`` was not used: it is not in our pinned environment and its classes would need
type-name mapping and still use the slow serializer.

Every class is constructible without arguments (rclpy defaults: zeros, ``''``, ``[]``, nested
defaults, ``Quaternion.w = 1.0``) and with keyword arguments; attribute names are rclpy's;
constants (``Marker.SPHERE``, ``DiagnosticStatus.WARN``) are class attributes; the ROS type
name is ``cls.__ros_type__`` (e.g. ``'sensor_msgs/msg/JointState'``).
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
from functools import cache
import struct
import types as _pytypes
from typing import Any

from cyclonedds.idl import IdlMeta, IdlStruct
from cyclonedds.idl import types as idl
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from collidability_ros.core.exceptions import InputError, ModelError
from collidability_ros.runtime.dds._cdr import PRIMITIVES, FieldType, generate_codec

__all__ = [
    'RosMessage',
    'is_message',
    'USED_TYPES',
    'get_message',
    'get_module',
    'ros_type_of',
    'dds_type_name',
    'type_hash',
    'serialize_message',
    'serializer',
    'deserializer',
    'deserialize_message',
    'register_service',
    'get_service',
    'ServiceTypes',
]

#: Every ROS type the product uses (their dependencies are generated too).
USED_TYPES = (
    'builtin_interfaces/msg/Time',
    'builtin_interfaces/msg/Duration',
    'std_msgs/msg/Header',
    'std_msgs/msg/ColorRGBA',
    'std_msgs/msg/String',
    'std_msgs/msg/Float64MultiArray',
    'std_msgs/msg/MultiArrayLayout',
    'std_msgs/msg/MultiArrayDimension',
    'sensor_msgs/msg/JointState',
    'sensor_msgs/msg/CompressedImage',
    'geometry_msgs/msg/Point',
    'geometry_msgs/msg/PointStamped',
    'geometry_msgs/msg/Vector3',
    'geometry_msgs/msg/Quaternion',
    'geometry_msgs/msg/Pose',
    'geometry_msgs/msg/Wrench',
    'geometry_msgs/msg/WrenchStamped',
    'visualization_msgs/msg/Marker',
    'visualization_msgs/msg/MarkerArray',
    'visualization_msgs/msg/UVCoordinate',
    'visualization_msgs/msg/MeshFile',
    'diagnostic_msgs/msg/DiagnosticArray',
    'diagnostic_msgs/msg/DiagnosticStatus',
    'diagnostic_msgs/msg/KeyValue',
    'rosgraph_msgs/msg/Clock',
    # live commands and ros2_control outputs (issue 10)
    'std_msgs/msg/Int8',
    'geometry_msgs/msg/TwistStamped',
    'geometry_msgs/msg/PoseStamped',
    'trajectory_msgs/msg/JointTrajectory',
)

# Non-zero defaults of the .msg files (rosbags' field definitions do not carry defaults).
_DEFAULTS = {('geometry_msgs/msg/Quaternion', 'w'): 1.0}

_IDL_PRIMITIVES = {
    'bool': bool,
    'byte': idl.byte,
    'char': idl.uint8,
    'int8': idl.int8,
    'uint8': idl.uint8,
    'int16': idl.int16,
    'uint16': idl.uint16,
    'int32': idl.int32,
    'uint32': idl.uint32,
    'int64': idl.int64,
    'uint64': idl.uint64,
    'float32': idl.float32,
    'float64': idl.float64,
}

_store = get_typestore(Stores.ROS2_JAZZY)
_classes: dict[str, type] = {}
_fields: dict[str, list[tuple[str, FieldType]]] = {}


def _convert(desc: tuple) -> FieldType:
    """Convert a rosbags field descriptor into a :data:`._cdr.FieldType`."""
    nodetype, rest = desc
    kind = int(nodetype)
    if kind == 1:  # BASE
        name = rest[0]
        if name in ('string', 'wstring'):
            return ('string',)
        return ('prim', name)
    if kind == 2:  # NAME
        return ('msg', rest)
    if kind == 3:  # ARRAY
        return ('array', _convert(rest[0]), rest[1])
    if kind == 4:  # SEQUENCE
        return ('seq', _convert(rest[0]))
    raise ValueError(f'unknown rosbags node type {desc!r}')


def _fields_of(ros_type: str) -> list[tuple[str, FieldType]]:
    if ros_type not in _fields:
        if ros_type not in _store.fielddefs:
            raise ModelError(f'unknown ROS message type {ros_type!r}', name=ros_type)
        _, fields = _store.fielddefs[ros_type]
        _fields[ros_type] = [(name, _convert(desc)) for name, desc in fields]
    return _fields[ros_type]


def dds_type_name(ros_type: str) -> str:
    """rmw_cyclonedds' DDS type name: ``'pkg/msg/T'`` -> ``'pkg::msg::dds_::T_'``."""
    pkg, kind, name = ros_type.split('/')
    return f'{pkg}::{kind}::dds_::{name}_'


def _idl_annotation(ftype: FieldType) -> Any:
    kind = ftype[0]
    if kind == 'prim':
        return _IDL_PRIMITIVES[ftype[1]]
    if kind == 'string':
        return str
    if kind == 'msg':
        return get_message(ftype[1])
    if kind == 'array':
        return idl.array[_idl_annotation(ftype[1]), ftype[2]]
    return idl.sequence[_idl_annotation(ftype[1])]


def _default(ros_type: str, fname: str, ftype: FieldType) -> dataclasses.Field:
    kind = ftype[0]
    if (ros_type, fname) in _DEFAULTS:
        return dataclasses.field(default=_DEFAULTS[ros_type, fname])
    if kind == 'prim':
        return dataclasses.field(default=PRIMITIVES[ftype[1]][2])
    if kind == 'string':
        return dataclasses.field(default='')
    if kind == 'msg':
        return dataclasses.field(default_factory=get_message(ftype[1]))
    if kind == 'seq':
        return dataclasses.field(default_factory=list)
    sub, n = ftype[1], ftype[2]
    if sub[0] == 'prim':
        value = PRIMITIVES[sub[1]][2]
        return dataclasses.field(default_factory=lambda: [value] * n)
    if sub[0] == 'string':
        return dataclasses.field(default_factory=lambda: [''] * n)
    cls = get_message(sub[1])
    return dataclasses.field(default_factory=lambda: [cls() for _ in range(n)])


class RosMessage:
    """Mixin of the generated message classes: plain-CDR codec instead of cyclonedds' own.

    Neither an IdlStruct nor a base class: cyclonedds would publish any base as an XTypes base
    type, and type matching with other DDS programs would fail. Its methods are copied onto each
    generated class; use :func:`is_message` to test for a message.

    ``serialize()`` returns CDR bytes with the 4-byte encapsulation header (XCDR1 little
    endian); ``deserialize(data)`` accepts such bytes (either byte order). These override the
    cyclonedds methods, so stock cyclonedds readers/writers use the same codec.
    """

    __ros_type__ = ''

    def serialize(self, buffer=None, endianness=None, use_version_2=None) -> bytes:  # noqa: D102
        return _codec(type(self).__ros_type__, '<')[0](self)

    @classmethod
    def deserialize(cls, data, has_header=True, use_version_2=None):  # noqa: D102
        return deserialize_message(data, cls)

    @classmethod
    def get_fields_and_field_types(cls) -> dict[str, str]:
        """Field names and ROS type strings, as rclpy messages offer."""
        fields = _store.fielddefs[cls.__ros_type__][1]
        return {name: _type_string(desc) for name, desc in fields}


def _type_string(desc: tuple) -> str:
    ftype = _convert(desc)
    kind = ftype[0]
    if kind == 'prim':
        return ftype[1]
    if kind == 'string':
        return 'string'
    if kind == 'msg':
        pkg, _, name = ftype[1].split('/')
        return f'{pkg}/{name}'
    inner = _type_string(desc[1][0])
    return f'{inner}[{ftype[2]}]' if kind == 'array' else f'sequence<{inner}>'


def get_message(ros_type: str) -> type:
    """Return the message class for a ROS type name.

    Accepts ``'sensor_msgs/msg/JointState'`` or ``'sensor_msgs/JointState'``. Raises
    :class:`ModelError` for an unknown type.
    """
    parts = ros_type.split('/')
    if len(parts) == 2:
        ros_type = f'{parts[0]}/msg/{parts[1]}'
    if ros_type in _classes:
        return _classes[ros_type]
    fields = _fields_of(ros_type)
    consts, _ = _store.fielddefs[ros_type]
    name = ros_type.rsplit('/', 1)[1]
    bases = (IdlStruct,)
    namespace = IdlMeta.__prepare__(name, bases, typename=dds_type_name(ros_type))
    for fname, ftype in fields:
        namespace['__annotations__'][fname] = _idl_annotation(ftype)
        namespace[fname] = _default(ros_type, fname, ftype)
    namespace['__module__'] = '.'.join(ros_type.split('/')[:2])
    namespace['__qualname__'] = name
    cls = dataclasses.dataclass(IdlMeta(name, bases, namespace))
    cls.__ros_type__ = ros_type
    for method in ('serialize', 'deserialize', 'get_fields_and_field_types'):
        setattr(cls, method, RosMessage.__dict__[method])
    for cname, ctype, cvalue in consts:
        if ctype == 'byte' and isinstance(cvalue, int):
            cvalue = bytes([cvalue])
        setattr(cls, cname, cvalue)
    _classes[ros_type] = cls
    return cls


@cache
def _codec(ros_type: str, endian: str):
    return generate_codec(ros_type, _fields_of, get_message, endian)


def is_message(obj: Any) -> bool:
    """True for an instance of a generated message class."""
    return bool(getattr(type(obj), '__ros_type__', '')) and isinstance(obj, IdlStruct)


def ros_type_of(msg_or_cls: Any) -> str:
    """ROS type name (``'pkg/msg/T'``) of a message instance or class."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    ros_type = getattr(cls, '__ros_type__', '')
    if not ros_type:
        raise InputError('msg_type', cls, 'not a ROS message class of this runtime')
    return ros_type


def serializer(msg_type: type) -> Callable[[Any], bytes]:
    """The generated ``serialize(msg) -> bytes`` function of a message class (fast path)."""
    return _codec(ros_type_of(msg_type), '<')[0]


def deserializer(msg_type: type) -> Callable[[Any, int], tuple[Any, int]]:
    """The generated little-endian ``deserialize(data, 4) -> (msg, end)`` of a class."""
    return _codec(ros_type_of(msg_type), '<')[1]


def serialize_message(msg: Any) -> bytes:
    """CDR bytes of ``msg`` with the encapsulation header ``00 01 00 00`` (XCDR1 LE)."""
    return _codec(ros_type_of(msg), '<')[0](msg)


def deserialize_message(data: bytes | bytearray | memoryview, msg_type: type) -> Any:
    """Decode CDR bytes (with encapsulation header, LE or BE) into an instance of ``msg_type``."""
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        raise InputError('data', bytes(data[:4]), 'not an XCDR1 (plain CDR) payload')
    endian = '<' if data[1] == 1 else '>'
    try:
        return _codec(ros_type_of(msg_type), endian)[1](data, 4)[0]
    except (IndexError, ValueError, UnicodeDecodeError, TypeError, struct.error) as exc:
        raise InputError('data', f'{len(data)} bytes', f'cannot decode {msg_type}: {exc}') from exc


def type_hash(ros_type: str) -> str:
    """RIHS01 type hash (``'RIHS01_<hex>'``), as ROS 2 Jazzy announces in endpoint user data."""
    return _store.hash_rihs01(ros_type)


@cache
def get_module(package: str) -> _pytypes.SimpleNamespace:
    """A ``<package>.msg``-like namespace with every class of ``package`` we know of."""
    prefix = f'{package}/msg/'
    names = [t for t in _store.fielddefs if t.startswith(prefix)]
    if not names:
        raise ModelError(f'unknown ROS message package {package!r}', name=package)
    return _pytypes.SimpleNamespace(**{t[len(prefix) :]: get_message(t) for t in names})


@dataclasses.dataclass(frozen=True)
class ServiceTypes:
    """A service type (``srv_type.Request``/``Response`` as rclpy) and its DDS wire structs.

    ``request_wire``/``response_wire`` are the DDS topic types rmw_cyclonedds uses: type names
    ``<pkg>::srv::dds_::<Srv>_Request_``/``_Response_``, with the request header
    (``cdds_request_header_t``: ``uint64 guid``, ``int64 seq``) in front of the fields.
    """

    name: str
    Request: type
    Response: type
    request_wire: type
    response_wire: type


_services: dict[str, ServiceTypes] = {}


def _wire_struct(ros_type: str) -> type:
    """IdlStruct of ``ros_type`` (a service request or response) with the request header."""
    name = ros_type.rsplit('/', 1)[1]
    bases = (IdlStruct,)
    namespace = IdlMeta.__prepare__(name, bases, typename=dds_type_name(ros_type))
    namespace['__annotations__']['guid'] = idl.uint64
    namespace['guid'] = dataclasses.field(default=0)
    namespace['__annotations__']['seq'] = idl.int64
    namespace['seq'] = dataclasses.field(default=0)
    for fname, ftype in _fields_of(ros_type):
        namespace['__annotations__'][fname] = _idl_annotation(ftype)
        namespace[fname] = _default(ros_type, fname, ftype)
    namespace['__module__'] = __name__
    namespace['__qualname__'] = f'{name}Wire'
    return dataclasses.dataclass(IdlMeta(f'{name}Wire', bases, namespace))


def register_service(srv_type: str, definition: str) -> ServiceTypes:
    """Register a ``.srv`` definition (request ``---`` response) as ``'pkg/srv/Name'``.

    Message types the definition refers to must be known (the Jazzy type store has them).
    """
    if srv_type in _services:
        return _services[srv_type]
    pkg, kind, name = srv_type.split('/')
    request_text, response_text = definition.split('\n---\n')
    for suffix, text in (('Request', request_text), ('Response', response_text)):
        # rosbags names every type pkg/msg/Name: parse under that name, store as pkg/srv/...
        parsed = get_types_from_msg(text, f'{pkg}/msg/{name}_{suffix}')
        _store.fielddefs[f'{pkg}/{kind}/{name}_{suffix}'] = parsed[f'{pkg}/msg/{name}_{suffix}']
    request, response = f'{srv_type}_Request', f'{srv_type}_Response'
    types = ServiceTypes(
        srv_type,
        get_message(request),
        get_message(response),
        _wire_struct(request),
        _wire_struct(response),
    )
    _services[srv_type] = types
    return types


def get_service(srv_type: str) -> ServiceTypes:
    """A registered service type (see :func:`register_service`)."""
    if srv_type not in _services:
        raise ModelError(f'unknown ROS service type {srv_type!r}', name=srv_type)
    return _services[srv_type]


for _t in USED_TYPES:
    get_message(_t)
