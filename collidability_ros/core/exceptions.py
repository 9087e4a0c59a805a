"""Exception hierarchy of collidability_ros.

Every error the package raises derives from :class:`CollidabilityError` and carries the context
a user needs to fix the problem (the parameter, the bad value, what is allowed).
"""

from __future__ import annotations

from typing import Any

__all__ = [
    'CollidabilityError',
    'ConfigError',
    'ModelError',
    'NumericalError',
    'InputError',
]


class CollidabilityError(Exception):
    """Base class of every error raised by collidability_ros."""


def _plain(value: Any) -> Any:
    """Numpy values as plain Python ones, so that messages read ``[0.0, 1.0]``."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, list | tuple):
        return type(value)(_plain(v) for v in value)
    return value


class ConfigError(CollidabilityError):
    """A configuration value (YAML or ROS parameter) is unknown or invalid.

    Attributes:
        name: Full parameter name, e.g. ``redundancy_controller.alpha_collidability``.
        value: The offending value as given.
        allowed: Human-readable description of what is allowed.
    """

    def __init__(self, name: str, value: Any, allowed: str, source: str | None = None):
        self.name = name
        self.value = value = _plain(value)
        self.allowed = allowed
        self.source = source
        where = f' in {source}' if source else ''
        super().__init__(f'invalid parameter {name!r}{where}: got {value!r}; allowed: {allowed}')


class ModelError(CollidabilityError):
    """A robot description, frame or joint name is missing or inconsistent."""

    def __init__(self, message: str, *, name: str | None = None, valid: list[str] | None = None):
        self.name = name
        self.valid = list(valid) if valid is not None else None
        if valid is not None:
            message = f'{message} (valid: {", ".join(valid)})'
        super().__init__(message)


class NumericalError(CollidabilityError):
    """A computation produced a non-finite value or met a case it cannot handle."""


class InputError(CollidabilityError):
    """A runtime input (message, state) is malformed: wrong length, NaN, unknown name.

    Nodes catch this, log it and fall back to a safe command; it is never a crash.
    """

    def __init__(self, field: str, value: Any, problem: str):
        self.field = field
        self.value = value = _plain(value)
        self.problem = problem
        super().__init__(f'{field}: {problem} (got {value!r})')
