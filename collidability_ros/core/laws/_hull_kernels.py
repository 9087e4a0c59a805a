"""Distance between two convex polytopes by GJK (private; Numba, cached, loaded by :mod:`.safety`).

The self rows of the safety filter need, for each pair the broad phase passes, the distance of
two links' convex hulls, their nearest points and the normal between them. For hulls apart,
:func:`hull_pairs` computes them here with the algorithm of Gilbert, Johnson and Keerthi (IEEE
J. Robotics and Automation, 1988) on the Minkowski difference ``B - A``: a simplex of support
points, reduced each iteration to the face nearest the origin (Ericson, Real-Time Collision
Detection, 5.1.5 and 5.1.6, for the nearest point of a triangle and a tetrahedron). Supports
climb the hull's edge graph (on a convex polytope a vertex no neighbour improves is a
maximiser) from the same object's previous support, the first from the object's first vertex:
the result is a function of the placements alone, not of earlier calls. Each iteration gives
an upper bound ``|v|`` and a lower bound ``v . w / |v|`` of the distance; the distance is
returned when they are within :data:`GAP_M`, or within :data:`STALL_GAP_M` where rounding stops
GJK first (a support already in the simplex, or no decrease of ``|v|``). Hulls that touch or
overlap (GJK reaches the origin), a non-polytope object and a run that stops without that
certificate are left to the caller (coal's GJK/EPA), which then also gives the penetration
depth.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ['GAP_M', 'STALL_GAP_M', 'hull_pairs']

_f8, _i8 = nb.float64, nb.int64
GAP_M = 1e-11
"""Gap between the upper and lower bound of a distance at which GJK stops [m]."""
STALL_GAP_M = 100.0 * GAP_M
"""Largest gap of a distance returned when rounding stops GJK before :data:`GAP_M` [m]."""
# A distance below this goes to the caller: the normal is not defined near contact [m].
_TOUCH_M = 1e-9
_MAX_ITERATIONS = 64


@nb.njit(cache=True, nogil=True, inline='always')
def _dot(x, y):
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]


@nb.njit(cache=True, nogil=True)
def _support(vertices, neighbours, neighbour_start, first, d):
    """The vertex (row of ``vertices``) of ``first``'s object farthest along ``d`` (3,).

    Climbs from ``first`` to a neighbour farther along ``d`` until none is.
    """
    best = first
    best_h = _dot(vertices[best], d)
    improved = True
    while improved:
        improved = False
        for e in range(neighbour_start[best], neighbour_start[best + 1]):
            u = neighbours[e]
            h = _dot(vertices[u], d)
            if h > best_h:
                best, best_h, improved = u, h, True
                break
    return best


@nb.njit(cache=True, nogil=True)
def _segment_weights(W, i, j, lam):
    """Weights (into ``lam[i]``, ``lam[j]``) of the point of segment W[i] W[j] nearest 0."""
    ab0, ab1, ab2 = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    t = 0.0
    if den > 0.0:
        t = -(W[i, 0] * ab0 + W[i, 1] * ab1 + W[i, 2] * ab2) / den
        t = min(max(t, 0.0), 1.0)
    lam[i], lam[j] = 1.0 - t, t


@nb.njit(cache=True, nogil=True)
def _norm2_of(W, lam, n):
    x0 = x1 = x2 = 0.0
    for i in range(n):
        x0 += lam[i] * W[i, 0]
        x1 += lam[i] * W[i, 1]
        x2 += lam[i] * W[i, 2]
    return x0 * x0 + x1 * x1 + x2 * x2


@nb.njit(cache=True, nogil=True)
def _triangle_weights(W, i, j, k, lam):
    """Weights (into ``lam[i, j, k]``) of the point of triangle W[i] W[j] W[k] nearest 0.

    Ericson 5.1.5 with the query point at the origin; a degenerate (flat) triangle: its best
    edge.
    """
    a, b, c = W[i], W[j], W[k]
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ac0, ac1, ac2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    d1 = -(ab0 * a[0] + ab1 * a[1] + ab2 * a[2])
    d2 = -(ac0 * a[0] + ac1 * a[1] + ac2 * a[2])
    lam[i] = lam[j] = lam[k] = 0.0
    if d1 <= 0.0 and d2 <= 0.0:
        lam[i] = 1.0
        return
    d3 = -(ab0 * b[0] + ab1 * b[1] + ab2 * b[2])
    d4 = -(ac0 * b[0] + ac1 * b[1] + ac2 * b[2])
    if d3 >= 0.0 and d4 <= d3:
        lam[j] = 1.0
        return
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        lam[i], lam[j] = 1.0 - t, t
        return
    d5 = -(ab0 * c[0] + ab1 * c[1] + ab2 * c[2])
    d6 = -(ac0 * c[0] + ac1 * c[1] + ac2 * c[2])
    if d6 >= 0.0 and d5 <= d6:
        lam[k] = 1.0
        return
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        lam[i], lam[k] = 1.0 - t, t
        return
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        lam[j], lam[k] = 1.0 - t, t
        return
    den = va + vb + vc  # |ab x ac|^2
    scale = ab0 * ab0 + ab1 * ab1 + ab2 * ab2 + ac0 * ac0 + ac1 * ac1 + ac2 * ac2
    if den > 1e-12 * scale * scale:
        v, w = vb / den, vc / den
        lam[i], lam[j], lam[k] = 1.0 - v - w, v, w
        return
    # Flat: the best of its edges.
    best = np.inf
    tmp = np.zeros(4)
    for e in range(3):
        p, q = (i, j) if e == 0 else ((j, k) if e == 1 else (i, k))
        tmp[:] = 0.0
        _segment_weights(W, p, q, tmp)
        n2 = _norm2_of(W, tmp, 4)
        if n2 < best:
            best = n2
            lam[i], lam[j], lam[k] = tmp[i], tmp[j], tmp[k]


# The faces of a tetrahedron 0123 with the vertex opposite each.
_FACES = np.array([[0, 1, 2, 3], [0, 2, 3, 1], [0, 3, 1, 2], [1, 3, 2, 0]], dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def _tetrahedron_weights(W, lam, faces):
    """Weights of the point of tetrahedron W[0..3] nearest 0; False: 0 is inside it."""
    best = np.inf
    tmp = np.zeros(4)
    found = False
    for f in range(4):
        i, j, k, o = faces[f, 0], faces[f, 1], faces[f, 2], faces[f, 3]
        a, b, c, d = W[i], W[j], W[k], W[o]
        ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        ac0, ac1, ac2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        n0 = ab1 * ac2 - ab2 * ac1
        n1 = ab2 * ac0 - ab0 * ac2
        n2 = ab0 * ac1 - ab1 * ac0
        s_origin = -(n0 * a[0] + n1 * a[1] + n2 * a[2])
        s_opposite = n0 * (d[0] - a[0]) + n1 * (d[1] - a[1]) + n2 * (d[2] - a[2])
        scale = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        flat = (
            abs(s_opposite)
            <= 1e-12
            * scale
            * math.sqrt((d[0] - a[0]) ** 2 + (d[1] - a[1]) ** 2 + (d[2] - a[2]) ** 2)
            or scale == 0.0
        )
        if not flat and s_origin * s_opposite >= 0.0:
            continue  # the origin is on the tetrahedron's side of this face
        tmp[:] = 0.0
        _triangle_weights(W, i, j, k, tmp)
        n2_ = _norm2_of(W, tmp, 4)
        found = True
        if n2_ < best:
            best = n2_
            for m in range(4):
                lam[m] = tmp[m]
    return found


@nb.njit(cache=True, nogil=True)
def _hull_pair(vertices, neighbours, neighbour_start, a_first, b_first, R_a, t_a, R_b, t_b, out):
    """GJK for hulls a and b at placements (R, t); True with ``out`` = (d, n, p_a, p_b).

    ``a_first``, ``b_first``: the rows of ``vertices`` the supports start from.
    False: the hulls touch or overlap, or no certified distance (the caller measures them).
    """
    W = np.zeros((4, 3))
    PA = np.zeros((4, 3))
    PB = np.zeros((4, 3))
    IA = np.full(4, -1, dtype=np.int64)
    IB = np.full(4, -1, dtype=np.int64)
    lam = np.zeros(4)
    da = np.zeros(3)
    db = np.zeros(3)
    pa = np.empty(3)
    pb = np.empty(3)
    ia, ib = a_first, b_first
    for r in range(3):
        PA[0, r] = R_a[r, 0] * vertices[ia, 0] + R_a[r, 1] * vertices[ia, 1]
        PA[0, r] += R_a[r, 2] * vertices[ia, 2] + t_a[r]
        PB[0, r] = R_b[r, 0] * vertices[ib, 0] + R_b[r, 1] * vertices[ib, 1]
        PB[0, r] += R_b[r, 2] * vertices[ib, 2] + t_b[r]
        W[0, r] = PB[0, r] - PA[0, r]
    IA[0], IB[0], lam[0], n = ia, ib, 1.0, 1
    v = W[0].copy()
    vv = _dot(v, v)
    faces = _FACES
    for _ in range(_MAX_ITERATIONS):
        if vv < _TOUCH_M * _TOUCH_M:
            return False
        # Support of B - A along -v: a farthest along v, b farthest along -v (in their frames).
        for c in range(3):
            da[c] = R_a[0, c] * v[0] + R_a[1, c] * v[1] + R_a[2, c] * v[2]
            db[c] = -(R_b[0, c] * v[0] + R_b[1, c] * v[1] + R_b[2, c] * v[2])
        ia = _support(vertices, neighbours, neighbour_start, ia, da)
        ib = _support(vertices, neighbours, neighbour_start, ib, db)
        for r in range(3):
            pa[r] = R_a[r, 0] * vertices[ia, 0] + R_a[r, 1] * vertices[ia, 1]
            pa[r] += R_a[r, 2] * vertices[ia, 2] + t_a[r]
            pb[r] = R_b[r, 0] * vertices[ib, 0] + R_b[r, 1] * vertices[ib, 1]
            pb[r] += R_b[r, 2] * vertices[ib, 2] + t_b[r]
        vw = v[0] * (pb[0] - pa[0]) + v[1] * (pb[1] - pa[1]) + v[2] * (pb[2] - pa[2])
        norm = math.sqrt(vv)
        gap = (vv - vw) / norm
        repeated = False
        for s in range(n):
            if IA[s] == ia and IB[s] == ib:
                repeated = True
        if gap <= GAP_M or repeated:
            if gap > STALL_GAP_M:
                return False  # stalled without the certificate
            break
        W[n, 0], W[n, 1], W[n, 2] = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
        PA[n, :] = pa
        PB[n, :] = pb
        IA[n], IB[n] = ia, ib
        n += 1
        lam[:] = 0.0
        if n == 2:
            _segment_weights(W, 0, 1, lam)
        elif n == 3:
            _triangle_weights(W, 0, 1, 2, lam)
        elif not _tetrahedron_weights(W, lam, faces):
            return False  # the origin is inside: the hulls overlap
        # Keep the points with a weight (the face nearest the origin).
        m = 0
        for s in range(n):
            if lam[s] > 0.0:
                if m != s:
                    W[m, :] = W[s, :]
                    PA[m, :] = PA[s, :]
                    PB[m, :] = PB[s, :]
                    IA[m], IB[m], lam[m] = IA[s], IB[s], lam[s]
                m += 1
        n = m
        v[:] = 0.0
        for s in range(n):
            for r in range(3):
                v[r] += lam[s] * W[s, r]
        new_vv = _dot(v, v)
        if new_vv >= vv:
            # No progress (rounding): accept only with the certificate of the last bound; the
            # distance of the new simplex's point, which the nearest points below are.
            if gap > STALL_GAP_M:
                return False
            vv = new_vv
            break
        vv = new_vv
    else:
        return False
    d = math.sqrt(vv)
    out[0] = d
    for r in range(3):
        out[1 + r] = v[r] / d
        x_a = x_b = 0.0
        for s in range(n):
            x_a += lam[s] * PA[s, r]
            x_b += lam[s] * PB[s, r]
        out[4 + r], out[7 + r] = x_a, x_b
    return True


@nb.njit(
    nb.boolean[::1](
        _i8[::1], _i8[:, ::1], _f8[:, :, ::1], _f8[:, ::1], _i8[::1], _i8[::1], _i8[::1],
        nb.boolean[::1], _f8[:, ::1],
    ),
    cache=True,
    nogil=True,
)  # fmt: skip
def hull_pairs(
    candidates, pairs, H_WG, vertices, vertex_start, neighbours, neighbour_start, exact, measured,
):  # fmt: skip
    """Measure each candidate pair (a row of ``pairs``) hull against hull; True: left to coal.

    Args:
        candidates: Pair rows to measure (C,).
        pairs: Objects (a, b) of each pair (P, 2).
        H_WG: Each object's placement [R | t] in the world (K, 3, 4).
        vertices: The objects' hull vertices in their own frames, stacked (V, 3) [m]; object
            k's are rows ``vertex_start[k]:vertex_start[k + 1]``.
        vertex_start: (K + 1,).
        neighbours: Each vertex's neighbours along its hull's edges (rows of ``vertices``),
            stacked: vertex u's are ``neighbours[neighbour_start[u]:neighbour_start[u + 1]]``.
        neighbour_start: (V + 1,).
        exact: Whether object k's vertices are its hull (a polytope); False: coal measures it.
        measured: Per candidate, (d, n from a towards b, p_a, p_b) (C, 10) [m], written where
            the result is False.
    """
    coal = np.zeros(len(candidates), dtype=nb.boolean)
    out = np.empty(10)
    for i in range(len(candidates)):
        p = candidates[i]
        a, b = pairs[p, 0], pairs[p, 1]
        if not (exact[a] and exact[b]):
            coal[i] = True
            continue
        ok = _hull_pair(
            vertices, neighbours, neighbour_start, vertex_start[a], vertex_start[b],
            H_WG[a, :, :3], H_WG[a, :, 3], H_WG[b, :, :3], H_WG[b, :, 3], out,
        )  # fmt: skip
        if ok:
            measured[i, :] = out
        else:
            coal[i] = True
    return coal
