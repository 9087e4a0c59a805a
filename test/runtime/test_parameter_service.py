"""A node's parameter services, called by a plain Cyclone DDS client the way rmw_cyclonedds does.

The client is stock cyclonedds with hand-written types (Jazzy's ``rcl_interfaces/srv/*.srv`` and
``msg/*.msg``), laid out as rmw_cyclonedds_cpp puts requests on the wire: topics
``rq/<node>/<service>Request`` / ``rr/<node>/<service>Reply``, type names
``rcl_interfaces::srv::dds_::<Srv>_Request_`` / ``_Response_``, and every sample starting with
``cdds_request_header_t`` (``serdata.hpp``: ``uint64 guid``, ``int64 seq``; ``rmw_send_request``
puts the request writer's instance handle and a counter there, ``rmw_send_response`` echoes both).
The server is a real ``obstacle_tracker`` process with the paper's parameter file; answers are
judged against that file and the parameter table of ``core/config/params.py``, and the refusals
against rclpy's texts (``rclpy/node.py`` ``_apply_descriptor``; ``rclpy/exceptions.py``).
"""

from pathlib import Path
import sys

from cyclonedds.domain import DomainParticipant
from dds_helpers import REPO, PlainClient, Proc, new_domain
from param_client import (
    DescribeParametersReply,
    DescribeParametersRequest,
    GetParametersReply,
    GetParametersRequest,
    GetParameterTypesReply,
    GetParameterTypesRequest,
    ListParametersReply,
    ListParametersRequest,
    Parameter_,
    SetParametersAtomicallyReply,
    SetParametersAtomicallyRequest,
    SetParametersReply,
    SetParametersRequest,
    value,
)
import pytest
import yaml

from collidability_ros.core.config.params import TRACKER
from collidability_ros.runtime.dds.discovery import loopback_environment

PARAMS_FILE = Path(REPO) / 'config' / 'paper_kinematic.yaml'
NODE = '/obstacle_tracker'


@pytest.fixture(scope='module')
def tracker():
    """An obstacle_tracker process with the paper's parameters; a plain participant."""
    domain = new_domain()
    proc = Proc(
        [
            sys.executable,
            '-m',
            'collidability_ros.nodes.obstacle_tracker',
            '--ros-args',
            '--params-file',
            str(PARAMS_FILE),
        ],
        loopback_environment(domain),
    )
    participant = DomainParticipant(domain)
    yield participant, proc
    proc.stop()


@pytest.fixture(scope='module')
def file_params():
    return yaml.safe_load(PARAMS_FILE.read_text())['obstacle_tracker']['ros__parameters']


def client(participant, service: str, request_type, reply_type) -> PlainClient:
    return PlainClient(participant, f'{NODE}/{service}', request_type, reply_type)


def test_get_parameters_returns_the_files_values(tracker, file_params):
    participant, proc = tracker
    get = client(participant, 'get_parameters', GetParametersRequest, GetParametersReply)
    reply = get.call(names=['publish_rate_hz', 'source', 'obstacles.names', 'use_sim_time'])
    rate, source, names, sim_time = reply.values
    assert (rate.type, rate.double_value) == (3, file_params['publish_rate_hz'])
    assert (source.type, source.string_value) == (4, file_params['source'])
    assert (names.type, names.string_array_value) == (9, file_params['obstacles']['names'])
    assert (sim_time.type, sim_time.bool_value) == (1, False)
    item = get.call(names=['obstacles.oncoming.position_m']).values[0]
    assert item.type == 8
    assert item.double_array_value == file_params['obstacles']['oncoming']['position_m']
    # rclpy: one unknown name empties the whole answer
    assert get.call(names=['publish_rate_hz', 'no_such_parameter']).values == []


def test_get_parameter_types(tracker):
    participant, _ = tracker
    types = client(
        participant, 'get_parameter_types', GetParameterTypesRequest, GetParameterTypesReply
    )
    reply = types.call(names=['publish_rate_hz', 'noise.seed', 'source', 'obstacles.names'])
    assert list(reply.types) == [3, 2, 4, 9]  # rcl_interfaces/msg/ParameterType
    assert list(types.call(names=['no_such_parameter']).types) == []


def test_describe_parameters_gives_the_declared_descriptions_units_and_ranges(tracker):
    participant, _ = tracker
    describe = client(
        participant, 'describe_parameters', DescribeParametersRequest, DescribeParametersReply
    )
    reply = describe.call(names=['publish_rate_hz', 'noise.seed', 'source'])
    rate, seed, source = reply.descriptors
    rate_spec, seed_spec, source_spec = (
        TRACKER.spec(n) for n in ('publish_rate_hz', 'noise.seed', 'source')
    )
    # read_only false: the node's set-parameters callback refuses a structural one with the
    # reason (nodes/live_parameters.py), which the constraints state too
    assert (rate.name, rate.type, rate.read_only) == ('publish_rate_hz', 3, False)
    assert rate.description == rate_spec.description and '[Hz]' in rate.description
    assert rate.additional_constraints.startswith(rate_spec.allowed() + '; ')
    assert 'read-only while the node runs' in rate.additional_constraints
    assert [(r.from_value, r.to_value) for r in rate.floating_point_range] == [
        (rate_spec.min_value, sys.float_info.max)  # no upper bound: the largest double
    ]
    assert rate.integer_range == []
    assert (seed.type, seed.description) == (2, seed_spec.description)
    assert [(r.from_value, r.to_value) for r in seed.integer_range] == [
        (seed_spec.min_value, 2**63 - 1)
    ]
    assert (source.type, source.description) == (4, source_spec.description)
    assert all(c in source.additional_constraints for c in source_spec.choices)
    assert describe.call(names=['source', 'no_such_parameter']).descriptors == []


def test_list_parameters_by_prefix_and_depth(tracker):
    participant, _ = tracker
    lister = client(participant, 'list_parameters', ListParametersRequest, ListParametersReply)
    everything = lister.call(prefixes=[], depth=0).result  # DEPTH_RECURSIVE
    expected = {s.name for s in TRACKER.params} | {'use_sim_time'}
    for item in ('oncoming', 'receding'):
        expected |= {s.name.replace('{item}', item) for s in TRACKER.items[0][1]}
    assert expected <= set(everything.names)
    assert {'obstacles', 'obstacles.oncoming', 'noise', 'kalman'} <= set(everything.prefixes)
    top = lister.call(prefixes=[], depth=1).result
    assert set(top.names) == {n for n in everything.names if '.' not in n}
    under = lister.call(prefixes=['obstacles'], depth=1).result
    assert (list(under.names), list(under.prefixes)) == (['obstacles.names'], ['obstacles'])
    deep = lister.call(prefixes=['obstacles.oncoming'], depth=0).result
    assert set(deep.names) == {n for n in expected if n.startswith('obstacles.oncoming.')}


def test_set_parameters_is_refused_as_rclpy_refuses_read_only_and_undeclared(tracker):
    participant, _ = tracker
    setter = client(participant, 'set_parameters', SetParametersRequest, SetParametersReply)
    rate = Parameter_('publish_rate_hz', value(type=3, double_value=5.0))
    unknown = Parameter_('no_such_parameter', value(type=3, double_value=1.0))
    sim_time = Parameter_('start_type_description_service', value(type=1, bool_value=False))
    results = setter.call(parameters=[rate, unknown, sim_time]).results
    structural = (
        "parameter 'obstacle_tracker.publish_rate_hz' is read-only while the node runs: it "
        "sets the node's period and timers at start-up; restart the node with the new value"
    )
    assert [(r.successful, r.reason) for r in results] == [
        (False, structural),  # the node's callback (nodes/live_parameters.py)
        (False, "Invalid access to undeclared parameter(s): ['no_such_parameter']"),
        # a read-only descriptor: rclpy's own text (Node._apply_descriptor)
        (False, 'Trying to set a read-only parameter: start_type_description_service.'),
    ]
    atomic = client(
        participant,
        'set_parameters_atomically',
        SetParametersAtomicallyRequest,
        SetParametersAtomicallyReply,
    )
    result = atomic.call(parameters=[rate]).result
    assert (result.successful, result.reason) == (False, structural)
    get = client(participant, 'get_parameters', GetParametersRequest, GetParametersReply)
    assert get.call(names=['publish_rate_hz']).values[0].double_value == 100.0  # unchanged


def test_a_malformed_parameter_is_refused_and_the_node_keeps_serving(tracker):
    participant, _ = tracker
    setter = client(participant, 'set_parameters', SetParametersRequest, SetParametersReply)
    bogus = Parameter_('use_sim_time', value(type=42))  # 42: no rcl_interfaces ParameterType
    (result,) = setter.call(parameters=[bogus]).results
    assert not result.successful and '42' in result.reason
    get = client(participant, 'get_parameters', GetParametersRequest, GetParametersReply)
    assert get.call(names=['use_sim_time']).values[0].type == 1
