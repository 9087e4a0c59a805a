"""Small argument checks shared by the control-law, plant and trajectory modules (private)."""

from __future__ import annotations

import numpy as np

from collidability_ros.core.exceptions import ConfigError, InputError

__all__ = [
    'positive_scalar',
    'positive_vector',
    'finite_vector',
    'task_vector',
    'joint_vector',
    'set_positive_field',
    'set_pseudoinverse_fields',
]


def positive_scalar(name: str, value, unit: str) -> float:
    """``value`` as a finite float > 0, or ConfigError naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, value, f'a finite number > 0 {unit}') from None
    if not (np.isfinite(x) and x > 0.0):
        raise ConfigError(name, value, f'a finite number > 0 {unit}')
    return x


def positive_vector(name: str, value, unit: str) -> np.ndarray:
    """``value`` as a read-only 1-D float array of finite entries > 0, or ConfigError."""
    try:
        x = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, value, f'a list of finite numbers > 0 {unit}') from None
    if x.ndim != 1 or x.size == 0 or not (np.isfinite(x).all() and (x > 0.0).all()):
        raise ConfigError(name, value, f'a non-empty list of finite numbers > 0 {unit}')
    x.setflags(write=False)
    return x


def task_vector(name: str, value, m: int = 3) -> np.ndarray:
    """``value`` as a float array of shape (m,) (3: position task, 6: pose task), or InputError."""
    x = np.asarray(value, dtype=float)
    if x.shape != (m,):
        raise InputError(name, value, f'expected shape ({m},)')
    return x


def joint_vector(name: str, value, n: int) -> np.ndarray:
    """``value`` as a float array of shape (n,), or InputError."""
    x = np.asarray(value, dtype=float)
    if x.shape != (n,):
        raise InputError(name, value, f'expected shape ({n},)')
    return x


def finite_vector(name: str, value, size: int | None = None) -> np.ndarray:
    """``value`` as a read-only 1-D float array of finite entries (of ``size``), or ConfigError."""
    try:
        x = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, value, 'a list of finite numbers') from None
    if x.ndim != 1 or (size is not None and x.size != size) or not np.isfinite(x).all():
        allowed = f'{size} finite numbers' if size is not None else 'a list of finite numbers'
        raise ConfigError(name, value, allowed)
    x.setflags(write=False)
    return x


def set_positive_field(cfg, name: str, unit: str) -> None:
    """Validate the scalar field ``name`` of a frozen config (> 0) and store it as a float."""
    object.__setattr__(cfg, name, positive_scalar(name, getattr(cfg, name), unit))


def set_pseudoinverse_fields(cfg) -> None:
    """Validate and store ``singular_value_threshold`` (> 0) and ``max_damping`` (>= 0)."""
    set_positive_field(cfg, 'singular_value_threshold', '[m/rad]')
    lam = cfg.max_damping
    try:
        lam = float(lam)
    except (TypeError, ValueError):
        raise ConfigError('max_damping', cfg.max_damping, 'a finite number >= 0 [m/rad]') from None
    if not (np.isfinite(lam) and lam >= 0.0):
        raise ConfigError('max_damping', cfg.max_damping, 'a finite number >= 0 [m/rad]')
    object.__setattr__(cfg, 'max_damping', lam)
