"""The package's judge (evaluation/judge.py) can fail: it sees collisions, limits, plane, clamps.

Expected values come from the URDF text (its <limit> tags), from geometry read here another
way (``urdf_geometry``: the STL files' own vertices, the boxes' sizes in the URDF text, placed
by forward kinematics; never the judge's coal objects), from clearances worked by hand, and
from the commands summed by hand; never from the code under test.
"""

from __future__ import annotations

from types import SimpleNamespace

import coal
import numpy as np
import pinocchio as pin
import pytest
from urdf_geometry import collision_elements

from collidability_ros.evaluation.judge import (
    TRAJECTORY_GAP_RAD,
    Judge,
    Sphere,
    example_robot_data_share,
    read_urdf_limits,
)

ROBOTS = example_robot_data_share() / 'example-robot-data' / 'robots'
PANDA = ROBOTS / 'panda_description' / 'urdf' / 'panda.urdf'
PANDA_SRDF = ROBOTS / 'panda_description' / 'srdf' / 'panda.srdf'
KINOVA = ROBOTS / 'kinova_description' / 'robots' / 'kinova.urdf'
KINOVA_SRDF = ROBOTS / 'kinova_description' / 'srdf' / 'kinova.srdf'
FINGERS = {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0}
ARM = tuple(f'panda_joint{i}' for i in range(1, 8))
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope='module')
def judge() -> Judge:
    return Judge(PANDA, PANDA_SRDF, [example_robot_data_share()], FINGERS)


def _run(q: np.ndarray, law: str = 'kinematic', names=ARM, **arrays) -> SimpleNamespace:
    """A stand-in for a RunResult: only the fields the judge reads.

    Kinematic law without a ``command``: the velocities that move q from tick to tick (the
    last one 0), so that the plant's trajectory is the commanded one.
    """
    q = np.atleast_2d(q)
    ticks = len(q)
    info = SimpleNamespace(joint_names=names, law=law, control_period_s=1e-3)
    zeros = np.zeros_like(q)
    command = zeros
    if law == 'kinematic':
        command = np.vstack([np.diff(q, axis=0) / 1e-3, np.zeros((1, q.shape[1]))])
    fields = {'command': command, 'qdot': zeros, 'tau': zeros, **arrays}
    return SimpleNamespace(info=info, q=q, t_s=np.arange(ticks) * 1e-3, **fields)


def test_limits_are_read_from_the_urdf_text():
    panda = read_urdf_limits(PANDA)
    # <limit effort="87.0" lower="-1.7628" upper="1.7628" velocity="2.175"/> in panda.urdf.
    assert (panda['panda_joint2'].lower, panda['panda_joint2'].upper) == (-1.7628, 1.7628)
    assert panda['panda_joint7'].effort == 12.0
    kinova = read_urdf_limits(KINOVA)
    continuous = {name for name, lim in kinova.items() if lim.continuous}
    assert continuous == {f'j2s6s200_joint_{i}' for i in (1, 4, 6)}
    assert kinova['j2s6s200_joint_1'].lower == -np.inf


def test_a_sphere_on_a_link_collides_and_a_far_one_does_not(judge):
    model = pin.buildModelFromUrdf(str(PANDA))
    data = model.createData()
    pin.forwardKinematics(model, data, np.concatenate([READY, [0.0, 0.0]]))
    p_elbow = data.oMi[model.getJointId('panda_joint4')].translation
    run = _run(np.tile(READY, (30, 1)))
    hit = judge.judge(run, [Sphere('on', p_elbow, np.zeros(3), 0.05)], stride=10)
    assert hit.collided and hit.problems()
    far = judge.judge(run, [Sphere('far', np.array([3.0, 0.0, 0.5]), np.zeros(3), 0.1)])
    # Nothing of the arm is farther than 1.2 m from its base: at least 3 - 1.2 - 0.1 m away.
    assert far.min_clearance_m > 1.6 and far.problems() == []


def test_a_moving_sphere_is_caught_between_stride_samples(judge):
    """A sphere that crosses the elbow within a few ticks is found by the refinement."""
    model = pin.buildModelFromUrdf(str(PANDA))
    data = model.createData()
    pin.forwardKinematics(model, data, np.concatenate([READY, [0.0, 0.0]]))
    p_elbow = data.oMi[model.getJointId('panda_joint4')].translation
    # Across the arm's plane (y) through the elbow at 4 m/s, centred on it at tick 150: 20 cm
    # away at the stride samples 100 and 200 (stride 100), so that even the convex hulls clear
    # it there and only the refinement sees the contact.
    ticks, stride, speed = 301, 100, 4.0
    velocity = np.array([0.0, speed, 0.0])
    start = p_elbow - velocity * 0.150
    run = _run(np.tile(READY, (ticks, 1)))
    for k in (100, 200):
        sample = judge.sphere_clearances(
            dict(zip(ARM, READY, strict=True)), [start + velocity * k * 1e-3], [0.01], hulls=True
        )
        assert sample.min() > 0.0
    verdict = judge.judge(run, [Sphere('fast', start, velocity, 0.01)], stride=stride)
    assert verdict.collided


def test_a_joint_past_its_urdf_limit_is_named(judge):
    q = np.tile(READY, (5, 1))
    q[3, 1] = 1.7628 + 0.1  # panda_joint2 over its upper limit
    verdict = judge.judge(_run(q), [Sphere('far', np.array([3.0, 0.0, 0.5]), np.zeros(3), 0.1)])
    assert verdict.worst_position_joint == 'panda_joint2'
    assert verdict.max_position_excess_rad == pytest.approx(0.1)


ELEMENTS = collision_elements(PANDA, [example_robot_data_share()])
MODEL = pin.buildModelFromUrdf(str(PANDA))


def _configurations() -> list[np.ndarray]:
    """READY and four configurations drawn within the URDF's limits (arm joints)."""
    rng = np.random.default_rng(1)
    limits = read_urdf_limits(PANDA)
    lower = np.array([limits[n].lower for n in ARM])
    upper = np.array([limits[n].upper for n in ARM])
    return [READY, *(rng.uniform(lower, upper) for _ in range(4))]


def _placed(q_arm: np.ndarray) -> list[np.ndarray]:
    """Every collision element's points (mesh vertices, box corners) in the world, (k, 3)."""
    data = MODEL.createData()
    pin.framesForwardKinematics(MODEL, data, np.concatenate([q_arm, [0.0, 0.0]]))
    out = []
    for element in ELEMENTS:
        M = data.oMf[MODEL.getFrameId(element.link)]
        out.append(element.points_L @ M.rotation.T + M.translation)
    return out


def test_the_judges_objects_are_the_urdfs_collision_elements(judge):
    """One object per <collision>, on its link: the pairing the tests below rely on."""
    objects = judge.geom.geometryObjects
    assert len(objects) == len(ELEMENTS) == 17
    for obj, element in zip(objects, ELEMENTS, strict=True):
        assert judge.model.frames[obj.parentFrame].name == element.link
    assert [e.kind for e in ELEMENTS].count('mesh') == 9  # link0-7 and the hand: STL files
    # link0.stl's extent as the file holds it (the base's frame is the world's).
    base = ELEMENTS[0].points_L
    assert base.shape == (600, 3) and 0.13 < base[:, 2].max() < 0.15 and base[:, 2].min() > -1e-3


@pytest.mark.parametrize('hulls', [False, True], ids=['meshes', 'hulls'])
def test_a_sphere_beyond_an_extreme_vertex_is_at_the_worked_distance(judge, hulls):
    """Clearance of a sphere set d beyond an object's extreme point along u: exactly d.

    Every point p of the object has ``u . p <= u . v*`` (v* its extreme vertex, read from the
    STL file or a box corner from the URDF's size), so a centre at ``v* + (d + r) u`` is at
    least d + r from the object, and exactly that from v*: the clearance is d. The same holds
    for the convex hull (v* is one of its vertices).
    """
    rng = np.random.default_rng(3)
    directions = [*np.vstack([np.eye(3), -np.eye(3)]), *rng.normal(size=(3, 3))]
    d, r = 0.03, 0.02
    checked = 0
    for q_arm in _configurations()[:3]:
        angles = dict(zip(ARM, q_arm, strict=True))
        for k, points in enumerate(_placed(q_arm)):
            for u in directions:
                u = u / np.linalg.norm(u)
                v_star = points[np.argmax(points @ u)]
                only = np.zeros((len(ELEMENTS), 1), bool)
                only[k] = True
                got = judge.sphere_clearances(
                    angles, [v_star + (d + r) * u], [r], hulls=hulls, only=only
                )[k, 0]
                assert got == pytest.approx(d, abs=1e-6), (ELEMENTS[k].link, u)
                checked += 1
    assert checked == 3 * 17 * 9


def test_clearance_to_the_fingertip_box_worked_by_hand(judge):
    """The left finger's rubber tip, a box: clearances of spheres near its face and corner.

    In the URDF: <box size="17.5e-3 15.2e-3 18.5e-3"/> at xyz (0, 7.58e-3, 45.25e-3), no
    rotation. A sphere of radius 1 cm 2 cm above its top face: 2 cm; off its corner by
    (3, 4, 12) mm: |(3, 4, 12)| - 5 mm = 13 - 5 = 8 mm for a radius of 5 mm.
    """
    centre_L = np.array([0.0, 7.58e-3, 45.25e-3])
    half = np.array([17.5e-3, 15.2e-3, 18.5e-3]) / 2
    face_L = centre_L + [0.0, 0.0, half[2] + 0.02 + 0.01]
    corner_L = centre_L + half + [3e-3, 4e-3, 12e-3]
    tip = 12  # panda_leftfinger's fourth <collision>
    assert judge.geom.geometryObjects[tip].name == 'panda_leftfinger_3'
    for q_arm in _configurations()[:2]:
        data = MODEL.createData()
        pin.framesForwardKinematics(MODEL, data, np.concatenate([q_arm, [0.0, 0.0]]))
        M = data.oMf[MODEL.getFrameId('panda_leftfinger')]
        centres = [M.act(face_L), M.act(corner_L)]
        got = judge.sphere_clearances(dict(zip(ARM, q_arm, strict=True)), centres, [0.01, 5e-3])
        assert got[tip, 0] == pytest.approx(0.02, abs=1e-9)
        assert got[tip, 1] == pytest.approx(0.008, abs=1e-9)


def test_plane_clearance_is_the_lowest_moving_vertex_read_from_the_files(judge):
    """Equal (both ways) to the lowest mesh vertex or box corner of the moving links.

    The points come from the STL files and the URDF's box sizes, placed by forward kinematics:
    not from the judge's coal objects. Against z = 0 and a tilted plane.
    """
    tilted = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    planes = [(np.array([0.0, 0.0, 1.0]), 0.0), (tilted, 0.1)]
    moving = [k for k, e in enumerate(ELEMENTS) if e.link != 'panda_link0']
    for q_arm in _configurations():
        angles = dict(zip(ARM, q_arm, strict=True))
        placed = _placed(q_arm)
        for normal, offset in planes:
            expected = min(float((placed[k] @ normal).min()) for k in moving) - offset
            got = judge.plane_clearance(angles, coal.Halfspace(normal, offset))
            assert got == pytest.approx(expected, abs=1e-9)


def test_a_link_through_the_plane_is_reported(judge):
    # Shoulder pitched fully forward, elbow straightened: the hand goes below the base plane.
    q = np.array([0.0, 1.76, 0.0, -0.07, 0.0, 1.0, 0.0])
    verdict = judge.judge(
        _run(np.tile(q, (3, 1))), [Sphere('far', np.array([-3.0, 0.0, 0.5]), np.zeros(3), 0.1)]
    )
    assert verdict.min_plane_clearance_m < 0.0
    assert any('plane' in line for line in verdict.problems())


def test_a_hand_folded_onto_the_base_is_a_self_collision(judge):
    # The elbow fully folded and the shoulder pitched back bring the hand onto links 0-2.
    q = np.array([0.0, -1.76, 0.0, -3.07, 0.0, 0.0, 0.0])
    assert judge.self_clearance(dict(zip(ARM, q, strict=True)))[1]
    assert not judge.self_clearance(dict(zip(ARM, READY, strict=True)))[1]


def test_velocity_and_torque_beyond_the_urdf_are_reported(judge):
    q = np.tile(READY, (3, 1))
    command = np.zeros_like(q)
    command[1, 6] = 2.61 * 1.5  # joint 7: 2.61 rad/s in the URDF
    fast = judge.judge(_run(q, command=command), [Sphere('far', np.array([3.0, 0, 0.5]), 0, 0.1)])
    assert fast.max_velocity_ratio == pytest.approx(1.5)
    tau = np.zeros_like(q)
    tau[:, 6] = 24.0  # joint 7: 12 N m in the URDF; held at rest it accelerates hard
    qdot = np.zeros_like(q)
    qdot[:, 6] = 2.6
    strong = judge.judge(
        _run(q, law='dynamic', command=tau, tau=tau, qdot=qdot),
        [Sphere('far', np.array([3.0, 0, 0.5]), 0, 0.1)],
    )
    assert strong.max_torque_ratio == pytest.approx(2.0)
    # 24 N m on the light wrist at 2.6 rad/s goes past 2.61 rad/s within 1 ms.
    assert strong.plant_velocity_clamps > 0


def _ticks_to(q0: np.ndarray, command: np.ndarray, dt: float = 1e-3) -> np.ndarray:
    """q_k = q_0 + dt * (command_0 + ... + command_{k-1}), summed by hand (revolute joints)."""
    steps = np.vstack([np.zeros((1, len(q0))), np.cumsum(command[:-1] * dt, axis=0)])
    return q0 + steps


def test_the_kinematic_commands_are_integrated_by_the_judge(judge):
    """A run whose plant says it stood still while its commands swung the arm into a sphere.

    Joint 1 commanded at 1 rad/s for 1 s: the judge's own integration turns the arm by
    1 rad, onto a sphere placed at the elbow of that pose; the reported trajectory (READY
    throughout) would have kept it clear. The gap is reported as a problem.
    """
    ticks, dt = 1001, 1e-3
    command = np.zeros((ticks, 7))
    command[:-1, 0] = 1.0
    turned = READY + [1.0, 0, 0, 0, 0, 0, 0]
    data = MODEL.createData()
    pin.forwardKinematics(MODEL, data, np.concatenate([turned, [0.0, 0.0]]))
    sphere = Sphere('there', data.oMi[MODEL.getJointId('panda_joint4')].translation, 0, 0.03)
    still = _run(np.tile(READY, (ticks, 1)), command=command)
    integrated = judge.integrated_angles(still)
    np.testing.assert_allclose(integrated, _ticks_to(READY, command, dt), rtol=0, atol=1e-12)
    assert integrated[-1, 0] == pytest.approx(1.0, abs=1e-12)
    verdict = judge.judge(still, [sphere])
    assert verdict.collided
    assert verdict.max_trajectory_gap_rad == pytest.approx(1.0, abs=1e-12)
    assert any('away from the commands' in line for line in verdict.problems())
    # The plant's trajectory is clear of that sphere: only the integration finds the contact.
    clear = judge.sphere_clearances(dict(zip(ARM, READY, strict=True)), [sphere.p0_W], [0.03])
    assert clear.min() > 0.0
    # Where the plant did move as commanded, nothing is reported of it.
    moved = _run(_ticks_to(READY, command, dt), command=command)
    agreed = judge.judge(moved, [Sphere('far', np.array([3.0, 0.0, 0.5]), np.zeros(3), 0.1)])
    assert agreed.max_trajectory_gap_rad <= TRAJECTORY_GAP_RAD and agreed.problems() == []


def test_a_continuous_joint_is_integrated_past_pi():
    """The Kinova's continuous joint 1 at 2 rad/s for 3 s: 6 rad, unwrapped, as summed."""
    kinova = Judge(KINOVA, KINOVA_SRDF, [example_robot_data_share()])
    names = tuple(n for n in read_urdf_limits(KINOVA))
    ticks = 3001
    command = np.zeros((ticks, len(names)))
    command[:-1, names.index('j2s6s200_joint_1')] = 2.0
    q0 = np.full(len(names), 3.0)  # within every joint's range
    expected = _ticks_to(q0, command)
    run = _run(np.tile(q0, (ticks, 1)), command=command, names=names)
    integrated = kinova.integrated_angles(run)
    np.testing.assert_allclose(integrated, expected, rtol=0, atol=1e-9)
    assert integrated[-1, names.index('j2s6s200_joint_1')] == pytest.approx(9.0, abs=1e-9)


def test_the_hull_vertices_are_mesh_vertices_read_from_the_files(judge):
    """Each object's hull points are among its STL vertices (or box corners), placed by FK.

    And they span the same extent: along any direction the farthest point is the file's.
    """
    rng = np.random.default_rng(5)
    directions = rng.normal(size=(6, 3))
    for q_arm in _configurations()[:2]:
        angles = dict(zip(ARM, q_arm, strict=True))
        for k, points in enumerate(_placed(q_arm)):
            hull = judge.hull_vertices_W(angles, k)
            gaps = np.min(np.linalg.norm(hull[:, None, :] - points[None, :, :], axis=2), axis=1)
            assert gaps.max() < 1e-6, ELEMENTS[k].link
            np.testing.assert_allclose(
                (hull @ directions.T).max(axis=0), (points @ directions.T).max(axis=0), atol=1e-6
            )


def test_a_box_hull_has_the_volume_of_the_urdf_size(judge):
    volumes = judge.hull_volumes_m3()
    for k, element in enumerate(ELEMENTS):
        if element.kind == 'box':
            assert volumes[k] == pytest.approx(float(np.prod(element.size)), rel=1e-12)


def test_without_a_plane_no_link_is_below_one():
    """plane_normal None: no plane check (a robot on a ceiling, a file without a plane)."""
    free = Judge(PANDA, None, [example_robot_data_share()], FINGERS, plane_normal=None)
    q = np.array([0.0, 1.76, 0.0, -0.1, 0.0, 1.0, 0.0])  # the hand below z = 0
    assert free.plane_clearance(dict(zip(ARM, q, strict=True))) == np.inf
    verdict = free.judge(
        _run(np.tile(q, (3, 1))), [Sphere('far', np.array([-3.0, 0.0, 0.5]), np.zeros(3), 0.1)]
    )
    assert not any('plane' in line for line in verdict.problems())
