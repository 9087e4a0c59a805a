"""Compiled kernels of the measures (Numba; private): the only implementation of their maths.

The collidability pairs and primary motion (:mod:`.collidability`), the manipulability
(:mod:`.manipulability`), and the loops of the plane and self-collision terms (:mod:`.plane`,
:mod:`.self_collision`; the same formulas as the numpy reference in :mod:`.plane`,
``inverse_distance_barrier`` and ``ellipsoid_plane_distance``: numpy costs ~80 us a step for
the Panda's links, nearly all of it per-operation overhead, the loop a few us). Loaded on first
use through each caller's ``kernels()`` (:func:`.._compiled.lazy_kernels`). Conventions and the
shared helpers: :mod:`.._kernel_math`; the chain Hessian contractions come from
:mod:`..model._kernels`.
"""

from __future__ import annotations

import math

import numba as nb
from numba import float64, int8, njit, types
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
    _div,
    _dot,
    _ediv,
    _helper,
    _mul,
    _norm,
    _rot,
    _rot_t,
    _scl,
    _sub,
)
from ..model._kernels import (
    _jacobian_derivative_step,
    hessian_along_left,
    jacobian_derivative_along,
)

__all__ = [
    'REGION_FAR',
    'REGION_SPLINE',
    'REGION_CONE',
    'REGION_CONTACT',
    'REGION_STILL',
    'pair_function',
    'collidability_pairs',
    'primary_motion',
    'manipulability',
    'barrier',
    'plane_links',
    'bounding_sphere_gaps',
    'capsule_gaps',
    'pair_distance_rows',
    'barrier_sum',
    'ellipsoid_sphere_distances',
]

# Region codes (must equal collidability.Region).
REGION_FAR = 0
REGION_SPLINE = 1
REGION_CONE = 2
REGION_CONTACT = 3
REGION_STILL = 4

_TINY = 1e-12


@_helper
def _project(g, wh, ws):
    """Gradient with respect to w_hat -> with respect to w (w = ws w_hat)."""
    return _div(_sub(g, _scl(_dot(g, wh), wh)), ws)


@_helper
def _floored(d, eps):
    """``1/sqrt(d^2 + eps^2)`` and its derivative with respect to d."""
    inv = 1.0 / math.sqrt(d * d + eps * eps)
    return inv, -d * inv * inv * inv


# --- the per-pair function of the collidability measure ----------------------------------------


@_helper
def pair_function(u, w, semi, phi_max, eps, still_speed, sqrt_floor, paper, smooth, band):
    """c(u, w) of one pair in normalised coordinates, see :mod:`.collidability`.

    With ``smooth``, the cone value is blended into the spline's grazing value ``1/d_b`` over
    ``-band_eff < phi <= 0`` (``band_eff = min(band, alpha / 2)``) with a smoothstep of
    ``x = 1 + phi / band_eff``, so that value and gradient are continuous at the cone boundary.

    Returns ``(value, dc_du, dc_dw, region, distance, phi, u_point, paper_direction,
    paper_scale)``; the last three are the paper-gradient ingredients (zero unless ``paper``).
    """
    zero = (0.0, 0.0, 0.0)
    n_raw = _norm(u)
    contact = n_raw <= 1.0
    n = max(n_raw, 1.0 + 1e-9)
    rho = math.sqrt(n * n - 1.0)
    u_hat = _div(u, n)
    w_safe = max(_norm(w), _TINY)
    w_hat = _div(w, w_safe)
    gamma = min(max(_dot(w_hat, u_hat), -1.0), 1.0)
    sin_beta = math.sqrt(max(1.0 - gamma * gamma, 0.0))
    phi = math.atan2(sin_beta, -gamma) - math.asin(1.0 / n)
    in_cone = phi <= 0.0 and not contact
    in_spline = phi > 0.0 and phi <= phi_max and not contact
    alpha = math.asin(1.0 / n)
    band_eff = min(band, 0.5 * alpha)
    in_band = smooth and in_cone and phi > -band_eff

    value = 0.0
    dc_du = zero
    dc_dw = zero
    distance = 0.0
    region = REGION_FAR
    u_point = zero
    paper_direction = zero
    paper_scale = 0.0
    wh, ws, sc = w_hat, w_safe, semi
    sc2 = _mul(sc, sc)

    if in_cone:
        # Cone: first root of |u + t w|^2 = 1; distance along the ray in metres.
        s = _dot(wh, u)
        sq = math.sqrt(max(s * s - rho * rho, 0.0))
        sq_safe = max(sq, sqrt_floor)
        tau = -s - sq
        m = max(_norm(_mul(sc, wh)), _TINY)
        d = tau * m
        c, dc_dd = _floored(d, eps)
        dtau_du = _sub(_scl(-1.0, wh), _div(_sub(_scl(s, wh), u), sq_safe))
        dtau_dwh = _sub(_scl(-1.0, u), _div(_scl(s, u), sq_safe))
        dd_dwh = _add(_scl(m, dtau_dwh), _scl(tau, _div(_mul(sc2, wh), m)))
        value = c
        dc_du = _scl(dc_dd * m, dtau_du)
        dc_dw = _scl(dc_dd, _project(dd_dwh, wh, ws))
        distance = d
        region = REGION_CONE
        if paper:
            u_point = _add(u, _scl(tau, wh))
            paper_direction = wh
            paper_scale = dc_dd
    if (not in_cone and (in_spline or (paper and not contact))) or in_band:
        # Spline: grazing ray at angle alpha from -u, in the plane of (u, w). With the paper
        # gradient it is also evaluated beyond phi_max (value 0) for the boundary point; in
        # the smooth band its h = 1 extension into the cone is blended with the cone value.
        uh, nn, rr, ga = u_hat, n, rho, gamma
        sin_a, cos_a = 1.0 / nn, rr / nn
        sb_safe = max(sin_beta, _TINY)
        z = _sub(wh, _scl(ga, uh))
        e_hat = _div(z, sb_safe)
        wb = _add(_scl(-cos_a, uh), _scl(sin_a, e_hat))
        m_b = max(_norm(_mul(sc, wb)), _TINY)
        d_b = rr * m_b
        g0, dg0_dd = _floored(d_b, eps)
        sp = min(max(phi / phi_max, 0.0), 1.0)
        h = 1.0 - 3.0 * sp * sp + 2.0 * sp * sp * sp
        dh_dphi = (-6.0 * sp + 6.0 * sp * sp) / phi_max
        rr_safe = max(rr, 1e-9)
        dalpha_du = _div(_scl(-1.0, uh), nn * rr_safe)
        dphi_du = _sub(_div(e_hat, nn), dalpha_du)
        dphi_dw = _div(_sub(uh, _scl(ga, wh)), ws * sb_safe)
        mu = _div(_mul(sc2, wb), m_b)
        mu_u, mu_e = _dot(mu, uh), _dot(mu, e_hat)
        nu = _div(_sub(mu, _scl(mu_e, e_hat)), sb_safe)
        nu_u = _dot(nu, uh)
        P_mu = _sub(mu, _scl(mu_u, uh))
        P_nu = _sub(nu, _scl(nu_u, uh))
        dmb_du = _sub(_scl(sin_a * mu_u + cos_a * mu_e, dalpha_du), _div(_scl(cos_a, P_mu), nn))
        dmb_du = _sub(dmb_du, _div(_scl(sin_a, _add(_scl(nu_u, z), _scl(ga, P_nu))), nn))
        dmb_dw = _project(_scl(sin_a, P_nu), wh, ws)
        ddb_du = _add(_div(_scl(m_b, u), rr_safe), _scl(rr, dmb_du))
        if in_spline:
            value = g0 * h
            dc_du = _add(_scl(g0 * dh_dphi, dphi_du), _scl(h * dg0_dd, ddb_du))
            dc_dw = _add(_scl(g0 * dh_dphi, dphi_dw), _scl(h * dg0_dd * rr, dmb_dw))
            region = REGION_SPLINE
        elif in_band:
            # c = c_cone + S(x) (g0 - c_cone), S(x) = x^2 (3 - 2 x), x = 1 + phi / band_eff.
            x = 1.0 + phi / band_eff
            S = x * x * (3.0 - 2.0 * x)
            dS = 6.0 * x * (1.0 - x)
            dband_du = _scl(0.5, dalpha_du) if 0.5 * alpha < band else zero
            dx_du = _sub(_div(dphi_du, band_eff), _scl(phi / (band_eff * band_eff), dband_du))
            dx_dw = _div(dphi_dw, band_eff)
            gap = g0 - value
            dg0_du = _scl(dg0_dd, ddb_du)
            dg0_dw = _scl(dg0_dd * rr, dmb_dw)
            dc_du = _add(_add(_scl(1.0 - S, dc_du), _scl(S, dg0_du)), _scl(dS * gap, dx_du))
            dc_dw = _add(_add(_scl(1.0 - S, dc_dw), _scl(S, dg0_dw)), _scl(dS * gap, dx_dw))
            value = value + S * gap
        if not in_cone:
            distance = d_b
        if paper and not in_cone:
            u_point = _add(u, _scl(rr, wb))
            cos_phi = _dot(wh, wb)
            sin_phi = max(math.sin(max(phi, 0.0)), 1e-9)
            paper_direction = _div(_sub(wh, _scl(cos_phi, wb)), -(rr_safe * sin_phi))
            paper_scale = g0 * dh_dphi if in_spline else 0.0

    if contact:
        # Obstacle centre inside the expanded ellipsoid; push apart whatever the motion.
        c_max = 1.0 / eps
        value = c_max * (2.0 - n_raw)
        dc_du = _div(_scl(-c_max, u), max(n_raw, _TINY))
        region = REGION_CONTACT
    else:
        # Still: fade out with a smoothstep of the relative speed |v_c| = |semi * w|.
        speed = _norm(_mul(semi, w))
        if speed < still_speed:
            x = speed / still_speed
            weight = x * x * (3.0 - 2.0 * x)
            dweight = 6.0 * x * (1.0 - x) / still_speed
            dspeed_dw = _div(_mul(sc2, w), max(speed, _TINY))
            dc_dw = _add(_scl(weight, dc_dw), _scl(value * dweight, dspeed_dw))
            dc_du = _scl(weight, dc_du)
            value *= weight
            region = REGION_STILL
            paper_scale *= weight
    return value, dc_du, dc_dw, region, distance, phi, u_point, paper_direction, paper_scale


@njit(
    float64(
        _IM, _IT3, _IT3, _IT3, _IV, _IV, _IM, _IM, _IV, _IV, _IM,
        float64, float64, float64, float64, types.boolean, types.boolean, float64,
        _V, _M, int8[:, ::1], _M, _M,
    ),
    **_OPTIONS,
)  # fmt: skip
def collidability_pairs(
    p_WC, R_WE, J_lin, J_ang, a, b, p_WO, v_WO, radius, qdot_d, dqdot_d_dq,
    phi_max, eps, still_speed, sqrt_floor, paper, smooth, band,
    gradient, value, region, distance, phi,
):  # fmt: skip
    """``C = sum_ij c_ij`` (returned) and its gradient (``'exact'`` or ``'paper'``) into outputs.

    Inputs as in :func:`.collidability.collidability`: link centres (L, 3), axes (L, 3, 3),
    Jacobians (L, 3, n), semi-axes (L,), obstacle centres, velocities (N, 3) and radii (N,),
    ``qdot_d`` (n,) and its derivative (n, n). Outputs: ``gradient`` (n,) and the per-pair
    ``value``, ``region``, ``distance`` and ``phi``, each (L, N).
    """
    n_links, n_obs, nv = p_WC.shape[0], p_WO.shape[0], J_lin.shape[2]
    total = 0.0
    for k in range(nv):
        gradient[k] = 0.0
    JGV = np.zeros(nv)  # sum_i J_lin_i^T GV_i (exact gradient)
    for i in range(n_links):
        R = R_WE[i]
        Jl, Ja = J_lin[i], J_ang[i]
        p_C = (p_WC[i, 0], p_WC[i, 1], p_WC[i, 2])
        v_link = (0.0, 0.0, 0.0)
        for k in range(nv):
            v_link = _add(v_link, _scl(qdot_d[k], _col(Jl, k)))
        semi_link = (a[i], b[i], b[i])
        GX = GV = TQ = (0.0, 0.0, 0.0)  # exact: sums over obstacles
        G = T = (0.0, 0.0, 0.0)  # paper: force and torque at the link centre
        for j in range(n_obs):
            r = radius[j]
            semi = (a[i] + r, b[i] + r, b[i] + r)
            x_c = _sub((p_WO[j, 0], p_WO[j, 1], p_WO[j, 2]), p_C)
            v_c = _sub((v_WO[j, 0], v_WO[j, 1], v_WO[j, 2]), v_link)
            u = _ediv(_rot_t(R, x_c), semi)
            w = _ediv(_rot_t(R, v_c), semi)
            c, dc_du, dc_dw, reg, dist, ph, u_point, direction, scale = pair_function(
                u, w, semi, phi_max, eps, still_speed, sqrt_floor, paper, smooth, band
            )
            value[i, j] = c
            region[i, j] = reg
            distance[i, j] = dist
            phi[i, j] = ph
            total += c
            # Back to world frame: gradients with respect to x_c and v_c.
            gx_W = _rot(R, _ediv(dc_du, semi))
            if not paper:
                gv_W = _rot(R, _ediv(dc_dw, semi))
                GX = _add(GX, gx_W)
                GV = _add(GV, gv_W)
                TQ = _add(TQ, _add(_cross(x_c, gx_W), _cross(v_c, gv_W)))
            elif reg == REGION_CONTACT:
                G = _sub(G, gx_W)
            else:
                # Eq. 35-39: move only the predicted (or boundary) contact point with the link.
                r_point = _rot(R, _mul(semi_link, u_point))
                if reg == REGION_CONE:
                    v_dir = _rot(R, _mul(semi, direction))
                    direction_W = _div(v_dir, max(_norm(v_dir), _TINY))
                else:
                    direction_W = _rot(R, _ediv(direction, semi))
                g_point = _scl(scale, direction_W)
                G = _add(G, g_point)
                T = _add(T, _cross(r_point, g_point))
        if paper:
            for k in range(nv):
                gradient[k] += _dot(_col(Jl, k), G) + _dot(_col(Ja, k), T)
            continue
        # Exact: chain rule through x_c, v_c and the ellipsoid axes. With A_i = d(J_lin_i
        # qdot_d)/dq, column k is W_k x J_k + omega_k x V_k (see .hessian); the recurrence
        # starts from V = sum_k qdot_d[k] J_k, which is v_link.
        W = (0.0, 0.0, 0.0)
        V = v_link
        for k in range(nv):
            Jk, wk = _col(Jl, k), _col(Ja, k)
            W, V, A_k = _jacobian_derivative_step(W, V, qdot_d[k], Jk, wk)
            gradient[k] -= _dot(Jk, GX) + _dot(wk, TQ) + _dot(A_k, GV)
            JGV[k] += _dot(Jk, GV)
    if not paper:
        for k in range(nv):
            acc = 0.0
            for m in range(nv):
                acc += dqdot_d_dq[m, k] * JGV[m]
            gradient[k] -= acc
    return total


# --- small dense linear algebra (m = 3) ----------------------------------------------------------


@_helper
def _lu_factor(A, piv):
    """In-place LU with partial pivoting (as LAPACK getrf); False on an exactly zero pivot."""
    m = A.shape[0]
    ok = True
    for k in range(m):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, m):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(m):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        if A[k, k] == 0.0:
            ok = False
            continue
        for i in range(k + 1, m):
            f = A[i, k] / A[k, k]
            A[i, k] = f
            for j in range(k + 1, m):
                A[i, j] -= f * A[k, j]
    return ok


@_helper
def _lu_solve(LU, piv, B):
    """Solve in place ``A X = B`` (B is m x k) with the factors of :func:`_lu_factor`."""
    m, cols = B.shape
    for k in range(m):
        p = piv[k]
        if p != k:
            for j in range(cols):
                B[k, j], B[p, j] = B[p, j], B[k, j]
    for j in range(cols):
        for i in range(1, m):
            acc = B[i, j]
            for t in range(i):
                acc -= LU[i, t] * B[t, j]
            B[i, j] = acc
        for i in range(m - 1, -1, -1):
            acc = B[i, j]
            for t in range(i + 1, m):
                acc -= LU[i, t] * B[t, j]
            B[i, j] = acc / LU[i, i]


@_helper
def _gram(J, damping2):
    """``J J^T + damping^2 I``."""
    m, nv = J.shape
    A = np.empty((m, m))
    for r in range(m):
        for c in range(r, m):
            acc = 0.0
            for k in range(nv):
                acc += J[r, k] * J[c, k]
            A[r, c] = acc
            A[c, r] = acc
        A[r, r] += damping2
    return A


@njit(types.boolean(_IM, _IM, _IV, float64, types.boolean, _V, _M), **_OPTIONS)
def primary_motion(J, J_ang, xdot_d, damping, with_derivative, qdot_d, dqdot_d_dq):
    """``qdot_d = J^+ xdot_d`` and ``d qdot_d / d q`` into the outputs; False if singular.

    ``J^+ = J^T A^-1`` with ``A = J J^T + damping^2 I``;
    ``d qdot_d/dq = Y - J^T A^-1 (B + J Y)`` with ``B = d(J v)/dq`` at ``v = qdot_d`` and
    ``Y = d(J^T y)/dq`` at ``y = A^-1 xdot_d`` (the damping held constant).
    """
    m, nv = J.shape
    A = _gram(J, damping * damping)
    piv = np.empty(m, dtype=np.int64)
    if not _lu_factor(A, piv):
        return False
    y = np.empty((m, 1))
    for r in range(m):
        y[r, 0] = xdot_d[r]
    _lu_solve(A, piv, y)
    for k in range(nv):
        acc = 0.0
        for r in range(m):
            acc += J[r, k] * y[r, 0]
        qdot_d[k] = acc
    if not with_derivative:
        dqdot_d_dq[:, :] = 0.0
        return True
    B = np.empty((1, m, nv))
    jacobian_derivative_along(J.reshape((1, m, nv)), J_ang.reshape((1, m, nv)), qdot_d, B)
    Y = dqdot_d_dq  # Y first, then Y - J^T X in place
    hessian_along_left(J, J_ang, y[:, 0].copy(), Y)
    X = B[0]
    for r in range(m):
        for k in range(nv):
            acc = X[r, k]
            for t in range(nv):
                acc += J[r, t] * Y[t, k]
            X[r, k] = acc
    _lu_solve(A, piv, X)
    for t in range(nv):
        for k in range(nv):
            acc = 0.0
            for r in range(m):
                acc += J[r, t] * X[r, k]
            Y[t, k] -= acc
    return True


@njit(float64(_IM, _IM, _V), **_OPTIONS)
def manipulability(J, J_ang, gradient):
    """``H = sqrt(det(J J^T))`` (returned) and ``dH/dq`` into ``gradient``; 0, 0 if det <= 0.

    ``dH/dq_k = H (J_k . sum_{i<=k} G_i x omega_i + omega_k . sum_{i>k} J_i x G_i)`` with
    ``G = (J J^T)^-1 J``.
    """
    m, nv = J.shape
    A = _gram(J, 0.0)
    piv = np.empty(m, dtype=np.int64)
    gradient[:] = 0.0
    if not _lu_factor(A, piv):
        return 0.0
    det = 1.0
    for r in range(m):
        det *= A[r, r]
        if piv[r] != r:
            det = -det
    if not det > 0.0:
        return 0.0
    H = math.sqrt(det)
    G = J.copy()
    _lu_solve(A, piv, G)
    upper = (0.0, 0.0, 0.0)
    for k in range(nv):
        upper = _add(upper, _cross(_col(J, k), _col(G, k)))
    lower = (0.0, 0.0, 0.0)
    for k in range(nv):
        Jk, wk, Gk = _col(J, k), _col(J_ang, k), _col(G, k)
        lower = _add(lower, _cross(Gk, wk))
        upper = _sub(upper, _cross(Jk, Gk))
        gradient[k] = H * (_dot(Jk, lower) + _dot(wk, upper))
    return H


# --- the plane and self-collision terms ---------------------------------------------------------

_f8 = nb.float64


@nb.njit(cache=True, inline='always')
def barrier(h, eps, h0):
    """``(c(h), dc/dh)`` of :func:`.plane.inverse_distance_barrier` for one distance."""
    if h >= h0:
        return 0.0, 0.0
    inv0 = 1.0 / math.sqrt(h0 * h0 + eps * eps)
    f0, df0 = inv0, -h0 * inv0 * inv0 * inv0
    if h > 0.0:
        inv = 1.0 / math.sqrt(h * h + eps * eps)
        f, df = inv, -h * inv * inv * inv
    else:
        f, df = (1.0 - h / eps) / eps, -1.0 / (eps * eps)
    return f - f0 - df0 * (h - h0), df - df0


@nb.njit(
    _f8(_f8[:, ::1], _f8[:, :, ::1], _f8[:, :, ::1], _f8[:, :, ::1], _f8[::1], _f8[::1],
        _f8[::1], _f8, _f8, _f8, _f8[::1], _f8[::1]),
    cache=True,
)  # fmt: skip
def plane_links(p_WC, R_WE, J_lin, J_ang, a, b, n, offset, eps, h0, gradient, distance):
    """Plane term over the links: fills ``gradient`` (n,) and ``distance`` (L,), returns P."""
    nv = gradient.shape[0]
    for k in range(nv):
        gradient[k] = 0.0
    total = 0.0
    m = np.empty(3)
    s = np.empty(3)
    for i in range(p_WC.shape[0]):
        semi = (a[i], b[i], b[i])
        norm2 = 0.0
        for c in range(3):
            w = R_WE[i, 0, c] * n[0] + R_WE[i, 1, c] * n[1] + R_WE[i, 2, c] * n[2]
            m[c] = semi[c] * w
            norm2 += m[c] * m[c]
        norm = math.sqrt(norm2)
        h = p_WC[i, 0] * n[0] + p_WC[i, 1] * n[1] + p_WC[i, 2] * n[2] - offset - norm
        distance[i] = h
        value, slope = barrier(h, eps, h0)
        if slope == 0.0 and value == 0.0:
            continue
        total += value
        # s = R D m / |m| (centre to support point, W); torque axis t = n x s.
        for r in range(3):
            s[r] = (
                R_WE[i, r, 0] * semi[0] * m[0]
                + R_WE[i, r, 1] * semi[1] * m[1]
                + R_WE[i, r, 2] * semi[2] * m[2]
            ) / norm
        t0 = n[1] * s[2] - n[2] * s[1]
        t1 = n[2] * s[0] - n[0] * s[2]
        t2 = n[0] * s[1] - n[1] * s[0]
        for k in range(nv):
            dh = (
                n[0] * J_lin[i, 0, k] + n[1] * J_lin[i, 1, k] + n[2] * J_lin[i, 2, k]
                + t0 * J_ang[i, 0, k] + t1 * J_ang[i, 1, k] + t2 * J_ang[i, 2, k]
            )  # fmt: skip
            gradient[k] += slope * dh
    return total


@nb.njit(_f8[::1](_f8[:, ::1], _f8[::1], _f8[::1], nb.int64[:, ::1]), cache=True)
def bounding_sphere_gaps(p_WC, a, b, pairs):
    """Lower bound of each pair's distance: centre distance minus both largest semi-axes [m]."""
    out = np.empty(pairs.shape[0])
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        dx = p_WC[j, 0] - p_WC[i, 0]
        dy = p_WC[j, 1] - p_WC[i, 1]
        dz = p_WC[j, 2] - p_WC[i, 2]
        out[k] = math.sqrt(dx * dx + dy * dy + dz * dz) - max(a[i], b[i]) - max(a[j], b[j])
    return out


@nb.njit(inline='always')
def _unit_clamp(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@nb.njit(_f8[::1](_f8[:, ::1], _f8[:, :, ::1], _f8[::1], _f8[::1], nb.int64[:, ::1]), cache=True)
def capsule_gaps(p_WC, R_WE, a, b, pairs):
    """Lower bound of each pair's distance: the distance of capsules containing them [m].

    An ellipsoid with semi-axes ``(a, b, b)`` along its frame's x lies in the capsule of
    radius ``b`` around the segment of half-length ``max(a - b, 0)`` on that axis (beyond the
    segment the ellipsoid's radius ``b sqrt(1 - x^2 / a^2)`` stays within the cap's
    ``sqrt(b^2 - (|x| - a + b)^2)``). Closest points of two segments as in Ericson, Real-Time
    Collision Detection, 5.1.9.
    """
    out = np.empty(pairs.shape[0])
    p1, p2, d1, d2, r = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        hi, hj = max(a[i] - b[i], 0.0), max(a[j] - b[j], 0.0)
        for c in range(3):
            p1[c] = p_WC[i, c] - hi * R_WE[i, c, 0]
            p2[c] = p_WC[j, c] - hj * R_WE[j, c, 0]
            d1[c] = 2.0 * hi * R_WE[i, c, 0]
            d2[c] = 2.0 * hj * R_WE[j, c, 0]
            r[c] = p1[c] - p2[c]
        aa = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
        ee = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
        ff = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
        s = t = 0.0
        if aa <= 1e-18 and ee > 1e-18:
            t = _unit_clamp(ff / ee)
        elif aa > 1e-18:
            cc = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
            if ee <= 1e-18:
                s = _unit_clamp(-cc / aa)
            else:
                bb = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
                denom = aa * ee - bb * bb
                s = _unit_clamp((bb * ff - cc * ee) / denom) if denom > 0.0 else 0.0
                t = (bb * s + ff) / ee
                if t < 0.0:
                    t, s = 0.0, _unit_clamp(-cc / aa)
                elif t > 1.0:
                    t, s = 1.0, _unit_clamp((bb - cc) / aa)
        dist2 = 0.0
        for c in range(3):
            x = p1[c] + d1[c] * s - p2[c] - d2[c] * t
            dist2 += x * x
        out[k] = math.sqrt(dist2) - b[i] - b[j]
    return out


@nb.njit(
    nb.void(_f8[:, :, ::1], _f8[:, :, ::1], _f8[:, ::1], nb.int64[:, ::1], _f8[:, ::1],
            _f8[:, :, ::1], _f8[:, ::1]),
    cache=True,
)  # fmt: skip
def pair_distance_rows(J_lin, J_ang, p_WC, pairs, normal, nearest, rows):
    """``dd/dq`` of each pair's distance, from its normal and nearest points, into ``rows``.

    Pair k = (i, j) with unit normal n from i to j and nearest points ``nearest[k, 0]`` on i,
    ``nearest[k, 1]`` on j (W): ``n.J_j + (r_j x n).W_j - n.J_i - (r_i x n).W_i`` with
    ``r = nearest - centre`` (the same formula as ``self_collision.ellipsoid_pair_distances``
    evaluated it with numpy).
    """
    nv = J_lin.shape[2]
    for k in range(pairs.shape[0]):
        n0, n1, n2 = normal[k, 0], normal[k, 1], normal[k, 2]
        for side in range(2):
            link = pairs[k, side]
            r0 = nearest[k, side, 0] - p_WC[link, 0]
            r1 = nearest[k, side, 1] - p_WC[link, 1]
            r2 = nearest[k, side, 2] - p_WC[link, 2]
            c0, c1, c2 = r1 * n2 - r2 * n1, r2 * n0 - r0 * n2, r0 * n1 - r1 * n0
            sign = 1.0 if side == 1 else -1.0
            for q in range(nv):
                lin = n0 * J_lin[link, 0, q] + n1 * J_lin[link, 1, q] + n2 * J_lin[link, 2, q]
                ang = c0 * J_ang[link, 0, q] + c1 * J_ang[link, 1, q] + c2 * J_ang[link, 2, q]
                if side == 0:
                    rows[k, q] = 0.0
                rows[k, q] += sign * (lin + ang)


@nb.njit(_f8(_f8[::1], _f8[:, ::1], _f8, _f8, _f8[::1]), cache=True)
def barrier_sum(d, rows, eps, h0, gradient):
    """``sum_k c(d_k)`` (returned) and ``sum_k c'(d_k) rows_k`` into ``gradient``."""
    total = 0.0
    for q in range(gradient.shape[0]):
        gradient[q] = 0.0
    for k in range(d.shape[0]):
        c, dc = barrier(d[k], eps, h0)
        total += c
        for q in range(gradient.shape[0]):
            gradient[q] += dc * rows[k, q]
    return total


# --- exact ellipsoid-sphere distances (conventional.clearances) ---------------------------------

# Bisection steps of the ellipse root: enough to reach adjacent doubles from any bracket.
_ROOT_STEPS = 1100


@_helper
def _ellipse_root(r0, z0, z1, g):
    """Root s of ``(r0 z0 / (s + r0))^2 + (z1 / (s + 1))^2 = 1`` by bisection (Eberly)."""
    n0 = r0 * z0
    s0 = z1 - 1.0
    s1 = 0.0 if g < 0.0 else math.sqrt(n0 * n0 + z1 * z1) - 1.0
    s = 0.0
    for _ in range(_ROOT_STEPS):
        s = 0.5 * (s0 + s1)
        if s == s0 or s == s1:
            break
        ratio0 = n0 / (s + r0)
        ratio1 = z1 / (s + 1.0)
        g = ratio0 * ratio0 + ratio1 * ratio1 - 1.0
        if g > 0.0:
            s0 = s
        elif g < 0.0:
            s1 = s
        else:
            break
    return s


@_helper
def _nearest_on_ellipse(e0, e1, y0, y1):
    """Nearest point of the ellipse ``(x0/e0)^2 + (x1/e1)^2 = 1`` to ``(y0, y1)``.

    ``e0 >= e1 > 0``, ``y0, y1 >= 0``, inside or outside (D. Eberly, "Distance from a point to
    an ellipse, an ellipsoid, or a hyperellipsoid", Geometric Tools, 2013).
    """
    if y1 > 0.0:
        if y0 > 0.0:
            z0, z1 = y0 / e0, y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g != 0.0:
                r0 = (e0 / e1) * (e0 / e1)
                s = _ellipse_root(r0, z0, z1, g)
                return r0 * y0 / (s + r0), y1 / (s + 1.0)
            return y0, y1
        return 0.0, e1
    numer0, denom0 = e0 * y0, e0 * e0 - e1 * e1
    if numer0 < denom0:
        xde0 = numer0 / denom0
        return e0 * xde0, e1 * math.sqrt(1.0 - xde0 * xde0)
    return e0, 0.0


@njit(types.void(_IM, _IT3, _IV, _IV, _IM, _IV, _M, _T3, _T3), **_OPTIONS)
def ellipsoid_sphere_distances(p_WC, R_WE, a, b, p_WO, radius, distance, normal, nearest):
    """Signed distance of each link spheroid ``(a, b, b)`` to each sphere, exact.

    Writes ``distance`` (L, N) [m] (negative in penetration), ``normal`` (L, N, 3): the
    spheroid's outward unit normal at ``nearest`` (L, N, 3), its surface point nearest to the
    sphere's centre (outside, the direction from it to the centre; inside, from the centre to
    it). The spheroid's axis of revolution is its frame's x axis; the centre's distance to the
    surface reduces to a point and an ellipse in the plane of that axis.
    """
    for i in range(p_WC.shape[0]):
        R = R_WE[i]
        ai, bi = a[i], b[i]
        for j in range(p_WO.shape[0]):
            local = _rot_t(R, (p_WO[j, 0] - p_WC[i, 0], p_WO[j, 1] - p_WC[i, 1],
                               p_WO[j, 2] - p_WC[i, 2]))  # fmt: skip
            u, v, w = local[0], local[1], local[2]
            rho = math.sqrt(v * v + w * w)
            cy, cz = (v / rho, w / rho) if rho > 0.0 else (1.0, 0.0)
            if ai >= bi:
                axial, radial = _nearest_on_ellipse(ai, bi, abs(u), rho)
            else:
                radial, axial = _nearest_on_ellipse(bi, ai, rho, abs(u))
            if u < 0.0:
                axial = -axial
            gap = math.sqrt((axial - u) * (axial - u) + (radial - rho) * (radial - rho))
            if (u / ai) * (u / ai) + (rho / bi) * (rho / bi) < 1.0:
                gap = -gap
            distance[i, j] = gap - radius[j]
            n0, n1 = axial / (ai * ai), radial / (bi * bi)
            scale = 1.0 / math.sqrt(n0 * n0 + n1 * n1)
            n_W = _rot(R, (n0 * scale, n1 * scale * cy, n1 * scale * cz))
            p_W = _rot(R, (axial, radial * cy, radial * cz))
            for k in range(3):
                normal[i, j, k] = n_W[k]
                nearest[i, j, k] = p_WC[i, k] + p_W[k]
