"""Desired end-effector position trajectories x_d(t) with their first two derivatives.

Every trajectory is a frozen dataclass with ``sample(t) -> (x_d, xdot_d, xddot_d)``: for a
scalar t [s] each is shape (3,) [m, m/s, m/s^2]; for an array of k times each is (k, 3).
Before t = 0 the trajectory rests at its start; after its duration it rests at its end.

- :class:`ConstantVelocityLine`: the paper's kinematic case (``xdot_d = [-1, 1, 0] m/s`` for
  2 s). The velocity jumps at t = 0 and t = duration (the acceleration impulses there are not
  represented; ``xddot_d`` is 0 everywhere).
- :class:`BangBangLine`: the paper's dynamic case (``xddot_d = ±[-1, 1, 0] m/s^2``), rest to
  rest along a straight line: +a for the first half of the duration, -a for the second.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from collidability_ros.core._checks import finite_vector, set_positive_field
from collidability_ros.core.exceptions import ConfigError

__all__ = ['EndEffectorTrajectory', 'ConstantVelocityLine', 'BangBangLine']

Sample = tuple[np.ndarray, np.ndarray, np.ndarray]


class EndEffectorTrajectory(ABC):
    """A desired end-effector position x_d(t) in the world frame, with xdot_d and xddot_d."""

    duration_s: float

    @abstractmethod
    def sample(self, t) -> Sample:
        """(x_d [m], xdot_d [m/s], xddot_d [m/s^2]) at time(s) t [s]: (3,) each, or (k, 3)."""

    @property
    def end_p_WE(self) -> np.ndarray:
        """Position [m] held after the duration, shape (3,)."""
        return self.sample(self.duration_s)[0]


@dataclass(frozen=True)
class ConstantVelocityLine(EndEffectorTrajectory):
    """Straight line at constant velocity from ``start_p_WE`` for ``duration_s``, then hold.

    Attributes:
        start_p_WE: Start position in W, shape (3,) [m].
        velocity_m_s: Velocity in W during the motion, shape (3,) [m/s].
        duration_s: Motion time [s] > 0; for t >= duration_s the end point is held.
    """

    start_p_WE: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    duration_s: float

    def __post_init__(self):
        """Validate; store the vectors as tuples, and as arrays for :meth:`sample`."""
        _set_vector(self, 'start_p_WE')
        _set_vector(self, 'velocity_m_s')
        set_positive_field(self, 'duration_s', '[s]')
        _cache_array(self, '_p0', self.start_p_WE)
        _cache_array(self, '_v', self.velocity_m_s)

    def sample(self, t) -> Sample:
        """(x_d, xdot_d, xddot_d) at time(s) t [s]; the velocity is v on [0, duration)."""
        p0, v, T = self._p0, self._v, self.duration_s
        if np.ndim(t) == 0:
            # The controller's case, in float arithmetic; bit for bit the array path below
            # (the min/max clamp keeps NaN and the sign of a zero time, as np.clip does).
            t = float(t)
            x_d = p0 + min(max(t, 0.0), T) * v
            xdot_d = v.copy() if 0.0 <= t < T else np.zeros(3)
            return x_d, xdot_d, np.zeros(3)
        t = np.asarray(t, dtype=float)[..., None]
        moving = (t >= 0.0) & (t < T)
        x_d = p0 + np.clip(t, 0.0, T) * v
        xdot_d = np.where(moving, v, 0.0)
        return x_d, xdot_d, np.zeros_like(x_d)


@dataclass(frozen=True)
class BangBangLine(EndEffectorTrajectory):
    """Rest-to-rest straight line: acceleration +a then -a, each for half of ``duration_s``.

    The path length is ``a T^2 / 4`` and the peak speed ``a T / 2`` (T = duration_s), reached
    at T/2. For the paper's ``xddot_d = ±[-1, 1, 0] m/s^2`` use ``direction=(-1, 1, 0)`` and
    ``acceleration_m_s2=sqrt(2)``: the direction is normalised, the magnitude is a.

    Attributes:
        start_p_WE: Start position in W, shape (3,) [m].
        direction: Direction of motion in W, shape (3,), nonzero (stored normalised).
        acceleration_m_s2: Magnitude a [m/s^2] > 0 of the acceleration.
        duration_s: Motion time T [s] > 0; at rest at the end point afterwards.
    """

    start_p_WE: tuple[float, float, float]
    direction: tuple[float, float, float]
    acceleration_m_s2: float
    duration_s: float

    def __post_init__(self):
        """Validate; store the vectors as tuples and the direction as a unit vector."""
        _set_vector(self, 'start_p_WE')
        u = finite_vector('direction', self.direction, 3)
        norm = float(np.linalg.norm(u))
        if not norm > 0.0:
            raise ConfigError('direction', self.direction, 'a nonzero 3-vector')
        object.__setattr__(self, 'direction', tuple((u / norm).tolist()))
        set_positive_field(self, 'acceleration_m_s2', '[m/s^2]')
        set_positive_field(self, 'duration_s', '[s]')
        _cache_array(self, '_p0', self.start_p_WE)
        _cache_array(self, '_u', self.direction)

    def sample(self, t) -> Sample:
        """(x_d, xdot_d, xddot_d) at time(s) t [s]; xddot_d = +a u, then -a u from T/2 to T."""
        a, T = self.acceleration_m_s2, self.duration_s
        p0, u = self._p0, self._u
        half = 0.5 * T
        if np.ndim(t) == 0:
            # The controller's case, in float arithmetic; bit for bit the array path below:
            # the same expressions in the same order, np.clip as min/max, and the phase chosen
            # by if/else instead of np.where. Multiplying by the bool ``moving`` keeps the
            # array path's signed zero (-a * 0 = -0.0) at rest after the end.
            t_raw = float(t)
            moving = 0.0 <= t_raw < T
            t = min(max(t_raw, 0.0), T)
            remaining = T - t
            if t < half:
                s, sdot, sddot = 0.5 * a * t * t, a * t, a * moving
            else:
                s = a * half * half - 0.5 * a * remaining * remaining
                sdot, sddot = a * remaining, -a * moving
            return p0 + s * u, sdot * u, sddot * u
        t_raw = np.asarray(t, dtype=float)[..., None]
        moving = (t_raw >= 0.0) & (t_raw < T)
        t = np.clip(t_raw, 0.0, T)
        first = t < half
        remaining = T - t
        s = np.where(first, 0.5 * a * t * t, a * half * half - 0.5 * a * remaining * remaining)
        sdot = np.where(first, a * t, a * remaining)
        sddot = np.where(first, a, -a) * moving
        return p0 + s * u, sdot * u, sddot * u


def _set_vector(obj, name: str) -> None:
    """Validate the 3-vector field ``name`` of a frozen dataclass and store it as a tuple."""
    object.__setattr__(obj, name, tuple(finite_vector(name, getattr(obj, name), 3).tolist()))


def _cache_array(obj, name: str, vector: tuple[float, ...]) -> None:
    """Keep ``vector`` on a frozen dataclass as the read-only array ``name`` (not a field)."""
    array = np.array(vector)
    array.setflags(write=False)
    object.__setattr__(obj, name, array)
