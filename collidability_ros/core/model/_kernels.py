"""Compiled kernels of the model (Numba; private): link frames, chain Hessians, limit bounds.

Called by :mod:`.robot` (``frame_kinematics``), :mod:`.hessian` (the chain Hessian
contractions) and :mod:`.limits` (``joint_limit_bounds``) through their lazy ``kernels()``
(:func:`.._compiled.lazy_kernels`); :mod:`..measures._kernels` calls the Hessian contractions
too. Conventions and the shared helpers: :mod:`.._kernel_math`.
"""

from __future__ import annotations

import math

from numba import float64, int8, njit, types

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
