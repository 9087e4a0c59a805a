"""Compiled loops of the plane and self-collision terms (private; Numba, cached).

Same formulas as the numpy reference in :mod:`.plane` (``inverse_distance_barrier``,
``ellipsoid_plane_distance``); numpy costs ~80 us a step for the Panda's links, nearly all of
it per-operation overhead, the loop a few us. Loaded on first use through :func:`load`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = [
    'barrier',
    'plane_links',
    'bounding_sphere_gaps',
    'capsule_gaps',
    'pair_distance_rows',
    'barrier_sum',
]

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
