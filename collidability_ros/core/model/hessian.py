"""Second derivatives of point positions of a serial chain of 1-DoF joints.

For a point p on a body supported by revolute or prismatic joints, column j of its
translational Jacobian is ``z_j x (p - o_j)`` (revolute) or ``z_j`` (prismatic). Differentiating
with respect to ``q_k`` gives, with ``l = min(j, k)`` and ``h = max(j, k)`` in chain order,

    d J[:, j] / d q_k = omega_l x J[:, h]

where ``omega_l`` is column l of the body's angular Jacobian (``z_l`` for a revolute joint, zero
for a prismatic one). The tensor is symmetric in (j, k), as the Hessian of p(q) must be.
Pinocchio orders joints so that ancestors have smaller indices, so index order is chain order.

The contractions the measures need are computed in O(n) with cumulative sums instead of
forming the (3, n, n) tensor, in compiled loops (:mod:`._kernels`, which the measures call
directly); :func:`point_hessian` forms the tensor with numpy (for tests and small problems).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .._compiled import as_kernel_array as _c
from .._compiled import lazy_kernels

__all__ = ['cross', 'point_hessian', 'jacobian_derivative_along', 'hessian_along_left']

kernels = lazy_kernels(__package__)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis (faster than ``np.cross`` on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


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
    omega = np.moveaxis(J_ang[..., :, lo], -3, -1)
    lin = np.moveaxis(J_lin[..., :, hi], -3, -1)
    return np.moveaxis(cross(omega, lin), -1, -3)


def jacobian_derivative_along(J_lin: np.ndarray, J_ang: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``d (J_lin(q) v) / d q`` at fixed v, shape (..., 3, n).

    Column k is ``W_k x J_k + omega_k x V_k`` with ``W_k = sum_{j <= k} v_j omega_j`` and
    ``V_k = sum_{j > k} v_j J_j``.
    """
    shape = np.broadcast_shapes(J_lin.shape, J_ang.shape)
    n = shape[-1]
    Jl, Ja = (_c(np.broadcast_to(x, shape)) for x in (J_lin, J_ang))
    out = np.empty(shape)
    kernels().jacobian_derivative_along(
        Jl.reshape(-1, 3, n),
        Ja.reshape(-1, 3, n),
        _c(v),
        out.reshape(-1, 3, n),
    )
    return out


def hessian_along_left(J_lin: np.ndarray, J_ang: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``Y[j, k] = y . d J_lin[:, j] / d q_k`` for one point, shape (n, n), symmetric.

    ``Y[j, k] = (y x omega_l) . J_h`` with ``l = min(j, k)``, ``h = max(j, k)``.
    """
    n = J_lin.shape[-1]
    out = np.empty((n, n))
    Jl, Ja, y = (_c(x) for x in (J_lin, J_ang, y))
    kernels().hessian_along_left(Jl, Ja, y, out)
    return out
