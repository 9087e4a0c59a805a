"""Yoshikawa's manipulability ``H = sqrt(det(J J^T))`` and its gradient."""

from __future__ import annotations

import numpy as np

from .._compiled import call_kernel, lazy_kernels
from .collidability import MeasureResult

__all__ = ['manipulability']

kernels = lazy_kernels(__package__)


def manipulability(J: np.ndarray, J_ang: np.ndarray) -> MeasureResult:
    """Manipulability of the translational task and ``dH/dq``.

    ``dH/dq_k = H sum_i G_i . dJ_i/dq_k`` with ``G = (J J^T)^-1 J``; with the chain Hessian
    ``dJ_i/dq_k = omega_min(i,k) x J_max(i,k)`` (see :mod:`.hessian`) this is
    ``J_k . sum_{i<=k} (G_i x omega_i) + omega_k . sum_{i>k} (J_i x G_i)``, O(n).
    At an exact singularity (``H = 0``) the gradient does not exist; it is returned as zero.
    Compiled in :func:`._kernels.manipulability` (numpy needed ~40 µs, mostly call overhead).

    Args:
        J: Translational Jacobian of the end effector, world axes, shape (3, n).
        J_ang: Angular Jacobian of the end-effector body, world axes, shape (3, n).
    """
    gradient = np.empty(J.shape[1])
    value = call_kernel(kernels().manipulability, (J, J_ang), gradient)
    return MeasureResult(value, gradient)
