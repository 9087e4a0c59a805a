"""The compiled hull-to-hull distance (core/laws/_hull_kernels.py), judged without it.

Two judges that do not use the code under test. First the certificate of a polytope distance
itself: the nearest points lie on their hulls (so the distance returned, theirs, is an upper
bound) and the slab between the two hulls along the normal, over all their vertices, is as wide
(a lower bound), so no two points of the hulls are closer. Then coal's GJK/EPA (run to 1e-12
m) on the same coal hulls, away from contact: within 1e-8 m (coal's own error on two boxes
face to face reaches ~7e-9 m, and next to contact it may call hulls 3e-8 m apart touching). The
hulls are the Panda's self-collision objects in random placements (hypothesis); hulls that
touch or overlap, and shapes that are not polytopes, must be left to coal.
"""

from __future__ import annotations

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.laws._hull_kernels import STALL_GAP_M, hull_pairs
from collidability_ros.core.laws.safety import SafetyConfig, SafetyFilter

CONFIG = Path(__file__).resolve().parents[3] / 'config'
_REQUEST = coal.DistanceRequest()
_REQUEST.gjk_tolerance = 1e-12
_REQUEST.epa_tolerance = 1e-12
_CACHE = {}


def _filter() -> SafetyFilter:
    if 'filter' not in _CACHE:
        robot = load_scenario(CONFIG / 'panda_kinematic.yaml').controller.robot
        _CACHE['filter'] = SafetyFilter(robot, SafetyConfig(self_collision=True))
    return _CACHE['filter']


def _vertices(shape) -> np.ndarray:
    """A coal convex's or box's vertices in its own frame (V, 3) [m], read from coal."""
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide)
        return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1)
                         for sz in (-1, 1)])  # fmt: skip
    return np.asarray(shape.points()).reshape(-1, 3)


_unit = st.floats(-1.0, 1.0, allow_nan=False)
_placement = st.tuples(
    st.tuples(_unit, _unit, _unit, _unit).filter(lambda x: np.linalg.norm(x) > 0.1),
    st.tuples(*[st.floats(-0.3, 0.3, allow_nan=False)] * 3),
)


def _H(placement) -> np.ndarray:
    quaternion, t = placement
    x, y, z, w = np.asarray(quaternion) / np.linalg.norm(quaternion)
    H = np.zeros((3, 4))
    H[:, :3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    H[:, 3] = t
    return H


def _measure(f, pair: int, H_a, H_b):
    """The kernel on one pair with objects a and b placed at H_a, H_b: (to_coal, measured)."""
    a, b = f._self_pair_list[pair]
    H_WG = np.zeros((len(f._self_hulls), 3, 4))
    H_WG[a], H_WG[b] = H_a, H_b
    measured = np.full((1, 10), np.nan)
    to_coal = hull_pairs(
        np.array([pair], dtype=np.int64), f._self_pairs, H_WG, *f._self_graph, measured
    )
    return bool(to_coal[0]), measured[0]


def _coal(f, pair: int, H_a, H_b):
    a, b = f._self_pair_list[pair]
    result = coal.DistanceResult()
    d = coal.distance(
        f._self_hulls[a],
        coal.Transform3s(H_a[:, :3], H_a[:, 3]),
        f._self_hulls[b],
        coal.Transform3s(H_b[:, :3], H_b[:, 3]),
        _REQUEST,
        result,
    )
    return d, result


@settings(max_examples=300, deadline=None)
@given(pair=st.integers(0, 10_000), place_a=_placement, place_b=_placement)
def test_hulls_apart_get_coals_distance_and_a_certificate(pair, place_a, place_b):
    f = _filter()
    pair %= len(f._self_pair_list)
    H_a, H_b = _H(place_a), _H(place_b)
    to_coal, (d, *rest) = _measure(f, pair, H_a, H_b)
    n, p_a, p_b = np.array(rest[:3]), np.array(rest[3:6]), np.array(rest[6:9])
    d_coal, result = _coal(f, pair, H_a, H_b)
    if to_coal:
        assert d_coal < 1e-6, f'hulls {d_coal} m apart left to coal'
        return
    assert abs(np.linalg.norm(p_b - p_a) - d) <= 1e-12
    np.testing.assert_allclose(n, (p_b - p_a) / d, atol=1e-9)
    a, b = f._self_pair_list[pair]
    x_a = _vertices(f._self_hulls[a]) @ H_a[:, :3].T + H_a[:, 3]
    x_b = _vertices(f._self_hulls[b]) @ H_b[:, :3].T + H_b[:, 3]
    # Each nearest point on its hull: the hull's face planes hold it.
    for p, placement, shape in ((p_a, H_a, f._self_hulls[a]), (p_b, H_b, f._self_hulls[b])):
        local = placement[:, :3].T @ (p - placement[:, 3])
        if isinstance(shape, coal.Box):
            assert np.all(np.abs(local) <= np.asarray(shape.halfSide) + 1e-9)
        else:
            normals = np.asarray(shape.normals()).reshape(-1, 3)
            offsets = np.asarray(shape.offsets()).reshape(-1)
            assert np.all(normals @ local + offsets <= 1e-9)
    # The separating slab: no vertex of a beyond p_a's plane, none of b before p_b's; its
    # width bounds the distance from below, to within the kernel's stall certificate.
    assert np.max(x_a @ n) <= n @ p_a + 1e-9
    assert np.min(x_b @ n) >= n @ p_b - 1e-9
    slab = np.min(x_b @ n) - np.max(x_a @ n)
    assert 0.0 < slab and d - slab <= STALL_GAP_M + 1e-12
    if d_coal > 1e-6:
        assert abs(d - d_coal) <= 1e-8
    if d_coal > 1e-3:
        np.testing.assert_allclose(n, result.normal, atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(pair=st.integers(0, 10_000), place=_placement, nudge=st.floats(0.0, 0.05))
def test_touching_or_overlapping_hulls_go_to_coal(pair, place, nudge):
    """The same object's placement for both (overlap), or b moved a little from a's."""
    f = _filter()
    pair %= len(f._self_pair_list)
    H_a = _H(place)
    H_b = H_a.copy()
    H_b[:, 3] += nudge * np.array([1.0, 0.0, 0.0])
    d_coal, _ = _coal(f, pair, H_a, H_b)
    to_coal, measured = _measure(f, pair, H_a, H_b)
    if d_coal < -1e-6:  # overlapping (coal's verdict, away from its uncertainty at contact)
        assert to_coal
    elif d_coal > 1e-6:  # b pushed clear of a: then the distance must be right
        assert to_coal or abs(measured[0] - d_coal) <= 1e-8


def test_shapes_without_vertices_go_to_coal():
    f = _filter()
    vertices, vertex_start, neighbours, neighbour_start, exact = f._self_graph
    not_exact = exact.copy()
    a, _ = f._self_pair_list[0]
    not_exact[a] = False
    H_WG = np.zeros((len(f._self_hulls), 3, 4))
    H_WG[:, :, :3] = np.eye(3)
    H_WG[:, 0, 3] = np.arange(len(f._self_hulls))  # 1 m apart: measurable
    measured = np.zeros((1, 10))
    graph = (vertices, vertex_start, neighbours, neighbour_start)
    candidates = np.array([0], dtype=np.int64)
    args = (candidates, f._self_pairs, H_WG, *graph)
    assert not hull_pairs(*args, exact, measured)[0]
    assert hull_pairs(*args, not_exact, measured)[0]
