"""``~/get_type_description``: Jazzy's type description service, for the message types in use.

As rcl's ``rcl_node_type_description_service_handle_request`` (``rcl/src/rcl/node.c``): the
request names a type and its RIHS01 hash; the node looks the hash up among the types its
publishers and subscriptions use (rcl's node type cache) and answers the
``type_description_interfaces/msg/TypeDescription`` of that type: the type and every type it
refers to (sorted by name), each field with the REP-2011 ``FieldType`` (``type_id`` with the
array/bounded/unbounded-sequence offsets 48/96/144, ``capacity``, ``string_capacity``,
``nested_type_name``) and an empty ``default_value``. This is the structure the RIHS01 hash is
computed over, so hashing the answer gives the announced ``typehash`` back. Failure reasons are
rcl's (``Failed to parse type hash``, ``Type not currently in use by this node``).

Differences from rcl: ``type_sources`` stays empty (the ``.msg`` file texts are not available
here, only their field definitions); service types are not in the cache (their RIHS01 hash
covers the request, response and event messages). As in rclpy, the node starts this service
only when its read-only parameter ``start_type_description_service`` (default true) is true.
"""

from __future__ import annotations

import re
from typing import Any

from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import TIDMAP

from collidability_ros.runtime.dds import interfaces

__all__ = ['SERVICE_TYPE', 'type_description', 'TypeDescriptionService']

SERVICE_TYPE = 'type_description_interfaces/srv/GetTypeDescription'
interfaces.register_service(
    SERVICE_TYPE,
    # Jazzy's GetTypeDescription.srv (the request default "include_type_sources true" is not
    # kept by the parser; it only matters for requests built here)
    'string type_name\nstring type_hash\nbool include_type_sources\n---\n'
    'bool successful\nstring failure_reason\n'
    'type_description_interfaces/TypeDescription type_description\n'
    'type_description_interfaces/TypeSource[] type_sources\n'
    'type_description_interfaces/KeyValue[] extra_information\n',
)
_HASH = re.compile(r'^RIHS01_[0-9a-f]{64}$')
_msg = interfaces.get_message


def _field_type(desc: tuple) -> tuple[int, int, int, str]:
    """``(type_id, capacity, string_capacity, nested_type_name)`` of a rosbags field."""
    offset = capacity = 0
    if desc[0] == Nodetype.ARRAY:
        offset, capacity = 48, desc[1][1]
        desc = desc[1][0]
    elif desc[0] == Nodetype.SEQUENCE:
        bound = desc[1][1]
        offset, capacity = (96, bound) if bound else (144, 0)
        desc = desc[1][0]
    kind, rest = desc
    if kind == Nodetype.NAME:
        return offset + 1, capacity, 0, rest
    name, string_bound = rest
    if name == 'string' and string_bound:
        return offset + TIDMAP['bounded_string'], capacity, string_bound, ''
    return offset + TIDMAP[name], capacity, 0, ''


def _individual(ros_type: str, referenced: dict[str, Any]) -> Any:
    fielddefs = interfaces._store.fielddefs[ros_type][1] or [
        ('structure_needs_at_least_one_member', (Nodetype.BASE, ('uint8', 0)))
    ]
    fields = []
    for name, desc in fielddefs:
        type_id, capacity, string_capacity, nested = _field_type(desc)
        if nested and nested not in referenced:
            referenced[nested] = None  # reserve (recursive types), then fill
            referenced[nested] = _individual(nested, referenced)
        fields.append(
            _msg('type_description_interfaces/msg/Field')(
                name=name,
                type=_msg('type_description_interfaces/msg/FieldType')(
                    type_id=type_id,
                    capacity=capacity,
                    string_capacity=string_capacity,
                    nested_type_name=nested,
                ),
                default_value='',
            )
        )
    return _msg('type_description_interfaces/msg/IndividualTypeDescription')(
        type_name=ros_type, fields=fields
    )


def type_description(ros_type: str) -> Any:
    """``type_description_interfaces/msg/TypeDescription`` of a message type."""
    referenced: dict[str, Any] = {}
    main = _individual(ros_type, referenced)
    return _msg('type_description_interfaces/msg/TypeDescription')(
        type_description=main,
        referenced_type_descriptions=[
            referenced[name] for name in sorted(referenced) if name != ros_type
        ],
    )


class TypeDescriptionService:
    """``~/get_type_description`` on ``node`` for the types of its topics."""

    def __init__(self, node):
        self._node = node
        node.create_service(
            interfaces.get_service(SERVICE_TYPE), '~/get_type_description', self._handle
        )

    def _types_in_use(self) -> dict[str, str]:
        endpoints = list(self._node.publishers) + list(self._node.subscriptions)
        ros_types = {interfaces.ros_type_of(e.msg_type) for e in endpoints}
        return {interfaces.type_hash(t): t for t in ros_types}

    def _handle(self, request, response):
        response.successful = False
        if not _HASH.match(request.type_hash):
            response.failure_reason = 'Failed to parse type hash'
            return response
        ros_type = self._types_in_use().get(request.type_hash)
        if ros_type is None:
            response.failure_reason = 'Type not currently in use by this node'
            return response
        response.type_description = type_description(ros_type)
        response.successful = True
        return response
