"""Khachiyan's iteration with Todd and Yildirim's away steps, written out with numpy.

The reference for the compiled ``khachiyan_weights`` (core/model/_fit_kernels.py): each
iteration forms ``X = sum_i u_i q_i q_i^T`` of the lifted points and inverts it with
``numpy.linalg.inv`` (the kernel factors it), then takes the same forward or away step.
Reference: M. J. Todd and E. A. Yildirim, "On Khachiyan's algorithm for the computation of
minimum-volume enclosing ellipsoids", Discrete Applied Mathematics 155 (2007).
"""

from __future__ import annotations

import numpy as np

__all__ = ['khachiyan_weights_reference']


def khachiyan_weights_reference(P: np.ndarray, tolerance: float = 3e-3, iterations: int = 20000):
    """``(center, A)`` of the points' (unscaled) approximate MVEE ``(p - c)^T A (p - c) <= 1``."""
    n, d = P.shape
    Qt = np.column_stack((P, np.ones(n)))
    u = np.full(n, 1.0 / n)
    for _ in range(iterations):
        X_inv = np.linalg.inv((Qt.T * u) @ Qt)
        M = np.sum((Qt @ X_inv) * Qt, axis=1)
        j = int(np.argmax(M))
        support = np.flatnonzero(u > 0.0)
        k = int(support[np.argmin(M[support])])
        forward, away = M[j] / (d + 1.0) - 1.0, 1.0 - M[k] / (d + 1.0)
        if forward <= tolerance and away <= tolerance:
            break
        if away > forward and M[k] > 1.0 and u[k] < 1.0:
            step = min((d + 1.0 - M[k]) / ((d + 1.0) * (M[k] - 1.0)), u[k] / (1.0 - u[k]))
            u = (1.0 + step) * u
            u[k] = max(u[k] - step, 0.0)
        else:
            step = (M[j] - d - 1.0) / ((d + 1.0) * (M[j] - 1.0))
            u = (1.0 - step) * u
            u[j] += step
    c = P.T @ u
    return c, np.linalg.inv((P.T * u) @ P - np.outer(c, c)) / d
