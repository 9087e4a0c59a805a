"""Ellipsoid fitting: containment (random clouds, primitives, real meshes) and tightness."""

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
from khachiyan_reference import khachiyan_weights_reference
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.model.ellipsoid_fit import (
    convex_hull_points,
    convex_hull_volume,
    enclosing_prolate,
    fit_link_ellipsoids,
    mvee,
    shape_points,
)
from collidability_ros.core.model.robot import fit_ellipsoids_from_collision, paper_arm_urdf_path

SHARE = Path(pin.__file__).parents[4] / 'share'
ROBOTS = SHARE / 'example-robot-data/robots'
URDFS = {
    'ur5': ROBOTS / 'ur_description/urdf/ur5_robot.urdf',
    'panda': ROBOTS / 'panda_description/urdf/panda.urdf',
    'kinova': ROBOTS / 'kinova_description/robots/kinova.urdf',
}


def clouds():
    """Random non-flat point clouds: a random affine image of a random cube sample."""
    return st.tuples(st.integers(0, 2**32 - 1), st.integers(4, 60)).map(_cloud)


def _cloud(args):
    seed, n = args
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) + 0.2 * np.eye(3)
    while abs(np.linalg.det(A)) < 1e-2:
        A = rng.normal(size=(3, 3))
    return rng.uniform(-1.0, 1.0, (n, 3)) @ A.T + rng.normal(size=3)


def inside_general(e, points):
    d = points - e.center
    return np.einsum('ij,jk,ik->i', d, e.shape_matrix, d)


def prolate_radius(center, axis, a, b, points):
    """Independent check of (s/a)^2 + (r/b)^2 with the radial part from a cross product."""
    d = points - center
    s = d @ axis
    r = np.linalg.norm(np.cross(d, axis), axis=1)
    return (s / a) ** 2 + (r / b) ** 2


@settings(max_examples=60, deadline=None)
@given(clouds())
def test_mvee_contains_every_point_and_is_no_bigger_than_the_box_ellipsoid(points):
    e = mvee(points)
    assert np.all(inside_general(e, points) <= 1.0 + 1e-9)
    # Tight on at least one point (it was scaled onto the farthest one).
    assert np.max(inside_general(e, points)) == pytest.approx(1.0, abs=1e-9)
    # The ellipsoid sqrt(3) x the principal-frame bounding box also contains the cloud.
    c = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - c)
    local = (points - c) @ Vt.T
    half = 0.5 * (local.max(axis=0) - local.min(axis=0))
    # (Khachiyan stops at a (1 + 3e-3)-approximation: volume within 1.003^(3/2) of optimal.)
    assert e.volume_m3 <= 4 / 3 * np.pi * np.prod(np.sqrt(3) * half) * 1.003**1.5


@settings(max_examples=40, deadline=None)
@given(clouds())
def test_mvee_is_the_plain_numpy_iterations(points):
    """The compiled iteration against khachiyan_reference.py's, written out with numpy."""
    e = mvee(points)
    P = convex_hull_points(points)
    center, A = khachiyan_weights_reference(P)
    diff = points - center
    A = A / np.max(np.einsum('ij,jk,ik->i', diff, A, diff))
    assert np.allclose(e.center, center, rtol=0, atol=1e-9 * np.abs(points).max())
    assert np.allclose(e.shape_matrix, A, rtol=1e-8, atol=0)


@settings(max_examples=60, deadline=None)
@given(clouds())
def test_prolate_fit_contains_every_point(points):
    fit = enclosing_prolate(points)
    assert np.linalg.norm(fit.axis) == pytest.approx(1.0)
    assert np.all(prolate_radius(fit.center, fit.axis, fit.a, fit.b, points) <= 1.0 + 1e-9)
    # Never smaller than the convex hull it must contain.
    assert fit.volume_m3 >= convex_hull_volume(points) * (1 - 1e-9)


def test_prolate_fit_of_a_cylinder_is_the_known_optimum():
    # Cylinder of radius r, half length h along z: the spheroid with the cylinder's axis that
    # contains both rims and has least volume a b^2 has a = sqrt(3) h, b = sqrt(3/2) r
    # (maximise 1/2 log X + log Y on h^2 X + r^2 Y = 1: h^2 X = 1/3, r^2 Y = 2/3).
    r, h = 0.05, 0.5
    points = shape_points(coal.Cylinder(r, 2 * h))
    fit = enclosing_prolate(points)
    assert abs(fit.axis[2]) == pytest.approx(1.0, abs=1e-6)
    # Within the polygon's circumscription factor (1/cos(pi/32)) of the analytic optimum.
    slack = 1.0 / np.cos(np.pi / 32)
    assert np.sqrt(3) * h <= fit.a * (1 + 1e-6) <= np.sqrt(3) * h * slack * (1 + 1e-3)
    assert np.sqrt(1.5) * r <= fit.b * (1 + 1e-6) <= np.sqrt(1.5) * r * slack * (1 + 1e-3)


@pytest.mark.parametrize(
    'shape',
    [
        coal.Box(0.2, 0.4, 1.0),
        coal.Sphere(0.3),
        coal.Cylinder(0.1, 0.8),
        coal.Capsule(0.05, 0.6),
        coal.Ellipsoid(0.1, 0.2, 0.3),
    ],
    ids=lambda s: type(s).__name__,
)
def test_primitive_shapes_are_contained_by_their_fit(shape):
    fit = enclosing_prolate(shape_points(shape))
    # Check on a dense sample of the shape's surface taken by coal's own support function:
    # the farthest point of the shape along each of many directions.
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(3000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    support = np.array([_support(shape, d) for d in directions])
    assert np.all(prolate_radius(fit.center, fit.axis, fit.a, fit.b, support) <= 1.0 + 1e-9)


def _support(shape, direction):
    """Farthest point of the shape along ``direction`` (closed forms, not coal's code)."""
    if isinstance(shape, coal.Box):
        return np.sign(direction) * np.asarray(shape.halfSide)
    if isinstance(shape, coal.Sphere):
        return shape.radius * direction
    if isinstance(shape, coal.Ellipsoid):
        radii = np.asarray(shape.radii)
        scaled = radii * direction
        return radii * scaled / np.linalg.norm(scaled)
    if isinstance(shape, coal.Cylinder):
        radial = np.array([direction[0], direction[1], 0.0])
        norm = np.linalg.norm(radial)
        rim = shape.radius * radial / norm if norm > 0 else np.zeros(3)
        return rim + np.array([0.0, 0.0, np.sign(direction[2]) * shape.halfLength])
    if isinstance(shape, coal.Capsule):
        end = np.array([0.0, 0.0, np.sign(direction[2]) * shape.halfLength])
        return end + shape.radius * direction
    raise TypeError(shape)


def _load(urdf):
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    return model, geom


@pytest.mark.parametrize('robot', sorted(URDFS))
def test_link_ellipsoids_contain_every_mesh_vertex(robot):
    model, geom = _load(URDFS[robot])
    ellipsoids, reports = fit_link_ellipsoids(model, geom)
    assert len(ellipsoids) == len(reports) > 0
    moving = {model.frames[o.parentFrame].name for o in geom.geometryObjects if o.parentJoint}
    assert {e.frame for e in ellipsoids} == moving
    for ell, report in zip(ellipsoids, reports, strict=True):
        frame = model.frames[model.getFrameId(ell.frame)]
        for obj in geom.geometryObjects:
            if model.frames[obj.parentFrame].name != ell.frame:
                continue
            # Vertices into the link frame with Pinocchio's SE3 algebra, one point at a time.
            L_M_G = frame.placement.inverse() * obj.placement
            p_L = np.array([L_M_G.act(p) for p in shape_points(obj.geometry)])
            radius = prolate_radius(ell.p_LC, ell.axis_L, ell.a, ell.b, p_L)
            assert np.all(radius <= 1.0 + 1e-9), (robot, obj.name, radius.max())
        # Tightness against the hull: no worse than 3.5x (the sqrt(3) box fit was up to ~10x).
        assert 1.0 <= report.volume_ratio < 3.5, (robot, report)
        # The MVEE is (1 + 3e-3)-approximate: its volume within (1.003)^(3/2) of the optimum.
        assert report.mvee_volume_m3 <= report.volume_m3 * 1.003**1.5 * (1 + 1e-9)


def test_ur5_forearm_is_much_tighter_than_the_box_fit():
    model, geom = _load(URDFS['ur5'])
    ellipsoids, _ = fit_link_ellipsoids(model, geom)
    forearm = next(e for e in ellipsoids if e.frame == 'forearm_link')
    # The mesh's bounding box: the old fit gave sqrt(3) x its largest half extent (0.424 m).
    obj = next(o for o in geom.geometryObjects if o.name.startswith('forearm'))
    p = shape_points(obj.geometry)
    half = 0.5 * (p.max(axis=0) - p.min(axis=0))
    assert forearm.a < 0.9 * np.sqrt(3) * half.max()


def test_groupings_and_errors():
    model, geom = _load(URDFS['panda'])
    per_link, _ = fit_link_ellipsoids(model, geom)
    per_object, _ = fit_link_ellipsoids(model, geom, group='object')
    per_joint, _ = fit_link_ellipsoids(model, geom, group='joint')
    assert len(per_object) == sum(1 for o in geom.geometryObjects if o.parentJoint)
    assert len(per_joint) <= len(per_link) < len(per_object)
    with pytest.raises(ConfigError, match='group'):
        fit_link_ellipsoids(model, geom, group='body')


def test_urdf_entry_point_fits_the_paper_arm_cylinders():
    for ell in fit_ellipsoids_from_collision(paper_arm_urdf_path()):
        assert abs(ell.axis_L[0]) == pytest.approx(1.0, abs=1e-6)
        assert (0.5 / ell.a) ** 2 + (0.05 / ell.b) ** 2 <= 1.0 + 1e-9
