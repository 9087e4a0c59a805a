"""Compiled kernels of the measures (Numba): the only implementation of their maths.

Why compiled: a controller step evaluates a few hundred link-obstacle pairs (Panda with 64
spheres: 512) and contracts chain Hessians, with ~40 scalar operations per pair per formula.
Vectorised numpy spends almost all of that time in per-call overhead of ~150 tiny array
operations (~1 µs each, whatever the pair count); a compiled loop over pairs costs ~0.1 µs a
pair and one dispatch (~1 µs) a call. Measured on the paper arm (4 links, 2 obstacles), the
measure went from ~300 µs to ~5 µs and a whole controller step from ~620 µs to ~70 µs
(``bench/bench_controller.py``).

The public modules (:mod:`.collidability`, :mod:`.hessian`, :mod:`.manipulability`,
:mod:`.pseudoinverse`) keep their documented formulas, validation and result types; they call
these kernels, which are written as plain scalar loops over the same expressions (3-vectors as
tuples, so nothing is allocated per pair). The tests compare them with straightforward numpy
references written in the test files.

Conventions: every kernel takes C-contiguous float64 arrays and writes its array results into
output arrays the caller allocates; the signatures are explicit, so a mismatching argument
raises ``TypeError`` instead of compiling a new specialisation in the middle of a control loop
(the wrappers convert such arguments and retry). Floating point follows IEEE (no fastmath) and
numpy's error model (division by zero gives inf/nan, no exception).

Compilation and cache: the kernels are compiled at the first import of this module (the
public modules import it lazily, at their first call, through :mod:`._compiled`, so processes
that only read configuration never load Numba) and cached on disk (``cache=True``): in
``__pycache__`` next to this file when that directory is writable (a colcon install owned by
its user, an editable checkout), otherwise in the user-wide cache (``$XDG_CACHE_HOME/numba`` or
``~/.cache/numba``); when neither is writable :mod:`._compiled` sets ``NUMBA_CACHE_DIR`` to a
per-user directory under the temporary directory. Set ``NUMBA_CACHE_DIR`` to choose it
explicitly. Measured on this 2-core machine: compiling all kernels ~7 s once (per Python and
Numba version); a fresh process importing the controller and evaluating a first measure from
the cache ~0.5 s, of which ~0.15 s is importing Numba and ~0.1-0.15 s loading the kernels
(``first_use`` in ``bench/results_controller.json``).
"""

from __future__ import annotations

import math

from numba import float64, int8, int64, njit, types
import numpy as np

__all__ = [
    'REGION_FAR',
    'REGION_SPLINE',
    'REGION_CONE',
    'REGION_CONTACT',
    'REGION_STILL',
    'collidability_pairs',
    'primary_motion',
    'jacobian_derivative_along',
    'hessian_along_left',
    'manipulability',
    'damping_from_sigma_min',
    'damped_pseudoinverse',
    'max_feasible_step',
    'saturate',
    'max_feasible_step_bounds',
    'saturate_bounds',
    'joint_limit_bounds',
    'bounds_contain',
    'all_within',
    'task_scaling',
    'all_finite',
    'SNS_OK',
    'NO_SNS',
    'SNS_FALLBACK',
    'SNS_BAD_THRESHOLD',
    'SNS_BAD_MAX_DAMPING',
    'sns',
    'saturate_joint_rows',
    'frame_kinematics',
    'on_bound',
    'kinematic_scale_step',
    'kinematic_bounded_step',
    'dynamic_parts',
    'dynamic_bounded_step',
]

# Region codes (must equal collidability.Region).
REGION_FAR = 0
REGION_SPLINE = 1
REGION_CONE = 2
REGION_CONTACT = 3
REGION_STILL = 4

_TINY = 1e-12
_OPTIONS = {'cache': True, 'nogil': True, 'error_model': 'numpy'}

# Outputs (writeable) and inputs (read-only types, which accept writeable arrays too).
_M = float64[:, ::1]
_T3 = float64[:, :, ::1]
_V = float64[::1]
_IM = types.Array(float64, 2, 'C', readonly=True)
_IT3 = types.Array(float64, 3, 'C', readonly=True)
_IV = types.Array(float64, 1, 'C', readonly=True)


def _helper(function):
    """A small function compiled into its callers (not cached on its own)."""
    return njit(nogil=True, error_model='numpy')(function)


# --- 3-vectors as tuples ------------------------------------------------------------------------


@_helper
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@_helper
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@_helper
def _scl(s, a):
    return (s * a[0], s * a[1], s * a[2])


@_helper
def _div(a, s):
    return (a[0] / s, a[1] / s, a[2] / s)


@_helper
def _mul(a, b):
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@_helper
def _ediv(a, b):
    return (a[0] / b[0], a[1] / b[1], a[2] / b[2])


@_helper
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@_helper
def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@_helper
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@_helper
def _rot(R, x):
    """R x."""
    return (
        R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
        R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
        R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2],
    )


@_helper
def _rot_t(R, x):
    """R^T x."""
    return (
        R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
        R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
        R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2],
    )


@_helper
def _col(M, k):
    """Column k of a (3, n) matrix."""
    return (M[0, k], M[1, k], M[2, k])


@_helper
def _project(g, wh, ws):
    """Gradient with respect to w_hat -> with respect to w (w = ws w_hat)."""
    return _div(_sub(g, _scl(_dot(g, wh), wh)), ws)


@_helper
def _floored(d, eps):
    """``1/sqrt(d^2 + eps^2)`` and its derivative with respect to d."""
    inv = 1.0 / math.sqrt(d * d + eps * eps)
    return inv, -d * inv * inv * inv


@_helper
def _jacobian_derivative_step(W, V, v_k, J_k, omega_k):
    """Step k of column ``W_k x J_k + omega_k x V_k`` of ``d (J_lin v) / dq``.

    Takes ``W = sum_{m<k} v_m omega_m`` and ``V = sum_{m>=k} v_m J_m`` and returns the sums
    moved past k (``W_k`` including it, ``V_k`` without it) with the column.
    """
    W = _add(W, _scl(v_k, omega_k))
    V = _sub(V, _scl(v_k, J_k))
    return W, V, _add(_cross(W, J_k), _cross(omega_k, V))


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


# --- damped pseudoinverse (one-sided Jacobi SVD) -------------------------------------------------


@njit(float64(float64, float64, float64), **_OPTIONS)
def damping_from_sigma_min(sigma_min, threshold, max_damping):
    """λ = λ_max sqrt(1 - (σ_min/ε)²) for σ_min < ε, else 0 (see :mod:`.pseudoinverse`)."""
    if sigma_min >= threshold:
        return 0.0
    ratio = sigma_min / threshold
    return max_damping * math.sqrt(1.0 - ratio * ratio)


@njit(float64(_IM, float64, float64, _M, _M, _V), **_OPTIONS)
def damped_pseudoinverse(J, threshold, max_damping, J_pinv, null_projector, sigma):
    """``J^+ = V diag(σ/(σ²+λ²)) U^T`` and ``I - J^+ J`` into the outputs; returns λ.

    The SVD is one-sided Jacobi (Hestenes) on the m rows of J (m <= n): plane rotations
    ``A <- G^T A``, ``U <- U G`` until the rows of A are orthogonal to working precision; then
    ``J = U A``, ``σ_i = |A_i|`` and ``V^T`` has rows ``A_i / σ_i``, so that
    ``J^+ = sum_i A_i^T U_i^T / (σ_i² + λ²)`` (no division by σ_i: rank-deficient rows are
    exactly zero). Jacobi is accurate to a few ulp in each singular value; for m = 3 it
    converges in 3-6 sweeps. Returns -1.0 when J is rank deficient and damping is disabled,
    -2.0 when J is not finite.
    """
    m, n = J.shape
    A = J.copy()
    U = np.eye(m)
    for _sweep in range(100):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = beta = gamma = 0.0
                for k in range(n):
                    alpha += A[p, k] * A[p, k]
                    beta += A[q, k] * A[q, k]
                    gamma += A[p, k] * A[q, k]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(n):
                    ap, aq = A[p, k], A[q, k]
                    A[p, k] = c * ap - s * aq
                    A[q, k] = s * ap + c * aq
                for k in range(m):
                    up, uq = U[k, p], U[k, q]
                    U[k, p] = c * up - s * uq
                    U[k, q] = s * up + c * uq
        if not rotated:
            break
    # Singular values in decreasing order (selection sort of the row norms).
    order = np.arange(m)
    norms = np.empty(m)
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += A[i, k] * A[i, k]
        norms[i] = math.sqrt(acc)
    for i in range(m):
        best = i
        for j in range(i + 1, m):
            if norms[order[j]] > norms[order[best]]:
                best = j
        order[i], order[best] = order[best], order[i]
        sigma[i] = norms[order[i]]
    if not math.isfinite(sigma[0] + sigma[m - 1]):
        return -2.0
    sigma_min = sigma[m - 1]
    lam = damping_from_sigma_min(sigma_min, threshold, max_damping)
    if lam == 0.0 and sigma_min == 0.0:
        return -1.0
    lam2 = lam * lam
    for k in range(n):
        for r in range(m):
            J_pinv[k, r] = 0.0
    for i in range(m):
        row = order[i]
        scale = 1.0 / (sigma[i] * sigma[i] + lam2)
        for k in range(n):
            a_k = A[row, k] * scale
            for r in range(m):
                J_pinv[k, r] += a_k * U[r, row]
    for k in range(n):
        for c in range(n):
            acc = 0.0
            for r in range(m):
                acc += J_pinv[k, r] * J[r, c]
            null_projector[k, c] = (1.0 if k == c else 0.0) - acc
    return lam


# --- saturation (eq. 41 and 63 with task scaling) ------------------------------------------------


@njit(float64(_IV, _IV, _IV), **_OPTIONS)
def max_feasible_step(base, direction, bound):
    """Largest ``k in [0, 1]`` with ``|base_i + k direction_i| <= bound_i`` (see .saturation).

    A NaN ratio gives 0 (as the minimum of ratios containing NaN would).
    """
    k = math.inf
    moving = False
    for i in range(direction.shape[0]):
        d = direction[i]
        if d != 0.0:
            moving = True
            ratio = (math.copysign(bound[i], d) - base[i]) / d
            if math.isnan(ratio):
                return 0.0
            if ratio < k:
                k = ratio
    if not moving or k >= 1.0:
        return 1.0
    return k if k > 0.0 else 0.0


@_helper
def _clip(x, bound):
    """Clip x to [-bound, bound]; NaN stays NaN."""
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


SATURATION_OK = 0
SATURATION_INFEASIBLE = 1
SATURATION_NOT_FINITE = 2
SATURATION_BAD_BOUND = 3


@njit(types.Tuple((float64, float64, int64))(_IV, _IV, _IV, _IV, types.boolean, _V), **_OPTIONS)
def saturate(r, z, bound, bias, has_bias, command):
    """``command = clip(r_s + k z)`` with task scale s and null scale k (see .saturation).

    Returns ``(s, k, status)``, status one of the ``SATURATION_*`` codes: infeasible (the bias
    alone violates a bound; command is the bias clipped, s = k = 0), not finite (command), or a
    bound that is not > 0 (nothing computed).
    """
    n = r.shape[0]
    for i in range(n):
        if not bound[i] > 0.0:
            return 0.0, 0.0, SATURATION_BAD_BOUND
    r_s = np.empty(n)
    if not has_bias:
        s = max_feasible_step(np.zeros(n), r, bound)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else s * r[i]
    else:
        infeasible = False
        for i in range(n):
            if abs(bias[i]) > bound[i]:
                infeasible = True
        if infeasible:
            status = SATURATION_INFEASIBLE
            for i in range(n):
                command[i] = _clip(bias[i], bound[i])
                if not math.isfinite(command[i]):
                    status = SATURATION_NOT_FINITE
            return 0.0, 0.0, status
        d = np.empty(n)
        for i in range(n):
            d[i] = r[i] - bias[i]
        s = max_feasible_step(bias, d, bound)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else bias[i] + s * d[i]
    k = max_feasible_step(r_s, z, bound)
    status = SATURATION_OK
    for i in range(n):
        command[i] = _clip(r_s[i] + k * z[i], bound[i])
        if not math.isfinite(command[i]):
            status = SATURATION_NOT_FINITE
    return s, k, status


@_helper
def _kinematic_parts(
    J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
):
    """The kinematic law's parts before Sat, in a fixed loop order.

    ``e = x_d - p_WE``, ``xdot_cmd = xdot_d + gain e``, ``qdot_R = J^+ xdot_cmd`` and
    ``qdot_N = (I - J^+ J) g``.
    """
    m, n = x_d.shape[0], g.shape[0]
    for i in range(m):
        e[i] = x_d[i] - p_WE[i]
        xdot_cmd[i] = xdot_d[i] + gain * e[i]
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += J_pinv[j, i] * xdot_cmd[i]
        qdot_R[j] = acc
        acc = 0.0
        for i in range(n):
            acc += null_projector[j, i] * g[i]
        qdot_N[j] = acc


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IM, _IM, _IV, _IV, _IV, float64, _IV, _IV, float64, _V, _V, _V, _V, _V, _V, int64[::1]
    ),
    **_OPTIONS,
)
def kinematic_scale_step(
    J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, bound, rtol,
    e, xdot_cmd, qdot_R, qdot_N, applied, command, at_bound,
):  # fmt: skip
    """The kinematic law with the paper's symmetric Sat, from the error to the bounded command.

    :func:`_kinematic_parts`, then ``command`` and the scales as :func:`saturate` without
    bias, ``applied = k qdot_N``, and ``at_bound[:count]`` the joints whose command is on
    ``+-bound`` within ``rtol (1 + bound)`` (as ``saturation.joints_on_bound``): one call for
    what took about a dozen numpy operations. Returns ``(s, k, status, count)``; with a status
    other than ``SATURATION_OK`` neither ``applied`` nor ``at_bound`` is written (count 0).
    """
    _kinematic_parts(
        J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
    )
    s, k, status = saturate(qdot_R, qdot_N, bound, bound, False, command)
    count = 0
    if status == SATURATION_OK:
        for j in range(g.shape[0]):
            applied[j] = k * qdot_N[j]
            tol = rtol * (1.0 + abs(bound[j]))
            if command[j] >= bound[j] - tol or command[j] <= -bound[j] + tol:
                at_bound[count] = j
                count += 1
    return s, k, status, count


@njit(
    types.void(
        _IM, _IM, _IM, _IV, _IM, _IV, _IV, _IV, _IV,
        _IV, _IV, _IV, _IV, _IV, float64, float64, float64,
        _V, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V,
    ),
    **_OPTIONS,
)  # fmt: skip
def dynamic_parts(
    J_pinv, P, M, nle, Jdot, Jdot_v, v_WE, v, p_WE,
    x_d, xdot_d, xddot_d, g, gdot, position_gain, velocity_gain, nullspace_gain,
    e, edot, a, qddot_R, tau_R, qdot_R, qdot_N, edot_N, inner, phi_N, tau_N,
):  # fmt: skip
    """The dynamic law's parts before Sat (eq. 53-58; see ``dynamic_law.dynamic_step``).

    ``e = x_d - p_WE``, ``edot = xdot_d - v_WE``,
    ``a = xddot_d + K_v edot + K_p e - Jdot v``, ``qddot_R = J^+ a``, ``tau_R = M qddot_R + N``;
    ``qdot_R = J^+ v_WE``, ``qdot_N = P v``, ``edot_N = P g - qdot_N``,
    ``inner = gdot + Jdot^T (J^+)^T (qdot_R - g) + K_N edot_N``, ``phi_N = P inner``,
    ``tau_N = M phi_N``, with ``P = I - J^+ J``: one call for about twenty numpy operations.
    """
    m, n = x_d.shape[0], v.shape[0]
    for i in range(m):
        e[i] = x_d[i] - p_WE[i]
        edot[i] = xdot_d[i] - v_WE[i]
        a[i] = xddot_d[i] + velocity_gain * edot[i] + position_gain * e[i] - Jdot_v[i]
    for j in range(n):
        acc_a = acc_v = 0.0
        for i in range(m):
            acc_a += J_pinv[j, i] * a[i]
            acc_v += J_pinv[j, i] * v_WE[i]
        qddot_R[j], qdot_R[j] = acc_a, acc_v
    y = np.zeros(m)  # (J^+)^T (qdot_R - g)
    for j in range(n):
        d = qdot_R[j] - g[j]
        for i in range(m):
            y[i] += J_pinv[j, i] * d
    for j in range(n):
        acc_tau = acc_v = acc_g = acc_c = 0.0
        for k in range(n):
            acc_tau += M[j, k] * qddot_R[k]
            acc_v += P[j, k] * v[k]
            acc_g += P[j, k] * g[k]
        for i in range(m):
            acc_c += Jdot[i, j] * y[i]
        tau_R[j] = acc_tau + nle[j]
        qdot_N[j] = acc_v
        edot_N[j] = acc_g - acc_v
        inner[j] = gdot[j] + acc_c + nullspace_gain * edot_N[j]
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += P[j, k] * inner[k]
        phi_N[j] = acc
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += M[j, k] * phi_N[k]
        tau_N[j] = acc


@njit(int64(_IV, _IV, _IV, float64, int64[::1]), **_OPTIONS)
def on_bound(command, lower, upper, rtol, out):
    """The joints on a bound, into ``out[:count]`` (count returned).

    Joint i is on a bound when ``command_i >= upper_i - tol`` or ``<= lower_i + tol``, with
    ``tol = rtol (1 + |bound|)`` (``saturation.joints_on_bound``).
    """
    count = 0
    for i in range(command.shape[0]):
        hi, lo = upper[i], lower[i]
        if command[i] >= hi - rtol * (1.0 + abs(hi)) or command[i] <= lo + rtol * (1.0 + abs(lo)):
            out[count] = i
            count += 1
    return count


@njit(float64(_IV, _IV, _IV, _IV), **_OPTIONS)
def max_feasible_step_bounds(base, direction, lower, upper):
    """Largest ``k in [0, 1]`` with ``lower_i <= base_i + k direction_i <= upper_i``.

    The asymmetric form of :func:`max_feasible_step`: the same loop with ``upper_i`` for
    ``d_i > 0`` and ``lower_i`` for ``d_i < 0`` in place of ``copysign(b_i, d_i)``, so that
    ``lower = -bound, upper = bound`` gives bit-identical ratios (copysign is exact).
    """
    k = math.inf
    moving = False
    for i in range(direction.shape[0]):
        d = direction[i]
        if d != 0.0:
            moving = True
            ratio = ((upper[i] if d > 0.0 else lower[i]) - base[i]) / d
            if math.isnan(ratio):
                return 0.0
            if ratio < k:
                k = ratio
    if not moving or k >= 1.0:
        return 1.0
    return k if k > 0.0 else 0.0


@_helper
def _clip_bounds(x, lower, upper):
    """Clip x to [lower, upper]; NaN stays NaN."""
    if x > upper:
        return upper
    if x < lower:
        return lower
    return x


@njit(
    types.Tuple((float64, float64, int64))(_IV, _IV, _IV, _IV, _IV, types.boolean, _V),
    **_OPTIONS,
)
def saturate_bounds(r, z, lower, upper, bias, has_bias, command):
    """:func:`saturate` with asymmetric bounds ``lower <= command <= upper`` (see .saturation).

    Without a bias the unscalable part is 0, which must lie in the bounds (else infeasible, as
    for a bias outside them). Returns ``(s, k, status)`` with the ``SATURATION_*`` codes;
    ``SATURATION_BAD_BOUND`` when some ``lower_i > upper_i`` or a bound is NaN.
    """
    n = r.shape[0]
    for i in range(n):
        if not lower[i] <= upper[i]:
            return 0.0, 0.0, SATURATION_BAD_BOUND
    infeasible = False
    for i in range(n):
        b = bias[i] if has_bias else 0.0
        if b > upper[i] or b < lower[i]:
            infeasible = True
    if infeasible:
        status = SATURATION_INFEASIBLE
        for i in range(n):
            command[i] = _clip_bounds(bias[i] if has_bias else 0.0, lower[i], upper[i])
            if not math.isfinite(command[i]):
                status = SATURATION_NOT_FINITE
        return 0.0, 0.0, status
    r_s = np.empty(n)
    if not has_bias:
        s = max_feasible_step_bounds(np.zeros(n), r, lower, upper)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else s * r[i]
    else:
        d = np.empty(n)
        for i in range(n):
            d[i] = r[i] - bias[i]
        s = max_feasible_step_bounds(bias, d, lower, upper)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else bias[i] + s * d[i]
    k = max_feasible_step_bounds(r_s, z, lower, upper)
    status = SATURATION_OK
    for i in range(n):
        command[i] = _clip_bounds(r_s[i] + k * z[i], lower[i], upper[i])
        if not math.isfinite(command[i]):
            status = SATURATION_NOT_FINITE
    return s, k, status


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


@njit(int64(_IV, _IV, _IV), **_OPTIONS)
def bounds_contain(x, lower, upper):
    """0: 0 is outside ``[lower, upper]``; 1: 0 inside, x outside; 2: both inside (SNS test)."""
    n = x.shape[0]
    for i in range(n):
        if not (lower[i] <= 0.0 <= upper[i]):
            return 0
    for i in range(n):
        if not (lower[i] <= x[i] <= upper[i]):
            return 1
    return 2


@njit(types.boolean(_IV, _IV, _IV), **_OPTIONS)
def all_within(x, lower, upper):
    """True when ``lower_i <= x_i <= upper_i`` for every i (NaN: False)."""
    for i in range(x.shape[0]):
        if not (lower[i] <= x[i] <= upper[i]):
            return False
    return True


@njit(types.Tuple((float64, int64))(_IV, _IV, _IV, _IV), **_OPTIONS)
def task_scaling(a, b, lower, upper):
    """SNS task scale: largest s in [0, 1] with ``lower <= s a + b <= upper`` (see .sns).

    Returns ``(s, critical)``: s = -1 when no s in [0, 1] is feasible; critical is the joint
    whose bound limits s (the smallest upper ratio), -1 when s = 1 (no joint limits it).
    """
    s_max = math.inf
    s_min = 0.0
    critical = -1
    infeasible = False
    for i in range(a.shape[0]):
        ai = a[i]
        if ai > 0.0:
            up = (upper[i] - b[i]) / ai
            low = (lower[i] - b[i]) / ai
        elif ai < 0.0:
            up = (lower[i] - b[i]) / ai
            low = (upper[i] - b[i]) / ai
        else:
            if not (lower[i] <= b[i] <= upper[i]):
                infeasible = True
            continue
        if up < s_max:
            s_max = up
            critical = i
        if low > s_min:
            s_min = low
    if s_max >= 1.0:
        s_max = 1.0
        critical = -1
    if infeasible or s_min > s_max or s_max < 0.0:
        return -1.0, critical
    return s_max, critical


@njit(types.boolean(_IV), **_OPTIONS)
def all_finite(x):
    """True when every entry of x is finite (``np.isfinite(x).all()`` without its overhead)."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


# --- saturation in the null space (Flacco et al. 2015, Algorithm 1) -----------------------------

# Status codes of :func:`sns`.
SNS_OK = 0
SNS_FALLBACK = 1
SNS_BAD_THRESHOLD = 2
SNS_BAD_MAX_DAMPING = 3


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IM, _IV, _IV, _IV, _IV, _IV, _IM, float64, float64, float64, _V, _V, _V, int64[::1]
    ),
    **_OPTIONS,
)
def sns(
    J,
    xdot,
    g,
    lower,
    upper,
    r,
    null_projector,
    sigma_min,
    threshold,
    max_damping,
    command,
    qdot_task,
    qdot_null,
    order,
):
    """The whole SNS velocity of :func:`.sns.sns_velocity` in one call (see :mod:`.sns`).

    ``r = J^+ xdot`` (the caller's product), ``null_projector`` and ``sigma_min`` come from
    the damped pseudoinverse of J. Writes the command, the task part and the null-space term
    (shape (n,)) and the saturated joints in the order saturated (the first ``count`` entries
    of ``order``, shape (n,)). Returns ``(s, k, count, status)``, status one of:
    ``SNS_OK``; ``SNS_FALLBACK`` when 0 is outside the bounds or r breaks no bound (nothing
    written: the caller applies the paper's Sat); ``SNS_BAD_THRESHOLD`` or
    ``SNS_BAD_MAX_DAMPING`` when a reduced pseudoinverse was needed with parameters
    :func:`.pseudoinverse.damped_pseudoinverse` rejects (nothing valid written).
    """
    m, n = J.shape
    if bounds_contain(r, lower, upper) != 1:
        # 0 outside the bounds (infeasible), or no bound broken by the task: the paper's Sat.
        return 0.0, 0.0, 0, SNS_FALLBACK
    weight = np.ones(n)
    q_sat = np.zeros(n)
    a = r.copy()
    b = np.zeros(n)
    count = 0
    # The current reduced pseudoinverse of J W (its null projector N is used at the end).
    JW = np.empty((m, n))
    red_pinv = np.empty((n, m))
    red_null = np.empty((n, n))
    red_sigma = np.empty(m)
    Jq = np.empty(m)
    # Algorithm 1's s*: the largest scale met, with its task parts, weights, N and joint count
    # (no copy of N while no joint is saturated: it is then the full J's).
    best_s = -1.0
    best_a, best_b, best_w = np.empty(n), np.empty(n), np.empty(n)
    best_null = np.empty((n, n))
    best_count = 0
    floor = sigma_min if sigma_min < threshold else threshold
    while True:
        s, critical = task_scaling(a, b, lower, upper)
        if s > best_s:
            best_s, best_count = s, count
            for i in range(n):
                best_a[i], best_b[i], best_w[i] = a[i], b[i], weight[i]
                if count > 0:
                    for c in range(n):
                        best_null[i, c] = red_null[i, c]
        if s >= 1.0 or critical < 0 or count + 1 > n - m:
            break
        # Saturate the most critical joint at the bound it hits, remove it from the task.
        weight[critical] = 0.0
        q_sat[critical] = upper[critical] if a[critical] > 0.0 else lower[critical]
        order[count] = critical
        count += 1
        if not threshold > 0.0:
            return 0.0, 0.0, 0, SNS_BAD_THRESHOLD
        if not max_damping >= 0.0:
            return 0.0, 0.0, 0, SNS_BAD_MAX_DAMPING
        for c in range(m):
            for i in range(n):
                JW[c, i] = J[c, i] * weight[i]
        lam = damped_pseudoinverse(JW, threshold, max_damping, red_pinv, red_null, red_sigma)
        if lam < 0.0:  # rank deficient with damping disabled, or not finite
            break
        if red_sigma[m - 1] < floor:  # the remaining joints lost rank: keep the best so far
            break
        for c in range(m):
            acc = 0.0
            for i in range(n):
                acc += J[c, i] * q_sat[i]
            Jq[c] = acc
        for i in range(n):
            if weight[i] == 0.0:  # exact: (J W)^+ has zero rows there
                a[i] = 0.0
                b[i] = q_sat[i]
                continue
            acc_a = 0.0
            acc_b = 0.0
            for c in range(m):
                acc_a += red_pinv[i, c] * xdot[c]
                acc_b += red_pinv[i, c] * Jq[c]
            a[i] = acc_a
            b[i] = q_sat[i] - acc_b
    s = best_s
    for i in range(n):
        qdot_task[i] = best_a[i] + best_b[i] if s == 1.0 else s * best_a[i] + best_b[i]
    # z = W N (W g): the null-space term on the free joints only.
    for i in range(n):
        acc = 0.0
        if best_count == 0:
            for c in range(n):
                acc += null_projector[i, c] * g[c]
            qdot_null[i] = acc
            continue
        for c in range(n):
            acc += best_null[i, c] * (best_w[c] * g[c])
        qdot_null[i] = best_w[i] * acc
    k = max_feasible_step_bounds(qdot_task, qdot_null, lower, upper)
    for i in range(n):
        command[i] = _clip_bounds(qdot_task[i] + k * qdot_null[i], lower[i], upper[i])
    return s, k, best_count, SNS_OK


NO_SNS = -1
"""``sns_status`` of :func:`kinematic_bounded_step` when SNS was not asked for."""


@njit(
    types.Tuple((float64, float64, int64, int64, int64, int64))(
        _IM, _IM, _IM, _IV, _IV, _IV, float64, _IV, _IV, _IV, types.boolean,
        float64, float64, float64, float64,
        _V, _V, _V, _V, _V, _V, _V, int64[::1], int64[::1],
    ),
    **_OPTIONS,
)  # fmt: skip
def kinematic_bounded_step(
    J, J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, lower, upper, use_sns,
    sigma_min, threshold, max_damping, rtol,
    e, xdot_cmd, qdot_R, qdot_N, command, qdot_task, qdot_null, order, at_bound,
):  # fmt: skip
    """The kinematic law with bounds ``lower <= command <= upper``, from the error on.

    :func:`_kinematic_parts`; then with ``use_sns`` :func:`sns` (its fallback, and without
    ``use_sns`` the whole Sat: :func:`saturate_bounds` on ``qdot_R, qdot_N``); then the
    joints on a bound into ``at_bound[:on_count]`` as :func:`on_bound`. Returns ``(s, k,
    status, sns_status, sns_count, on_count)``: ``status`` a ``SATURATION_*`` code (OK after
    SNS), ``sns_status`` an ``SNS_*`` code or :data:`NO_SNS`; SNS's joints are
    ``order[:sns_count]`` and its task and null parts ``qdot_task``, ``qdot_null`` when
    ``sns_status`` is ``SNS_OK``. Nothing is valid after a bad bound or parameter.
    """
    _kinematic_parts(
        J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
    )
    sns_status, sns_count = NO_SNS, 0
    s = k = 0.0
    status = SATURATION_OK
    if use_sns:
        s, k, sns_count, sns_status = sns(
            J, xdot_cmd, g, lower, upper, qdot_R, null_projector, sigma_min, threshold,
            max_damping, command, qdot_task, qdot_null, order,
        )  # fmt: skip
        if sns_status == SNS_BAD_THRESHOLD or sns_status == SNS_BAD_MAX_DAMPING:
            return 0.0, 0.0, status, sns_status, 0, 0
    if sns_status != SNS_OK:
        s, k, status = saturate_bounds(qdot_R, qdot_N, lower, upper, qdot_R, False, command)
        if status == SATURATION_BAD_BOUND or status == SATURATION_NOT_FINITE:
            return s, k, status, sns_status, 0, 0
    on_count = on_bound(command, lower, upper, rtol, at_bound)
    return s, k, status, sns_status, sns_count, on_count


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IV,
        _IV,
        _IV,
        _IV,
        _IM,
        _IV,
        _IV,
        _IV,
        _IV,
        _IV,
        types.boolean,
        float64,
        _V,
        _V,
        _V,
        _V,
        int64[::1],
    ),
    **_OPTIONS,
)
def saturate_joint_rows(
    tau_task,
    qddot_task,
    tau_null,
    qddot_null,
    M,
    nle,
    a_base,
    bound,
    a_lo,
    a_hi,
    torques,
    rtol,
    command,
    null_rows,
    lower,
    upper,
    at_bound,
):
    """The dynamic law's Sat of the stacked rows ``[τ; θddot]``, and the joints on a bound.

    Stacks the rows ``r = [τ_task; θddot_task]``, ``z = [τ_null; θddot_null]`` (written into
    ``null_rows``, shape (2n,)), the base ``[N + M a_base; a_base]`` and the bounds
    ``[-τ_max; a_lo] <= rows <= [τ_max; a_hi]`` (into ``lower``, ``upper``, shape (2n,)) and
    runs :func:`saturate_bounds` on them into ``command`` (2n). With ``torques`` the torque
    rows are computed here, ``τ_task = M θddot_task + N`` and ``τ_null = M θddot_null`` (the
    ``tau_*`` inputs are then not read). Then the joints whose torque or acceleration row is
    on a bound, as :func:`.saturation.joints_on_bound` with ``rtol`` decides it (same
    operations), in increasing order into the first ``count`` entries of ``at_bound`` (n).
    Returns ``(s, k, status, count)`` with the status of :func:`saturate_bounds`.
    """
    n = qddot_task.shape[0]
    r, base = np.empty(2 * n), np.empty(2 * n)
    for i in range(n):
        t_base, t_task, t_null = 0.0, 0.0, 0.0
        for c in range(n):
            t_base += M[i, c] * a_base[c]
            if torques:
                t_task += M[i, c] * qddot_task[c]
                t_null += M[i, c] * qddot_null[c]
        if torques:
            r[i], null_rows[i] = t_task + nle[i], t_null
        else:
            r[i], null_rows[i] = tau_task[i], tau_null[i]
        r[n + i], null_rows[n + i] = qddot_task[i], qddot_null[i]
        base[i], base[n + i] = nle[i] + t_base, a_base[i]
        lower[i], lower[n + i] = -bound[i], a_lo[i]
        upper[i], upper[n + i] = bound[i], a_hi[i]
    s, k, status = saturate_bounds(r, null_rows, lower, upper, base, True, command)
    count = 0
    if status == SATURATION_BAD_BOUND:
        return s, k, status, count
    for j in range(n):
        for i in (j, n + j):
            tol_hi = rtol * (1.0 + abs(upper[i]))
            tol_lo = rtol * (1.0 + abs(lower[i]))
            if command[i] >= upper[i] - tol_hi or command[i] <= lower[i] + tol_lo:
                at_bound[count] = j
                count += 1
                break
    return s, k, status, count


@njit(
    types.Tuple((float64, float64, int64, int64, int64, int64, float64))(
        _IM, _IM, _IM, _IM, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV,
        types.boolean, float64, float64, float64, float64,
        _V, _V, _V, _V, int64[::1], int64[::1],
    ),
    **_OPTIONS,
)  # fmt: skip
def dynamic_bounded_step(
    J, J_pinv, P, M, nle, a, inner, qddot_R, tau_R, phi_N, tau_N, bound, a_lo, a_hi,
    use_sns, sigma_min, threshold, max_damping, rtol,
    command, null_rows, lower, upper, at_bound, order,
):  # fmt: skip
    """The dynamic law with acceleration bounds ``a_lo <= θddot <= a_hi``, after its parts.

    With ``use_sns`` and ``qddot_R`` outside the bounds, SNS on the accelerations relative to
    the braking base ``a_b = clip(0, a_lo, a_hi)`` (task ``a - J a_b``, null vector ``inner``,
    bounds ``a_lo - a_b, a_hi - a_b``; its fallback the bounded Sat, as
    ``sns.sns_velocity``), then :func:`saturate_joint_rows` on the stacked rows (the torque
    rows from SNS's accelerations). Returns ``(s, k, status, sns_status, sns_count, count,
    sns_scale)``: ``status`` of :func:`saturate_joint_rows`, or of the fallback's Sat when that
    failed (``sns_status`` ``SNS_FALLBACK``); ``sns_status`` an ``SNS_*`` code or
    :data:`NO_SNS`; SNS's joints ``order[:sns_count]``, the joints on a bound
    ``at_bound[:count]``, ``sns_scale`` SNS's task scale (1 without SNS).
    """
    m, n = a.shape[0], a_lo.shape[0]
    a_brake = np.empty(n)
    for i in range(n):
        a_brake[i] = min(max(a_lo[i], 0.0), a_hi[i])
    qddot_task, qddot_null = qddot_R.copy(), phi_N.copy()
    torques = use_sns and not all_within(qddot_R, a_lo, a_hi)
    sns_status, sns_count, sns_scale = NO_SNS, 0, 1.0
    if torques:
        xdot, r = np.empty(m), np.empty(n)
        lo, hi = np.empty(n), np.empty(n)
        for i in range(m):
            acc = a[i]
            for j in range(n):
                acc -= J[i, j] * a_brake[j]
            xdot[i] = acc
        for j in range(n):
            lo[j], hi[j] = a_lo[j] - a_brake[j], a_hi[j] - a_brake[j]
            acc = 0.0
            for i in range(m):
                acc += J_pinv[j, i] * xdot[i]
            r[j] = acc
        task, null, scratch = np.empty(n), np.empty(n), np.empty(n)
        s, k, sns_count, sns_status = sns(
            J, xdot, inner, lo, hi, r, P, sigma_min, threshold, max_damping,
            scratch, task, null, order,
        )  # fmt: skip
        if sns_status == SNS_BAD_THRESHOLD or sns_status == SNS_BAD_MAX_DAMPING:
            return 0.0, 0.0, SATURATION_OK, sns_status, 0, 0, 0.0
        if sns_status == SNS_FALLBACK:  # the bounded Sat of r and (I - J^+ J) inner
            for j in range(n):
                acc = 0.0
                for c in range(n):
                    acc += P[j, c] * inner[c]
                null[j] = acc
            s, k, status = saturate_bounds(r, null, lo, hi, r, False, scratch)
            if status == SATURATION_BAD_BOUND or status == SATURATION_NOT_FINITE:
                return 0.0, 0.0, status, sns_status, 0, 0, 0.0
            task[:] = r
            sns_count = 0
        sns_scale = s
        for j in range(n):
            qddot_task[j], qddot_null[j] = a_brake[j] + task[j], null[j]
    s, k, status, count = saturate_joint_rows(
        tau_R, qddot_task, tau_N, qddot_null, M, nle, a_brake, bound, a_lo, a_hi, torques,
        rtol, command, null_rows, lower, upper, at_bound,
    )  # fmt: skip
    return s, k, status, sns_status, sns_count, count, sns_scale
