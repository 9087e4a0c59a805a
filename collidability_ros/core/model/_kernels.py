"""Compiled kernels of the model (Numba; private): frames, Hessians, limits, enclosing fits.

Called by :mod:`.robot` (``frame_kinematics``), :mod:`.hessian` (the chain Hessian
contractions), :mod:`.limits` (``joint_limit_bounds``) and :mod:`.ellipsoid_fit`
(``khachiyan_weights``) through their lazy ``kernels()``
(:func:`.._compiled.lazy_kernels`); :mod:`..measures._kernels` calls the Hessian contractions
too. Conventions and the shared helpers: :mod:`.._kernel_math`.
"""

from __future__ import annotations

import math

from numba import float64, int8, int64, njit, types
import numpy as np

from .._kernel_math import (
    _IM,
    _IT3,
    _IV,
    _M,
    _OPTIONS,
    _T3,
    _V,
    _add,
    _col,
    _cross,
    _dot,
    _helper,
    _scl,
    _sub,
)

__all__ = [
    'frame_kinematics',
    'jacobian_derivative_along',
    'hessian_along_left',
    'joint_limit_bounds',
    'khachiyan_weights',
]


# --- link frames from Pinocchio's joint Jacobians -----------------------------------------------


@njit(
    types.void(_IT3, types.Array(float64, 2, 'F', readonly=True), int8[:, ::1], _M, _T3, _T3, _T3),
    **_OPTIONS,
)
def frame_kinematics(H, J_world, support, p_WC, R_WE, J_lin, J_ang):
    """Placements and LOCAL_WORLD_ALIGNED Jacobians of L frames from ``data.J``.

    ``H`` (L, 4, 4): the frames' placements in W; ``J_world`` (6, n): Pinocchio's joint
    Jacobians in W at the world origin (``data.J``, column-major); ``support`` (L, n): 1 where
    velocity DoF k moves frame i. Column k of frame i's Jacobian at its origin p is
    ``[v_k + w_k x p; w_k]`` on its support, 0 elsewhere (as ``pin.getFrameJacobian``).
    """
    n_frames, nv = H.shape[0], J_world.shape[1]
    for i in range(n_frames):
        p0, p1, p2 = H[i, 0, 3], H[i, 1, 3], H[i, 2, 3]
        p_WC[i, 0], p_WC[i, 1], p_WC[i, 2] = p0, p1, p2
        for r in range(3):
            for c in range(3):
                R_WE[i, r, c] = H[i, r, c]
        for k in range(nv):
            if support[i, k]:
                w0, w1, w2 = J_world[3, k], J_world[4, k], J_world[5, k]
                J_lin[i, 0, k] = J_world[0, k] + (w1 * p2 - w2 * p1)
                J_lin[i, 1, k] = J_world[1, k] + (w2 * p0 - w0 * p2)
                J_lin[i, 2, k] = J_world[2, k] + (w0 * p1 - w1 * p0)
                J_ang[i, 0, k], J_ang[i, 1, k], J_ang[i, 2, k] = w0, w1, w2
            else:
                for r in range(3):
                    J_lin[i, r, k] = 0.0
                    J_ang[i, r, k] = 0.0


# --- chain Hessian contractions ----------------------------------------------------------------


@_helper
def _jacobian_derivative_step(W, V, v_k, J_k, omega_k):
    """Step k of column ``W_k x J_k + omega_k x V_k`` of ``d (J_lin v) / dq``.

    Takes ``W = sum_{m<k} v_m omega_m`` and ``V = sum_{m>=k} v_m J_m`` and returns the sums
    moved past k (``W_k`` including it, ``V_k`` without it) with the column.
    """
    W = _add(W, _scl(v_k, omega_k))
    V = _sub(V, _scl(v_k, J_k))
    return W, V, _add(_cross(W, J_k), _cross(omega_k, V))


@njit(types.void(_IT3, _IT3, _IV, _T3), **_OPTIONS)
def jacobian_derivative_along(J_lin, J_ang, v, out):
    """``out[b] = d (J_lin[b] v) / d q``: column k is ``W_k x J_k + omega_k x V_k``."""
    nv = J_lin.shape[2]
    for b in range(J_lin.shape[0]):
        Jl, Ja = J_lin[b], J_ang[b]
        W = (0.0, 0.0, 0.0)
        V = (0.0, 0.0, 0.0)
        for k in range(nv):
            V = _add(V, _scl(v[k], _col(Jl, k)))
        for k in range(nv):
            W, V, col = _jacobian_derivative_step(W, V, v[k], _col(Jl, k), _col(Ja, k))
            out[b, 0, k] = col[0]
            out[b, 1, k] = col[1]
            out[b, 2, k] = col[2]


@njit(types.void(_IM, _IM, _IV, _M), **_OPTIONS)
def hessian_along_left(J_lin, J_ang, y, out):
    """``out[j, k] = y . d J_lin[:, j] / d q_k = (y x omega_l) . J_h``, l = min, h = max."""
    nv = J_lin.shape[1]
    yv = (y[0], y[1], y[2])
    for low in range(nv):
        yw = _cross(yv, _col(J_ang, low))
        for high in range(low, nv):
            x = _dot(yw, _col(J_lin, high))
            out[low, high] = x
            out[high, low] = x


# --- joint-limit bounds --------------------------------------------------------------------------


@_helper
def _approach_speed(distance, v_max, deceleration, dt):
    """Fastest speed towards a bound ``distance >= 0`` away: ``min(v, sqrt(2 b d), d / dt)``."""
    speed = v_max
    braking = math.sqrt(2.0 * deceleration * distance)
    if braking < speed:
        speed = braking
    step = distance / dt
    if step < speed:
        speed = step
    return speed


@njit(
    types.void(_IV, _IV, _IV, _IV, _IV, float64, float64, float64, types.boolean, _V, _V),
    **_OPTIONS,
)
def joint_limit_bounds(theta, v, lower, upper, v_max, margin, deceleration, dt, accel, lo, hi):
    """Per-joint command bounds from the position limits (see :mod:`.limits`).

    Velocity bounds ``[lo, hi]`` first: towards a finite bound at distance ``d`` beyond the
    margin, ``_approach_speed(d)``; in the margin (inside the limit) 0; beyond the limit by
    ``e``, ``-_approach_speed(e)`` (back towards it). The margin is at most a quarter of the
    range. With ``accel`` the bounds become accelerations ``(bound - v) / dt`` for the
    semi-implicit Euler step ``v' = v + a dt``. Non-finite limits bound the velocity only.
    """
    for i in range(theta.shape[0]):
        vm = v_max[i]
        lo_i = -vm
        hi_i = vm
        m = margin
        if math.isfinite(lower[i]) and math.isfinite(upper[i]):
            quarter = 0.25 * (upper[i] - lower[i])
            if quarter < m:
                m = quarter
        if math.isfinite(upper[i]):
            d = upper[i] - m - theta[i]
            if d >= 0.0:
                hi_i = _approach_speed(d, vm, deceleration, dt)
            elif theta[i] <= upper[i]:
                hi_i = 0.0
            else:
                hi_i = -_approach_speed(theta[i] - upper[i], vm, deceleration, dt)
        if math.isfinite(lower[i]):
            d = theta[i] - (lower[i] + m)
            if d >= 0.0:
                lo_i = -_approach_speed(d, vm, deceleration, dt)
            elif theta[i] >= lower[i]:
                lo_i = 0.0
            else:
                lo_i = _approach_speed(lower[i] - theta[i], vm, deceleration, dt)
        if lo_i > hi_i:  # only with a NaN-free degenerate range: keep the bounds ordered
            lo_i = hi_i
        if accel:
            lo[i] = (lo_i - v[i]) / dt
            hi[i] = (hi_i - v[i]) / dt
        else:
            lo[i] = lo_i
            hi[i] = hi_i


# --- the minimum-volume enclosing ellipsoid (ellipsoid_fit.mvee) --------------------------------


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
