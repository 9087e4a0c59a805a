"""Declare a node's parameters from the core table, read them back, validate them once.

Every :class:`~collidability_ros.core.config.params.ParamSpec` of a
:class:`~collidability_ros.core.config.params.NodeSchema` becomes one ``declare_parameter`` with a
:class:`ParameterDescriptor` (description with unit, range, allowed values; read-only, or, for
a node that tunes live, the reason a structural one cannot change: :mod:`.live_parameters`)
and a typed value (an optional parameter's :data:`~collidability_ros.core.config.params.UNSET`
sentinel); per-item
parameters (``obstacles.<name>.radius_m``) are declared after their item-name list is read.
The values are validated with :meth:`NodeSchema.resolve`, and overrides that name no declared
parameter (a misspelt name in the parameter file or a ``-p``) are rejected. Every problem is a
:class:`~collidability_ros.core.exceptions.ConfigError` naming the parameter, the value and what
is allowed; :func:`load_settings` logs it as one fatal line, and the node's ``main`` exits 2.
"""

from __future__ import annotations

from collections.abc import Callable
import difflib
from pathlib import Path
import sys
from typing import Any, TypeVar

from collidability_ros.core.config.params import UNSET, NodeSchema, ParamSpec
from collidability_ros.core.config.scenario import FILE_PARAMETERS, anchor_file_parameters
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.nodes.live_parameters import read_only_text
from collidability_ros.runtime import (
    RUNTIME,
    FloatingPointRange,
    IntegerRange,
    Parameter,
    ParameterDescriptor,
)

__all__ = [
    'FatalConfigError',
    'descriptor',
    'declared_default',
    'declare_schema',
    'undeclared_overrides',
    'anchor_node_file_parameters',
    'load_settings',
]


if RUNTIME == 'rclpy':
    from rclpy.exceptions import ParameterException as _RuntimeParameterError
else:  # the DDS runtime's parameter exceptions are ConfigErrors
    _RuntimeParameterError = ConfigError

_TYPES = {
    'bool': Parameter.Type.BOOL,
    'int': Parameter.Type.INTEGER,
    'double': Parameter.Type.DOUBLE,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}
_DOUBLE_MAX = sys.float_info.max
#: The :data:`UNSET` sentinels as a parameter file (and ``ros2 param dump``) writes them.
_UNSET_YAML = {'string': "''", 'string_array': "['']", 'double_array': '[.nan]'}
_INT_MAX = 2**63 - 1

T = TypeVar('T')


class FatalConfigError(ConfigError):
    """A ConfigError that the node has already logged as its fatal line."""


def descriptor(
    spec: ParamSpec, live: tuple[str, ...] | None = None, node: str = ''
) -> ParameterDescriptor:
    """Descriptor of a spec: description, range (numbers) and constraints text.

    ``live``: the names the node lets change while it runs (:mod:`.live_parameters`, whose
    callback refuses the others with the reason, also written in the constraints); None:
    every parameter is ``read_only`` (rclpy's own refusal).
    """
    constraints = spec.allowed()
    if spec.default is None and '{item}' not in spec.name and spec.type in UNSET:
        constraints += f'; {_UNSET_YAML[spec.type]}: unset'
    if live is not None:
        constraints += '; ' + (
            'settable while the node runs (applied at its next period)'
            if spec.name in live
            else read_only_text(node, spec.name)
        )
    desc = ParameterDescriptor(
        description=spec.description,
        additional_constraints=constraints,
        read_only=live is None,
    )
    bounded = spec.min_value is not None or spec.max_value is not None
    if spec.type == 'double' and bounded:
        lo = -_DOUBLE_MAX if spec.min_value is None else float(spec.min_value)
        hi = _DOUBLE_MAX if spec.max_value is None else float(spec.max_value)
        desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif spec.type == 'int' and bounded:
        lo = -_INT_MAX if spec.min_value is None else int(spec.min_value)
        hi = _INT_MAX if spec.max_value is None else int(spec.max_value)
        desc.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    return desc


def _override(node: Any, name: str) -> tuple[Any, str | None] | None:
    """``(value, source)`` of the override given for ``name``, or None."""
    store = getattr(node, '_params', None)
    if store is not None and hasattr(store, 'override'):  # our DDS runtime
        ov = store.override(name)
        return None if ov is None else (ov.value, ov.source)
    overrides = getattr(node, '_parameter_overrides', {})  # rclpy
    return (overrides[name].value, None) if name in overrides else None


def undeclared_overrides(node: Any) -> dict[str, tuple[Any, str | None]]:
    """Overrides (file or ``-p``) whose names were never declared: ``name -> (value, source)``.

    On the DDS runtime this is ``ParameterStore.undeclared_overrides()``; on rclpy the keys of
    ``Node._parameter_overrides`` that are not declared parameters.
    """
    store = getattr(node, '_params', None)
    if store is not None and hasattr(store, 'undeclared_overrides'):
        return {n: (ov.value, ov.source) for n, ov in store.undeclared_overrides().items()}
    overrides = getattr(node, '_parameter_overrides', {})
    return {n: (p.value, None) for n, p in overrides.items() if not node.has_parameter(n)}


def _plain(value: Any) -> Any:
    """A value as the schema wants it: arrays as lists (rclpy may give ``array.array``)."""
    if isinstance(value, str | bool | int | float) or value is None:
        return value
    return list(value)


def _allowed_hint(spec: ParamSpec, value: Any) -> str:
    allowed = spec.allowed()
    ints = isinstance(value, int) or (
        isinstance(value, list | tuple) and any(isinstance(v, int) for v in value)
    )
    if spec.type in ('double', 'double_array') and ints:
        allowed += ' (write numbers with a decimal point, e.g. 1.0)'
    return allowed


def declared_default(spec: ParamSpec) -> Any:
    """The value ``spec`` is declared with: its default, else its :data:`UNSET` sentinel.

    Only a required per-item spec (``{item}`` in its name, no default) is declared by type
    alone (``Parameter.Type``): it has a value whenever the node runs.
    """
    if spec.default is not None:
        return _plain(spec.default)
    if '{item}' not in spec.name and spec.type in UNSET:
        return list(UNSET[spec.type]) if spec.type.endswith('_array') else UNSET[spec.type]
    return _TYPES[spec.type]


def _declare(
    node: Any, spec: ParamSpec, name: str, given: dict[str, Any], live: tuple[str, ...] | None
) -> None:
    default = declared_default(spec)
    try:
        param = node.declare_parameter(name, default, descriptor(spec, live, node.get_name()))
    except _RuntimeParameterError as err:
        value, source = _override(node, name) or (getattr(err, 'value', None), None)
        raise ConfigError(
            f'{node.get_name()}.{name}', value, _allowed_hint(spec, value), source
        ) from err
    if param.value is not None:
        given[name] = _plain(param.value)


def declare_schema(
    node: Any, schema: NodeSchema, live: tuple[str, ...] | None = None
) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node``; return the validated values.

    ``live``: see :func:`descriptor`.

    Raises:
        ConfigError: a bad value or type, a missing required per-item value, or an override
            naming no parameter of this node; the name is ``<node name>.<parameter>``.
    """
    given: dict[str, Any] = {}
    for spec in schema.params:
        _declare(node, spec, spec.name, given, live)
    for list_name, specs in schema.items:
        _validated(node, schema.spec(list_name), list_name, given)
        for item in given.get(list_name, schema.spec(list_name).default):
            for spec in specs:
                _declare(node, spec, spec.name.replace('{item}', item), given, live)
    unknown = undeclared_overrides(node)
    if unknown:
        name, (value, source) = next(iter(unknown.items()))
        close = difflib.get_close_matches(name, list(given) + [s.name for s in schema.params])
        hint = f' (did you mean {close[0]!r}?)' if close else ''
        raise ConfigError(
            f'{node.get_name()}.{name}', value, f'a parameter of {schema.node}{hint}', source
        )
    try:
        return schema.resolve(given)
    except ConfigError as err:
        name = err.name.split('.', 1)[1] if err.name.startswith(schema.node + '.') else err.name
        found = _override(node, name)
        raise ConfigError(
            f'{node.get_name()}.{name}', err.value, err.allowed, found[1] if found else None
        ) from err


def _validated(node: Any, spec: ParamSpec, name: str, given: dict[str, Any]) -> None:
    try:
        spec.validate(given.get(name, spec.default), name)
    except ConfigError as err:
        found = _override(node, name)
        raise ConfigError(
            f'{node.get_name()}.{name}', err.value, err.allowed, found[1] if found else None
        ) from err


def _params_file_of(node: Any, name: str) -> Path | None:
    """The ``--params-file`` that set parameter ``name`` of ``node``; None for ``-p`` or unset."""
    found = _override(node, name)
    if found is None:
        return None
    source = found[1]
    if source is None:  # rclpy keeps no source: merge the command line as rcl does
        from collidability_ros.runtime.dds.arguments import (
            parse_ros_args,
            resolve_parameter_overrides,
        )

        args = parse_ros_args(sys.argv)
        override = resolve_parameter_overrides(args, node.get_fully_qualified_name()).get(name)
        source = (
            override.source
            if override is not None and override.source in args.params_files
            else None
        )
    return Path(source) if source is not None and ':=' not in source else None


def anchor_node_file_parameters(node: Any, values: dict[str, Any]) -> dict[str, Any]:
    """``values`` with each relative file parameter made relative to the file that sets it.

    A path set in a ``--params-file`` is taken relative to that file's directory (as
    ``collidability_sim`` does); one given with ``-p`` stays relative to the current directory.
    """
    out = dict(values)
    for name in FILE_PARAMETERS:
        params_file = _params_file_of(node, name) if out.get(name) else None
        if params_file is not None:
            base_dir = params_file.expanduser().resolve().parent
            out = anchor_file_parameters(out, base_dir, (name,))
    return out


def load_settings(
    node: Any,
    schema: NodeSchema,
    build: Callable[[dict[str, Any]], T],
    live: tuple[str, ...] | None = None,
) -> T:
    """``build(values)`` of the declared, validated parameters; fatal log line on error.

    ``live``: the names the node will let change while it runs (see :func:`descriptor`).

    Raises:
        FatalConfigError: after logging the problem as the node's fatal line.
    """
    try:
        return build(anchor_node_file_parameters(node, declare_schema(node, schema, live)))
    except ConfigError as err:
        node.get_logger().fatal(str(err))
        raise FatalConfigError(err.name, err.value, err.allowed, err.source) from err
