"""Yoshikawa's manipulability ``H = sqrt(det(J J^T))`` and its gradient."""

from __future__ import annotations

import numpy as np

from .collidability import MeasureResult
from .hessian import point_hessian

__all__ = ['manipulability']


def manipulability(J: np.ndarray, J_ang: np.ndarray) -> MeasureResult:
    """Manipulability of the translational task and ``dH/dq``.

    ``dH/dq_k = H tr((J J^T)^-1 dJ/dq_k J^T)``, with ``dJ/dq_k`` from :func:`point_hessian`.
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
    hess = point_hessian(J, J_ang)  # hess[r, i, k] = d J[r, i] / d q_k
    gradient = H_value * np.einsum('ri,rik->k', np.linalg.solve(A, J), hess)
    return MeasureResult(float(H_value), gradient)
