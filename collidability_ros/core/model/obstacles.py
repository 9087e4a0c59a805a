"""Spherical obstacles in uniform (constant-velocity) motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError

__all__ = ['SphereObstacles']


@dataclass(frozen=True)
class SphereObstacles:
    """A set of N spheres, each moving at constant velocity from a stamped state.

    Attributes:
        p_WO: Centres in world at ``stamp_s`` [m], shape (N, 3).
        v_WO: Velocities in world [m/s], shape (N, 3).
        radius: Radii [m], shape (N,).
        stamp_s: Time at which ``p_WO`` holds [s].
        names: Optional names, one per sphere.
    """

    p_WO: np.ndarray
    v_WO: np.ndarray
    radius: np.ndarray
    stamp_s: float = 0.0
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        p = np.asarray(self.p_WO, dtype=float).reshape(-1, 3)
        v = np.asarray(self.v_WO, dtype=float).reshape(-1, 3)
        r = np.asarray(self.radius, dtype=float).reshape(-1)
        if not (len(p) == len(v) == len(r)):
            raise InputError(
                'obstacles', (len(p), len(v), len(r)), 'centres, velocities and radii differ'
            )
        for field_name, values in (('p_WO', p), ('v_WO', v), ('radius', r)):
            if not np.all(np.isfinite(values)):
                raise InputError(f'obstacles.{field_name}', values.tolist(), 'not finite')
        if np.any(r <= 0.0):
            raise InputError('obstacles.radius', r.tolist(), 'radii must be > 0 [m]')
        if not np.isfinite(self.stamp_s):
            raise InputError('obstacles.stamp_s', self.stamp_s, 'not finite')
        names = tuple(self.names) or tuple(f'obstacle{j}' for j in range(len(r)))
        if len(names) != len(r):
            raise InputError('obstacles.names', names, f'expected {len(r)} names')
        object.__setattr__(self, 'p_WO', p)
        object.__setattr__(self, 'v_WO', v)
        object.__setattr__(self, 'radius', r)
        object.__setattr__(self, 'stamp_s', float(self.stamp_s))
        object.__setattr__(self, 'names', names)

    @property
    def count(self) -> int:
        """Number of spheres N."""
        return len(self.radius)

    def at(self, t_s: float) -> SphereObstacles:
        """The same spheres predicted to time ``t_s`` [s] by uniform motion."""
        if not np.isfinite(t_s):
            raise InputError('t_s', t_s, 'not finite')
        # Already validated: build the prediction without re-checking every array.
        predicted = object.__new__(SphereObstacles)
        for name, value in (
            ('p_WO', self.p_WO + (t_s - self.stamp_s) * self.v_WO),
            ('v_WO', self.v_WO),
            ('radius', self.radius),
            ('stamp_s', float(t_s)),
            ('names', self.names),
        ):
            object.__setattr__(predicted, name, value)
        return predicted

    @classmethod
    def empty(cls) -> SphereObstacles:
        """No obstacles."""
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
