"""Second derivatives of point positions of a serial chain of 1-DoF joints.

For a point p on a body supported by revolute or prismatic joints, column j of its
translational Jacobian is ``z_j x (p - o_j)`` (revolute) or ``z_j`` (prismatic). Differentiating
with respect to ``q_k`` gives, with ``l = min(j, k)`` and ``h = max(j, k)`` in chain order,

    d J[:, j] / d q_k = omega_l x J[:, h]

where ``omega_l`` is column l of the body's angular Jacobian (``z_l`` for a revolute joint, zero
for a prismatic one). The tensor is symmetric in (j, k), as the Hessian of p(q) must be.
Pinocchio orders joints so that ancestors have smaller indices, so index order is chain order.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ['point_hessian']


@lru_cache(maxsize=32)
def _index_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    idx = np.arange(n)
    return np.minimum.outer(idx, idx), np.maximum.outer(idx, idx)


def point_hessian(J_lin: np.ndarray, J_ang: np.ndarray) -> np.ndarray:
    """Hessian ``d J_lin[:, j] / d q_k`` of point positions, shape (..., 3, n, n).

    Args:
        J_lin: Translational Jacobians of the points, world axes, shape (..., 3, n).
        J_ang: Angular Jacobians of the bodies carrying them, world axes, shape (..., 3, n).

    Returns:
        ``H[..., :, j, k] = d J_lin[..., :, j] / d q_k``.
    """
    lo, hi = _index_pairs(J_lin.shape[-1])
    return np.cross(J_ang[..., :, lo], J_lin[..., :, hi], axis=-3)
