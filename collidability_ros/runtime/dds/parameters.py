"""rclpy-compatible parameters: ``Parameter``, descriptors, exceptions and a parameter store.

Pure Python (no DDS, no message types). Semantics mirror rclpy's ``Node`` (Jazzy):

* ``declare(name, value, descriptor)``: the type is inferred from the default value
  (``Parameter.Type.from_parameter_value``) unless ``descriptor.dynamic_typing``; an override
  (params file or ``-p``) replaces the default and must have *exactly* that type. rclpy does not
  coerce: an integer override (``rate: 100``) for a double parameter (default ``100.0``) raises
  :class:`InvalidParameterTypeException`, as does ``[1.0, 2.0]`` for a parameter declared with
  default ``[]`` (typed BYTE_ARRAY by rclpy: declare such parameters with
  ``Parameter.Type.DOUBLE_ARRAY`` instead). Our messages say so and name the file.
* ranges: ``integer_range``/``floating_point_range`` (``from_value``..``to_value``, bounds always
  allowed, ``step`` checked from ``from_value``; doubles with relative tolerance 1e-6) raise
  :class:`InvalidParameterValueException` naming the parameter, the value and the range.
* ``undeclared_overrides()`` lists overrides no declaration consumed, so a node can reject
  misspelt parameter names after declaring everything (:meth:`ParameterStore.check_overrides`).

The message-like classes (:class:`ParameterDescriptor`, ranges, :class:`SetParametersResult`)
are mutable dataclasses, as the rcl_interfaces messages they stand for (user code assigns their
fields).
"""

from __future__ import annotations

import array
from collections.abc import Callable, Iterable, Mapping
import copy
from dataclasses import dataclass, field
import difflib
from enum import Enum
import math
from typing import Any
import warnings

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.arguments import ParameterOverride

__all__ = [
    'Parameter',
    'ParameterDescriptor',
    'FloatingPointRange',
    'IntegerRange',
    'SetParametersResult',
    'ParameterStore',
    'ParameterException',
    'ParameterNotDeclaredException',
    'ParameterAlreadyDeclaredException',
    'InvalidParameterException',
    'InvalidParameterTypeException',
    'InvalidParameterValueException',
    'ParameterImmutableException',
    'ParameterUninitializedException',
    'PARAMETER_SEPARATOR_STRING',
    'PARAM_REL_TOL',
]

PARAMETER_SEPARATOR_STRING = '.'
#: Relative tolerance of floating-point range checks (rclpy ``Node.PARAM_REL_TOL``).
PARAM_REL_TOL = 1e-6


class Parameter:
    """A named, typed parameter value (``rclpy.parameter.Parameter``)."""

    class Type(Enum):
        """Parameter types, valued as ``rcl_interfaces/msg/ParameterType``."""

        NOT_SET = 0
        BOOL = 1
        INTEGER = 2
        DOUBLE = 3
        STRING = 4
        BYTE_ARRAY = 5
        BOOL_ARRAY = 6
        INTEGER_ARRAY = 7
        DOUBLE_ARRAY = 8
        STRING_ARRAY = 9

        @classmethod
        def from_parameter_value(cls, parameter_value: Any) -> Parameter.Type:
            """Type of a Python value, exactly as rclpy infers it (``[]`` is BYTE_ARRAY).

            Raises:
                TypeError: not a bool/int/float/str or a list/tuple of one of those (or bytes).
            """
            if parameter_value is None:
                return cls.NOT_SET
            if isinstance(parameter_value, bool):
                return cls.BOOL
            if isinstance(parameter_value, int):
                return cls.INTEGER
            if isinstance(parameter_value, float):
                return cls.DOUBLE
            if isinstance(parameter_value, str):
                return cls.STRING
            if isinstance(parameter_value, (list, tuple, array.array)):
                if all(isinstance(v, bytes) for v in parameter_value):
                    return cls.BYTE_ARRAY
                if all(isinstance(v, bool) for v in parameter_value):
                    return cls.BOOL_ARRAY
                if all(isinstance(v, int) for v in parameter_value):
                    return cls.INTEGER_ARRAY
                if all(isinstance(v, float) for v in parameter_value):
                    return cls.DOUBLE_ARRAY
                if all(isinstance(v, str) for v in parameter_value):
                    return cls.STRING_ARRAY
                raise TypeError(
                    'The given value is not a list of one of the allowed types'
                    f" '{parameter_value}'."
                )
            raise TypeError(
                f"The given value is not one of the allowed types '{parameter_value}'."
            )

        def check(self, parameter_value: Any) -> bool:
            """True if the value is acceptable for this type (rclpy's rules)."""
            seq = (list, tuple)
            T = Parameter.Type
            if self == T.NOT_SET:
                return parameter_value is None
            if self == T.BOOL:
                return isinstance(parameter_value, bool)
            if self == T.INTEGER:
                return isinstance(parameter_value, int)
            if self == T.DOUBLE:
                return isinstance(parameter_value, float)
            if self == T.STRING:
                return isinstance(parameter_value, str)
            if self == T.BYTE_ARRAY:
                return isinstance(parameter_value, seq) and all(
                    isinstance(v, bytes) and len(v) == 1 for v in parameter_value
                )
            if self == T.BOOL_ARRAY:
                return isinstance(parameter_value, seq) and all(
                    isinstance(v, bool) for v in parameter_value
                )
            if self == T.INTEGER_ARRAY:
                return isinstance(parameter_value, (*seq, array.array)) and all(
                    isinstance(v, int) for v in parameter_value
                )
            if self == T.DOUBLE_ARRAY:
                return isinstance(parameter_value, (*seq, array.array)) and all(
                    isinstance(v, float) for v in parameter_value
                )
            if self == T.STRING_ARRAY:
                return isinstance(parameter_value, seq) and all(
                    isinstance(v, str) for v in parameter_value
                )
            return False

    def __init__(self, name: str, type_: Parameter.Type | None = None, value: Any = None):
        if type_ is None:
            type_ = Parameter.Type.from_parameter_value(value)
        if not isinstance(type_, Parameter.Type):
            raise TypeError(f"type must be an instance of '{Parameter.Type!r}'")
        if not type_.check(value):
            raise ValueError(f"Type '{type_}' and value '{value}' do not agree")
        self._type_ = type_
        self._name = name
        self._value = value

    @property
    def name(self) -> str:
        """Fully qualified parameter name (dotted)."""
        return self._name

    @property
    def type_(self) -> Parameter.Type:
        """Parameter type."""
        return self._type_

    @property
    def value(self) -> Any:
        """The value (``None`` when NOT_SET)."""
        return self._value

    def __repr__(self) -> str:
        return f'Parameter({self._name!r}, {self._type_}, {self._value!r})'

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Parameter):
            return NotImplemented
        return (self._name, self._type_, self._value) == (other._name, other._type_, other._value)

    __hash__ = None  # type: ignore[assignment]


@dataclass
class FloatingPointRange:
    """``rcl_interfaces/msg/FloatingPointRange``: allowed doubles ``from_value..to_value``."""

    from_value: float = 0.0
    to_value: float = 0.0
    step: float = 0.0


@dataclass
class IntegerRange:
    """``rcl_interfaces/msg/IntegerRange``: allowed integers ``from_value..to_value``."""

    from_value: int = 0
    to_value: int = 0
    step: int = 0


@dataclass
class ParameterDescriptor:
    """``rcl_interfaces/msg/ParameterDescriptor`` (``type`` is a ``Parameter.Type`` value)."""

    name: str = ''
    type: int = 0
    description: str = ''
    additional_constraints: str = ''
    read_only: bool = False
    dynamic_typing: bool = False
    floating_point_range: list[FloatingPointRange] = field(default_factory=list)
    integer_range: list[IntegerRange] = field(default_factory=list)


@dataclass
class SetParametersResult:
    """``rcl_interfaces/msg/SetParametersResult``."""

    successful: bool = False
    reason: str = ''


# --------------------------------------------------------------------------------------------
# Exceptions (rclpy.exceptions names; also ConfigErrors)
# --------------------------------------------------------------------------------------------


class ParameterException(ConfigError):  # noqa: N818 (rclpy name)
    """Base of parameter errors (``rclpy.exceptions.ParameterException``)."""

    def __init__(
        self,
        error_msg: str,
        parameters: Any,
        *,
        value: Any = None,
        allowed: str = '',
        source: str | None = None,
    ):
        super().__init__(str(parameters), value, allowed or error_msg, source=source)
        self.parameters = parameters
        where = f' (from {source})' if source else ''
        self.args = (f'{error_msg}: {parameters}{where}',)


class ParameterNotDeclaredException(ParameterException):
    """Access to an undeclared parameter."""

    def __init__(self, parameters: Any, *args: Any):
        super().__init__('Invalid access to undeclared parameter(s)', parameters)


class ParameterAlreadyDeclaredException(ParameterException):
    """Declaring a parameter twice."""

    def __init__(self, parameters: Any, *args: Any):
        super().__init__('Parameter(s) already declared', parameters)


class InvalidParameterException(ParameterException):
    """A parameter name is invalid (empty)."""

    def __init__(self, parameter: Any, *args: Any):
        super().__init__('Invalid parameter name', parameter)


class InvalidParameterTypeException(ParameterException):
    """A value of the wrong type for a statically typed parameter."""

    def __init__(self, desired_parameter: Parameter, expected_type: str, *args: Any, **kw: Any):
        source = kw.get('source')
        actual = Parameter.Type.from_parameter_value(desired_parameter.value).name
        msg = (
            f"Trying to set parameter '{desired_parameter.name}' to "
            f"'{desired_parameter.value!r}' of type '{actual}', expecting type '{expected_type}'"
        )
        if expected_type == 'DOUBLE' and actual == 'INTEGER':
            msg += ' (write it with a decimal point, e.g. 1.0: ROS does not convert int to double)'
        elif expected_type == 'DOUBLE_ARRAY' and actual == 'INTEGER_ARRAY':
            msg += ' (write every element with a decimal point, e.g. [1.0, 2.0])'
        ConfigError.__init__(
            self,
            desired_parameter.name,
            desired_parameter.value,
            f'type {expected_type}',
            source=source,
        )
        self.parameters = desired_parameter.name
        self._actual_type = desired_parameter.type_
        self._param_name = desired_parameter.name
        where = f' (from {source})' if source else ''
        self.args = (msg + where,)


class InvalidParameterValueException(ParameterException):
    """A value rejected by a descriptor (range) or by a set-parameters callback."""

    def __init__(self, parameter: Any, value: Any, reason: str, *args: Any, **kw: Any):
        source = kw.get('source')
        ConfigError.__init__(self, str(parameter), value, reason, source=source)
        self.parameters = parameter
        self.reason = reason
        where = f' (from {source})' if source else ''
        self.args = (
            f'Invalid parameter value ({value!r}) for parameter {parameter!r}{where}. '
            f'Reason: {reason}',
        )


class ParameterImmutableException(ParameterException):
    """Modifying a read-only parameter."""

    def __init__(self, parameter: Any, *args: Any):
        super().__init__('Attempted to modify read-only parameter', parameter)


class ParameterUninitializedException(ParameterException):
    """Reading a statically typed parameter that has no value."""

    def __init__(self, parameter_name: str, *args: Any):
        super().__init__(f"The parameter '{parameter_name}' is not initialized", parameter_name)
        self.args = (f"The parameter '{parameter_name}' is not initialized",)


# --------------------------------------------------------------------------------------------
# Store
# --------------------------------------------------------------------------------------------

SetCallback = Callable[[list[Parameter]], SetParametersResult]


def _range_text(lo: Any, hi: Any, step: Any) -> str:
    return f'[{lo}, {hi}]' + (f' in steps of {step}' if step else '')


def _check_integer_range(parameter: Parameter, rng: IntegerRange) -> SetParametersResult:
    lo, hi = min(rng.from_value, rng.to_value), max(rng.from_value, rng.to_value)
    v = parameter.value
    if v in (lo, hi):
        return SetParametersResult(successful=True)
    if not lo < v < hi:
        return SetParametersResult(
            reason=f'Parameter {parameter.name} out of range. Min: {lo}, Max: {hi}, value: {v} '
            f'(allowed: {_range_text(lo, hi, rng.step)})'
        )
    if rng.step != 0 and (v - lo) % rng.step != 0:
        return SetParametersResult(
            reason=f'The parameter value for {parameter.name} is not a valid step. Min: {lo}, '
            f'max: {hi}, value: {v}, step: {rng.step}'
        )
    return SetParametersResult(successful=True)


def _check_floating_point_range(
    parameter: Parameter, rng: FloatingPointRange
) -> SetParametersResult:
    lo, hi = min(rng.from_value, rng.to_value), max(rng.from_value, rng.to_value)
    v = parameter.value
    if math.isclose(v, lo, rel_tol=PARAM_REL_TOL) or math.isclose(v, hi, rel_tol=PARAM_REL_TOL):
        return SetParametersResult(successful=True)
    if not lo < v < hi:
        return SetParametersResult(
            reason=f'Parameter {parameter.name} out of range Min: {lo}, Max: {hi}, value: {v} '
            f'(allowed: {_range_text(lo, hi, rng.step)})'
        )
    if rng.step != 0.0:
        n = round((v - lo) / rng.step)
        if not math.isclose(lo + n * rng.step, v, rel_tol=PARAM_REL_TOL):
            return SetParametersResult(
                reason=f'The parameter value for {parameter.name} is not close enough to a '
                f'valid step. Min: {lo}, max: {hi}, value: {v}, step: {rng.step}'
            )
    return SetParametersResult(successful=True)


def _normalize_overrides(
    overrides: Mapping[str, Any] | Iterable[Parameter] | None,
) -> dict[str, ParameterOverride]:
    out: dict[str, ParameterOverride] = {}
    if overrides is None:
        return out
    if isinstance(overrides, Mapping):
        for name, ov in overrides.items():
            if isinstance(ov, ParameterOverride):
                out[name] = ov
            elif isinstance(ov, Parameter):
                out[name] = ParameterOverride(name, ov.value, 'parameter_overrides')
            else:
                out[name] = ParameterOverride(name, ov, 'parameter_overrides')
        return out
    for p in overrides:
        out[p.name] = ParameterOverride(p.name, p.value, 'parameter_overrides')
    return out


class ParameterStore:
    """A node's declared parameters, with rclpy's declare/get/set semantics.

    Args:
        overrides: Overrides by name, usually
            :func:`~collidability_ros.runtime.dds.arguments.resolve_parameter_overrides`
            (values keep their source for error messages); plain values or a list of
            :class:`Parameter` (rclpy's ``parameter_overrides=``) are accepted too.
        allow_undeclared_parameters: As rclpy's Node option of the same name.
    """

    def __init__(
        self,
        overrides: Mapping[str, Any] | Iterable[Parameter] | None = None,
        *,
        allow_undeclared_parameters: bool = False,
    ):
        self._overrides = _normalize_overrides(overrides)
        self._allow_undeclared = allow_undeclared_parameters
        self._parameters: dict[str, Parameter] = {}
        self._descriptors: dict[str, ParameterDescriptor] = {}
        self._callbacks: list[SetCallback] = []
        #: ``on_event(new, changed, deleted)`` after each successful declare/set/undeclare,
        #: as rclpy publishes a ``/parameter_events`` message (``Node._set_parameters``).
        self.on_event: Callable[[list, list, list], None] | None = None

    def _event(self, new=(), changed=(), deleted=()) -> None:
        if self.on_event is not None and (new or changed or deleted):
            self.on_event(list(new), list(changed), list(deleted))

    # -- declaration ---------------------------------------------------------------------

    def declare(
        self,
        name: str,
        value: Any = None,
        descriptor: ParameterDescriptor | None = None,
        ignore_override: bool = False,
    ) -> Parameter:
        """Declare a parameter and return it with its effective value (override or default).

        ``value`` may be a default value or a :class:`Parameter.Type` (statically typed, no
        default). Only a name (no value, no descriptor) declares a dynamically typed parameter,
        with rclpy's deprecation warning.

        Raises:
            InvalidParameterException: empty name.
            ParameterAlreadyDeclaredException: declared before.
            InvalidParameterTypeException: the override's type differs from the declared type.
            InvalidParameterValueException: out of the descriptor's range, or rejected by a
                set-parameters callback; the message names the value, the range and the source.
            ValueError: ``Parameter.Type.NOT_SET`` given as type, or a type with
                ``dynamic_typing``.
        """
        if not isinstance(name, str):
            raise TypeError(f'parameter name {name!r} is not a str')
        if not name:
            raise InvalidParameterException(name)
        if descriptor is not None and not isinstance(descriptor, ParameterDescriptor):
            raise TypeError(f'descriptor of {name!r} is not a ParameterDescriptor')
        only_name = value is None and descriptor is None
        descriptor = copy.deepcopy(descriptor) if descriptor is not None else ParameterDescriptor()
        if only_name:
            warnings.warn(
                f"when declaring parameter named '{name}', declaring a parameter only providing "
                'its name is deprecated; pass a default value, a Parameter.Type or a descriptor '
                'with dynamic_typing=True',
                stacklevel=2,
            )
            descriptor.dynamic_typing = True
        if isinstance(value, Parameter.Type):
            if value == Parameter.Type.NOT_SET:
                raise ValueError(
                    f'Cannot declare parameter {{{name}}} as statically typed of type NOT_SET'
                )
            if descriptor.dynamic_typing:
                raise ValueError(
                    f'When declaring parameter {{{name}}} passing a descriptor with '
                    '`dynamic_typing=True` is not allowed when the parameter type is provided'
                )
            descriptor.type = value.value
            value = None
        elif not descriptor.dynamic_typing and value is not None:
            descriptor.type = Parameter.Type.from_parameter_value(value).value
        source = None
        if not ignore_override and name in self._overrides:
            override = self._overrides[name]
            value, source = override.value, override.source
        if name in self._parameters:
            raise ParameterAlreadyDeclaredException([name])
        parameter = Parameter(name, value=value)
        result = self._apply_descriptor(parameter, descriptor, check_read_only=False)
        if result.successful:
            result = self._run_callbacks([parameter])
        if not result.successful:
            if result.reason.startswith('Wrong parameter type'):
                raise InvalidParameterTypeException(
                    parameter, Parameter.Type(descriptor.type).name, source=source
                )
            raise InvalidParameterValueException(
                name, parameter.value, result.reason, source=source
            )
        descriptor.name = name
        self._parameters[name] = parameter
        self._descriptors[name] = descriptor
        if parameter.type_ != Parameter.Type.NOT_SET:  # rclpy: an unset one is no event
            self._event(new=[parameter])
        return parameter

    def declare_parameters(
        self,
        namespace: str,
        parameters: Iterable[tuple],
        ignore_override: bool = False,
    ) -> list[Parameter]:
        """Rclpy's ``declare_parameters``: tuples ``(name[, value[, descriptor]])``."""
        out = []
        for entry in parameters:
            if not 1 <= len(entry) <= 3:
                raise TypeError(f'invalid parameter tuple {entry!r}; expecting length 1 to 3')
            name = f'{namespace}.{entry[0]}' if namespace else entry[0]
            value = entry[1] if len(entry) > 1 else None
            descriptor = entry[2] if len(entry) > 2 else None
            if len(entry) == 2 and descriptor is None:
                descriptor = ParameterDescriptor()
            out.append(self.declare(name, value, descriptor, ignore_override))
        return out

    def undeclare(self, name: str) -> None:
        """Undeclare a parameter.

        Raises:
            ParameterNotDeclaredException: not declared.
            ParameterImmutableException: read-only.
        """
        if name not in self._parameters:
            raise ParameterNotDeclaredException(name)
        if self._descriptors[name].read_only:
            raise ParameterImmutableException(name)
        parameter = self._parameters.pop(name)
        del self._descriptors[name]
        if parameter.type_ != Parameter.Type.NOT_SET:
            self._event(deleted=[parameter])

    # -- queries -------------------------------------------------------------------------

    def has(self, name: str) -> bool:
        """True if declared."""
        return name in self._parameters

    def names(self) -> list[str]:
        """Declared parameter names, in declaration order."""
        return list(self._parameters)

    def get(self, name: str) -> Parameter:
        """The declared parameter.

        Raises:
            ParameterNotDeclaredException: not declared (unless undeclared ones are allowed:
                then a NOT_SET parameter is returned).
            ParameterUninitializedException: statically typed and without a value.
        """
        if name in self._parameters:
            parameter = self._parameters[name]
            if parameter.type_ != Parameter.Type.NOT_SET or self._descriptors[name].dynamic_typing:
                return parameter
            raise ParameterUninitializedException(name)
        if self._allow_undeclared:
            return Parameter(name, Parameter.Type.NOT_SET, None)
        raise ParameterNotDeclaredException(name)

    def get_or(self, name: str, alternative_value: Parameter | None = None) -> Parameter:
        """The parameter, or the alternative if undeclared or uninitialized."""
        if alternative_value is None:
            alternative_value = Parameter(name, Parameter.Type.NOT_SET)
        parameter = self._parameters.get(name)
        if parameter is None or parameter.type_ == Parameter.Type.NOT_SET:
            return alternative_value
        return parameter

    def get_by_prefix(self, prefix: str) -> dict[str, Parameter]:
        """Parameters under ``prefix.`` keyed by the rest of their name (rclpy semantics)."""
        if prefix:
            prefix += PARAMETER_SEPARATOR_STRING
        return {n[len(prefix) :]: p for n, p in self._parameters.items() if n.startswith(prefix)}

    def describe(self, name: str) -> ParameterDescriptor:
        """The parameter's descriptor (a copy).

        Raises:
            ParameterNotDeclaredException: not declared and undeclared ones are not allowed.
        """
        if name in self._descriptors:
            return copy.deepcopy(self._descriptors[name])
        if self._allow_undeclared:
            return ParameterDescriptor()
        raise ParameterNotDeclaredException(name)

    def override(self, name: str) -> ParameterOverride | None:
        """The override given for a name (declared or not), or None."""
        return self._overrides.get(name)

    def undeclared_overrides(self) -> dict[str, ParameterOverride]:
        """Overrides whose name was never declared (misspelt or unknown names)."""
        return {n: ov for n, ov in self._overrides.items() if n not in self._parameters}

    def check_overrides(self, ignore: Iterable[str] = ()) -> None:
        """Raise if an override names an undeclared parameter; call after declaring all.

        Raises:
            ConfigError: naming the unknown parameter, its source (file or ``-p``) and the
                closest declared names.
        """
        skip = set(ignore)
        unknown = {n: ov for n, ov in self.undeclared_overrides().items() if n not in skip}
        if not unknown:
            return
        name, ov = next(iter(unknown.items()))
        close = difflib.get_close_matches(name, self.names(), n=3)
        hint = f'; did you mean {", ".join(close)}?' if close else ''
        others = (
            f' (and {len(unknown) - 1} more: {", ".join(list(unknown)[1:])})'
            if (len(unknown) > 1)
            else ''
        )
        raise ConfigError(
            name,
            ov.value,
            f'a declared parameter of this node: {", ".join(self.names()) or "none"}{hint}'
            f'{others}',
            source=ov.source,
        )

    # -- setting -------------------------------------------------------------------------

    def add_on_set_parameters_callback(self, callback: SetCallback) -> None:
        """Add a callback in front (called with the list of parameters to set)."""
        self._callbacks.insert(0, callback)

    def remove_on_set_parameters_callback(self, callback: SetCallback) -> None:
        """Remove a callback (ValueError if absent)."""
        self._callbacks.remove(callback)

    def set(self, parameters: list[Parameter]) -> list[SetParametersResult]:
        """Set parameters one by one (rclpy ``set_parameters``).

        Raises:
            ParameterNotDeclaredException: one is undeclared and undeclared ones are not
                allowed (those before it stay set).
        """
        results = []
        for parameter in parameters:
            self._check_declared([parameter])
            results.append(self._set_atomically([parameter]))
        return results

    def set_atomically(self, parameters: list[Parameter]) -> SetParametersResult:
        """Set all or none of the parameters (rclpy ``set_parameters_atomically``)."""
        self._check_declared(parameters)
        return self._set_atomically(parameters)

    def _check_declared(self, parameters: list[Parameter]) -> None:
        if not all(isinstance(p, Parameter) for p in parameters):
            raise TypeError(f"parameter must be instance of type '{Parameter!r}'")
        undeclared = [p.name for p in parameters if p.name not in self._parameters]
        if undeclared and not self._allow_undeclared:
            raise ParameterNotDeclaredException(undeclared)

    def _set_atomically(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            descriptor = self._descriptors.get(parameter.name)
            if descriptor is None:
                descriptor = ParameterDescriptor(dynamic_typing=True)
            result = self._apply_descriptor(parameter, copy.deepcopy(descriptor), True)
            if not result.successful:
                return result
        result = self._run_callbacks(parameters)
        if not result.successful:
            return result
        new, changed, deleted = [], [], []
        for parameter in parameters:
            if parameter.type_ == Parameter.Type.NOT_SET:
                old = self._parameters.pop(parameter.name, None)
                self._descriptors.pop(parameter.name, None)
                if old is not None and old.type_ != Parameter.Type.NOT_SET:
                    deleted.append(parameter)
                continue
            (changed if parameter.name in self._parameters else new).append(parameter)
            if parameter.name not in self._descriptors:
                self._descriptors[parameter.name] = ParameterDescriptor(
                    name=parameter.name, dynamic_typing=True
                )
            if self._descriptors[parameter.name].dynamic_typing:
                self._descriptors[parameter.name].type = parameter.type_.value
            self._parameters[parameter.name] = parameter
        self._event(new, changed, deleted)
        return result

    def _run_callbacks(self, parameters: list[Parameter]) -> SetParametersResult:
        result = SetParametersResult(successful=True)
        for callback in self._callbacks:
            result = callback(parameters)
            if not result.successful:
                return result
        return result

    def _apply_descriptor(
        self, parameter: Parameter, descriptor: ParameterDescriptor, check_read_only: bool
    ) -> SetParametersResult:
        if check_read_only and descriptor.read_only:
            return SetParametersResult(
                reason=f'Trying to set a read-only parameter: {parameter.name}.'
            )
        if descriptor.dynamic_typing:
            descriptor.type = parameter.type_.value
        elif parameter.name in self._parameters and parameter.type_ == Parameter.Type.NOT_SET:
            return SetParametersResult(reason='Static parameter cannot be undeclared')
        elif (
            parameter.type_ != Parameter.Type.NOT_SET and parameter.type_.value != descriptor.type
        ):
            return SetParametersResult(
                reason=f"Wrong parameter type, expected '{Parameter.Type(descriptor.type)}' "
                f"got '{parameter.type_}'"
            )
        if parameter.type_ == Parameter.Type.INTEGER and descriptor.integer_range:
            return _check_integer_range(parameter, descriptor.integer_range[0])
        if parameter.type_ == Parameter.Type.DOUBLE and descriptor.floating_point_range:
            return _check_floating_point_range(parameter, descriptor.floating_point_range[0])
        return SetParametersResult(successful=True)
