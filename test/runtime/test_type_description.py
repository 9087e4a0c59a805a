"""``~/get_type_description`` of a node process, called by a plain Cyclone DDS client.

The client asks for the type of the node's ``joint_states`` with the RIHS01 hash the node
announces in that writer's user data (``typehash=...;``, as rmw_cyclonedds in Jazzy). The answer
must be REP-2011's description of ``sensor_msgs/msg/JointState``: hashed again here (the JSON of
type_description + referenced_type_descriptions without default values, sha256, as
rosidl_generator_type_description does) it gives the announced hash back. Failure texts are
rcl's (``rcl_node_type_description_service_handle_request``, ``rcl/src/rcl/node.c``).
"""

from dataclasses import dataclass
import hashlib
import json

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int64, sequence, uint8, uint64
from cyclonedds.qos import Policy
from dds_helpers import PlainClient, Proc, new_domain, take_until
import pytest

from collidability_ros.runtime.dds.discovery import loopback_environment

_MSG = 'type_description_interfaces::msg::dds_::'
_SRV = 'type_description_interfaces::srv::dds_::'


@dataclass
class FieldType_(IdlStruct, typename=f'{_MSG}FieldType_'):  # noqa: N801
    type_id: uint8
    capacity: uint64
    string_capacity: uint64
    nested_type_name: str


@dataclass
class Field_(IdlStruct, typename=f'{_MSG}Field_'):  # noqa: N801
    name: str
    type: FieldType_
    default_value: str


@dataclass
class IndividualTypeDescription_(IdlStruct, typename=f'{_MSG}IndividualTypeDescription_'):  # noqa: N801
    type_name: str
    fields: sequence[Field_]


@dataclass
class TypeDescription_(IdlStruct, typename=f'{_MSG}TypeDescription_'):  # noqa: N801
    type_description: IndividualTypeDescription_
    referenced_type_descriptions: sequence[IndividualTypeDescription_]


@dataclass
class TypeSource_(IdlStruct, typename=f'{_MSG}TypeSource_'):  # noqa: N801
    type_name: str
    encoding: str
    raw_file_contents: str


@dataclass
class KeyValue_(IdlStruct, typename=f'{_MSG}KeyValue_'):  # noqa: N801
    key: str
    value: str


@dataclass
class GetTypeDescriptionRequest(IdlStruct, typename=f'{_SRV}GetTypeDescription_Request_'):
    guid: uint64
    seq: int64
    type_name: str
    type_hash: str
    include_type_sources: bool


@dataclass
class GetTypeDescriptionReply(IdlStruct, typename=f'{_SRV}GetTypeDescription_Response_'):
    guid: uint64
    seq: int64
    successful: bool
    failure_reason: str
    type_description: TypeDescription_
    type_sources: sequence[TypeSource_]
    extra_information: sequence[KeyValue_]


# type_description_interfaces/msg/FieldType constants (REP 2011)
NESTED, DOUBLE, STRING, UNBOUNDED_SEQUENCE = 1, 11, 17, 144


def rihs01(description: TypeDescription_) -> str:
    def individual(d: IndividualTypeDescription_) -> dict:
        return {
            'type_name': d.type_name,
            'fields': [
                {
                    'name': f.name,
                    'type': {
                        'type_id': f.type.type_id,
                        'capacity': f.type.capacity,
                        'string_capacity': f.type.string_capacity,
                        'nested_type_name': f.type.nested_type_name,
                    },
                }
                for f in d.fields
            ],
        }

    hashable = {
        'type_description': individual(description.type_description),
        'referenced_type_descriptions': [
            individual(d) for d in description.referenced_type_descriptions
        ],
    }
    return 'RIHS01_' + hashlib.sha256(json.dumps(hashable).encode()).hexdigest()


@pytest.fixture
def talker():
    domain = new_domain()
    # named after its domain, so that no other suite's node can answer in its place
    name = f'talker_{domain}'
    proc = Proc.node('talker', loopback_environment(domain), '-r', f'__node:={name}')
    assert proc.wait_line('READY') is not None, proc.text
    yield DomainParticipant(domain), proc, name
    proc.stop()


def test_type_description_of_a_topic_type_hashes_to_the_announced_hash(talker):
    participant, proc, name = talker
    writer = take_until(
        participant,
        BuiltinDataReader(participant, BuiltinTopicDcpsPublication),
        lambda e: e if e.topic_name == 'rt/joint_states' else None,
    )
    assert writer is not None, proc.text
    announced = dict(
        item.split('=', 1)
        for item in writer.qos[Policy.Userdata].data.decode().split(';')
        if '=' in item
    )['typehash']
    client = PlainClient(
        participant,
        f'/{name}/get_type_description',
        GetTypeDescriptionRequest,
        GetTypeDescriptionReply,
    )
    reply = client.call(
        type_name='sensor_msgs/msg/JointState', type_hash=announced, include_type_sources=True
    )
    assert (reply.successful, reply.failure_reason) == (True, '')
    main = reply.type_description.type_description
    assert main.type_name == 'sensor_msgs/msg/JointState'
    assert [(f.name, f.type.type_id, f.type.nested_type_name) for f in main.fields] == [
        ('header', NESTED, 'std_msgs/msg/Header'),
        ('name', UNBOUNDED_SEQUENCE + STRING, ''),
        ('position', UNBOUNDED_SEQUENCE + DOUBLE, ''),
        ('velocity', UNBOUNDED_SEQUENCE + DOUBLE, ''),
        ('effort', UNBOUNDED_SEQUENCE + DOUBLE, ''),
    ]
    referenced = [d.type_name for d in reply.type_description.referenced_type_descriptions]
    assert referenced == ['builtin_interfaces/msg/Time', 'std_msgs/msg/Header']
    assert rihs01(reply.type_description) == announced

    unused = client.call(
        type_name='std_msgs/msg/Bool', type_hash='RIHS01_' + '0' * 64, include_type_sources=False
    )
    assert (unused.successful, unused.failure_reason) == (
        False,
        'Type not currently in use by this node',
    )
    bad = client.call(type_name='x', type_hash='not-a-hash', include_type_sources=False)
    assert (bad.successful, bad.failure_reason) == (False, 'Failed to parse type hash')
