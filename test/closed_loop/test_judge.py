"""The judge of test/closed_loop can fail: it sees collisions, limits, the plane and clamps.

Expected values come from the URDF text (its <limit> tags) and from geometry computed here
another way (mesh vertices), never from the code under test.
"""

from __future__ import annotations

from types import SimpleNamespace

from judge import Judge, Sphere, example_robot_data_share, read_urdf_limits
import numpy as np
import pinocchio as pin
import pytest

ROBOTS = example_robot_data_share() / 'example-robot-data' / 'robots'
PANDA = ROBOTS / 'panda_description' / 'urdf' / 'panda.urdf'
PANDA_SRDF = ROBOTS / 'panda_description' / 'srdf' / 'panda.srdf'
KINOVA = ROBOTS / 'kinova_description' / 'robots' / 'kinova.urdf'
FINGERS = {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0}
ARM = tuple(f'panda_joint{i}' for i in range(1, 8))
READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope='module')
def judge() -> Judge:
    return Judge(PANDA, PANDA_SRDF, [example_robot_data_share()], FINGERS)


def _run(q: np.ndarray, law: str = 'kinematic', **arrays) -> SimpleNamespace:
    """A stand-in for a RunResult: only the fields the judge reads."""
    q = np.atleast_2d(q)
    ticks = len(q)
    info = SimpleNamespace(joint_names=ARM, law=law, control_period_s=1e-3)
    zeros = np.zeros_like(q)
    fields = {'command': zeros, 'qdot': zeros, 'tau': zeros, **arrays}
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


def test_plane_clearance_is_the_lowest_moving_mesh_vertex(judge):
    """Against the vertices of every moving mesh placed by Pinocchio, without coal."""
    rng = np.random.default_rng(1)
    lower = np.array([read_urdf_limits(PANDA)[n].lower for n in ARM])
    upper = np.array([read_urdf_limits(PANDA)[n].upper for n in ARM])
    for _ in range(5):
        q = rng.uniform(lower, upper)
        angles = dict(zip(ARM, q, strict=True))
        expected = np.inf
        judge._place(angles)
        for k, obj in enumerate(judge.geom.geometryObjects):
            if obj.parentJoint == 0 or not hasattr(obj.geometry, 'vertices'):
                continue
            M = judge.geom_data.oMg[k]
            z = obj.geometry.vertices() @ M.rotation[2] + M.translation[2]
            expected = min(expected, float(z.min()))
        # The finger boxes are not meshes: they can only lower the judge's value.
        assert judge.plane_clearance(angles) <= expected + 1e-9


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
