"""Yoshikawa's manipulability ``H = sqrt(det(J J^T))`` and its gradient."""

from __future__ import annotations

import numpy as np

from .collidability import MeasureResult
from .hessian import cross

__all__ = ['manipulability']


def manipulability(J: np.ndarray, J_ang: np.ndarray) -> MeasureResult:
    """Manipulability of the translational task and ``dH/dq``.

    ``dH/dq_k = H sum_i G_i . dJ_i/dq_k`` with ``G = (J J^T)^-1 J``; with the chain Hessian
    ``dJ_i/dq_k = omega_min(i,k) x J_max(i,k)`` (see :mod:`.hessian`) this is
    ``J_k . sum_{i<=k} (G_i x omega_i) + omega_k . sum_{i>k} (J_i x G_i)``, O(n).
    At an exact singularity (``H = 0``) the gradient does not exist; it is returned as zero.

    Args:
        J: Translational Jacobian of the end effector, world axes, shape (3, n).
        J_ang: Angular Jacobian of the end-effector body, world axes, shape (3, n).
    """
    A = J @ J.T
    det = float(np.linalg.det(A))
    if det <= 0.0:
        return MeasureResult(0.0, np.zeros(J.shape[1]))
    H_value = np.sqrt(det)
    G = np.linalg.solve(A, J).T  # (n, 3)
    Jc, Wc = J.T, J_ang.T
    lower = np.cumsum(cross(G, Wc), axis=0)
    after = cross(Jc, G)
    upper = after.sum(axis=0) - np.cumsum(after, axis=0)
    gradient = H_value * ((Jc * lower).sum(axis=1) + (Wc * upper).sum(axis=1))
    return MeasureResult(float(H_value), gradient)
