"""Robot-geometry clearances against closed forms and an independent point-mesh distance."""

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.model.geometry import RobotGeometry, clearance_series

SHARE = Path(pin.__file__).parents[4] / 'share'
ROBOTS = SHARE / 'example-robot-data/robots'

# Three links on revolute joints about y; each carries a box 0.4 x 0.1 x 0.1 m centred 0.2 m
# along its x axis (the link is 0.5 m long, the next joint at x = 0.5 m).
BOX_ARM = """<?xml version="1.0"?>
<robot name="boxes">
  <link name="base"/>
  {links}
</robot>
"""
LINK = """
  <joint name="j{k}" type="revolute">
    <parent link="{parent}"/><child link="l{k}"/>
    <origin xyz="{x} 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/>
  </joint>
  <link name="l{k}">
    <collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.1 0.1"/></geometry></collision>
  </link>
"""


def box_arm(links=3):
    text = BOX_ARM.format(
        links=''.join(
            LINK.format(k=k, parent='base' if k == 1 else f'l{k - 1}', x=0.0 if k == 1 else 0.5)
            for k in range(1, links + 1)
        )
    )
    model = pin.buildModelFromXML(text)
    geom = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION)
    return model, geom


def test_sphere_clearance_of_a_box_link_is_the_face_distance():
    model, geom = box_arm(1)
    geometry = RobotGeometry.from_models(model, geom)
    for angle in (0.0, 0.4, -1.1):
        q = np.array([angle])
        M = geometry.placements(q)
        # Sphere of radius 0.05 m on the box's local +z axis, 0.3 m above its centre: the
        # joint rotates about y, so the box centre is R_y(angle) (0.2, 0, 0).
        R = pin.utils.rotate('y', angle)
        centre = R @ np.array([0.2, 0.0, 0.0])
        p = centre + R @ np.array([0.0, 0.0, 0.3])
        d = geometry.obstacle_clearances(M, p[None], np.array([0.05]))
        assert d.shape == (1, 1)
        assert d[0, 0] == pytest.approx(0.3 - 0.05 - 0.05, abs=1e-6)


def test_plane_clearance_is_the_lowest_corner():
    model, geom = box_arm(1)
    geometry = RobotGeometry.from_models(model, geom)
    for angle in (0.0, 0.3, 1.2, -0.7):
        M = geometry.placements(np.array([angle]))
        R = pin.utils.rotate('y', angle)
        centre = R @ np.array([0.2, 0.0, 0.0])
        # Lowest point of a box with half extents h: centre_z - sum_k h_k |R[2, k]|.
        h = np.array([0.2, 0.05, 0.05])
        lowest = centre[2] - np.sum(h * np.abs(R[2]))
        d = geometry.plane_clearances(M, np.array([0.0, 0.0, 1.0]), -0.5)
        assert d[0] == pytest.approx(lowest + 0.5, abs=1e-9)


def test_self_clearance_pairs_and_distance_of_a_folded_arm():
    model, geom = box_arm(3)
    geometry = RobotGeometry.from_models(model, geom)
    names = geometry.object_names
    # Only links 1 and 3 are neither the same nor parent and child.
    assert [(names[i][:2], names[j][:2]) for i, j in geometry.self_pairs] == [('l1', 'l3')]
    # Fold link 2 straight up (-pi/2 about y turns x into +z) and link 3 straight back (-pi/2
    # again): link 3 runs parallel to link 1, 0.5 m above the joint-2 axis.
    q = np.array([0.0, -np.pi / 2, -np.pi / 2])
    d = geometry.self_clearances(geometry.placements(q))
    # Box 1 spans z in [-0.05, 0.05]; box 3 is centred 0.5 m up: its faces at 0.45 and 0.55.
    assert d[0] == pytest.approx(0.45 - 0.05, abs=1e-6)


def _point_mesh_distance(p, vertices, triangles):
    """Exact distance from p to a triangle soup (closest point on each triangle, vectorised)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    ab, ac, ap = b - a, c - a, p - a
    n = np.cross(ab, ac)
    n_norm = np.linalg.norm(n, axis=1)
    good = n_norm > 1e-15
    a, b, c, ab, ac, ap, n, n_norm = (x[good] for x in (a, b, c, ab, ac, ap, n, n_norm))
    unit = n / n_norm[:, None]
    # Barycentric coordinates of the projection of p on each triangle's plane.
    proj = p - (np.einsum('ij,ij->i', ap, unit))[:, None] * unit
    v0, v1, v2 = ab, ac, proj - a
    d00, d01, d11 = (np.einsum('ij,ij->i', x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum('ij,ij->i', v2, v0), np.einsum('ij,ij->i', v2, v1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    inside = (v >= 0) & (w >= 0) & (v + w <= 1)
    best = np.full(len(a), np.inf)
    best[inside] = np.abs(np.einsum('ij,ij->i', ap, unit))[inside]
    for s, e in ((a, b), (b, c), (c, a)):
        seg = e - s
        t = np.clip(np.einsum('ij,ij->i', p - s, seg) / np.einsum('ij,ij->i', seg, seg), 0, 1)
        closest = s + t[:, None] * seg
        best = np.minimum(best, np.linalg.norm(p - closest, axis=1))
    return float(best.min())


def test_mesh_clearance_matches_an_independent_point_to_triangle_distance():
    urdf = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    geometry = RobotGeometry.from_models(model, geom)
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.0, 1.0, model.nq)
    M = geometry.placements(q)
    k = next(i for i, o in enumerate(geom.geometryObjects) if o.name.startswith('forearm'))
    shape = geom.geometryObjects[k].geometry
    vertices = np.asarray(shape.vertices())
    indices = (shape.tri_indices(i) for i in range(shape.num_tris))
    triangles = np.array([[t[0], t[1], t[2]] for t in indices])
    world = vertices @ M[k].rotation.T + M[k].translation
    for _ in range(5):
        direction = rng.normal(size=3)
        p = world.mean(axis=0) + 0.5 * direction / np.linalg.norm(direction)
        d = geometry.obstacle_clearances(M, p[None], np.array([0.05]))[k, 0]
        assert d == pytest.approx(_point_mesh_distance(p, world, triangles) - 0.05, abs=1e-6)


def test_srdf_pairs_leave_out_the_disabled_links():
    import xml.etree.ElementTree as ET

    urdf = ROBOTS / 'panda_description/urdf/panda.urdf'
    srdf = ROBOTS / 'panda_description/srdf/panda.srdf'
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    with_srdf = RobotGeometry.from_models(model, geom, srdf)
    disabled = {
        frozenset((e.get('link1'), e.get('link2')))
        for e in ET.parse(str(srdf)).getroot().iter('disable_collisions')
    }
    links = [model.frames[o.parentFrame].name for o in geom.geometryObjects]
    assert with_srdf.self_pairs
    for i, j in with_srdf.self_pairs:
        assert frozenset((links[i], links[j])) not in disabled and links[i] != links[j]


def test_series_finds_the_minimum_of_every_tick():
    model, geom = box_arm(1)
    geometry = RobotGeometry.from_models(model, geom)
    T = 101
    q = np.zeros((T, 1))
    # A sphere passing the box's vertical edge (x, y) = (0.4, 0.05) at 0.35 m (centre), closest
    # at tick 37: p(s) = edge + 0.35 u + s w with u, w the unit diagonals of the xy plane.
    u, w = np.array([1.0, 1.0, 0.0]) / np.sqrt(2), np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    s = 0.01 * (np.arange(T) - 37)
    p = (np.array([0.4, 0.05, 0.0]) + 0.35 * u + s[:, None] * w)[:, None, :]
    series = clearance_series(geometry, q, p, np.array([0.05]), stride=10)
    assert np.nanmin(series.obstacle_m) == pytest.approx(0.3, abs=1e-6)
    assert int(np.nanargmin(series.obstacle_m[:, 0])) == 37
    assert np.all(series.obstacle_lower_m[:, 0] >= 0.3 - 1e-6)


def test_coal_is_the_distance_backend_for_primitives():
    # The box face distance through coal directly, as a cross-check of the pose conventions.
    d = coal.distance(
        coal.Box(0.4, 0.1, 0.1),
        coal.Transform3s(),
        coal.Sphere(0.05),
        coal.Transform3s(np.eye(3), np.array([0.0, 0.0, 0.3])),
        coal.DistanceRequest(),
        coal.DistanceResult(),
    )
    assert d == pytest.approx(0.2, abs=1e-9)


def test_mesh_minimum_is_the_minimum_over_every_tick_and_object():
    urdf = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    geometry = RobotGeometry.from_models(model, geom)
    rng = np.random.default_rng(5)
    T = 40
    # A random joint path and a sphere sweeping through the workspace.
    q = np.cumsum(rng.normal(scale=0.05, size=(T, model.nq)), axis=0)
    start, end = rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.6, 0.6, 3)
    p = (start + np.linspace(0.0, 1.0, T)[:, None] * (end - start))[:, None, :]
    t_s = 0.01 * np.arange(T)
    series = clearance_series(geometry, q, p, np.array([0.08]), t_s=t_s)
    # Every mesh at every tick, the brute force way.
    brute = np.array(
        [
            geometry.obstacle_clearances(geometry.placements(x), p[k], [0.08]).min()
            for k, x in enumerate(q)
        ]
    )
    assert np.nanmin(series.obstacle_m) == pytest.approx(brute.min(), abs=1e-9)
    assert np.all(series.obstacle_lower_m[:, 0] <= brute + 1e-9)
    resolved = np.isfinite(series.obstacle_m[:, 0])
    assert np.allclose(series.obstacle_m[resolved, 0], brute[resolved], atol=1e-9)
    assert series.mesh_queries < T * geometry.count  # far fewer than every mesh at every tick


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    normal=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda n: np.linalg.norm(n) > 0.1),
    offset=st.floats(-1.0, 1.0),
)
def test_series_plane_clearance_is_the_lowest_object_of_each_tick(seed, normal, offset):
    """The series' plane clearance (all ticks at once) is plane_clearances() tick by tick."""
    model, geom = box_arm(3)
    geometry = RobotGeometry.from_models(model, geom)
    q = np.random.default_rng(seed).uniform(-3.0, 3.0, (7, model.nq))
    n = np.array(normal)
    series = clearance_series(geometry, q, np.zeros((7, 0, 3)), np.zeros(0), plane=(n, offset))
    expected = [geometry.plane_clearances(geometry.placements(x), n, offset).min() for x in q]
    np.testing.assert_allclose(series.plane_m, expected, rtol=1e-12, atol=1e-15)


@pytest.fixture(scope='module')
def ur5_geometry():
    urdf = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    return RobotGeometry.from_models(model, geom)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spheres=st.integers(1, 2), ticks=st.integers(2, 40))
def test_minimum_only_series_keeps_the_minima_of_the_full_one(ur5_geometry, seed, spheres, ticks):
    """The same minima (every tick, t > 0) from the same mesh queries; resolved ticks agree."""
    geometry = ur5_geometry
    rng = np.random.default_rng(seed)
    q = np.cumsum(rng.normal(scale=0.1, size=(ticks, geometry.model.nq)), axis=0)
    start, end = rng.uniform(-0.7, 0.7, (2, spheres, 3))
    p = start + np.linspace(0.0, 1.0, ticks)[:, None, None] * (end - start)
    radius = rng.uniform(0.03, 0.2, spheres)
    t_s = 0.01 * np.arange(ticks)
    plane = (np.array([0.0, 0.0, 1.0]), -0.1)
    full = clearance_series(geometry, q, p, radius, stride=3, plane=plane, t_s=t_s)
    pruned = clearance_series(
        geometry, q, p, radius, stride=3, plane=plane, t_s=t_s, minimum_only=True
    )
    for later in (t_s >= 0.0, t_s > 0.0):
        for j in range(spheres):
            assert np.nanmin(pruned.obstacle_m[later, j]) == np.nanmin(full.obstacle_m[later, j])
    both = np.isfinite(pruned.obstacle_m) & np.isfinite(full.obstacle_m)
    assert np.array_equal(pruned.obstacle_m[both], full.obstacle_m[both])
    assert pruned.mesh_queries == full.mesh_queries
    assert np.all(pruned.obstacle_lower_m <= full.obstacle_lower_m)
    assert np.array_equal(pruned.self_m, full.self_m, equal_nan=True)
    assert np.array_equal(pruned.plane_m, full.plane_m)
