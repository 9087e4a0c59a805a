"""Compiled rows of the safety filter (private; Numba, cached, loaded by :mod:`.safety`).

A sphere against a convex polytope is a point against the polytope: the signed distance is
the centre's distance to the polytope minus the radius. :func:`point_polytope` computes the
centre's distance exactly (a finite search, no iteration to a tolerance): inside, the largest
of the face planes' heights above the point (the nearest face); outside, the nearest point of
the boundary's triangles, searched first on the face whose plane is farthest (the nearest
point when it is the point's projection, since every facing plane's height bounds the distance
from below) and then on the other facing faces whose plane and triangles' bounding spheres
come nearer than the best so far. The polytope is held in its own frame: face planes
``n . x + o <= 0`` (unit ``n``, outward), its faces as triangles (grouped by face) and each
triangle's bounding sphere.

:func:`safety_rows` builds every row of :meth:`.safety.SafetyFilter.rows` in one call: the
objects' placements from their joints', the bounding-sphere broad phase, the exact distances
of the polytope objects, the keep-out plane rows and ``n^T J_p`` from the joint Jacobians.
:func:`self_and_limit_rows` is the broad phase of the self-collision rows (the checked pairs
whose bounding spheres come closer than the self influence distance and that may have come
closer since coal last measured them: coal measures those) and the joint-limit rows;
:func:`self_rows` makes the self rows of coal's measurements.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = [
    'filter_problem',
    'filter_result',
    'own_slack_arrays',
    'point_polytope',
    'relaxed_arrays',
    'safety_rows',
    'self_and_limit_rows',
    'self_rows',
]

_f8, _i8 = nb.float64, nb.int64
# ``obstacle_index`` of a self row and of a joint-limit row (:data:`.safety.ROW_SELF`,
# :data:`.safety.ROW_JOINT_LIMIT`).
_ROW_SELF, _ROW_JOINT_LIMIT = -2, -3


@nb.njit(cache=True, nogil=True, inline='always')
def _closest_on_triangle(p, tri, out):
    """Nearest point to ``p`` (3,) of the triangle ``tri`` (9,: a, b, c), into ``out`` (3,).

    Ericson, Real-Time Collision Detection, 5.1.5 (Voronoi regions of the vertices, edges and
    face, in that order).
    """
    ab0, ab1, ab2 = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    ac0, ac1, ac2 = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    ap0, ap1, ap2 = p[0] - tri[0], p[1] - tri[1], p[2] - tri[2]
    d1 = ab0 * ap0 + ab1 * ap1 + ab2 * ap2
    d2 = ac0 * ap0 + ac1 * ap1 + ac2 * ap2
    if d1 <= 0.0 and d2 <= 0.0:  # vertex a
        out[0], out[1], out[2] = tri[0], tri[1], tri[2]
        return
    bp0, bp1, bp2 = p[0] - tri[3], p[1] - tri[4], p[2] - tri[5]
    d3 = ab0 * bp0 + ab1 * bp1 + ab2 * bp2
    d4 = ac0 * bp0 + ac1 * bp1 + ac2 * bp2
    if d3 >= 0.0 and d4 <= d3:  # vertex b
        out[0], out[1], out[2] = tri[3], tri[4], tri[5]
        return
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge ab
        w = d1 / (d1 - d3)
        out[0], out[1], out[2] = tri[0] + w * ab0, tri[1] + w * ab1, tri[2] + w * ab2
        return
    cp0, cp1, cp2 = p[0] - tri[6], p[1] - tri[7], p[2] - tri[8]
    d5 = ab0 * cp0 + ab1 * cp1 + ab2 * cp2
    d6 = ac0 * cp0 + ac1 * cp1 + ac2 * cp2
    if d6 >= 0.0 and d5 <= d6:  # vertex c
        out[0], out[1], out[2] = tri[6], tri[7], tri[8]
        return
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge ac
        w = d2 / (d2 - d6)
        out[0], out[1], out[2] = tri[0] + w * ac0, tri[1] + w * ac1, tri[2] + w * ac2
        return
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:  # edge bc
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[0] = tri[3] + w * (tri[6] - tri[3])
        out[1] = tri[4] + w * (tri[7] - tri[4])
        out[2] = tri[5] + w * (tri[8] - tri[5])
        return
    denom = 1.0 / (va + vb + vc)  # the face
    v, w = vb * denom, vc * denom
    out[0] = tri[0] + ab0 * v + ac0 * w
    out[1] = tri[1] + ab1 * v + ac1 * w
    out[2] = tri[2] + ab2 * v + ac2 * w


@nb.njit(cache=True, nogil=True, inline='always')
def _row(J, support, p_W, n_W, out):
    """``out = n^T J_lin + (p x n)^T J_ang`` over the supporting DoFs; False if all ~0."""
    x0 = p_W[1] * n_W[2] - p_W[2] * n_W[1]
    x1 = p_W[2] * n_W[0] - p_W[0] * n_W[2]
    x2 = p_W[0] * n_W[1] - p_W[1] * n_W[0]
    movable = False
    for c in range(J.shape[1]):
        if support[c]:
            a = (
                n_W[0] * J[0, c] + n_W[1] * J[1, c] + n_W[2] * J[2, c]
                + x0 * J[3, c] + x1 * J[4, c] + x2 * J[5, c]
            )  # fmt: skip
            out[c] = a
            movable = movable or abs(a) > 1e-12
        else:
            out[c] = 0.0
    return movable


@nb.njit(cache=True, nogil=True, inline='always')
def _any(flags):
    """Whether any of the booleans ``flags`` is set."""
    for flag in flags:
        if flag:
            return True
    return False


@nb.njit(cache=True, nogil=True, inline='always')
def _supports(p, w, distance, vertices, adjacency, adjacency_start, start):
    """Whether the plane through ``w`` normal to ``p - w`` has every vertex on w's side.

    Then ``w`` is the nearest point of the polytope to ``p`` (up to 1e-14 m): the polytope
    lies within ``n . x <= n . w + s`` (``s`` the largest excess), so its distance to ``p`` is
    at least ``|p - w| - s``. The largest ``n . x`` over the vertices by ascent along the hull's
    edges from the vertex ``start``: on a convex polytope a vertex no neighbour of which is
    higher is a highest one.
    """
    n0, n1, n2 = (p[0] - w[0]) / distance, (p[1] - w[1]) / distance, (p[2] - w[2]) / distance
    x, y, z = vertices[0], vertices[1], vertices[2]
    v = start
    top = n0 * x[v] + n1 * y[v] + n2 * z[v]
    while True:
        step = -1
        for e in range(adjacency_start[v], adjacency_start[v + 1]):
            u = adjacency[e]
            h = n0 * x[u] + n1 * y[u] + n2 * z[u]
            if h > top:
                top, step = h, u
        if step < 0:
            break
        v = step
    return top <= n0 * w[0] + n1 * w[1] + n2 * w[2] + 1e-14


@nb.njit(cache=True, nogil=True, inline='always')
def _nearest_on_face(p, f, face_start, triangles, q, out_p):
    """Nearest point of face ``f``'s triangles to ``p`` into ``out_p``; its squared distance."""
    best2 = np.inf
    for t in range(face_start[f], face_start[f + 1]):
        _closest_on_triangle(p, triangles[t], q)
        e0, e1, e2 = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        d2 = e0 * e0 + e1 * e1 + e2 * e2
        if d2 < best2:
            best2 = d2
            out_p[0], out_p[1], out_p[2] = q[0], q[1], q[2]
    return best2


@nb.njit(cache=True, nogil=True)
def _point_polytope(p, polytope, f0, f1, heights, q, hint, out_p, out_n):
    """:func:`point_polytope` on an object's faces f0 to f1 of concatenated ones: (d, face).

    ``polytope``: the concatenated arrays ``(vertices, adjacency, adjacency_start, planes,
    face_start, face_vertex, triangles, bounds)``. ``hint``: a face to try first (-1: none);
    the face of the nearest point is returned (-1 inside), to be the next call's hint.
    ``heights`` (at least f1 - f0) and ``q`` (3) are work arrays.
    """
    vertices, adjacency, adjacency_start, planes, face_start, face_vertex, triangles, bounds = (
        polytope
    )
    p0, p1, p2 = p[0], p[1], p[2]
    if hint >= 0:  # the face of the last call: its nearest point if the plane there supports
        d = math.sqrt(_nearest_on_face(p, hint, face_start, triangles, q, out_p))
        start = face_vertex[hint]
        if d > 1e-12 and _supports(p, out_p, d, vertices, adjacency, adjacency_start, start):
            for c in range(3):
                out_n[c] = (p[c] - out_p[c]) / d
            return d, hint
    nx, ny, nz, no = planes[0], planes[1], planes[2], planes[3]
    for f in range(f0, f1):
        heights[f - f0] = nx[f] * p0 + ny[f] * p1 + nz[f] * p2 + no[f]
    best_h, best_f = -np.inf, f0
    for f in range(f0, f1):
        if heights[f - f0] > best_h:
            best_h, best_f = heights[f - f0], f
    if best_h <= 0.0:  # inside (or on): the nearest face, along its normal
        out_n[0], out_n[1], out_n[2] = nx[best_f], ny[best_f], nz[best_f]
        for c in range(3):
            out_p[c] = p[c] - best_h * out_n[c]
        return best_h, -1
    # Outside: the nearest point of the farthest plane's face bounds the distance from above,
    # and is the nearest point when the plane there supports the polytope.
    best2 = _nearest_on_face(p, best_f, face_start, triangles, q, out_p)
    best = math.sqrt(best2)
    face = best_f
    start = face_vertex[best_f]
    if best > best_h * (1.0 + 1e-14) and not _supports(
        p, out_p, best, vertices, adjacency, adjacency_start, start
    ):  # another face is nearer: search every facing one
        cx, cy, cz, cr = bounds[0], bounds[1], bounds[2], bounds[3]
        for f in range(f0, f1):
            if heights[f - f0] <= 0.0 or f == best_f:
                continue
            for t in range(face_start[f], face_start[f + 1]):
                e0, e1, e2 = p0 - cx[t], p1 - cy[t], p2 - cz[t]
                reach = best + cr[t]
                if e0 * e0 + e1 * e1 + e2 * e2 >= reach * reach:
                    continue
                _closest_on_triangle(p, triangles[t], q)
                e0, e1, e2 = p0 - q[0], p1 - q[1], p2 - q[2]
                d2 = e0 * e0 + e1 * e1 + e2 * e2
                if d2 < best2:
                    best2 = d2
                    best = math.sqrt(d2)
                    face = f
                    out_p[0], out_p[1], out_p[2] = q[0], q[1], q[2]
    if best > 1e-12:
        for c in range(3):
            out_n[c] = (p[c] - out_p[c]) / best
    else:  # on the surface: the nearest face's normal
        out_n[0], out_n[1], out_n[2] = nx[best_f], ny[best_f], nz[best_f]
    return best, face


@nb.njit(
    _f8(_f8[::1], _f8[:, ::1], _i8[::1], _i8[::1], _f8[:, ::1], _i8[::1], _i8[::1],
        _f8[:, ::1], _f8[:, ::1], _f8[::1], _f8[::1]),
    cache=True,
    nogil=True,
)  # fmt: skip
def point_polytope(
    p, vertices, adjacency, adjacency_start, planes, face_start, face_vertex, triangles, bounds,
    out_p, out_n,
):  # fmt: skip
    """Signed distance [m] of the point ``p`` (3,) to a convex polytope, with its witness.

    Args:
        p: The point, in the polytope's frame.
        vertices: Its vertices (3, V).
        adjacency: The vertices' neighbours along the hull's edges, vertex v's from
            ``adjacency_start[v]`` to ``adjacency_start[v + 1]`` (V + 1,).
        adjacency_start: See ``adjacency``.
        planes: Face planes (4, F): unit outward normals (rows 0-2) and offsets (row 3),
            ``n . x + o <= 0`` inside.
        face_start: Face f's triangles are ``face_start[f]`` to ``face_start[f + 1]`` (F + 1,).
        face_vertex: A vertex of each face (F,).
        triangles: The faces as triangles (T, 9), vertices a, b, c.
        bounds: Bounding sphere of each triangle (4, T): centre (rows 0-2), radius (row 3).
        out_p: Nearest point of the boundary (3,), filled.
        out_n: Unit normal from the boundary towards ``p`` (the nearest face's outward normal
            when ``p`` is inside), filled.

    Returns:
        The distance to the polytope outside, minus the distance to its boundary inside.
    """
    F = planes.shape[1]
    polytope = (
        vertices,
        adjacency,
        adjacency_start,
        planes,
        face_start,
        face_vertex,
        triangles,
        bounds,
    )
    d, _ = _point_polytope(p, polytope, 0, F, np.empty(F), np.empty(3), -1, out_p, out_n)
    return d


@nb.njit(
    nb.types.Tuple((_f8[:, ::1], _f8[::1], _f8[::1], _i8[::1], _i8[::1], _f8, _f8, _i8[:, ::1]))(
        _f8[:, :, ::1], _i8[::1], _f8[:, :, ::1], _f8[:, ::1], _f8[::1], nb.boolean[::1],
        _f8[:, ::1], _i8[::1], _f8[:, ::1], _i8[::1], _i8[::1], _f8[:, ::1], _i8[::1], _i8[::1],
        _i8[::1], _f8[:, ::1], _f8[:, ::1], _f8[:, ::1], nb.boolean[:, ::1], _f8[:, ::1],
        _f8[:, ::1], _f8[::1], _i8[:, ::1], _f8[::1], _f8, nb.boolean, _f8, _f8, _f8),
    cache=True,
    nogil=True,
)  # fmt: skip
def safety_rows(
    H_WJ, joint_row, H_JG, c_G, R_bound, polytope,
    points, point_start,
    vertices, adjacency, adjacency_start, planes, plane_start, face_start, face_vertex,
    triangles, bounds,
    J, support, p_WO, v_WO, radius, hints, n_P, plane_offset, with_plane, gamma, d_s, d_i,
):  # fmt: skip
    """The rows of :meth:`.safety.SafetyFilter.rows` (its docstring has the maths).

    Objects k = 0..K-1, spheres j = 0..N-1.

    Args:
        H_WJ: Placements of the objects' joints (J, 4, 4).
        joint_row: Each object's row of ``H_WJ`` (K,).
        H_JG: The objects' fixed placements in their joints (K, 4, 4).
        c_G: Centre of each object's bounding sphere in its frame (K, 3) [m].
        R_bound: Its radius (K,) [m].
        polytope: Whether each object is a polytope (its distances are computed here).
        points: Support points of all objects (P, 3): the plane rows' lowest point is the
            lowest of an object's.
        point_start: Object k's points are ``point_start[k]`` to ``point_start[k + 1]``.
        vertices: The polytopes' vertices (3, V), as in :func:`point_polytope` (all objects'
            one after the other, and so are the next arrays; indices are into them).
        adjacency: Their neighbours (E,), as in :func:`point_polytope`.
        adjacency_start: Where each vertex's neighbours start (V + 1,).
        planes: The face planes (4, F).
        plane_start: Object k's planes, as ``point_start``.
        face_start: Each face's triangles (F + 1,).
        face_vertex: A vertex of each face (F,).
        triangles: The faces' triangles (T, 9).
        bounds: The triangles' bounding spheres (4, T).
        J: The joint Jacobians in the world frame (6, nv), ``data.J``.
        support: The velocity DoFs that move each object (K, nv).
        p_WO: The spheres' centres (N, 3) [m].
        v_WO: Their velocities (N, 3) [m/s].
        radius: Their radii (N,) [m].
        hints: Per pair, the face of its last nearest point (K, N), -1 for none: tried first
            (a hint: the result does not depend on it), updated in place.
        n_P: The keep-out plane's unit normal (3,): its free side is ``n_P . x >= offset``.
        plane_offset: Its offset [m].
        with_plane: Whether there is a plane.
        gamma: The barrier's gain [1/s].
        d_s: Its margin [m].
        d_i: The influence distance [m].

    Returns:
        ``(A, b, d, object, obstacle, min_distance, unheld, pending)``: the movable rows
        (sphere rows in object-then-sphere order, then the plane rows; obstacle -1 for the
        plane), the smallest distance of any sphere pair within ``d_i`` and plane pair of a
        movable object (inf when none), the largest excess ``-b`` of a sphere pair no joint
        moves (an object fixed to the world, a normal no joint changes: no command holds its
        barrier; 0 when none) [m/s], and the (object, sphere) pairs of non-polytope objects
        that passed the broad phase, for the caller to measure. An object whose ``support``
        row is empty (fixed to the world) has no plane pair: where the base stands is the
        mounting's, not the filter's.
    """
    polytope_arrays = (
        vertices,
        adjacency,
        adjacency_start,
        planes,
        face_start,
        face_vertex,
        triangles,
        bounds,
    )
    K, N, nv = H_JG.shape[0], p_WO.shape[0], J.shape[1]
    cap = K * N + K
    A = np.empty((cap, nv))
    b = np.empty(cap)
    d_of = np.empty(cap)
    k_of = np.empty(cap, dtype=np.int64)
    j_of = np.empty(cap, dtype=np.int64)
    pending = np.empty((K * N, 2), dtype=np.int64)
    m, n_pending, min_d, unheld = 0, 0, np.inf, 0.0
    heights = np.empty(max(1, np.max(plane_start[1:] - plane_start[:-1])))
    R = np.empty((3, 3))
    t = np.empty(3)
    c_W = np.empty(3)
    p_G = np.empty(3)
    w_G = np.empty(3)
    n_G = np.empty(3)
    p_W = np.empty(3)
    n_W = np.empty(3)
    q = np.empty(3)
    for k in range(K):
        H = H_WJ[joint_row[k]]
        G = H_JG[k]
        for r in range(3):  # H_WG = H_WJ H_JG
            for c in range(3):
                R[r, c] = H[r, 0] * G[0, c] + H[r, 1] * G[1, c] + H[r, 2] * G[2, c]
            t[r] = H[r, 0] * G[0, 3] + H[r, 1] * G[1, 3] + H[r, 2] * G[2, 3] + H[r, 3]
        for r in range(3):
            c_W[r] = R[r, 0] * c_G[k, 0] + R[r, 1] * c_G[k, 1] + R[r, 2] * c_G[k, 2] + t[r]
        for j in range(N):
            e0, e1, e2 = c_W[0] - p_WO[j, 0], c_W[1] - p_WO[j, 1], c_W[2] - p_WO[j, 2]
            if math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) - R_bound[k] - radius[j] >= d_i:
                continue  # broad phase: the bounding spheres are d_i apart
            if not polytope[k]:
                pending[n_pending, 0], pending[n_pending, 1] = k, j
                n_pending += 1
                continue
            for c in range(3):  # the sphere's centre in the object's frame, R^T (p - t)
                p_G[c] = (
                    R[0, c] * (p_WO[j, 0] - t[0])
                    + R[1, c] * (p_WO[j, 1] - t[1])
                    + R[2, c] * (p_WO[j, 2] - t[2])
                )
            f0, f1 = plane_start[k], plane_start[k + 1]
            centre, hints[k, j] = _point_polytope(
                p_G, polytope_arrays, f0, f1, heights, q, hints[k, j], w_G, n_G
            )
            d = centre - radius[j]
            if d >= d_i:
                continue
            min_d = min(min_d, d)
            for r in range(3):
                p_W[r] = R[r, 0] * w_G[0] + R[r, 1] * w_G[1] + R[r, 2] * w_G[2] + t[r]
                n_W[r] = R[r, 0] * n_G[0] + R[r, 1] * n_G[1] + R[r, 2] * n_G[2]
            v_n = n_W[0] * v_WO[j, 0] + n_W[1] * v_WO[j, 1] + n_W[2] * v_WO[j, 2]
            if _row(J, support[k], p_W, n_W, A[m]):
                b[m], d_of[m], k_of[m], j_of[m] = gamma * (d - d_s) + v_n, d, k, j
                m += 1
            else:  # the row 0 <= b: broken by the sphere alone when b < 0
                unheld = max(unheld, -(gamma * (d - d_s) + v_n))
    if with_plane:
        for k in range(K):
            if not _any(support[k]):
                continue  # fixed to the world: no plane pair
            H = H_WJ[joint_row[k]]
            G = H_JG[k]
            for r in range(3):
                for c in range(3):
                    R[r, c] = H[r, 0] * G[0, c] + H[r, 1] * G[1, c] + H[r, 2] * G[2, c]
                t[r] = H[r, 0] * G[0, 3] + H[r, 1] * G[1, 3] + H[r, 2] * G[2, 3] + H[r, 3]
            n_t = n_P[0] * t[0] + n_P[1] * t[1] + n_P[2] * t[2]
            for c in range(3):  # the plane's normal in the object's frame, R^T n_P
                n_G[c] = R[0, c] * n_P[0] + R[1, c] * n_P[1] + R[2, c] * n_P[2]
            centre = n_G[0] * c_G[k, 0] + n_G[1] * c_G[k, 1] + n_G[2] * c_G[k, 2] + n_t
            if centre - R_bound[k] - plane_offset >= d_i:
                continue  # broad phase: the bounding sphere is d_i clear of the plane
            low, low_h = -1, np.inf
            for v in range(point_start[k], point_start[k + 1]):
                h = n_G[0] * points[v, 0] + n_G[1] * points[v, 1] + n_G[2] * points[v, 2]
                if h < low_h:
                    low, low_h = v, h
            d = (low_h + n_t) - plane_offset
            if d >= d_i:
                continue
            min_d = min(min_d, d)
            for r in range(3):
                p_W[r] = (
                    R[r, 0] * points[low, 0] + R[r, 1] * points[low, 1]
                    + R[r, 2] * points[low, 2] + t[r]
                )  # fmt: skip
                n_W[r] = -n_P[r]  # the row is -n_P^T J_p: away from the free side
            if _row(J, support[k], p_W, n_W, A[m]):
                b[m], d_of[m], k_of[m], j_of[m] = gamma * (d - d_s), d, k, -1
                m += 1
    return (
        A[:m], b[:m], d_of[:m], k_of[:m], j_of[:m], min_d, unheld, pending[:n_pending]
    )  # fmt: skip


@nb.njit(cache=True, nogil=True, inline='always')
def _metric(J, P, task_weight, eps, H):
    """``H = w_t J^T J + P^T P + eps I``, symmetrised: the task-weighted norm of a change."""
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            h = 0.0
            for r in range(J.shape[0]):
                h += J[r, i] * J[r, j]
            g = 0.0
            for r in range(P.shape[0]):
                g += P[r, i] * P[r, j]
            H[i, j] = task_weight * h + g + (eps if i == j else 0.0)
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (H[i, j] + H[j, i])
            H[i, j] = s
            H[j, i] = s


@nb.njit(cache=True, nogil=True, inline='always')
def _cholesky(M, L):
    """Lower Cholesky factor of ``M`` into ``L``; False when M is not positive definite."""
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = M[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
        for i in range(j):
            L[i, j] = 0.0
    return True


@nb.njit(cache=True, nogil=True, inline='always')
def _cholesky_solve(L, y, out):
    """``out = M^-1 y`` with ``M = L L^T``."""
    n = L.shape[0]
    for i in range(n):  # L z = y
        s = y[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = z
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@nb.njit(cache=True, nogil=True)
def _relaxed(H, f, C, hi, lo, m, slack_weight, no_bound):
    """:func:`relaxed_arrays`."""
    n = f.shape[0]
    rows = C.shape[0]
    H_t = np.zeros((n + 1, n + 1))
    diag = 1.0
    for i in range(n):
        for j in range(n):
            H_t[i, j] = H[i, j]
        diag = max(diag, abs(H[i, i]))
    H_t[n, n] = slack_weight * diag
    f_t = np.zeros(n + 1)
    f_t[:n] = f
    C_t = np.zeros((rows, n + 1))
    for r in range(rows):
        for j in range(n):
            C_t[r, j] = C[r, j]
        if r < m:
            C_t[r, n] = -1.0
    hi_t = np.empty(n + 1 + rows)
    lo_t = np.empty(n + 1 + rows)
    for i in range(n):
        hi_t[i], lo_t[i] = hi[i], lo[i]
    hi_t[n], lo_t[n] = no_bound, 0.0
    for r in range(rows):
        hi_t[n + 1 + r], lo_t[n + 1 + r] = hi[n + r], lo[n + r]
    return H_t, f_t, C_t, hi_t, lo_t


@nb.njit(
    nb.types.Tuple((_i8, _f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1], _f8[:, ::1]))(
        _f8[:, ::1], _f8[::1], _f8[::1], _f8[:, ::1], _f8[:, ::1], _f8, _f8, _f8, _f8[::1],
        _f8[::1], nb.boolean, _f8[:, ::1], _f8[::1], _f8[::1], _f8, nb.boolean, _f8[::1],
        _f8[::1], _f8, _f8, _f8),
    cache=True,
    nogil=True,
)  # fmt: skip
def filter_problem(
    A, b, nominal, J, P, task_weight, eps, tolerance, lower, upper,
    torque, M, nle, v, period_s, with_accel, a_lo, a_hi, no_bound, certain, slack_weight,
):  # fmt: skip
    """The filter's QP on the law's command, as DAQP takes it, or that the command holds.

    Kinematic (``torque`` False): rows ``A x <= b`` on x = qdot, cost ``1/2 |x - nominal|_H^2``
    with ``H`` the task-weighted metric of ``J`` and ``P``. Dynamic: x = tau, the rows on
    ``v+ = v + T M^-1 (x - N)``: ``B x <= c`` with ``B = T A M^-1``, ``c = b - A v + B N``,
    ``H = M^-1 W M^-1`` (the metric on the joint acceleration) and, with ``with_accel``, the
    rows ``a_lo <= M^-1 (x - N) <= a_hi``. ``M^-1`` from the Cholesky factor of M,
    symmetrised; the check of the law's command solves with the factor only.

    Args:
        A: The barrier rows (m, nv).
        b: Their bounds (m,).
        nominal: The law's command (nv,).
        J: Task Jacobian (3 or 6, nv).
        P: The null-space projector (nv, nv).
        task_weight: w_t.
        eps: The cost's regularisation.
        tolerance: A row broken by no more than this is held [m/s].
        lower: Lower bounds of x (nv,).
        upper: Upper bounds of x (nv,).
        torque: The dynamic law's problem.
        M: Joint-space inertia (nv, nv) (dynamic).
        nle: Nonlinear effects N (nv,) (dynamic).
        v: Joint velocity (nv,) (dynamic).
        period_s: Control period T (dynamic).
        with_accel: Whether the acceleration rows are there (dynamic).
        a_lo: Their lower bounds (nv,).
        a_hi: Their upper bounds (nv,).
        no_bound: DAQP's infinity.
        certain: A barrier row that no x within the bounds breaks by less than this makes the
            problem infeasible for certain (status 2).
        slack_weight: The relaxed problem's slack weight (:func:`relaxed_arrays`).

    Returns:
        ``(status, H, f, C, hi, lo, M_inv)``: status 0 the command holds every row (the rest
        unset); 1 the QP ``min 1/2 x^T H x + f^T x``, ``lo <= [x; C x] <= hi`` (the barrier
        rows first, then the acceleration rows); 2 infeasible for certain (one barrier row
        alone cannot be held within the bounds): the relaxed problem of
        :func:`relaxed_arrays` instead (over ``[x; t]``); -1 M is not positive definite.
    """
    m, n = A.shape
    H = np.empty((n, n))
    f = np.empty(n)
    M_inv = np.empty((n, n))
    k = n if torque and with_accel else 0
    C = np.empty((m + k, n))
    hi = np.empty(n + m + k)
    lo = np.empty(n + m + k)
    if not torque:
        holds = True
        for r in range(m):
            s = 0.0
            for c in range(n):
                s += A[r, c] * nominal[c]
            if s > b[r] + tolerance:
                holds = False
                break
        if holds:
            return 0, H, f, C, hi, lo, M_inv
        _metric(J, P, task_weight, eps, H)
        for r in range(m):
            for j in range(n):
                C[r, j] = A[r, j]
            hi[n + r] = b[r]
    else:
        L = np.empty((n, n))
        if not _cholesky(M, L):
            return -1, H, f, C, hi, lo, M_inv
        a = np.empty(n)
        _cholesky_solve(L, nominal - nle, a)  # the law's joint acceleration
        holds = True
        for r in range(m):
            s = 0.0
            vr = 0.0
            for c in range(n):
                s += A[r, c] * a[c]
                vr += A[r, c] * v[c]
            if period_s * s > b[r] - vr + tolerance:
                holds = False
                break
        if holds:
            return 0, H, f, C, hi, lo, M_inv
        e = np.zeros(n)
        col = np.empty(n)
        for j in range(n):
            e[j] = 1.0
            _cholesky_solve(L, e, col)
            e[j] = 0.0
            for i in range(n):
                M_inv[i, j] = col[i]
        for i in range(n):
            for j in range(i + 1, n):
                s = 0.5 * (M_inv[i, j] + M_inv[j, i])
                M_inv[i, j] = s
                M_inv[j, i] = s
        for r in range(m):  # B = T A M^-1, c = b - A v + B N
            vr = 0.0
            for j in range(n):
                s = 0.0
                for q in range(n):
                    s += A[r, q] * M_inv[q, j]
                C[r, j] = period_s * s
                vr += A[r, j] * v[j]
            bn = 0.0
            for j in range(n):
                bn += C[r, j] * nle[j]
            hi[n + r] = b[r] - vr + bn
        W = np.empty((n, n))
        _metric(J, P, task_weight, eps, W)
        WM = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                s = 0.0
                for q in range(n):
                    s += W[i, q] * M_inv[q, j]
                WM[i, j] = s
        for i in range(n):
            for j in range(n):
                s = 0.0
                for q in range(n):
                    s += M_inv[i, q] * WM[q, j]
                H[i, j] = s
        for i in range(n):
            for j in range(i + 1, n):
                s = 0.5 * (H[i, j] + H[j, i])
                H[i, j] = s
                H[j, i] = s
        for r in range(k):  # a_lo + M^-1 N <= M^-1 x <= a_hi + M^-1 N
            s = 0.0
            for j in range(n):
                C[m + r, j] = M_inv[r, j]
                s += M_inv[r, j] * nle[j]
            hi[n + m + r] = a_hi[r] + s
            lo[n + m + r] = a_lo[r] + s
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += H[i, j] * nominal[j]
        f[i] = -s
        hi[i], lo[i] = upper[i], lower[i]
    status = 1
    for r in range(m):
        lo[n + r] = -no_bound
        least = -hi[n + r]  # the row's least value within the bounds, over its bound
        for j in range(n):
            c = C[r, j]
            if c > 0.0:
                least += c * lower[j]
            elif c < 0.0:
                least += c * upper[j]
        if least > certain:
            status = 2
    if status == 2:
        H_t, f_t, C_t, hi_t, lo_t = _relaxed(H, f, C, hi, lo, m, slack_weight, no_bound)
        return 2, H_t, f_t, C_t, hi_t, lo_t, M_inv
    return 1, H, f, C, hi, lo, M_inv


@nb.njit(
    nb.types.Tuple((_f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1]))(
        _f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1], _i8, _f8, _f8),
    cache=True,
    nogil=True,
)  # fmt: skip
def relaxed_arrays(H, f, C, hi, lo, m, slack_weight, no_bound):
    """The problem of :func:`filter_problem` over ``[x; t]``, its first m rows ``<= hi + t``.

    ``t >= 0`` is a simple bound (after x's), weighted ``slack_weight max(1, max |H_ii|)`` in
    the cost: ``(H_t, f_t, C_t, hi_t, lo_t)``, the rows in the same order.
    """
    return _relaxed(H, f, C, hi, lo, m, slack_weight, no_bound)


@nb.njit(
    nb.types.Tuple(
        (_i8, _f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1], nb.int32[::1])
    )(_f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1], _f8[::1], _i8, _f8, _f8, nb.int32),
    cache=True,
    nogil=True,
)  # fmt: skip
def own_slack_arrays(H_t, f_t, C_t, hi_t, lo_t, x_t, m, slack_weight, tolerance, active):
    """Step 2 of an infeasible step: a slack of its own for each barrier row step 1 breaks.

    Step 1 is the problem of :func:`relaxed_arrays` (over ``[x; t]``, the first ``m`` rows
    sharing the slack t) and ``x_t`` its solution. A row is broken when its excess at step 1's
    command clipped to its bounds is above 0; the worst excess is ``w``. Step 2, over ``[x;
    s]`` (k slacks, one per broken row in row order): ``0 <= s_i <= w + tolerance (1 + w)``
    (at ``w`` exactly DAQP may find none), cost ``1/2 x^T H x + f^T x + sum (W s_i + 1/2 W_q
    s_i^2)`` with ``W_q = max(1, max |H_ii|)`` (DAQP wants a definite H; well conditioned) and
    ``W = slack_weight W_q`` (an exact penalty), the broken rows ``C_r x - s_i <= hi_r``, the
    other rows and the bounds hard, and DAQP's working set starting with every slack at its
    lower bound (sense ``active``), where most end.

    Returns:
        ``(k, H_s, f_s, C_s, hi_s, lo_s, sense)``; k = 0: step 1's command breaks no row (up
        to the solver's tolerance), the arrays unset.
    """
    n = f_t.shape[0] - 1
    rows = C_t.shape[0]
    broken = np.empty(m, dtype=np.int64)
    k, worst = 0, 0.0
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += C_t[r, j] * min(max(x_t[j], lo_t[j]), hi_t[j])
        s -= hi_t[n + 1 + r]
        if s > 0.0:
            broken[k] = r
            k += 1
            worst = max(worst, s)
    H_s = np.zeros((n + k, n + k))
    f_s = np.empty(n + k)
    C_s = np.zeros((rows, n + k))
    hi_s = np.empty(n + k + rows)
    lo_s = np.empty(n + k + rows)
    sense = np.zeros(n + k + rows, dtype=np.int32)
    if k == 0:
        return 0, H_s, f_s, C_s, hi_s, lo_s, sense
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(H_t[i, i]))
        for j in range(n):
            H_s[i, j] = H_t[i, j]
        f_s[i] = f_t[i]
        hi_s[i], lo_s[i] = hi_t[i], lo_t[i]
    bound = worst + tolerance * (1.0 + worst)
    for i in range(k):
        H_s[n + i, n + i] = scale
        f_s[n + i] = slack_weight * scale
        hi_s[n + i], lo_s[n + i] = bound, 0.0
        sense[n + i] = active
        C_s[broken[i], n + i] = -1.0
    for r in range(rows):
        for j in range(n):
            C_s[r, j] = C_t[r, j]
        hi_s[n + k + r], lo_s[n + k + r] = hi_t[n + 1 + r], lo_t[n + 1 + r]
    return k, H_s, f_s, C_s, hi_s, lo_s, sense


@nb.njit(
    nb.types.Tuple((_f8[::1], _f8, _f8, _f8))(
        _f8[::1], _f8[::1], _f8[:, ::1], _f8[::1], _i8, _i8, _f8[::1], _f8[::1], _f8[:, ::1],
        nb.boolean, _f8[:, ::1]),
    cache=True,
    nogil=True,
)  # fmt: skip
def filter_result(x, nominal, C, hi, m, slack, lower, upper, J, torque, M_inv):
    """The solution clipped to its bounds and what it changed.

    ``C``, ``hi``: as :func:`filter_problem` returns them, the first ``m`` rows the barrier's;
    ``slack`` 1 when they are the relaxed problem's (one more simple bound), else 0.
    ``(x, max_violation, command_change, task_change)``: the largest excess of a barrier row
    over its bound (>= 0), ``|x - nominal|`` and ``|J dx|`` (``|J M^-1 dx|`` for torques).
    """
    n = x.shape[0]
    out = np.empty(n)
    dx = np.empty(n)
    change = 0.0
    for i in range(n):
        out[i] = min(max(x[i], lower[i]), upper[i])
        dx[i] = out[i] - nominal[i]
        change += dx[i] * dx[i]
    worst = 0.0
    for r in range(m):
        s = -hi[n + slack + r]
        for j in range(n):
            s += C[r, j] * out[j]
        worst = max(worst, s)
    if torque:
        da = np.empty(n)
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += M_inv[i, j] * dx[j]
            da[i] = s
        dx = da
    task = 0.0
    for r in range(J.shape[0]):
        s = 0.0
        for j in range(n):
            s += J[r, j] * dx[j]
        task += s * s
    return out, worst, math.sqrt(change), math.sqrt(task)


@nb.njit(cache=True, nogil=True, inline='always')
def _highest(H, n_W, sign, points, v0, v1):
    """``max sign n.x`` over ``points[v0:v1]`` (in the object's frame) placed at ``H`` (3, 4)."""
    n0 = sign * (H[0, 0] * n_W[0] + H[1, 0] * n_W[1] + H[2, 0] * n_W[2])  # sign R^T n
    n1 = sign * (H[0, 1] * n_W[0] + H[1, 1] * n_W[1] + H[2, 1] * n_W[2])
    n2 = sign * (H[0, 2] * n_W[0] + H[1, 2] * n_W[1] + H[2, 2] * n_W[2])
    high = -np.inf
    for v in range(v0, v1):
        high = max(high, n0 * points[v, 0] + n1 * points[v, 1] + n2 * points[v, 2])
    return high + sign * (H[0, 3] * n_W[0] + H[1, 3] * n_W[1] + H[2, 3] * n_W[2])


@nb.njit(cache=True, nogil=True)
def _slab_gap(H_a, H_b, n_W, points, point_start, a, b):
    """``min_{x in b} n.x - max_{y in a} n.y`` over the two objects' support points in world.

    ``H_a``, ``H_b``: the objects' world placements (3, 4) ``[R | t]``; their support points are
    ``points[point_start[k]:point_start[k + 1]]`` in their own frames. Positive: the width of
    a slab normal to ``n_W`` between the two hulls, a lower bound of their distance [m].
    """
    low = -_highest(H_b, n_W, -1.0, points, point_start[b], point_start[b + 1])
    return low - _highest(H_a, n_W, 1.0, points, point_start[a], point_start[a + 1])


@nb.njit(cache=True, nogil=True, inline='always')
def _record_placements(last, p, pairs, H_WG):
    """Pair p's two objects' world placements into ``last[p, :24]`` (the broad phase's memory)."""
    for s in range(2):
        k = pairs[p, s]
        for r in range(3):
            for c in range(4):
                last[p, 12 * s + 4 * r + c] = H_WG[k, r, c]


@nb.njit(
    nb.types.Tuple((_i8[::1], _f8[:, :, ::1], _f8[:, ::1], _f8[::1], _f8[::1], _i8[::1],
                    _i8[::1], _i8[::1]))(
        _f8[:, :, ::1], _f8[::1], _i8[::1], _f8[:, ::1], _f8[::1], _f8[::1], _f8[::1],
        nb.boolean, nb.boolean, _f8[:, ::1], _f8[::1], _f8[::1], _i8[::1], _i8[::1],
    ),
    cache=True,
    nogil=True,
)  # fmt: skip
def self_and_limit_rows(
    H_WJ, statics, indices, last, q, v, scalars, with_self, with_limits,
    A_in, b_in, d_in, k_in, j_in,
):  # fmt: skip
    """Broad phase of the self rows and the joint-limit rows of :meth:`.safety.SafetyFilter.rows`.

    Self pairs: objects k = 0..K-1 (every object of a checked pair), pairs p = 0..P-1. A pair
    passes when its bounding spheres are closer than ``d_i`` and it cannot be shown to stay
    ``d_i`` apart since it was last measured: each object's points moved by at most ``|t -
    t_last| + |R - R_last|_F r_origin`` (``r_origin`` the largest distance of its points from
    its frame's origin), so the pair's distance is at least its last distance minus the two
    motions. Failing that, the last measurement's unit normal ``n`` (from a towards b) still
    bounds the distance now from below: ``min_{x in b} n.x - max_{y in a} n.y`` over the
    objects' support points at their current placements (the width of a slab between them; any
    direction gives a bound, the last normal a tight one while the pair moves little). A pair
    that bound keeps ``d_i`` apart is not measured either; the bound is recorded in ``last``
    as its distance, with the current placements. The caller measures the pairs that pass and
    records them in ``last``.

    Joint-limit rows: for each velocity DoF i with ``theta_i = q[q_index[i]]``, the row ``e_i``
    with bound ``gamma (q_max_i - margin - theta_i)`` and ``-e_i`` with ``gamma (theta_i -
    q_min_i - margin)``, each only when its bound is below ``max(v_max_i, |v_i|)`` (infinite
    limits: none), by joint, upper before lower.

    The fixed data comes packed in two arrays (passing an array to a kernel costs about a
    microsecond; this runs at every step).

    Args:
        H_WJ: Placements of the joints the sphere rows read (J, 4, 4).
        statics: ``K * 16`` the objects' fixed placements in their joints ``H_JG``, ``K * 5``
            per object its bounding sphere's centre (in its frame) and radius and
            ``r_origin`` [m], ``3 * nv`` ``q_max``, ``q_min`` and the velocity limit per DoF,
            then the objects' support points one after the other (3 per point, in the
            object's frame) [m].
        indices: ``[K, P, nv]``, each object's row of ``H_WJ`` (K; -1: fixed to the world),
            the pairs (2 P, object indices), each DoF's coordinate in q (nv), where each
            object's support points start (K + 1).
        last: Per pair (P, 28): its two objects' placements ``[R | t]`` (2 x 12, row-major),
            its distance (minus coal's tolerance) when last measured (``-inf``: never), and
            that measurement's unit normal from a towards b (3).
        q: The configuration (nq,) (empty without the limits).
        v: The joint velocity (nv,) [rad/s].
        scalars: ``[d_i, gamma, margin]``: the self influence distance [m], the barrier's gain
            [1/s], the joint-limit rows' margin [rad].
        with_self: Whether to run the self pairs' broad phase.
        with_limits: Whether to make the joint-limit rows.
        A_in: The sphere and plane rows (m, nv), as :func:`safety_rows` returns them (the
            objects' indices in the robot geometry).
        b_in: Their bounds (m,).
        d_in: Their distances (m,).
        k_in: Their objects (m,).
        j_in: Their obstacles (m,).

    Returns:
        ``(candidates, H_WG, A, b, d, object, obstacle, partner)``: the self pairs to measure
        (ascending), every self object's world placement (K, 3, 4) ``[R | t]``, and the rows
        given followed by the joint-limit rows (``e_i`` or ``-e_i``, the bound, the distance to
        the limit [rad], the DoF i, :data:`_ROW_JOINT_LIMIT`), partner -1 for every row.
    """
    K, P, nv = indices[0], indices[1], indices[2]
    d_i, gamma, margin = scalars[0], scalars[1], scalars[2]
    H_JG = statics[: 16 * K].reshape((K, 4, 4))
    objects = statics[16 * K : 21 * K].reshape((K, 5))
    limits = statics[21 * K : 21 * K + 3 * nv].reshape((3, nv))
    q_max, q_min, v_max = limits[0], limits[1], limits[2]
    joint_row = indices[3 : 3 + K]
    pairs = indices[3 + K : 3 + K + 2 * P].reshape((P, 2))
    q_index = indices[3 + K + 2 * P : 3 + K + 2 * P + nv]
    point_start = indices[3 + K + 2 * P + nv : 4 + 2 * K + 2 * P + nv]
    points = statics[21 * K + 3 * nv :].reshape((-1, 3))
    H_WG = np.empty((K, 3, 4))
    out = np.empty(P, dtype=np.int64)
    m = 0
    if with_self:
        c_W = np.empty((K, 3))
        for k in range(K):
            G = H_JG[k]
            if joint_row[k] < 0:  # fixed to the world: H_WG = H_JG
                for r in range(3):
                    for c in range(4):
                        H_WG[k, r, c] = G[r, c]
            else:
                H = H_WJ[joint_row[k]]
                for r in range(3):  # H_WG = H_WJ H_JG
                    for c in range(4):
                        H_WG[k, r, c] = H[r, 0] * G[0, c] + H[r, 1] * G[1, c] + H[r, 2] * G[2, c]
                    H_WG[k, r, 3] += H[r, 3]
            for r in range(3):
                c_W[k, r] = (
                    H_WG[k, r, 0] * objects[k, 0] + H_WG[k, r, 1] * objects[k, 1]
                    + H_WG[k, r, 2] * objects[k, 2] + H_WG[k, r, 3]
                )  # fmt: skip
        for p in range(P):
            a, b = pairs[p, 0], pairs[p, 1]
            e0, e1, e2 = c_W[a, 0] - c_W[b, 0], c_W[a, 1] - c_W[b, 1], c_W[a, 2] - c_W[b, 2]
            if math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) - objects[a, 3] - objects[b, 3] >= d_i:
                continue  # the bounding spheres are d_i apart
            moved = 0.0
            for s in range(2):
                k = pairs[p, s]
                rot, trans = 0.0, 0.0
                for r in range(3):
                    for c in range(3):
                        x = H_WG[k, r, c] - last[p, 12 * s + 4 * r + c]
                        rot += x * x
                    x = H_WG[k, r, 3] - last[p, 12 * s + 4 * r + 3]
                    trans += x * x
                moved += math.sqrt(trans) + math.sqrt(rot) * objects[k, 4]
            if last[p, 24] - moved >= d_i:
                continue  # d_i apart when last measured, and neither moved enough since
            if last[p, 24] > -np.inf:
                gap = _slab_gap(H_WG[a], H_WG[b], last[p, 25:28], points, point_start, a, b)
                if gap >= d_i:  # a lower bound of the distance now: record it as measured
                    _record_placements(last, p, pairs, H_WG)
                    last[p, 24] = gap
                    continue
            out[m] = p
            m += 1
    rows = 0
    for i in range(nv if with_limits else 0):  # (q is empty without the limits)
        reach = max(v_max[i], abs(v[i]))
        theta = q[q_index[i]]
        if gamma * (q_max[i] - margin - theta) < reach:
            rows += 1
        if gamma * (theta - q_min[i] - margin) < reach:
            rows += 1
    m_in = b_in.shape[0]
    A_out = np.zeros((m_in + rows, nv))
    b_out = np.empty(m_in + rows)
    d_out = np.empty(m_in + rows)
    k_out = np.empty(m_in + rows, dtype=np.int64)
    j_out = np.empty(m_in + rows, dtype=np.int64)
    partner = np.full(m_in + rows, -1, dtype=np.int64)
    for r in range(m_in):
        for c in range(nv):
            A_out[r, c] = A_in[r, c]
        b_out[r], d_out[r], k_out[r], j_out[r] = b_in[r], d_in[r], k_in[r], j_in[r]
    r = m_in
    for i in range(nv if rows else 0):
        if r == m_in + rows:
            break
        reach = max(v_max[i], abs(v[i]))
        theta = q[q_index[i]]
        hi = gamma * (q_max[i] - margin - theta)
        if hi < reach:
            A_out[r, i], b_out[r], d_out[r] = 1.0, hi, q_max[i] - theta
            k_out[r], j_out[r] = i, _ROW_JOINT_LIMIT
            r += 1
        lo = gamma * (theta - q_min[i] - margin)
        if lo < reach:
            A_out[r, i], b_out[r], d_out[r] = -1.0, lo, theta - q_min[i]
            k_out[r], j_out[r] = i, _ROW_JOINT_LIMIT
            r += 1
    return out[:m], H_WG, A_out, b_out, d_out, k_out, j_out, partner


@nb.njit(
    nb.types.Tuple((_f8[:, ::1], _f8[::1], _f8[::1], _i8[::1], _i8[::1], _i8[::1], _i8, _f8))(
        _i8[::1], _f8[:, ::1], _f8[:, :, ::1], _f8[:, ::1], nb.boolean[:, ::1], _i8[:, ::1],
        _i8[::1], _f8[:, ::1], _f8[::1], _f8[:, ::1], _f8[::1], _f8[::1], _i8[::1], _i8[::1],
        _i8[::1], _i8),
    cache=True,
    nogil=True,
)  # fmt: skip
def self_rows(
    candidates, measured, H_WG, J, support, pairs, object_ids, last, scalars,
    A_in, b_in, d_in, k_in, j_in, partner_in, at,
):  # fmt: skip
    """The self rows of the pairs coal measured, inserted into the rows given at row ``at``.

    Each measurement is recorded in ``last`` for the next step's broad phase.

    A pair (a, b) at distance ``d < d_i`` with witness points ``p_a``, ``p_b`` and unit normal
    ``n`` from a towards b has ``ddot = n^T (J_b(p_b) - J_a(p_a)) v``; its row is ``n^T (J_a(p_a)
    - J_b(p_b)) v <= gamma (d - d_s)``, made when a joint changes the distance (some entry of
    the row above 1e-12).

    Args:
        candidates: The pairs measured (C,), as :func:`self_and_limit_rows` returned them.
        measured: Per candidate (C, 10): coal's distance [m] (NaN: coal found none, the pair
            is measured again next step), the unit normal from a towards b (recorded in
            ``last``), ``p_a`` and ``p_b`` in the world frame [m] (read only when the distance
            is below ``d_i``).
        H_WG: Every self object's world placement (K, 3, 4) ``[R | t]``.
        J: The joint Jacobians in the world frame (6, nv), ``data.J``.
        support: The velocity DoFs that move each self object (K, nv).
        pairs: The pairs' objects (P, 2).
        object_ids: Each self object's index in the robot geometry (K,).
        last: Per pair (P, 28), as in :func:`self_and_limit_rows`; each measured pair's
            placements, distance minus ``tolerance`` (``-inf`` when NaN) and normal are
            written.
        scalars: ``[d_i, gamma, d_s, tolerance]``: the self influence distance [m], the
            barrier's gain [1/s], the self margin [m], coal's tolerance kept off a recorded
            distance [m].
        A_in: The other rows (m, nv), as :func:`self_and_limit_rows` returns them.
        b_in: Their bounds (m,).
        d_in: Their distances (m,).
        k_in: Their objects (m,).
        j_in: Their obstacles (m,).
        partner_in: Their partners (m,).
        at: Where the self rows go: after the sphere and plane rows, before the joint-limit
            rows.

    Returns:
        ``(A, b, d, object, obstacle, partner, count, min_self)``: the rows given with the
        self rows (by candidate: object a's index in the robot geometry, :data:`_ROW_SELF`,
        object b's) inserted, their count, and the smallest distance below ``d_i`` (inf:
        none).
    """
    d_i, gamma, d_s, tolerance = scalars[0], scalars[1], scalars[2], scalars[3]
    C, nv = candidates.shape[0], J.shape[1]
    A = np.empty((C, nv))
    b = np.empty(C)
    d_of = np.empty(C)
    a_of = np.empty(C, dtype=np.int64)
    b_of = np.empty(C, dtype=np.int64)
    row_b = np.empty(nv)
    min_self = np.inf
    m = 0
    for i in range(C):
        c = candidates[i]
        d = measured[i, 0]
        if math.isnan(d):
            last[c, 24] = -np.inf  # no distance: measured again next step
            continue
        _record_placements(last, c, pairs, H_WG)
        last[c, 24] = d - tolerance
        for r in range(3):
            last[c, 25 + r] = measured[i, 1 + r]
        if d >= d_i:
            continue
        min_self = min(min_self, d)
        n_W = measured[i, 1:4]
        ka, kb = pairs[c, 0], pairs[c, 1]
        _row(J, support[ka], measured[i, 4:7], n_W, A[m])
        _row(J, support[kb], measured[i, 7:10], n_W, row_b)
        movable = False
        for col in range(nv):
            A[m, col] -= row_b[col]
            movable = movable or abs(A[m, col]) > 1e-12
        if not movable:
            continue  # no joint changes this distance: measured, not a row
        b[m], d_of[m], a_of[m], b_of[m] = gamma * (d - d_s), d, object_ids[ka], object_ids[kb]
        m += 1
    total = b_in.shape[0] + m
    A_out = np.empty((total, nv))
    b_out = np.empty(total)
    d_out = np.empty(total)
    k_out = np.empty(total, dtype=np.int64)
    j_out = np.empty(total, dtype=np.int64)
    partner = np.empty(total, dtype=np.int64)
    for r in range(total):
        if at <= r < at + m:  # a self row
            s = r - at
            src_A, b_out[r], d_out[r] = A[s], b[s], d_of[s]
            k_out[r], j_out[r], partner[r] = a_of[s], _ROW_SELF, b_of[s]
        else:
            s = r if r < at else r - m
            src_A, b_out[r], d_out[r] = A_in[s], b_in[s], d_in[s]
            k_out[r], j_out[r], partner[r] = k_in[s], j_in[s], partner_in[s]
        for col in range(nv):
            A_out[r, col] = src_A[col]
    return A_out, b_out, d_out, k_out, j_out, partner, m, min_self
