"""Self-collision term: pair selection (adjacency, SRDF against Pinocchio), FD gradient."""

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core._compiled import lazy_kernels
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.measures.self_collision import (
    SelfCollisionParams,
    ellipsoid_pair_distances,
    self_collision_pairs,
    self_collision_term,
)
from collidability_ros.core.model.ellipsoid_fit import fit_link_ellipsoids
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)
SHARE = Path(pin.__file__).parents[4] / 'share'
PANDA = SHARE / 'example-robot-data/robots/panda_description'


def kinematics(robot, q):
    return robot.ellipsoid_kinematics(robot.create_data(), q)


def test_paper_arm_pairs_are_the_non_adjacent_links():
    names = [e.frame for e in ROBOT.ellipsoids]
    pairs = {(names[i], names[j]) for i, j in self_collision_pairs(ROBOT.model, ROBOT.ellipsoids)}
    assert pairs == {('link1', 'link3'), ('link1', 'link4'), ('link2', 'link4')}


def test_srdf_pairs_are_pinocchios_enabled_pairs():
    urdf, srdf = PANDA / 'urdf/panda.urdf', PANDA / 'srdf/panda.srdf'
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    ellipsoids, _ = fit_link_ellipsoids(model, geom)
    names = [e.frame for e in ellipsoids]
    pairs = self_collision_pairs(model, ellipsoids, srdf)
    ours = {frozenset((names[i], names[j])) for i, j in pairs}
    # Pinocchio's reading of the same SRDF, on the geometry objects.
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(model, geom, str(srdf))
    theirs = set()
    for pair in geom.collisionPairs:
        a = model.frames[geom.geometryObjects[pair.first].parentFrame].name
        b = model.frames[geom.geometryObjects[pair.second].parentFrame].name
        if a != b and a in names and b in names:
            theirs.add(frozenset((a, b)))
    assert ours == theirs and ours


@pytest.mark.parametrize('seed', range(10))
def test_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    pairs = self_collision_pairs(ROBOT.model, ROBOT.ellipsoids)
    params = SelfCollisionParams(pairs, 1e-3, 3.0)
    # Redraw until every pair is separated and at least one is within the influence zone.
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        d, _ = ellipsoid_pair_distances(kinematics(ROBOT, q), pairs)
        if np.all(d > 0.02) and np.any(d < 3.0):
            break
    result = self_collision_term(kinematics(ROBOT, q), params)
    # GJK on two ellipsoids converges to ~1e-10 m: a larger step keeps that noise at ~1e-6.
    step = 1e-4
    fd = np.zeros(ROBOT.nv)
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = step
        plus = self_collision_term(kinematics(ROBOT, pin.integrate(ROBOT.model, q, dq)), params)
        minus = self_collision_term(kinematics(ROBOT, pin.integrate(ROBOT.model, q, -dq)), params)
        fd[k] = (plus.value - minus.value) / (2 * step)
    assert np.allclose(result.gradient, fd, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(fd).max()))


def test_folded_arm_penetrates_and_descending_separates():
    # Joint 3 folds link 3 back over link 1 (links of 1 m, ellipsoids a = 0.6 m, b = 0.1 m).
    q = np.array([0.0, 0.0, 3.0, 0.0])
    pairs = self_collision_pairs(ROBOT.model, ROBOT.ellipsoids)
    params = SelfCollisionParams(pairs, 1e-3, 0.2)
    before = self_collision_term(kinematics(ROBOT, q), params)
    assert before.value > 0.0
    direction = before.gradient / np.linalg.norm(before.gradient)
    q_next = pin.integrate(ROBOT.model, q, -1e-4 * direction)
    after = self_collision_term(kinematics(ROBOT, q_next), params)
    assert after.value < before.value


def test_params_are_validated():
    with pytest.raises(ConfigError, match='self_collision.pairs'):
        SelfCollisionParams(((1, 1),))
    with pytest.raises(ConfigError, match='influence_distance_m'):
        SelfCollisionParams((), 1e-3, -1.0)


def test_closed_loop_the_self_term_opens_a_folded_arm_and_keeps_the_task():
    from collidability_ros.core.config.scenario import load_scenario
    from collidability_ros.core.simulation.metrics import compute_metrics
    from collidability_ros.core.simulation.simulator import simulate

    config = Path(__file__).resolve().parents[3] / 'config' / 'paper_kinematic.yaml'
    hold = {'measure': 'none', 'alpha_manipulability': 0.0, 'trajectory.vector': [0.0] * 3}
    folded = [0.0, 0.4, 2.8, 0.8]  # link 3 folded back over link 1: pairs ~0.2 m apart
    robot = load_scenario(config).controller.robot  # its explicit ellipsoids
    pairs = self_collision_pairs(robot.model, robot.ellipsoids)

    def run(enabled):
        ctrl = dict(hold)
        ctrl.update({
            'self_collision.enabled': enabled, 'self_collision.influence_distance_m': 0.3,
            'alpha_self_collision': -0.05,
        })  # fmt: skip
        plant = {'duration_s': 1.0, 'initial_position_rad': folded}
        scenario = load_scenario(config, {'redundancy_controller': ctrl, 'simulated_plant': plant})
        return simulate(scenario)

    def pair_distances(x):
        return ellipsoid_pair_distances(kinematics(robot, robot.configuration(x)), pairs)[0]

    off, on = run(False), run(True)
    start = pair_distances(off.q[0])
    assert np.allclose(pair_distances(off.q[-1]), start)
    assert np.all(pair_distances(on.q[-1]) > start + 0.01)
    assert compute_metrics(on).max_tracking_error_m < 1e-4
    # The robot's own geometry (cylinders) opens up as well.
    assert np.nanmin(on.self_clearance_m[-20:]) > np.nanmin(on.self_clearance_m[:10]) + 0.01


def test_far_pairs_skip_coal_and_report_a_lower_bound():
    pairs = self_collision_pairs(ROBOT.model, ROBOT.ellipsoids)
    rng = np.random.default_rng(11)
    for _ in range(20):
        kin = kinematics(ROBOT, rng.uniform(-np.pi, np.pi, ROBOT.nq))
        exact, _ = ellipsoid_pair_distances(kin, pairs)
        result = self_collision_term(kin, SelfCollisionParams(pairs, 1e-3, 0.05))
        # Pairs within the influence distance: coal's value; the others: a bound below it.
        near = exact < 0.05
        assert np.allclose(result.distance_m[near], exact[near])
        assert np.all(result.distance_m <= exact + 1e-9)
        assert np.all((result.distance_m >= 0.05) | near)


@settings(max_examples=300, deadline=None)
@given(
    semi=st.lists(st.floats(0.01, 0.5), min_size=4, max_size=4),
    axes=st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
    offset=st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3),
)
def test_the_capsule_bound_lies_between_the_sphere_bound_and_the_true_distance(semi, axes, offset):
    """Any two ellipsoids (prolate or oblate): sphere gap <= capsule gap <= coal's distance."""
    a, b = np.array(semi[:2]), np.array(semi[2:])
    R = np.stack([pin.exp3(np.array(axes[:3])), pin.exp3(np.array(axes[3:]))])
    p = np.array([[0.0, 0.0, 0.0], offset])
    pairs = np.array([[0, 1]], dtype=np.int64)
    kernels = lazy_kernels('collidability_ros.core.measures')()
    capsule = kernels.capsule_gaps(p, R, a, b, pairs)[0]
    sphere = kernels.bounding_sphere_gaps(p, a, b, pairs)[0]
    shapes = [coal.Ellipsoid(a[i], b[i], b[i]) for i in range(2)]
    poses = [coal.Transform3s(R[i], p[i]) for i in range(2)]
    exact = coal.distance(
        shapes[0], poses[0], shapes[1], poses[1], coal.DistanceRequest(), coal.DistanceResult()
    )
    assert sphere <= capsule + 1e-12
    if exact > 0.0:  # coal's penetration depths are not distances: only the sign is asserted
        assert capsule <= exact + 1e-6
    else:
        assert capsule <= 1e-6
