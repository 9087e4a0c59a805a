"""The parameter services every node offers, as rclpy's ``ParameterService`` (Jazzy).

``~/describe_parameters``, ``~/get_parameters``, ``~/get_parameter_types``,
``~/list_parameters``, ``~/set_parameters`` and ``~/set_parameters_atomically`` (types
``rcl_interfaces/srv/*``, QoS ``qos_profile_parameters``), answered exactly as
``rclpy/parameter_service.py`` does: an undeclared name empties the whole ``get``/``describe``/
``get_types`` answer; ``set_parameters`` sets each parameter atomically on its own and reports
each result (a read-only parameter: ``Trying to set a read-only parameter: <name>.``, from
``Node._apply_descriptor``); an undeclared one is refused with the exception text. The service
definitions are Jazzy's ``rcl_interfaces/srv/*.srv`` (field names as rclpy uses them).

``~/get_type_description`` is in :mod:`.type_description`.
"""

from __future__ import annotations

from typing import Any

from collidability_ros.runtime.dds import interfaces
from collidability_ros.runtime.dds.parameters import (
    PARAMETER_SEPARATOR_STRING,
    Parameter,
    ParameterDescriptor,
    ParameterNotDeclaredException,
    ParameterUninitializedException,
    SetParametersResult,
)
from collidability_ros.runtime.dds.qos import qos_profile_parameters

__all__ = [
    'SERVICE_DEFINITIONS',
    'ParameterService',
    'list_parameters',
    'value_to_msg',
    'value_from_msg',
    'descriptor_to_msg',
]

#: rcl_interfaces/srv definitions (Jazzy), request --- response.
SERVICE_DEFINITIONS = {
    'rcl_interfaces/srv/DescribeParameters': (
        'string[] names\n---\nrcl_interfaces/ParameterDescriptor[] descriptors\n'
    ),
    'rcl_interfaces/srv/GetParameters': (
        'string[] names\n---\nrcl_interfaces/ParameterValue[] values\n'
    ),
    'rcl_interfaces/srv/GetParameterTypes': 'string[] names\n---\nuint8[] types\n',
    'rcl_interfaces/srv/ListParameters': (
        'uint64 DEPTH_RECURSIVE=0\nstring[] prefixes\nuint64 depth\n'
        '---\nrcl_interfaces/ListParametersResult result\n'
    ),
    'rcl_interfaces/srv/SetParameters': (
        'rcl_interfaces/Parameter[] parameters\n'
        '---\nrcl_interfaces/SetParametersResult[] results\n'
    ),
    'rcl_interfaces/srv/SetParametersAtomically': (
        'rcl_interfaces/Parameter[] parameters\n---\nrcl_interfaces/SetParametersResult result\n'
    ),
}
for _name, _definition in SERVICE_DEFINITIONS.items():
    interfaces.register_service(_name, _definition)

_T = Parameter.Type
_VALUE_FIELDS = {
    _T.BOOL: 'bool_value',
    _T.INTEGER: 'integer_value',
    _T.DOUBLE: 'double_value',
    _T.STRING: 'string_value',
    _T.BYTE_ARRAY: 'byte_array_value',
    _T.BOOL_ARRAY: 'bool_array_value',
    _T.INTEGER_ARRAY: 'integer_array_value',
    _T.DOUBLE_ARRAY: 'double_array_value',
    _T.STRING_ARRAY: 'string_array_value',
}
_msg = interfaces.get_message


def value_to_msg(parameter: Parameter) -> Any:
    """``rcl_interfaces/msg/ParameterValue`` of a parameter (``get_parameter_value``)."""
    msg = _msg('rcl_interfaces/msg/ParameterValue')(type=parameter.type_.value)
    field = _VALUE_FIELDS.get(parameter.type_)
    if field is not None:
        value = parameter.value
        setattr(msg, field, list(value) if parameter.type_.value >= 5 else value)
    return msg


def value_from_msg(name: str, msg: Any) -> Parameter:
    """``Parameter.from_parameter_msg``: a parameter from a ParameterValue message."""
    type_ = Parameter.Type(msg.type)
    field = _VALUE_FIELDS.get(type_)
    return Parameter(name, type_, None if field is None else getattr(msg, field))


def descriptor_to_msg(descriptor: ParameterDescriptor) -> Any:
    """``rcl_interfaces/msg/ParameterDescriptor`` of a descriptor."""
    fp = _msg('rcl_interfaces/msg/FloatingPointRange')
    ir = _msg('rcl_interfaces/msg/IntegerRange')
    return _msg('rcl_interfaces/msg/ParameterDescriptor')(
        name=descriptor.name,
        type=int(descriptor.type),
        description=descriptor.description,
        additional_constraints=descriptor.additional_constraints,
        read_only=bool(descriptor.read_only),
        dynamic_typing=bool(descriptor.dynamic_typing),
        floating_point_range=[
            fp(from_value=float(r.from_value), to_value=float(r.to_value), step=float(r.step))
            for r in descriptor.floating_point_range
        ],
        integer_range=[
            ir(from_value=int(r.from_value), to_value=int(r.to_value), step=int(r.step))
            for r in descriptor.integer_range
        ],
    )


def _result_to_msg(result: SetParametersResult) -> Any:
    return _msg('rcl_interfaces/msg/SetParametersResult')(
        successful=bool(result.successful), reason=result.reason
    )


def list_parameters(names: list[str], prefixes: list[str], depth: int) -> tuple[list, list]:
    """``(names, prefixes)`` as rclpy's ``Node.list_parameters`` (Jazzy) selects them.

    Raises:
        TypeError, ValueError: as rclpy (prefixes not a list of str; negative depth).
    """
    if not isinstance(prefixes, list) or not all(isinstance(p, str) for p in prefixes):
        raise TypeError('All prefixes must be instances of type str')
    if not isinstance(depth, int):
        raise TypeError('The depth must be instance of type int')
    if depth < 0:
        raise ValueError('The depth must be greater than or equal to zero')
    sep = PARAMETER_SEPARATOR_STRING
    recursive_depth = 0  # ListParameters.Request.DEPTH_RECURSIVE

    def separator_less_than_depth(s: str) -> bool:
        return s.count(sep) < depth

    recursive = len(prefixes) == 0 and depth == recursive_depth
    out_names: list[str] = []
    out_prefixes: list[str] = []
    for name in names:
        if not recursive:
            get_all = len(prefixes) == 0 and separator_less_than_depth(name)
            if not get_all and not any(
                name == prefix
                or (
                    name.startswith(prefix + sep)
                    and (
                        depth == recursive_depth
                        or separator_less_than_depth(name[len(prefix) + 1 :])
                    )
                )
                for prefix in prefixes
            ):
                continue
        out_names.append(name)
        last = name.rfind(sep)
        if last != -1 and name[:last] not in out_prefixes:
            out_prefixes.append(name[:last])
    return out_names, out_prefixes


class ParameterService:
    """Creates the six parameter services on ``node`` (rclpy's ``ParameterService``)."""

    def __init__(self, node):
        self._node = node
        base = node.get_name()
        for srv, suffix, callback in (
            ('DescribeParameters', 'describe_parameters', self._describe),
            ('GetParameters', 'get_parameters', self._get),
            ('GetParameterTypes', 'get_parameter_types', self._get_types),
            ('ListParameters', 'list_parameters', self._list),
            ('SetParameters', 'set_parameters', self._set),
            ('SetParametersAtomically', 'set_parameters_atomically', self._set_atomically),
        ):
            node.create_service(
                interfaces.get_service(f'rcl_interfaces/srv/{srv}'),
                f'{base}/{suffix}',
                callback,
                qos_profile=qos_profile_parameters,
            )

    def _describe(self, request, response):
        out = []
        for name in request.names:
            try:
                out.append(descriptor_to_msg(self._node.describe_parameter(name)))
            except ParameterNotDeclaredException:
                out = []
                break
        response.descriptors = out
        return response

    def _get(self, request, response):
        out = []
        for name in request.names:
            try:
                out.append(value_to_msg(self._node.get_parameter(name)))
            except (ParameterNotDeclaredException, ParameterUninitializedException):
                out = []
                break
        response.values = out
        return response

    def _get_types(self, request, response):
        out = []
        for name in request.names:
            try:
                out.append(self._node.get_parameter_type(name))
            except ParameterNotDeclaredException:
                out = []
                break
        response.types = out
        return response

    def _list(self, request, response):
        result = _msg('rcl_interfaces/msg/ListParametersResult')()
        try:
            result.names, result.prefixes = list_parameters(
                self._node._params.names(), list(request.prefixes), int(request.depth)
            )
        except (TypeError, ValueError):
            pass
        response.result = result
        return response

    def _set(self, request, response):
        results = []
        for p in request.parameters:
            try:
                result = self._node.set_parameters_atomically([value_from_msg(p.name, p.value)])
            except ParameterNotDeclaredException as exc:
                result = SetParametersResult(successful=False, reason=str(exc))
            except ValueError as exc:  # a type id that is no ParameterType (rclpy would raise)
                result = SetParametersResult(successful=False, reason=str(exc))
            results.append(_result_to_msg(result))
        response.results = results
        return response

    def _set_atomically(self, request, response):
        try:
            params = [value_from_msg(p.name, p.value) for p in request.parameters]
            result = self._node.set_parameters_atomically(params)
        except ParameterNotDeclaredException as exc:
            result = SetParametersResult(successful=False, reason=str(exc))
        except ValueError as exc:  # a type id that is no ParameterType (rclpy would raise)
            result = SetParametersResult(successful=False, reason=str(exc))
        response.result = _result_to_msg(result)
        return response
