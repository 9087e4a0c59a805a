"""The safety filter's compiled distances (core/laws/_safety_kernels.py) against coal.

A sphere against a collision object's convex hull (or box) is a point against a polytope:
:func:`point_polytope` must give coal's signed distance of the same hull to the sphere's
centre, and a witness and normal that give the same distance Jacobian (the row depends on the
witness only through the line along the normal). coal runs here to a tolerance of 1e-12 m;
the poses, points and shapes are drawn at random. The rows of the whole filter, with the
hint of each pair's last face carried from one state to the next, must not depend on that
hint.
"""

from __future__ import annotations

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.laws.safety import SafetyConfig, SafetyFilter, _polytope
from collidability_ros.core.model.obstacles import SphereObstacles

CONFIG = Path(__file__).resolve().parents[3] / 'config'
_REQUEST = coal.DistanceRequest()
_REQUEST.gjk_tolerance = 1e-12
_REQUEST.epa_tolerance = 1e-12
_CACHE = {}


def _panda():
    if 'filter' not in _CACHE:
        robot = load_scenario(CONFIG / 'panda_kinematic.yaml').controller.robot
        _CACHE['robot'] = robot
        _CACHE['filter'] = SafetyFilter(robot, SafetyConfig())
    return _CACHE['robot'], _CACHE['filter']


def _kernels():
    from collidability_ros.core.laws import _safety_kernels

    return _safety_kernels


def _one(shape):
    """One polytope's arrays, as :func:`point_polytope` takes them."""
    poly = _polytope(shape)
    assert poly is not None
    starts = np.zeros(len(poly.neighbours) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(a) for a in poly.neighbours])
    adjacency = np.array([u for a in poly.neighbours for u in a], dtype=np.int64)
    face_start = np.searchsorted(poly.plane_of, np.arange(len(poly.planes) + 1))
    corners = poly.triangles.reshape(-1, 3, 3)
    centre = corners.mean(axis=1)
    radius = np.max(np.linalg.norm(corners - centre[:, None], axis=2), axis=1)
    return (
        np.ascontiguousarray(poly.vertices.T),
        adjacency,
        starts,
        np.ascontiguousarray(poly.planes.T),
        face_start.astype(np.int64),
        poly.face_vertex,
        np.ascontiguousarray(poly.triangles),
        np.ascontiguousarray(np.column_stack([centre, radius]).T),
    )


def _coal(shape, p, radius):
    """The signed distance coal gives of ``shape`` (at the origin) to a sphere at p, witness."""
    result = coal.DistanceResult()
    d = coal.distance(
        shape,
        coal.Transform3s(),
        coal.Sphere(radius),
        coal.Transform3s(np.eye(3), np.asarray(p, dtype=float)),
        _REQUEST,
        result,
    )
    return d, np.array(result.getNearestPoint1()), np.array(result.normal)


def _shapes():
    if 'shapes' not in _CACHE:
        _, filt = _panda()
        geometry = filt.geometry
        hulls = [geometry.hull(i) for i in range(geometry.count)]
        _CACHE['shapes'] = hulls + [coal.Box(0.04, 0.3, 0.1)]
    return _CACHE['shapes']


points = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 17), points, st.floats(0.0, 0.3), st.floats(0.01, 0.1))
def test_point_polytope_is_coals_distance_with_the_same_row(index, direction, reach, radius):
    """Signed distance within 1e-9 m of coal's; witness and normal give coal's row."""
    shape = _shapes()[index]
    arrays = _one(shape)
    vertices = arrays[0].T
    centre = vertices.mean(axis=0)
    extent = float(np.max(np.linalg.norm(vertices - centre, axis=1)))
    # From inside the hull (reach ~0) to well outside it.
    p = centre + direction * (extent * 0.7 + reach)
    out_p, out_n = np.empty(3), np.empty(3)
    d = _kernels().point_polytope(p, *arrays, out_p, out_n) - radius
    d_coal, w_coal, n_coal = _coal(shape, p, radius)
    assert d == pytest.approx(d_coal, abs=1e-9)
    assert np.linalg.norm(out_n) == pytest.approx(1.0, abs=1e-12)
    if d + radius > 1e-4:  # outside: the nearest point is unique
        assert np.allclose(out_p, w_coal, atol=1e-7)
        assert np.allclose(out_n, n_coal, atol=1e-6)
    else:  # inside: on the nearest face's plane, its distance along the normal
        heights = vertices @ out_n
        assert float(np.max(heights)) == pytest.approx(float(out_n @ out_p), abs=1e-12)
        assert out_n @ (p - out_p) == pytest.approx(d + radius, abs=1e-12)
        # coal's normal is the same where the nearest face is unambiguous.
        planes = arrays[3]
        depth = np.sort(-(planes[:3].T @ p + planes[3]))
        if depth[1] - depth[0] > 1e-6:
            assert np.allclose(out_n, n_coal, atol=1e-6)
    # The row of a point on the line of the witness along the normal: coal's witness too.
    assert np.linalg.norm(np.cross(w_coal - out_p, out_n)) < 1e-6


def test_a_box_is_measured_like_coals_box():
    box = coal.Box(0.1, 0.2, 0.3)
    arrays = _one(box)
    out_p, out_n = np.empty(3), np.empty(3)
    for p in ([0.2, 0.0, 0.0], [0.2, 0.3, 0.4], [0.01, 0.02, -0.03], [0.0, 0.12, 0.0]):
        d = _kernels().point_polytope(np.array(p), *arrays, out_p, out_n) - 0.01
        assert d == pytest.approx(_coal(box, p, 0.01)[0], abs=1e-12)


def test_shapes_that_are_no_polytope_are_left_to_coal():
    assert _polytope(coal.Sphere(0.1)) is None
    assert _polytope(coal.Cylinder(0.1, 0.3)) is None


@settings(max_examples=20, deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7).map(np.array),
    st.lists(st.floats(-0.3, 0.3), min_size=24, max_size=24).map(np.array),
    st.lists(st.floats(-0.01, 0.01), min_size=7, max_size=7).map(np.array),
)
def test_rows_do_not_depend_on_the_last_states_hints(fraction, offsets, step):
    """Two states in turn through one filter (hints carried) and each through a fresh one."""
    robot, _ = _panda()
    lo, hi = robot.limits.lower_rad, robot.limits.upper_rad
    q = robot.configuration(lo + (0.1 + 0.8 * fraction) * (hi - lo))
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    centres = np.array([data.oMf[f].translation for f in robot.ellipsoid_frame_ids])
    p = centres[np.arange(8) % len(centres)] + offsets.reshape(8, 3)
    spheres = SphereObstacles(p, np.zeros((8, 3)), np.full(8, 0.05))
    carried = SafetyFilter(robot, SafetyConfig())
    for q_k in (q, pin.integrate(robot.model, q, step)):
        data = robot.create_data()
        pin.computeJointJacobians(robot.model, data, q_k)
        a = carried.rows(data, spheres)
        b = SafetyFilter(robot, SafetyConfig()).rows(data, spheres)
        assert np.array_equal(a.object_index, b.object_index)
        assert np.array_equal(a.obstacle_index, b.obstacle_index)
        assert np.allclose(a.distance_m, b.distance_m, atol=1e-12)
        assert np.allclose(a.A, b.A, atol=1e-9)
