"""Conventional measure: exact distances (against coal and a surface sampling), its gradient."""

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.measures.conventional import (
    ConventionalParams,
    clearances,
    conventional,
)
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)
PARAMS = ConventionalParams()
# coal's GJK converges to 1e-10 m; central differences with this step then agree to ~1e-5.
FD_STEP = 1e-6
FD_TOL = 1e-4


def evaluate(q, obstacles):
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    return conventional(kin, obstacles, PARAMS)


@pytest.mark.parametrize('seed', range(20))
def test_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    # The measure has a kink at contact: redraw scenes where a pair penetrates.
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        centres = rng.uniform(-2.5, 2.5, (3, 3))
        obstacles = SphereObstacles(centres, np.zeros((3, 3)), [0.2, 0.3, 0.1])
        result = evaluate(q, obstacles)
        if np.all(result.pairs.predicted_distance_m > 0.0):
            break
    assert np.all(result.pairs.predicted_distance_m > 0.0)
    fd = np.zeros(ROBOT.nv)
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = FD_STEP
        plus = evaluate(pin.integrate(ROBOT.model, q, dq), obstacles).value
        minus = evaluate(pin.integrate(ROBOT.model, q, -dq), obstacles).value
        fd[k] = (plus - minus) / (2 * FD_STEP)
    assert np.all(np.abs(fd - result.gradient) <= FD_TOL * (1 + np.abs(fd).max()))


def test_clearance_along_principal_axes_is_exact():
    # Stretched arm (q = 0): link 1 centre (0.5, 0, 0), long axis x, semi-axes (a, b, b).
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), np.zeros(ROBOT.nq))
    a, b = ROBOT.ellipsoids[0].a, ROBOT.ellipsoids[0].b
    radius = 0.2
    sphere_centres = [[0.5, 0.0, b + radius + 0.7], [0.5 - a - radius - 0.3, 0.0, 0.0]]
    cl = clearances(kin, SphereObstacles(sphere_centres, np.zeros((2, 3)), [radius, radius]))
    assert cl.distance_m[0] == pytest.approx([0.7, 0.3], abs=1e-8)


def test_moving_away_still_counts():
    """Distance-only: the velocity of obstacles does not change the measure."""
    q = np.array([0.1, 0.5, 0.3, 0.7])
    p = [[1.0, 1.0, 0.5]]
    still = evaluate(q, SphereObstacles(p, [[0.0, 0.0, 0.0]], [0.2]))
    away = evaluate(q, SphereObstacles(p, [[0.0, 5.0, 0.0]], [0.2]))
    assert still.value == away.value > 0.0


def _surface_distance(kin, i, centre, samples=400):
    """Signed distance of a point to link i's spheroid from a dense sampling of its surface."""
    polar, azimuth = np.meshgrid(
        np.linspace(0, np.pi, samples), np.linspace(0, 2 * np.pi, samples)
    )
    a, b = kin.a[i], kin.b[i]
    local = np.stack(
        [
            a * np.cos(polar),
            b * np.sin(polar) * np.cos(azimuth),
            b * np.sin(polar) * np.sin(azimuth),
        ],
        axis=-1,
    ).reshape(-1, 3)
    gap = np.min(np.linalg.norm(local @ kin.R_WE[i].T + kin.p_WC[i] - centre, axis=1))
    x = kin.R_WE[i].T @ (centre - kin.p_WC[i])
    inside = (x[0] / a) ** 2 + (x[1] ** 2 + x[2] ** 2) / b**2 < 1.0
    return -gap if inside else gap


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.4))
def test_distances_are_coals_when_apart_and_the_geometric_depth_in_penetration(seed, spread):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    links = rng.integers(len(kin.a), size=3)
    centres = kin.p_WC[links] + rng.normal(scale=spread + 1e-3, size=(3, 3))
    radius = rng.uniform(0.02, 0.2, 3)
    cl = clearances(kin, SphereObstacles(centres, np.zeros((3, 3)), radius))
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    for i in range(len(kin.a)):
        shape = coal.Ellipsoid(kin.a[i], kin.b[i], kin.b[i])
        pose = coal.Transform3s(kin.R_WE[i], kin.p_WC[i])
        for j in range(3):
            d = cl.distance_m[i, j]
            # Never deeper than a sphere through the centre can be.
            assert d >= -(kin.b[i] + radius[j]) - 1e-12
            # The nearest point is on the surface and the normal is the outward one there.
            x = kin.R_WE[i].T @ (cl.p_W_link[i, j] - kin.p_WC[i])
            level = (x[0] / kin.a[i]) ** 2 + (x[1] ** 2 + x[2] ** 2) / kin.b[i] ** 2
            assert level == pytest.approx(1.0, abs=1e-9)
            outward = kin.R_WE[i] @ (x / np.array([kin.a[i], kin.b[i], kin.b[i]]) ** 2)
            assert np.allclose(cl.normal_W[i, j], outward / np.linalg.norm(outward), atol=1e-9)
            if d > 1e-3:  # apart: coal's GJK
                result = coal.DistanceResult()
                sphere = coal.Transform3s(np.eye(3), centres[j])
                expected = coal.distance(
                    shape, pose, coal.Sphere(radius[j]), sphere, request, result
                )
                assert d == pytest.approx(expected, abs=1e-8)
            else:  # touching or inside: the surface sampling (its spacing bounds the error)
                spacing = np.pi * max(kin.a[i], kin.b[i]) / 400
                expected = _surface_distance(kin, i, centres[j]) - radius[j]
                assert d == pytest.approx(expected, abs=spacing)
