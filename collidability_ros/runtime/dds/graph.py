"""The process's entry in the ROS graph: ``ParticipantEntitiesInfo`` on ``ros_discovery_info``.

As rmw_cyclonedds_cpp (``rmw_node.cpp``, ``rmw_context_impl_s::init``) with rmw_dds_common's
``Context`` (``add_node_graph``, ``add_publisher_graph``, ``add_subscriber_graph``,
``add_service_graph`` and the ``remove_*`` counterparts, each publishing the participant's
whole entry again):

* DDS topic ``ros_discovery_info`` (``avoid_ros_namespace_conventions``: no ``rt/`` prefix),
  type ``rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_``, QoS reliable, transient local,
  keep last 1 (late joiners such as ``ros2 node list`` get the current entry);
* ``gid``: the participant's GID; every node has its namespace, name, and the GIDs of its
  readers (subscriptions, service request readers) and writers (publishers, service reply
  writers). A GID is the entity's 16-byte DDS GUID (``get_entity_gid`` / ``convert_guid_to_gid``
  copy ``dds_guid_t.v``; Jazzy's ``rmw_dds_common/msg/Gid`` is ``char[16] data``).
"""

from __future__ import annotations

import threading
from typing import Any

from cyclonedds._clayer import ddspy_write
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.topic import Topic

from collidability_ros.runtime.dds import interfaces

__all__ = ['GraphPublisher', 'entity_gid', 'DISCOVERY_INFO_TOPIC', 'DISCOVERY_INFO_TYPE']

DISCOVERY_INFO_TOPIC = 'ros_discovery_info'
DISCOVERY_INFO_TYPE = 'rmw_dds_common/msg/ParticipantEntitiesInfo'


def entity_gid(entity: Any) -> bytes:
    """The ROS GID of a DDS entity: its 16-byte GUID, as rmw_cyclonedds' ``get_entity_gid``."""
    return entity.guid.bytes


class _NodeEntry:
    __slots__ = ('namespace', 'name', 'readers', 'writers')

    def __init__(self, namespace: str, name: str):
        self.namespace, self.name = namespace, name
        self.readers: list[bytes] = []
        self.writers: list[bytes] = []


class GraphPublisher:
    """Publishes this participant's nodes and endpoints, again after every change."""

    def __init__(self, participant):
        self._msg_type = interfaces.get_message(DISCOVERY_INFO_TYPE)
        self._gid_type = interfaces.get_message('rmw_dds_common/msg/Gid')
        self._node_type = interfaces.get_message('rmw_dds_common/msg/NodeEntitiesInfo')
        qos = Qos(
            Policy.Reliability.Reliable(max_blocking_time=100_000_000),
            Policy.Durability.TransientLocal,
            Policy.History.KeepLast(1),
            Policy.DataRepresentation(use_cdrv0_representation=True),
            Policy.Userdata(f'typehash={interfaces.type_hash(DISCOVERY_INFO_TYPE)};'.encode()),
        )
        self._topic = Topic(participant, DISCOVERY_INFO_TOPIC, self._msg_type)
        self._writer = DataWriter(participant, self._topic, qos)
        self.gid = entity_gid(participant)
        self._nodes: dict[int, _NodeEntry] = {}
        self._lock = threading.Lock()
        self._closed = False
        self._publish()

    @property
    def writer(self) -> DataWriter:
        """The ``ros_discovery_info`` writer."""
        return self._writer

    def message(self) -> Any:
        """The current ``ParticipantEntitiesInfo``."""
        gid = self._gid_type
        return self._msg_type(
            gid=gid(data=list(self.gid)),
            node_entities_info_seq=[
                self._node_type(
                    node_namespace=n.namespace,
                    node_name=n.name,
                    reader_gid_seq=[gid(data=list(g)) for g in n.readers],
                    writer_gid_seq=[gid(data=list(g)) for g in n.writers],
                )
                for n in self._nodes.values()
            ],
        )

    def _publish(self) -> None:
        if self._closed:
            return
        data = interfaces.serialize_message(self.message())
        pad = -len(data) % 4
        if pad:
            data = data[:3] + bytes([pad]) + data[4:] + bytes(pad)
        ddspy_write(self._writer._ref, data)

    def add_node(self, key: int, namespace: str, name: str) -> None:
        """Add a node (``key``: any id unique per node), then publish."""
        with self._lock:
            self._nodes[key] = _NodeEntry(namespace, name)
            self._publish()

    def remove_node(self, key: int) -> None:
        """Remove a node and its endpoints, then publish."""
        with self._lock:
            if self._nodes.pop(key, None) is not None:
                self._publish()

    def add_endpoints(
        self, key: int, readers: tuple[bytes, ...] = (), writers: tuple[bytes, ...] = ()
    ) -> None:
        """Associate reader/writer GIDs with a node, then publish."""
        with self._lock:
            node = self._nodes.get(key)
            if node is None:
                return
            node.readers.extend(readers)
            node.writers.extend(writers)
            self._publish()

    def remove_endpoints(
        self, key: int, readers: tuple[bytes, ...] = (), writers: tuple[bytes, ...] = ()
    ) -> None:
        """Dissociate reader/writer GIDs from a node, then publish."""
        with self._lock:
            node = self._nodes.get(key)
            if node is None:
                return
            node.readers[:] = [g for g in node.readers if g not in readers]
            node.writers[:] = [g for g in node.writers if g not in writers]
            self._publish()

    def close(self) -> None:
        """Stop publishing (the participant is going away)."""
        with self._lock:
            self._closed = True
