"""ROS 2 command-line arguments, parsed and applied as rcl and rclpy do (no DDS here).

:func:`parse_ros_args` splits ``argv`` into user arguments and ``--ros-args ... [--]`` sections
(several allowed) holding ``-p/--param``, ``--params-file``, ``-r/--remap``, ``--log-level``,
``-e/--enclave`` and the logging flags. The ``resolve_*`` functions then apply the result to one
node, mirroring the C code of rcl/rclpy (Jazzy):

* node name / namespace: ``__node:=`` (or ``__name:=``) and ``__ns:=`` rules, optionally prefixed
  ``node_name:``; the *first* matching rule wins (rcl ``_rcl_remap_first_match``); the namespace
  rule is matched against the already remapped node name (rcl ``rcl_node_init``).
* parameter overrides: params files and ``-p`` rules are merged *in command-line order* into one
  table of node entries (rcl ``rcl_arguments_t::parameter_overrides``); a node entry keeps the
  position where its name first appeared. rclpy then walks the entries in that order, keeps
  those whose name matches the node's fully qualified name (``/*`` = one token, ``/**`` = any
  number; rclpy ``_populate_node_parameters_from_rcl_params``) and lets later entries overwrite
  earlier ones. So a later file or ``-p`` beats an earlier one inside the same entry, and an
  entry first seen later (typically ``/ns/node`` after ``/**``) beats an earlier entry.
* topic names: expansion (``~``, ``{node}``, ``{ns}``), then the first matching remap rule whose
  ``from`` side, itself expanded for this node, equals the expanded name, then full validation
  (rcl ``rcl_node_resolve_name``).

Parameter values (files and ``-p``) are typed as rcl's YAML parser types them, which differs from
PyYAML: ``y``/``n``/``on``/``off`` are bools, ``0x1A``/``017`` are C integers (hex/octal),
``1e3``/``inf`` are doubles, ``null``/``~`` are strings, quoted scalars are strings, sequences
must hold one type (``[1, 2.5]`` is an error).

Errors raise :class:`~collidability_ros.core.exceptions.ConfigError` naming the argument or file
and the bad value; invalid names raise its subclasses named as rclpy names them
(:class:`InvalidTopicNameException`, ...).
"""

from __future__ import annotations

from dataclasses import dataclass
import logging as _pylogging
import math
import re
import sys
from typing import Any

import yaml

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.logging import LoggingSeverity, severity_from_string

__all__ = [
    'RemapRule',
    'ParameterOverride',
    'NodeParameters',
    'RosArgs',
    'NodeIdentity',
    'NameValidationException',
    'InvalidTopicNameException',
    'InvalidServiceNameException',
    'InvalidNodeNameException',
    'InvalidNamespaceException',
    'parse_ros_args',
    'remove_ros_args',
    'parse_params_file',
    'parse_parameter_value',
    'resolve_node_identity',
    'resolve_parameter_overrides',
    'expand_topic_name',
    'resolve_topic_name',
    'validate_topic_name',
    'validate_full_topic_name',
    'validate_node_name',
    'validate_namespace',
    'TOPIC_MAX_NAME_LENGTH',
    'NAMESPACE_MAX_LENGTH',
    'NODE_NAME_MAX_LENGTH',
]

_LOG = _pylogging.getLogger(__name__)

ROS_ARGS_FLAG = '--ros-args'
ROS_ARGS_END = '--'
PARAMS_KEY = 'ros__parameters'

#: rmw limits (rmw/validate_full_topic_name.h, validate_namespace.h, validate_node_name.h).
TOPIC_MAX_NAME_LENGTH = 255 - 8
NAMESPACE_MAX_LENGTH = TOPIC_MAX_NAME_LENGTH - 2
NODE_NAME_MAX_LENGTH = 255

# rcl lexer token: (([a-zA-Z](_)?)|_)([0-9a-zA-Z](_)?)*  (rcl/lexer.h)
_TOKEN = r'(?:[A-Za-z]_?|_)(?:[0-9A-Za-z]_?)*'
_NAME_BODY = rf'(?:~/|/)?{_TOKEN}(?:/{_TOKEN})*'
_REMAP_NAME_RE = re.compile(rf'{_NAME_BODY}', re.ASCII)
_NODE_PREFIX_RE = re.compile(rf'({_TOKEN}):(?!=)', re.ASCII)
_FQ_NAMESPACE_RE = re.compile(rf'/(?:{_TOKEN}(?:/{_TOKEN})*/?)?', re.ASCII)
_TOKEN_RE = re.compile(_TOKEN, re.ASCII)
_PARAM_NAME_RE = re.compile(r'[A-Za-z0-9_/]+(?:\.[A-Za-z0-9_/]+)*', re.ASCII)


# --------------------------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RemapRule:
    """One ``-r/--remap`` rule.

    Attributes:
        kind: ``'name'`` (topics and services), ``'topic'`` (``rostopic://``), ``'service'``
            (``rosservice://``), ``'node'`` (``__node``/``__name``) or ``'namespace'``
            (``__ns``).
        replacement: Right-hand side as given (a name, a node name or a namespace).
        match: Left-hand side name for ``name``/``topic``/``service`` rules, else ``None``.
        node_name: Node-name prefix (``talker:chatter:=x``) or ``None`` (applies to all nodes).
        source: The argument text, for error messages.
    """

    kind: str
    replacement: str
    match: str | None = None
    node_name: str | None = None
    source: str = ''


@dataclass(frozen=True)
class ParameterOverride:
    """An override value for one parameter and where it came from (file path or ``-p`` rule)."""

    name: str
    value: Any
    source: str


@dataclass(frozen=True)
class NodeParameters:
    """The overrides of one node entry (``/**``, ``/ns/node``, ``node``, ...), in rcl order."""

    node_name: str
    overrides: tuple[ParameterOverride, ...]


@dataclass(frozen=True)
class RosArgs:
    """The parsed command line.

    Attributes:
        user_args: Non-ROS arguments, in order (``argv[0]`` included when given).
        remap_rules: Remap rules in command-line order (first match wins).
        parameters: Node entries of parameter overrides in rcl order (see module docstring).
        params_files: ``--params-file`` paths in order.
        log_level: Default log level from ``--log-level LEVEL`` (last wins) or ``None``.
        logger_levels: ``(logger_name, level)`` pairs from ``--log-level name:=LEVEL``.
        enclave: ``-e/--enclave`` value (accepted and ignored) or ``None``.
        ros_args: The ROS arguments themselves (flags and values), in order.
    """

    user_args: tuple[str, ...] = ()
    remap_rules: tuple[RemapRule, ...] = ()
    parameters: tuple[NodeParameters, ...] = ()
    params_files: tuple[str, ...] = ()
    log_level: LoggingSeverity | None = None
    logger_levels: tuple[tuple[str, LoggingSeverity], ...] = ()
    enclave: str | None = None
    ros_args: tuple[str, ...] = ()


@dataclass(frozen=True)
class NodeIdentity:
    """Effective name, namespace and fully qualified name of a node after remapping."""

    name: str
    namespace: str
    fully_qualified_name: str


# --------------------------------------------------------------------------------------------
# Name validation (rmw / rcl rules)
# --------------------------------------------------------------------------------------------


class NameValidationException(ConfigError):  # noqa: N818 (rclpy name)
    """An invalid node name, namespace, topic or service name (message formatted as rclpy's).

    Attributes (besides ConfigError's): ``error_msg`` and ``invalid_index``.
    """

    name_type = 'name'

    def __init__(self, name: str, error_msg: str, invalid_index: int, source: str | None = None):
        super().__init__(self.name_type, name, error_msg, source=source)
        self.error_msg = error_msg
        self.invalid_index = invalid_index
        where = f' (from {source})' if source else ''
        self.args = (
            f"Invalid {self.name_type}{where}: {error_msg}:\n  '{name}'\n"
            f'   {" " * invalid_index}^',
        )


class InvalidTopicNameException(NameValidationException):
    """Raised when a topic name is invalid (rclpy.exceptions name)."""

    name_type = 'topic name'


class InvalidServiceNameException(NameValidationException):
    """Raised when a service name is invalid (rclpy.exceptions name)."""

    name_type = 'service name'


class InvalidNodeNameException(NameValidationException):
    """Raised when a node name is invalid (rclpy.exceptions name)."""

    name_type = 'node name'


class InvalidNamespaceException(NameValidationException):
    """Raised when a namespace is invalid (rclpy.exceptions name)."""

    name_type = 'namespace'


def _isalnum(c: str) -> bool:
    return c.isascii() and c.isalnum()


_TILDE_NOT_FOLLOWED_BY_SLASH = (
    "topic name must not have a tilde '~' that is not followed by a forward slash '/'"
)


def _topic_name_error(name: str) -> tuple[str, int] | None:
    """rcl_validate_topic_name: a possibly relative name, before expansion."""
    n = len(name)
    if n == 0:
        return 'topic name must not be empty string', 0
    if name[0].isascii() and name[0].isdigit():
        return 'topic name token must not start with a number', 0
    if name[-1] == '/':
        return 'topic name must not end with a forward slash', n - 1
    in_brace = False
    brace_at = 0
    bad_sub = "substitution name must not contain characters other than alphanumerics or '_'"
    for i, c in enumerate(name):
        if _isalnum(c):
            if c.isdigit() and in_brace and i - 1 == brace_at:
                return 'substitution name must not start with a number', i
        elif c == '_':
            pass
        elif c == '/':
            if in_brace:
                return bad_sub, i
        elif c == '~':
            if i != 0:
                return "topic name must not have tilde '~' unless it is the first character", i
        elif c == '{':
            if in_brace:
                return bad_sub, i
            in_brace, brace_at = True, i
        elif c == '}':
            if not in_brace:
                return "topic name must not have unmatched (unbalanced) curly braces '{}'", i
            in_brace = False
        else:
            if in_brace:
                return bad_sub, i
            return (
                "topic name must not contain characters other than alphanumerics, '_', '~', "
                "'{', or '}'",
                i,
            )
    if in_brace:
        return "topic name must not have unmatched (unbalanced) curly braces '{}'", brace_at
    for i in range(n - 1):
        if name[i] == '/' and name[i + 1].isascii() and name[i + 1].isdigit():
            return 'topic name token must not start with a number', i + 1
        if i == 1 and name[0] == '~' and name[1] != '/':
            return _TILDE_NOT_FOLLOWED_BY_SLASH, 1
    return None


def _full_topic_name_error(name: str, what: str = 'topic name') -> tuple[str, int] | None:
    """rmw_validate_full_topic_name: an absolute, expanded name."""
    n = len(name)
    if n == 0:
        return f'{what} must not be empty', 0
    if name[0] != '/':
        return f"{what} must be absolute, it must lead with a '/'", 0
    if name[-1] == '/':
        return f"{what} must not end with a '/'", n - 1
    for i, c in enumerate(name):
        if not (_isalnum(c) or c in '_/'):
            return f"{what} must not contain characters other than alphanumerics, '_', or '/'", i
    for i in range(n - 1):
        if name[i] == '/':
            if name[i + 1] == '/':
                return f"{what} must not contain repeated '/'", i + 1
            if name[i + 1].isdigit():
                return f'{what} must not have a token that starts with a number', i + 1
    return None


def validate_topic_name(name: str, *, is_service: bool = False, source: str | None = None) -> None:
    """Validate a topic/service name as written by a user (relative, ``~`` and ``{}`` allowed).

    Raises:
        InvalidTopicNameException: or InvalidServiceNameException when ``is_service``.
    """
    err = _topic_name_error(name)
    if err is not None:
        exc = InvalidServiceNameException if is_service else InvalidTopicNameException
        raise exc(name, err[0], err[1], source)


def validate_full_topic_name(
    name: str, *, is_service: bool = False, source: str | None = None
) -> None:
    """Validate a fully qualified, expanded topic/service name (rmw rules, max 247 chars).

    Raises:
        InvalidTopicNameException: or InvalidServiceNameException when ``is_service``.
    """
    err = _full_topic_name_error(name)
    if err is None and len(name) > TOPIC_MAX_NAME_LENGTH:
        err = (
            f"topic length should not exceed '{TOPIC_MAX_NAME_LENGTH}'",
            TOPIC_MAX_NAME_LENGTH - 1,
        )
    if err is not None:
        exc = InvalidServiceNameException if is_service else InvalidTopicNameException
        raise exc(name, err[0], err[1], source)


def validate_node_name(name: str, *, source: str | None = None) -> None:
    """Validate a node name (rmw rules: ``[A-Za-z_][A-Za-z0-9_]*``, max 255 chars).

    Raises:
        InvalidNodeNameException: if invalid.
    """
    err: tuple[str, int] | None = None
    if not name:
        err = ('node name must not be empty', 0)
    else:
        for i, c in enumerate(name):
            if not (_isalnum(c) or c == '_'):
                msg = "node name must not contain characters other than alphanumerics or '_'"
                err = (msg, i)
                break
        if err is None and name[0].isdigit():
            err = ('node name must not start with a number', 0)
        if err is None and len(name) > NODE_NAME_MAX_LENGTH:
            msg = f"node name length should not exceed '{NODE_NAME_MAX_LENGTH}'"
            err = (msg, NODE_NAME_MAX_LENGTH - 1)
    if err is not None:
        raise InvalidNodeNameException(name, err[0], err[1], source)


def validate_namespace(namespace: str, *, source: str | None = None) -> None:
    """Validate an absolute namespace (``/`` or a full topic name, max 245 chars).

    Raises:
        InvalidNamespaceException: if invalid.
    """
    if namespace == '/':
        return
    err = _full_topic_name_error(namespace, 'namespace')
    if err is not None and err[0] == "namespace must not end with a '/'":
        err = ("namespace must not end with a '/', unless only a '/'", err[1])
    if err is None and len(namespace) > NAMESPACE_MAX_LENGTH:
        err = (f"namespace should not exceed '{NAMESPACE_MAX_LENGTH}'", NAMESPACE_MAX_LENGTH - 1)
    if err is not None:
        raise InvalidNamespaceException(namespace, err[0], err[1], source)


# --------------------------------------------------------------------------------------------
# Topic name expansion and resolution
# --------------------------------------------------------------------------------------------

_SUBSTITUTION_RE = re.compile(r'\{([^{}]*)\}')


def expand_topic_name(
    name: str,
    node_name: str,
    namespace: str,
    *,
    is_service: bool = False,
    substitutions: dict[str, str] | None = None,
) -> str:
    """Expand a topic name for a node exactly as ``rcl_expand_topic_name``.

    ``~`` becomes ``<namespace>/<node>``, ``{node}``, ``{ns}``/``{namespace}`` and the given
    ``substitutions`` are replaced, and a relative result is prefixed with the namespace. As in
    rcl, the result is *not* fully validated (``/foo/{ns}`` gives ``/foo//my_ns``): use
    :func:`resolve_topic_name` for a name to create an entity with.

    Raises:
        InvalidTopicNameException: the input name is invalid or has an unknown substitution.
        InvalidNodeNameException, InvalidNamespaceException: the node name or namespace is.
    """
    validate_topic_name(name, is_service=is_service)
    validate_node_name(node_name)
    validate_namespace(namespace)
    subs = dict(substitutions or {})
    if name.startswith('/') and '{' not in name:
        return name
    out = name
    if out.startswith('~'):
        sep = '' if namespace == '/' else '/'
        out = f'{namespace}{sep}{node_name}{out[1:]}'

    def _substitute(m: re.Match[str]) -> str:
        key = m.group(1)
        if key == 'node':
            return node_name
        if key in ('ns', 'namespace'):
            return namespace
        if key in subs:
            return subs[key]
        exc = InvalidServiceNameException if is_service else InvalidTopicNameException
        raise exc(name, f'unknown substitution: {m.group(0)}', m.start())

    out = _SUBSTITUTION_RE.sub(_substitute, out)
    if not out.startswith('/'):
        sep = '' if namespace == '/' else '/'
        out = f'{namespace}{sep}{out}'
    return out


def resolve_topic_name(
    args: RosArgs,
    name: str,
    node_name: str,
    namespace: str,
    *,
    is_service: bool = False,
    only_expand: bool = False,
) -> str:
    """Expand, remap and validate a topic (or service) name, as ``rcl_node_resolve_name``.

    ``node_name``/``namespace`` are the node's *effective* ones (see
    :func:`resolve_node_identity`). Remap rules are tried in order; a rule applies when its node
    prefix (if any) equals ``node_name`` and its ``from`` side, expanded for this node, equals the
    expanded name. Its ``to`` side is then expanded for this node too.

    Raises:
        InvalidTopicNameException: (or InvalidServiceNameException) for an invalid input or
            result, naming the remap rule that produced an invalid result.
    """
    expanded = expand_topic_name(name, node_name, namespace, is_service=is_service)
    result, source = expanded, None
    if not only_expand:
        wanted = 'service' if is_service else 'topic'
        for rule in args.remap_rules:
            if rule.kind not in ('name', wanted):
                continue
            if rule.node_name is not None and rule.node_name != node_name:
                continue
            try:
                match = expand_topic_name(rule.match or '', node_name, namespace)
            except NameValidationException:
                continue
            if match == expanded:
                result = expand_topic_name(
                    rule.replacement, node_name, namespace, is_service=is_service
                )
                source = rule.source
                break
    validate_full_topic_name(result, is_service=is_service, source=source)
    return result


# --------------------------------------------------------------------------------------------
# Parameter values: rcl_yaml_param_parser typing
# --------------------------------------------------------------------------------------------

_TRUE = {'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'}
_FALSE = {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
_YAML_SPECIAL_FLOATS = {
    '.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan,
    '.inf': math.inf, '.Inf': math.inf, '.INF': math.inf,
    '+.inf': math.inf, '+.Inf': math.inf, '+.INF': math.inf,
    '-.inf': -math.inf, '-.Inf': -math.inf, '-.INF': -math.inf,
}  # fmt: skip
_WS = ' \t\n\v\f\r'
_C_INT_RE = re.compile(r'[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)', re.ASCII)
_C_DEC_FLOAT_RE = re.compile(r'[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?', re.ASCII)
_C_HEX_FLOAT_RE = re.compile(
    r'([+-]?)0[xX]((?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?)', re.ASCII
)
_C_INF_NAN_RE = re.compile(r'([+-]?)(?:(inf(?:inity)?)|nan(?:\([0-9A-Za-z_]*\))?)', re.I | re.A)
_STR_TAG = 'tag:yaml.org,2002:str'
_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1


def _c_strtoll(text: str) -> int | None:
    """``strtoll(text, &end, 0)`` consuming the whole string without overflow, else None."""
    body = text.lstrip(_WS)
    if not _C_INT_RE.fullmatch(body):
        return None
    sign = -1 if body.startswith('-') else 1
    digits = body.lstrip('+-')
    if digits[:2] in ('0x', '0X'):
        value = int(digits[2:], 16)
    elif len(digits) > 1 and digits[0] == '0':
        value = int(digits[1:], 8)
    else:
        value = int(digits)
    value *= sign
    return value if _INT64_MIN <= value <= _INT64_MAX else None


def _c_strtod(text: str) -> float | None:
    """``strtod`` consuming the whole string without ERANGE, else None."""
    body = text.lstrip(_WS)
    m = _C_INF_NAN_RE.fullmatch(body)
    if m:
        if m.group(2):
            return -math.inf if m.group(1) == '-' else math.inf
        return math.nan
    m = _C_HEX_FLOAT_RE.fullmatch(body)
    if m:
        mant = m.group(2)
        if 'p' not in mant.lower():
            mant += 'p0'
        digits = re.split('[pP]', mant)[0]
        try:
            value = float.fromhex(('-' if m.group(1) == '-' else '') + '0x' + mant)
        except OverflowError:
            return None
    elif _C_DEC_FLOAT_RE.fullmatch(body):
        digits = re.split('[eE]', body)[0]
        value = float(body)
    else:
        return None
    if math.isinf(value):
        return None  # ERANGE: overflow
    if value != 0.0 and abs(value) < sys.float_info.min:
        return None  # ERANGE: underflow to a subnormal
    if value == 0.0 and re.search('[1-9a-fA-F]', digits):
        return None  # ERANGE: underflow to zero
    return value


def _scalar_value(value: str, style: str | None, tag: str) -> bool | int | float | str:
    """Type one YAML scalar as rcl's ``get_value`` does."""
    if tag == _STR_TAG or style in ("'", '"'):
        return value
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    ival = _c_strtoll(value) if value else None
    if ival is not None:
        return ival
    if value in _YAML_SPECIAL_FLOATS:
        return _YAML_SPECIAL_FLOATS[value]
    dval = _c_strtod(value) if value else None
    if dval is not None:
        return dval
    return value


class _StructureError(Exception):
    """A YAML document that is valid YAML but not a valid ROS parameter structure."""

    def __init__(self, name: str, value: Any, allowed: str, line: int | None = None):
        self.name, self.value, self.allowed, self.line = name, value, allowed, line
        super().__init__(allowed)


class _RawLoader(yaml.SafeLoader):
    """Composes a node tree keeping scalars untyped (tag ``''`` unless an explicit tag)."""

    def resolve(self, kind, value, implicit):  # noqa: D102
        if kind is yaml.ScalarNode:
            return ''
        return super().resolve(kind, value, implicit)

    def compose_node(self, parent, index):  # noqa: D102
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _StructureError(
                'alias',
                f'*{event.anchor}',
                'no YAML aliases (rcl does not support them)',
                event.start_mark.line + 1,
            )
        return super().compose_node(parent, index)


def _line(node: yaml.Node) -> int:
    return node.start_mark.line + 1


_TYPE_NAMES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


def _value_from_node(node: yaml.Node, name: str) -> Any:
    """A parameter value from a scalar or a sequence of same-typed scalars."""
    if isinstance(node, yaml.ScalarNode):
        if node.value == '' and node.style not in ("'", '"'):
            raise _StructureError(name, '', 'a value (found none)', _line(node))
        return _scalar_value(node.value, node.style, node.tag)
    if isinstance(node, yaml.SequenceNode):
        items = []
        for item in node.value:
            if not isinstance(item, yaml.ScalarNode):
                raise _StructureError(
                    name, 'nested list/mapping', 'a list of scalars of one type', _line(item)
                )
            items.append(_value_from_node(item, name))
        if not items:
            raise _StructureError(
                name,
                [],
                'a non-empty list (rcl cannot type an empty list: the parameter would be '
                'NOT_SET); omit the key to keep the default',
                _line(node),
            )
        first = type(items[0])
        for item in items[1:]:
            if type(item) is not first:
                raise _StructureError(
                    name,
                    list(items),
                    f'a list of one type (rcl: sequence should be of same type); first item is '
                    f'{_TYPE_NAMES[first]}, found {_TYPE_NAMES[type(item)]} {item!r} (write '
                    f'1.0 rather than 1 in a list of doubles)',
                    _line(node),
                )
        return tuple(items)
    raise _StructureError(name, 'a mapping', 'a scalar or a list', _line(node))


def parse_parameter_value(
    text: str, source: str | None = None, name: str = 'parameter value'
) -> Any:
    """Parse a ``-p name:=VALUE`` value as ``rcl_parse_yaml_value`` does.

    Returns a bool, int, float, str or a tuple of one of those.

    Raises:
        ConfigError: invalid YAML, a mapping, an empty or mixed-type list, or no value.
    """
    where = source or f'value {text!r}'
    try:
        node = yaml.compose(text, Loader=_RawLoader)
    except _StructureError as exc:
        raise ConfigError(exc.name, exc.value, exc.allowed, source=where) from None
    except yaml.YAMLError as exc:
        raise ConfigError(name, text, f'valid YAML ({exc})', source=where) from None
    if node is None:
        raise ConfigError(name, text, 'a value (found none)', source=where)
    try:
        return _value_from_node(node, name)
    except _StructureError as exc:
        raise ConfigError(name, text, exc.allowed, source=where) from None


def _validate_params_node_name(name: str) -> str | None:
    """rcl_yaml_param_parser ``_validate_name``: None if OK, else the reason."""
    if name in ('/**', '/*'):
        return None
    head, sep, node = name.rpartition('/')
    if sep:
        ns = head + '/'
        if not ns.startswith('/'):
            ns = '/' + ns
        parts = ns[1:-1].split('/') if ns != '/' else []
        for part in parts:
            if part == '':
                return 'repeated forward slash'
            if part in ('**', '*'):
                continue
            err = _full_topic_name_error('/' + part, 'namespace')
            if err:
                return err[0]
    if node not in ('*', '**'):
        try:
            validate_node_name(node)
        except InvalidNodeNameException as exc:
            return exc.error_msg
    return None


def _flatten_params(mapping: yaml.MappingNode, prefix: str, out: dict[str, Any]) -> None:
    for key_node, value_node in mapping.value:
        if not isinstance(key_node, yaml.ScalarNode) or key_node.value == '':
            raise _StructureError(
                prefix or PARAMS_KEY,
                'a non-scalar or empty key',
                'parameter names as keys',
                _line(key_node),
            )
        name = f'{prefix}.{key_node.value}' if prefix else key_node.value
        if isinstance(value_node, yaml.MappingNode):
            _flatten_params(value_node, name, out)
        else:
            out[name] = _value_from_node(value_node, name)


def _walk_node_level(
    mapping: yaml.MappingNode, parts: list[str], out: list[tuple[str, dict[str, Any]]]
) -> None:
    for key_node, value_node in mapping.value:
        if not isinstance(key_node, yaml.ScalarNode) or key_node.value == '':
            raise _StructureError(
                '/'.join(parts) or '<top level>',
                'a non-scalar or empty key',
                'node names (or namespaces) as keys',
                _line(key_node),
            )
        key = key_node.value
        if key.startswith(PARAMS_KEY):
            if not parts:
                raise _StructureError(
                    PARAMS_KEY,
                    key,
                    f'a node name (e.g. /**) before {PARAMS_KEY}',
                    _line(key_node),
                )
            node_name = '/'.join(parts)
            reason = _validate_params_node_name(node_name)
            if reason:
                raise _StructureError(
                    'node name',
                    node_name,
                    f'a valid node name or wildcard: {reason}',
                    _line(key_node),
                )
            if isinstance(value_node, yaml.ScalarNode) and value_node.value == '':
                params: dict[str, Any] = {}
            elif not isinstance(value_node, yaml.MappingNode):
                raise _StructureError(
                    f'{node_name}.{PARAMS_KEY}',
                    'a non-mapping',
                    'a mapping of parameter names to values',
                    _line(value_node),
                )
            else:
                params = {}
                _flatten_params(value_node, '', params)
            out.append((node_name, params))
        elif isinstance(value_node, yaml.MappingNode):
            _walk_node_level(value_node, [*parts, key], out)
        else:
            raise _StructureError(
                '/'.join([*parts, key]),
                _describe(value_node),
                f"a mapping holding '{PARAMS_KEY}' (layout: node_name: {{{PARAMS_KEY}: "
                '{name: value}}, node_name may be /**, /*, /ns/node)',
                _line(value_node),
            )


def _describe(node: yaml.Node) -> Any:
    if isinstance(node, yaml.ScalarNode):
        return node.value
    return 'a list' if isinstance(node, yaml.SequenceNode) else 'a mapping'


def parse_params_file(path: str) -> tuple[NodeParameters, ...]:
    """Parse a ROS 2 parameters YAML file into node entries (file order, names as written).

    Raises:
        ConfigError: unreadable file, invalid YAML, no ``ros__parameters`` at all, a value where
            a node name or ``ros__parameters`` mapping is expected, an invalid node name, a
            mixed-type or empty list; the error names the file, the key and the line.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            text = stream.read()
    except OSError as exc:
        raise ConfigError(
            '--params-file', path, f'a readable YAML file ({exc.strerror})', source=path
        ) from None
    entries: list[tuple[str, dict[str, Any]]] = []
    try:
        documents = list(yaml.compose_all(text, Loader=_RawLoader))
        for doc in documents:
            if doc is None:
                continue
            if not isinstance(doc, yaml.MappingNode):
                raise _StructureError(
                    '<top level>',
                    _describe(doc),
                    f'a mapping node_name: {{{PARAMS_KEY}: {{...}}}}',
                    _line(doc),
                )
            _walk_node_level(doc, [], entries)
    except _StructureError as exc:
        line = f' (line {exc.line})' if exc.line else ''
        raise ConfigError(exc.name, exc.value, exc.allowed + line, source=path) from None
    except yaml.YAMLError as exc:
        raise ConfigError('params file', path, f'valid YAML: {exc}', source=path) from None
    if not entries and text.strip() and any(d is not None for d in documents):
        raise ConfigError(
            'params file', path, f"at least one 'node_name: {PARAMS_KEY}:' section", source=path
        )
    merged: dict[str, dict[str, Any]] = {}
    for node_name, params in entries:
        merged.setdefault(node_name, {}).update(params)
    return tuple(
        NodeParameters(n, tuple(ParameterOverride(k, v, path) for k, v in p.items()))
        for n, p in merged.items()
    )


# --------------------------------------------------------------------------------------------
# Command-line parsing
# --------------------------------------------------------------------------------------------


def _parse_remap_rule(text: str, source: str) -> RemapRule:
    """Parse ``[node:][rostopic://|rosservice://]from:=to``, ``[node:]__node:=x`` or ``__ns``."""
    bad = (
        "'from:=to' with ROS names (e.g. joint_states:=/robot/joint_states), "
        "'__node:=new_name', '__ns:=/new/ns', optionally prefixed 'node_name:'"
    )
    rest, node_name = text, None
    if not rest.startswith(('rostopic://', 'rosservice://')):
        m = _NODE_PREFIX_RE.match(rest)
        if m:
            node_name, rest = m.group(1), rest[m.end() :]
    kind = 'name'
    for prefix, k in (('rostopic://', 'topic'), ('rosservice://', 'service')):
        if rest.startswith(prefix):
            kind, rest = k, rest[len(prefix) :]
    lhs, sep, rhs = rest.partition(':=')
    if not sep:
        raise ConfigError('--remap', text, bad, source=source)
    if lhs in ('__node', '__name') and kind == 'name':
        if not _TOKEN_RE.fullmatch(rhs):
            raise ConfigError('--remap', text, f'a valid node name after {lhs}:=', source=source)
        return RemapRule('node', rhs, None, node_name, source)
    if lhs == '__ns' and kind == 'name':
        if not _FQ_NAMESPACE_RE.fullmatch(rhs):
            raise ConfigError(
                '--remap',
                text,
                'a fully qualified namespace after __ns:= (e.g. /robot)',
                source=source,
            )
        ns = rhs if rhs == '/' else rhs.rstrip('/')
        return RemapRule('namespace', ns, None, node_name, source)
    if '*' in lhs:
        raise ConfigError('--remap', text, 'no wildcards (not implemented by rcl)', source=source)
    if '\\' in rhs:
        raise ConfigError(
            '--remap', text, 'no backreferences (not implemented by rcl)', source=source
        )
    if not _REMAP_NAME_RE.fullmatch(lhs) or not _REMAP_NAME_RE.fullmatch(rhs):
        raise ConfigError('--remap', text, bad, source=source)
    return RemapRule(kind, rhs, lhs, node_name, source)


def _parse_param_rule(text: str, source: str) -> tuple[str, str, Any]:
    """Parse ``[node:]name:=value`` into (node entry name, parameter name, value)."""
    allowed = "'name:=value' (e.g. -p rate:=100.0), optionally prefixed 'node_name:'"
    node_name = '/**'
    rest = text
    m = _NODE_PREFIX_RE.match(rest)
    if m:
        node_name, rest = m.group(1), rest[m.end() :]
    name, sep, value = rest.partition(':=')
    if not sep:
        raise ConfigError('--param', text, allowed + " (missing ':=')", source=source)
    if not _PARAM_NAME_RE.fullmatch(name):
        raise ConfigError(
            '--param', text, allowed + f' (invalid parameter name {name!r})', source=source
        )
    return node_name, name, parse_parameter_value(value, source=source, name=name)


def _parse_log_level(text: str, source: str) -> tuple[str | None, LoggingSeverity]:
    allowed = "'LEVEL' or 'logger_name:=LEVEL' with LEVEL one of debug, info, warn, error, fatal"
    name, sep, level = text.rpartition(':=')
    if not sep:
        name, level = None, text
    elif not name:
        raise ConfigError('--log-level', text, allowed + ' (empty logger name)', source=source)
    try:
        return name, severity_from_string(level)
    except ValueError:
        raise ConfigError('--log-level', text, allowed, source=source) from None


_VALUE_FLAGS = {
    '-p': 'param', '--param': 'param', '-r': 'remap', '--remap': 'remap',
    '--params-file': 'params_file', '--log-level': 'log_level',
    '-e': 'enclave', '--enclave': 'enclave', '--log-config-file': 'log_config',
}  # fmt: skip
_BOOL_FLAGS = {
    f'--{state}-{what}-logs'
    for state in ('enable', 'disable')
    for what in ('stdout', 'rosout', 'external-lib')
}


def parse_ros_args(argv: list[str] | tuple[str, ...]) -> RosArgs:
    """Parse a command line as ``rcl_parse_arguments`` does.

    ROS arguments live in ``--ros-args`` sections, each ending at ``--`` or at the end; several
    sections are allowed. Outside them, a bare ``from:=to`` is still a remap rule (rcl's
    deprecated form, with a warning); everything else is a user argument.

    Raises:
        ConfigError: an unknown ROS argument (rclpy raises UnknownROSArgsError), a flag without
            its value, or an invalid rule/file/level (naming the argument and the bad value).
    """
    user: list[str] = []
    ros: list[str] = []
    remaps: list[RemapRule] = []
    files: list[str] = []
    logger_levels: list[tuple[str, LoggingSeverity]] = []
    default_level: LoggingSeverity | None = None
    enclave: str | None = None
    table: dict[str, dict[str, ParameterOverride]] = {}

    def _add(node_name: str, overrides: tuple[ParameterOverride, ...]) -> None:
        entry = table.setdefault(node_name, {})
        for ov in overrides:
            entry[ov.name] = ov

    argv = list(argv)
    in_ros = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if not in_ros:
            if arg == ROS_ARGS_FLAG:
                in_ros = True
            elif ':=' in arg and _looks_like_remap(arg):
                _LOG.warning(
                    "Found remap rule '%s'. This syntax is deprecated. Use '--ros-args "
                    "--remap %s' instead.",
                    arg,
                    arg,
                )
                remaps.append(_parse_remap_rule(arg, arg))
                ros.append(arg)
            else:
                user.append(arg)
            i += 1
            continue
        if arg == ROS_ARGS_FLAG:
            i += 1
            continue
        if arg == ROS_ARGS_END:
            in_ros = False
            i += 1
            continue
        if arg in _BOOL_FLAGS:
            _LOG.debug('ignoring ROS logging flag %s (not supported by this runtime)', arg)
            ros.append(arg)
            i += 1
            continue
        kind = _VALUE_FLAGS.get(arg)
        if kind is None:
            raise ConfigError(
                'ROS argument',
                arg,
                'one of -p/--param, --params-file, -r/--remap, --log-level, -e/--enclave, '
                '--log-config-file, --enable/--disable-{stdout,rosout,external-lib}-logs '
                "(end the ROS section with '--' to pass user arguments)",
                source='--ros-args',
            )
        if i + 1 >= len(argv):
            raise ConfigError(arg, None, f'a value after {arg}', source='--ros-args')
        value = argv[i + 1]
        source = f'{arg} {value}'
        ros.extend((arg, value))
        i += 2
        if kind == 'param':
            node_name, name, parsed = _parse_param_rule(value, source)
            _add(node_name, (ParameterOverride(name, parsed, source),))
        elif kind == 'remap':
            remaps.append(_parse_remap_rule(value, source))
        elif kind == 'params_file':
            files.append(value)
            for entry in parse_params_file(value):
                _add(entry.node_name, entry.overrides)
        elif kind == 'log_level':
            logger, level = _parse_log_level(value, source)
            if logger is None:
                default_level = level
            else:
                logger_levels.append((logger, level))
        elif kind == 'enclave':
            enclave = value
            _LOG.debug('ignoring enclave %r: security enclaves are not supported', value)
        else:
            _LOG.debug('ignoring --log-config-file %r: not supported by this runtime', value)
    return RosArgs(
        user_args=tuple(user),
        remap_rules=tuple(remaps),
        parameters=tuple(NodeParameters(n, tuple(entry.values())) for n, entry in table.items()),
        params_files=tuple(files),
        log_level=default_level,
        logger_levels=tuple(logger_levels),
        enclave=enclave,
        ros_args=tuple(ros),
    )


def _looks_like_remap(arg: str) -> bool:
    try:
        _parse_remap_rule(arg, arg)
    except ConfigError:
        return False
    return True


def remove_ros_args(argv: list[str] | tuple[str, ...]) -> list[str]:
    """Return the user arguments of ``argv`` (like ``rclpy.utilities.remove_ros_args``)."""
    return list(parse_ros_args(argv).user_args)


# --------------------------------------------------------------------------------------------
# Per-node resolution
# --------------------------------------------------------------------------------------------


def resolve_node_identity(args: RosArgs, node_name: str, namespace: str = '') -> NodeIdentity:
    """Effective node name and namespace after ``__node``/``__ns`` remapping (as rcl_node_init).

    ``namespace`` may be empty (root) or relative (a ``/`` is prepended), as for rclpy's Node.

    Raises:
        InvalidNodeNameException, InvalidNamespaceException: invalid name or namespace given.
    """
    validate_node_name(node_name)
    if not namespace:
        namespace = '/'
    elif not namespace.startswith('/'):
        namespace = '/' + namespace
    validate_namespace(namespace)
    name = node_name
    for rule in args.remap_rules:
        if rule.kind == 'node' and rule.node_name in (None, node_name):
            name = rule.replacement
            break
    for rule in args.remap_rules:
        if rule.kind == 'namespace' and rule.node_name in (None, name):
            namespace = rule.replacement
            break
    validate_node_name(name)
    validate_namespace(namespace)
    fqn = f'/{name}' if namespace == '/' else f'{namespace}/{name}'
    return NodeIdentity(name, namespace, fqn)


def _node_entry_regex(entry_name: str) -> re.Pattern[str]:
    if not entry_name.startswith('/'):
        entry_name = '/' + entry_name
    return re.compile(entry_name.replace('/*', r'(/\w+)'), re.ASCII)


def resolve_parameter_overrides(
    args: RosArgs, fully_qualified_name: str
) -> dict[str, ParameterOverride]:
    """The parameter overrides that apply to a node, as rclpy computes them (see module doc).

    Values are bool/int/float/str or lists of one of those (lists, as rclpy gives them).
    """
    result: dict[str, ParameterOverride] = {}
    for entry in args.parameters:
        if not _node_entry_regex(entry.node_name).fullmatch(fully_qualified_name):
            continue
        for ov in entry.overrides:
            value = list(ov.value) if isinstance(ov.value, tuple) else ov.value
            result[ov.name] = ParameterOverride(ov.name, value, ov.source)
    return result
