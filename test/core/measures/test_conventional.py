"""Conventional measure: exact distances (coal) and finite-difference gradient."""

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
