"""Compiled kernel of the ellipsoid fit (Numba; private): Khachiyan's iteration.

Called by :mod:`.ellipsoid_fit` (``mvee``) through its lazy ``kernels()``
(:func:`.._compiled.lazy_kernels`). A module of its own: a process that only loads a scenario
(the recorder checking its file, an install's configuration check) compiles or loads this one
kernel, not the model's others. Conventions: :mod:`.._kernel_math`.
"""

from __future__ import annotations

import math

from numba import float64, int64, njit
import numpy as np

from .._kernel_math import _IM, _OPTIONS, _V

__all__ = ['khachiyan_weights']


@njit(int64(_IM, float64, int64, _V), **_OPTIONS)
def khachiyan_weights(Qt, tolerance, max_iterations, u):
    """Khachiyan's iteration with Todd and Yildirim's away steps, on the lifted points ``Qt``.

    ``Qt`` (n, d + 1): the points as rows with a 1 appended; ``u`` (n,): the weights, written
    (started at 1 / n). Each iteration factors ``X = sum_i u_i q_i q_i^T`` (Cholesky) and takes
    ``M_i = q_i^T X^-1 q_i``; it stops when no point is more than ``tolerance`` outside or (for
    a support point) inside the current ellipsoid. Returns the iterations taken, or -1 when X
    is not positive definite (the points are flat).
    """
    n, m = Qt.shape
    d1 = float(m)
    u[:] = 1.0 / n
    X = np.empty((m, m))
    L = np.zeros((m, m))
    y = np.empty(m)
    M = np.empty(n)
    for iteration in range(max_iterations):
        X[:] = 0.0
        for i in range(n):
            w = u[i]
            if w == 0.0:
                continue
            for r in range(m):
                a = w * Qt[i, r]
                for c in range(r + 1):
                    X[r, c] += a * Qt[i, c]
        for r in range(m):
            for c in range(r + 1):
                s = X[r, c]
                for k in range(c):
                    s -= L[r, k] * L[c, k]
                if r == c:
                    if not s > 0.0:
                        return -1
                    L[r, r] = math.sqrt(s)
                else:
                    L[r, c] = s / L[c, c]
        j, k = 0, -1
        for i in range(n):  # M_i = |L^-1 q_i|^2, by forward substitution
            acc = 0.0
            for r in range(m):
                s = Qt[i, r]
                for c in range(r):
                    s -= L[r, c] * y[c]
                y[r] = s / L[r, r]
                acc += y[r] * y[r]
            M[i] = acc
            if acc > M[j]:
                j = i
            if u[i] > 0.0 and (k < 0 or acc < M[k]):
                k = i
        forward = M[j] / d1 - 1.0
        away = 1.0 - M[k] / d1
        if forward <= tolerance and away <= tolerance:
            return iteration
        if away > forward and M[k] > 1.0 and u[k] < 1.0:
            step = min((d1 - M[k]) / (d1 * (M[k] - 1.0)), u[k] / (1.0 - u[k]))
            for i in range(n):
                u[i] *= 1.0 + step
            u[k] = max(u[k] - step, 0.0)
        else:
            step = (M[j] - d1) / (d1 * (M[j] - 1.0))
            for i in range(n):
                u[i] *= 1.0 - step
            u[j] += step
    return max_iterations
