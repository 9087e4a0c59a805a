"""A link's collision ellipsoid: a prolate spheroid rigidly attached to a link frame.

Ellipsoid frame ``E``: origin at the centre, x axis along the link (semi-axis ``a``), y and z
across it (semi-axis ``b``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import ModelError

__all__ = ['LinkEllipsoid']


def _rotation_from_x_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation whose first column is ``axis`` (unit); the other two complete a right frame."""
    x = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.column_stack((x, y, np.cross(x, y)))


@dataclass(frozen=True)
class LinkEllipsoid:
    """A prolate collision ellipsoid rigidly attached to a link.

    Attributes:
        name: Name of the ellipsoid (used in telemetry and markers), usually the link name.
        frame: Pinocchio frame (link/body) the ellipsoid moves with.
        p_LC: Centre C in the link frame L [m], shape (3,).
        axis_L: Direction of the long axis in the link frame (normalised on construction).
        a: Semi-axis along the long axis [m].
        b: Semi-axis across it [m].
    """

    name: str
    frame: str
    p_LC: np.ndarray
    axis_L: np.ndarray
    a: float
    b: float

    def __post_init__(self) -> None:
        p_LC = np.asarray(self.p_LC, dtype=float).reshape(3)
        axis = np.asarray(self.axis_L, dtype=float).reshape(3)
        norm = float(np.linalg.norm(axis))
        if not np.all(np.isfinite(p_LC)):
            raise ModelError(f'ellipsoid {self.name!r}: centre must be finite, got {p_LC}')
        if not np.isfinite(norm) or norm < 1e-9:
            raise ModelError(
                f'ellipsoid {self.name!r}: axis must be a non-zero vector, got {axis}'
            )
        if not (self.a > 0.0 and self.b > 0.0):
            raise ModelError(
                f'ellipsoid {self.name!r}: semi-axes must be > 0 [m], got a={self.a}, b={self.b}'
            )
        object.__setattr__(self, 'p_LC', p_LC)
        object.__setattr__(self, 'axis_L', axis / norm)
        object.__setattr__(self, 'a', float(self.a))
        object.__setattr__(self, 'b', float(self.b))

    @property
    def L_T_E(self) -> pin.SE3:
        """Placement of the ellipsoid frame E in the link frame L."""
        return pin.SE3(_rotation_from_x_axis(self.axis_L), self.p_LC)
