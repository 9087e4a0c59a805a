"""Our processes' entries on ``ros_discovery_info``, read by a plain Cyclone DDS program.

What ``ros2 node list`` / ``ros2 node info`` read (rmw_dds_common's graph cache): the
``rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_`` samples on the DDS topic
``ros_discovery_info`` (reliable, transient local; ``rmw_cyclonedds_cpp/src/rmw_node.cpp``,
``rmw_context_impl_s::init``). The GIDs in them are checked against DDS's own discovery data
(the built-in DCPSParticipant/DCPSPublication/DCPSSubscription topics): a GID is the entity's
16-byte GUID (``get_entity_gid``), so each of the node's topics and services must appear with
the key of the DDS endpoint that serves it. The types below are hand-written from Jazzy's
``rmw_dds_common/msg/*.msg`` (``Gid.msg``: ``char[16] data``). No postponed annotations here:
cyclonedds resolves the IdlStruct annotations at run time.
"""

from dataclasses import dataclass

from cyclonedds.builtin import (
    BuiltinDataReader,
    BuiltinTopicDcpsParticipant,
    BuiltinTopicDcpsPublication,
    BuiltinTopicDcpsSubscription,
)
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, sequence, uint8
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from dds_helpers import Proc, new_domain, take_until
import pytest

from collidability_ros.runtime.dds.discovery import loopback_environment


@dataclass
class Gid_(IdlStruct, typename='rmw_dds_common::msg::dds_::Gid_'):  # noqa: N801
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo_(IdlStruct, typename='rmw_dds_common::msg::dds_::NodeEntitiesInfo_'):  # noqa: N801
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid_]
    writer_gid_seq: sequence[Gid_]


@dataclass
class ParticipantEntitiesInfo_(  # noqa: N801
    IdlStruct, typename='rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_'
):
    gid: Gid_
    node_entities_info_seq: sequence[NodeEntitiesInfo_]


@dataclass
class String_(IdlStruct, typename='std_msgs::msg::dds_::String_'):  # noqa: N801
    data: str


# rmw_cyclonedds' QoS for ros_discovery_info (its reader keeps all; one writer per process)
DISCOVERY_QOS = Qos(
    Policy.Reliability.Reliable(10**8),
    Policy.Durability.TransientLocal,
    Policy.History.KeepAll,
)


@pytest.fixture
def grapher():
    """A ``graph`` node process ``/graph_ns/grapher`` on a domain of its own."""
    domain = new_domain()
    proc = Proc.node(
        'graph',
        loopback_environment(domain),
        '-r',
        'test_node:__node:=grapher',
        '-r',
        '__ns:=/graph_ns',
    )
    assert proc.wait_line('READY') is not None, proc.text
    yield domain, proc
    proc.stop()


def _entry(sample, name: str):
    if not isinstance(sample, ParticipantEntitiesInfo_):
        return None
    for node in sample.node_entities_info_seq:
        if node.node_name == name:
            return sample, node
    return None


def _endpoints(participant, builtin, participant_gid: bytes, topics: set[str]) -> dict:
    """DDS key (16 bytes) of each of ``topics`` served by the participant with that GID."""
    reader = BuiltinDataReader(participant, builtin)
    found: dict[str, bytes] = {}

    def accept(sample):
        if sample.participant_key.bytes == participant_gid and sample.topic_name in topics:
            found[sample.topic_name] = sample.key.bytes
        return found if set(found) == topics else None

    return take_until(participant, reader, accept) or found


def test_nodes_and_endpoints_are_announced_with_their_dds_gids(grapher):
    domain, proc = grapher
    participant = DomainParticipant(domain)
    topic = Topic(participant, 'ros_discovery_info', ParticipantEntitiesInfo_)
    reader = DataReader(participant, topic, qos=DISCOVERY_QOS)
    found = take_until(participant, reader, lambda s: _entry(s, 'grapher'))
    assert found is not None, proc.text
    info, node = found
    assert (node.node_namespace, node.node_name) == ('/graph_ns', 'grapher')
    gid = bytes(info.gid.data)
    writers = {bytes(g.data) for g in node.writer_gid_seq}
    readers = {bytes(g.data) for g in node.reader_gid_seq}

    pubs = {
        'rt/graph_ns/chatter',
        'rr/graph_ns/grapher/get_parametersReply',
        'ros_discovery_info',
        'rt/rosout',
        'rt/parameter_events',
    }
    subs = {'rt/graph_ns/graph_cmd', 'rq/graph_ns/grapher/get_parametersRequest'}
    publications = _endpoints(participant, BuiltinTopicDcpsPublication, gid, pubs)
    subscriptions = _endpoints(participant, BuiltinTopicDcpsSubscription, gid, subs)
    # the participant GID is the participant that writes ros_discovery_info (found by its key)
    assert set(publications) == pubs and set(subscriptions) == subs
    assert publications['rt/graph_ns/chatter'] in writers
    assert publications['rr/graph_ns/grapher/get_parametersReply'] in writers
    assert subscriptions['rt/graph_ns/graph_cmd'] in readers
    assert subscriptions['rq/graph_ns/grapher/get_parametersRequest'] in readers
    # as an rclpy node: its /rosout and /parameter_events writers (rcl, rclpy's Node)
    assert publications['rt/rosout'] in writers
    assert publications['rt/parameter_events'] in writers
    # ros_discovery_info belongs to no node; 6 parameter services + get_type_description
    assert publications['ros_discovery_info'] not in writers
    assert (len(readers), len(writers)) == (1 + 7, 1 + 7 + 2)
    # the participant carries rmw_cyclonedds' "enclave=/;" user data
    ppant = take_until(
        participant,
        BuiltinDataReader(participant, BuiltinTopicDcpsParticipant),
        lambda p: p if p.key.bytes == gid else None,
    )
    assert ppant is not None and ppant.qos[Policy.Userdata].data == b'enclave=/;'


def test_entry_follows_endpoints_and_nodes_that_come_and_go(grapher):
    domain, proc = grapher
    participant = DomainParticipant(domain)
    reader = DataReader(
        participant,
        Topic(participant, 'ros_discovery_info', ParticipantEntitiesInfo_),
        qos=DISCOVERY_QOS,
    )
    first = take_until(participant, reader, lambda s: _entry(s, 'grapher'))
    assert first is not None, proc.text
    gid = bytes(first[0].gid.data)
    chatter = _endpoints(participant, BuiltinTopicDcpsPublication, gid, {'rt/graph_ns/chatter'})
    assert chatter['rt/graph_ns/chatter'] in {bytes(g.data) for g in first[1].writer_gid_seq}

    writer = DataWriter(
        participant,
        Topic(participant, 'rt/graph_ns/graph_cmd', String_),
        qos=Qos(
            Policy.Reliability.Reliable(10**8),
            Policy.Durability.TransientLocal,
            Policy.History.KeepLast(100),
        ),
    )
    writer.write(String_(data='change'))
    assert proc.wait_line('CHANGED') is not None, proc.text

    def changed(sample):
        # the late node appears first bare, then with each of its 7 services
        late = _entry(sample, 'late_node')
        if late is None or len(late[1].reader_gid_seq) < 7:
            return None
        return {n.node_name: n for n in sample.node_entities_info_seq}

    nodes = take_until(participant, reader, changed)
    assert nodes is not None, proc.text
    assert nodes['late_node'].node_namespace == '/graph_ns'
    assert chatter['rt/graph_ns/chatter'] not in {
        bytes(g.data) for g in nodes['grapher'].writer_gid_seq
    }
    late = nodes['late_node']
    # 7 services; writers: their 7 replies, /rosout and /parameter_events
    assert (len(late.reader_gid_seq), len(late.writer_gid_seq)) == (7, 7 + 2)
