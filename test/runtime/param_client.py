"""A parameter client as ``ros2 param`` is one, on plain Cyclone DDS with rmw_cyclonedds' layout.

Hand-written types of Jazzy's ``rcl_interfaces/srv/*.srv`` and ``msg/*.msg``, laid out as
rmw_cyclonedds_cpp puts requests on the wire (see :class:`dds_helpers.PlainClient`), and
:class:`ParamClient`, whose :meth:`ParamClient.dump` follows ros2cli's
``ros2param/verb/dump.py`` (Jazzy): every listed name, values by ``ros2param.api.get_value``,
nested at the dots under ``{node name: {ros__parameters: ...}}``, ``yaml.dump`` with
``default_flow_style=False``.
"""

from dataclasses import dataclass
from typing import Any

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import byte, float64, int32, int64, sequence, uint8, uint32, uint64
from cyclonedds.qos import Policy, Qos
from dds_helpers import PlainClient
import yaml

# -- rcl_interfaces messages ------------------------------------------------------------------


@dataclass
class ParameterValue_(IdlStruct, typename='rcl_interfaces::msg::dds_::ParameterValue_'):  # noqa: N801
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[byte]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


def value(**fields) -> ParameterValue_:
    base = dict(
        type=0,
        bool_value=False,
        integer_value=0,
        double_value=0.0,
        string_value='',
        byte_array_value=[],
        bool_array_value=[],
        integer_array_value=[],
        double_array_value=[],
        string_array_value=[],
    )
    return ParameterValue_(**{**base, **fields})


@dataclass
class Parameter_(IdlStruct, typename='rcl_interfaces::msg::dds_::Parameter_'):  # noqa: N801
    name: str
    value: ParameterValue_


@dataclass
class FloatingPointRange_(IdlStruct, typename='rcl_interfaces::msg::dds_::FloatingPointRange_'):  # noqa: N801
    from_value: float64
    to_value: float64
    step: float64


@dataclass
class IntegerRange_(IdlStruct, typename='rcl_interfaces::msg::dds_::IntegerRange_'):  # noqa: N801
    from_value: int64
    to_value: int64
    step: uint64


@dataclass
class ParameterDescriptor_(IdlStruct, typename='rcl_interfaces::msg::dds_::ParameterDescriptor_'):  # noqa: N801
    name: str
    type: uint8
    description: str
    additional_constraints: str
    read_only: bool
    dynamic_typing: bool
    floating_point_range: sequence[FloatingPointRange_]
    integer_range: sequence[IntegerRange_]


@dataclass
class SetParametersResult_(IdlStruct, typename='rcl_interfaces::msg::dds_::SetParametersResult_'):  # noqa: N801
    successful: bool
    reason: str


@dataclass
class ListParametersResult_(  # noqa: N801
    IdlStruct, typename='rcl_interfaces::msg::dds_::ListParametersResult_'
):
    names: sequence[str]
    prefixes: sequence[str]


# -- service samples: cdds_request_header_t (guid, seq), then the fields ----------------------

_SRV = 'rcl_interfaces::srv::dds_::'


@dataclass
class GetParametersRequest(IdlStruct, typename=f'{_SRV}GetParameters_Request_'):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParametersReply(IdlStruct, typename=f'{_SRV}GetParameters_Response_'):
    guid: uint64
    seq: int64
    values: sequence[ParameterValue_]


@dataclass
class GetParameterTypesRequest(IdlStruct, typename=f'{_SRV}GetParameterTypes_Request_'):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParameterTypesReply(IdlStruct, typename=f'{_SRV}GetParameterTypes_Response_'):
    guid: uint64
    seq: int64
    types: sequence[uint8]


@dataclass
class DescribeParametersRequest(IdlStruct, typename=f'{_SRV}DescribeParameters_Request_'):
    guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class DescribeParametersReply(IdlStruct, typename=f'{_SRV}DescribeParameters_Response_'):
    guid: uint64
    seq: int64
    descriptors: sequence[ParameterDescriptor_]


@dataclass
class ListParametersRequest(IdlStruct, typename=f'{_SRV}ListParameters_Request_'):
    guid: uint64
    seq: int64
    prefixes: sequence[str]
    depth: uint64


@dataclass
class ListParametersReply(IdlStruct, typename=f'{_SRV}ListParameters_Response_'):
    guid: uint64
    seq: int64
    result: ListParametersResult_


@dataclass
class SetParametersRequest(IdlStruct, typename=f'{_SRV}SetParameters_Request_'):
    guid: uint64
    seq: int64
    parameters: sequence[Parameter_]


@dataclass
class SetParametersReply(IdlStruct, typename=f'{_SRV}SetParameters_Response_'):
    guid: uint64
    seq: int64
    results: sequence[SetParametersResult_]


@dataclass
class SetParametersAtomicallyRequest(
    IdlStruct, typename=f'{_SRV}SetParametersAtomically_Request_'
):
    guid: uint64
    seq: int64
    parameters: sequence[Parameter_]


@dataclass
class SetParametersAtomicallyReply(IdlStruct, typename=f'{_SRV}SetParametersAtomically_Response_'):
    guid: uint64
    seq: int64
    result: SetParametersResult_


#: rcl_interfaces/msg/ParameterType values -> the ParameterValue_ field holding the value.
FIELDS = {
    1: 'bool_value',
    2: 'integer_value',
    3: 'double_value',
    4: 'string_value',
    5: 'byte_array_value',
    6: 'bool_array_value',
    7: 'integer_array_value',
    8: 'double_array_value',
    9: 'string_array_value',
}


def python_value(msg: ParameterValue_) -> Any:
    """The Python value of a ParameterValue_ (``ros2param.api.get_value``: arrays as lists)."""
    if msg.type == 0:
        return None
    got = getattr(msg, FIELDS[msg.type])
    return list(got) if msg.type >= 5 else got


def value_msg(python: Any) -> ParameterValue_:
    """A ParameterValue_ of a bool, int, float, str or a non-empty list of one of those."""
    kinds = {bool: 1, int: 2, float: 3, str: 4}
    if isinstance(python, list | tuple):
        kind = kinds[type(python[0])] + 5
        return value(type=kind, **{FIELDS[kind]: list(python)})
    kind = kinds[type(python)]
    return value(type=kind, **{FIELDS[kind]: python})


def _insert(tree: dict, key: str, item: Any) -> None:
    """``DumpVerb.insert_dict``: nest at the first dot, recursively."""
    head, _, rest = key.partition('.')
    if rest:
        _insert(tree.setdefault(head, {}), rest, item)
    else:
        tree[key] = item


class ParamClient:
    """The six parameter services of one node (``/name``), called as ``ros2 param`` does."""

    def __init__(self, participant, node: str):
        self.node = node
        self._clients: dict[str, PlainClient] = {}
        self._participant = participant

    def _client(self, service: str, request, reply) -> PlainClient:
        if service not in self._clients:
            self._clients[service] = PlainClient(
                self._participant, f'{self.node}/{service}', request, reply
            )
        return self._clients[service]

    def names(self) -> list[str]:
        """Every parameter name (``list_parameters``, recursive)."""
        lister = self._client('list_parameters', ListParametersRequest, ListParametersReply)
        return list(lister.call(prefixes=[], depth=0).result.names)

    def get(self, names: list[str]) -> list[ParameterValue_]:
        """``get_parameters``: [] if one name is unknown or has no value (as rclpy)."""
        getter = self._client('get_parameters', GetParametersRequest, GetParametersReply)
        return list(getter.call(names=list(names)).values)

    def describe(self, names: list[str]) -> list[ParameterDescriptor_]:
        """``describe_parameters``."""
        describer = self._client(
            'describe_parameters', DescribeParametersRequest, DescribeParametersReply
        )
        return list(describer.call(names=list(names)).descriptors)

    def set(self, **values: Any) -> list[SetParametersResult_]:
        """``set_parameters`` (one result each); keyword names with ``__`` for dots."""
        setter = self._client('set_parameters', SetParametersRequest, SetParametersReply)
        params = [Parameter_(n.replace('__', '.'), value_msg(v)) for n, v in values.items()]
        return list(setter.call(parameters=params).results)

    def set_named(self, values: dict[str, Any]) -> list[SetParametersResult_]:
        """``set_parameters`` of ``{dotted name: value}``."""
        setter = self._client('set_parameters', SetParametersRequest, SetParametersReply)
        params = [Parameter_(n, value_msg(v)) for n, v in values.items()]
        return list(setter.call(parameters=params).results)

    def values(self) -> dict[str, Any]:
        """``{name: python value}`` of every parameter, in one ``get_parameters`` call."""
        names = sorted(self.names())
        return {n: python_value(v) for n, v in zip(names, self.get(names), strict=True)}

    def dump(self) -> str:
        """The YAML ``ros2 param dump`` prints for the node."""
        names = sorted(self.names())
        got = self.get(names)
        params: dict[str, Any] = {}
        for name, msg in zip(names, got, strict=False):
            _insert(params, name, python_value(msg))
        base = self.node.rsplit('/', 1)[-1]
        return yaml.dump({base: {'ros__parameters': params}}, default_flow_style=False)


@dataclass
class Time_(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):  # noqa: N801
    sec: int32
    nanosec: uint32


@dataclass
class ParameterEvent_(IdlStruct, typename='rcl_interfaces::msg::dds_::ParameterEvent_'):  # noqa: N801
    stamp: Time_
    node: str
    new_parameters: sequence[Parameter_]
    changed_parameters: sequence[Parameter_]
    deleted_parameters: sequence[Parameter_]


@dataclass
class Log_(IdlStruct, typename='rcl_interfaces::msg::dds_::Log_'):  # noqa: N801
    stamp: Time_
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32


#: rmw_qos_profile_parameter_events: keep last 1000, reliable, volatile.
PARAMETER_EVENTS_QOS = Qos(
    Policy.Reliability.Reliable(10**9),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(1000),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)
#: rcl_qos_profile_rosout_default (rcl/include/rcl/logging_rosout.h): keep last 1000,
#: reliable, transient local (lifespan 10 s is the writer's).
ROSOUT_QOS = Qos(
    Policy.Reliability.Reliable(10**9),
    Policy.Durability.TransientLocal,
    Policy.History.KeepLast(1000),
    Policy.DataRepresentation(use_cdrv0_representation=True),
)
