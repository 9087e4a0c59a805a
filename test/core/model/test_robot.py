"""Robot model: ellipsoid kinematics, fitting helpers, limits, reduced models, errors."""

import functools
from pathlib import Path
import xml.etree.ElementTree as ET

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError, ModelError
from collidability_ros.core.model.description import NAMED_ROBOTS, RobotDescription
from collidability_ros.core.model.robot import (
    LimitOverride,
    LinkEllipsoid,
    RobotModel,
    fit_ellipsoid_between_joints,
    fit_ellipsoids_from_collision,
    paper_arm_urdf_path,
)

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)


def test_paper_arm_matches_the_paper():
    model = ROBOT.model
    assert model.nq == 4
    for j in range(1, 5):
        inertia = model.inertias[j]
        assert inertia.mass == pytest.approx(10.0)
        assert inertia.inertia[1, 1] == pytest.approx(5 / 6) and inertia.inertia[
            2, 2
        ] == pytest.approx(5 / 6)
    data = ROBOT.create_data()
    pin.framesForwardKinematics(model, data, np.zeros(4))
    assert np.allclose(data.oMf[ROBOT.ee_frame_id].translation, [4.0, 0.0, 0.0])


def test_ellipsoid_centre_jacobian_matches_finite_differences():
    q = np.random.default_rng(7).uniform(-np.pi, np.pi, ROBOT.nq)
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    step = 1e-7
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = step
        plus = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), pin.integrate(ROBOT.model, q, dq))
        assert np.allclose((plus.p_WC - kin.p_WC) / step, kin.J_lin[:, :, k], atol=1e-5)


def _pinocchio_frames(robot, q):
    """Placements and LOCAL_WORLD_ALIGNED Jacobians of the ellipsoid frames, by Pinocchio."""
    model, data = robot.model, robot.create_data()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    placements = [data.oMf[f] for f in robot.ellipsoid_frame_ids]
    jacobians = [
        pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
        for f in robot.ellipsoid_frame_ids
    ]
    return placements, np.array(jacobians)


@pytest.mark.parametrize('arm', ['paper', 'panda', 'kinova'])
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_ellipsoid_kinematics_are_pinocchios_frame_jacobians(arm, seed):
    # The Jacobians come from data.J in a compiled call; Pinocchio's own per-frame call is the
    # reference, on a serial arm, a reduced model and one with continuous joints (nq != nv).
    robot = _arm(arm)
    lower = np.maximum(robot.limits.lower_rad, -np.pi)
    upper = np.minimum(robot.limits.upper_rad, np.pi)
    q = robot.configuration(np.random.default_rng(seed).uniform(lower, upper))
    kin = robot.ellipsoid_kinematics(robot.create_data(), q)
    placements, J = _pinocchio_frames(robot, q)
    np.testing.assert_array_equal(kin.p_WC, [m.translation for m in placements])
    np.testing.assert_array_equal(kin.R_WE, [m.rotation for m in placements])
    np.testing.assert_allclose(kin.J_lin, J[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(kin.J_ang, J[:, 3:])


def test_fit_between_joints_contains_the_link_segment():
    for ell in fit_ellipsoid_between_joints(ROBOT.model, radius_m=0.05):
        # Both ends of the 1 m segment, 5 cm off axis, lie inside: (h/a)^2 + (r/b)^2 <= 1.
        assert (0.5 / ell.a) ** 2 + (0.05 / ell.b) ** 2 <= 1.0 + 1e-12
        assert np.allclose(ell.p_LC, [0.5, 0.0, 0.0]) and np.allclose(ell.axis_L, [1, 0, 0])


def test_fit_from_collision_contains_the_cylinders():
    ells = fit_ellipsoids_from_collision(paper_arm_urdf_path())
    assert len(ells) == 4
    for ell in ells:
        assert abs(ell.axis_L[0]) == pytest.approx(1.0, abs=1e-9)
        assert (0.5 / ell.a) ** 2 + (0.05 / ell.b) ** 2 <= 1.0 + 1e-9


def test_errors_name_the_problem():
    with pytest.raises(ModelError, match='unknown end-effector frame'):
        RobotModel.from_urdf(paper_arm_urdf_path(), 'nose', None)
    with pytest.raises(ModelError, match='not found'):
        RobotModel.from_urdf('/no/such/robot.urdf', 'ee', None)
    with pytest.raises(ModelError, match='semi-axes'):
        LinkEllipsoid('l', 'link1', [0, 0, 0], [1, 0, 0], 0.0, 0.1)
    bad = (LinkEllipsoid('l', 'no_such_link', [0, 0, 0], [1, 0, 0], 0.5, 0.1),)
    with pytest.raises(ModelError, match='unknown frame'):
        RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', bad)


# --- Real robots: limits from the URDF, reduced models, mimic joints (issue 8) -----------------

PANDA = NAMED_ROBOTS['panda']
FINGERS = {'panda_finger_joint1': 0.02}


def urdf_limits(path: Path) -> dict[str, dict[str, float]]:
    """``<limit>`` attributes per joint, read with ElementTree (not through Pinocchio)."""
    out = {}
    for joint in ET.parse(path).getroot().iter('joint'):
        limit = joint.find('limit')
        if limit is not None and joint.get('type') in ('revolute', 'prismatic', 'continuous'):
            out[joint.get('name')] = {k: float(v) for k, v in limit.attrib.items()}
    return out


def panda(**kw) -> RobotModel:
    return RobotModel.from_description(
        RobotDescription.load(PANDA.urdf_path()), 'panda_hand_tcp', None, **kw
    )


@functools.cache
def _arm(name: str) -> RobotModel:
    if name == 'paper':
        return ROBOT
    if name == 'panda':
        return panda(locked_joints=FINGERS)
    return RobotModel.from_urdf(NAMED_ROBOTS['kinova'].urdf_path(), 'j2s6s200_end_effector', None)


def test_limits_are_the_urdfs():
    robot = panda(locked_joints=FINGERS)
    expected = urdf_limits(PANDA.urdf_path())
    assert robot.joint_names == tuple(f'panda_joint{i}' for i in range(1, 8))
    for k, name in enumerate(robot.joint_names):
        assert robot.limits.lower_rad[k] == expected[name]['lower']
        assert robot.limits.upper_rad[k] == expected[name]['upper']
        assert robot.limits.velocity_rad_s[k] == expected[name]['velocity']
        assert robot.limits.effort_nm[k] == expected[name]['effort']
    # The wrist allows 12 N m (issue 8 item 2: not a silent 300 N m).
    assert robot.limits.effort_nm[4:].tolist() == [12.0, 12.0, 12.0]


def test_paper_arm_urdf_carries_the_paper_limits():
    limits = ROBOT.limits
    assert limits.velocity_rad_s.tolist() == [3.0] * 4  # (paper)
    assert limits.effort_nm.tolist() == [300.0] * 4  # (paper)


def test_continuous_joints_have_no_position_limit():
    robot = RobotModel.from_urdf(NAMED_ROBOTS['kinova'].urdf_path(), 'j2s6s200_end_effector', None)
    free = np.isinf(robot.limits.lower_rad) & np.isinf(robot.limits.upper_rad)
    assert np.flatnonzero(free).tolist() == [0, 3, 5]
    assert robot.limits.lower_rad[1] == pytest.approx(0.820304748437)


def test_overrides_replace_the_urdf_limits_one_or_per_joint():
    overrides = {
        'velocity_rad_s': LimitOverride('p.velocity', (1.5,)),
        'effort_nm': LimitOverride('p.effort', tuple(float(k + 1) for k in range(7))),
        'upper_rad': LimitOverride('p.upper', (1.0,)),
        'lower_rad': LimitOverride('p.lower', None),  # None keeps the URDF's
    }
    robot = panda(locked_joints=FINGERS, limit_overrides=overrides)
    assert robot.limits.velocity_rad_s.tolist() == [1.5] * 7
    assert robot.limits.effort_nm.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert robot.limits.upper_rad.tolist() == [1.0] * 7
    assert robot.limits.lower_rad[0] == -2.8973
    with pytest.raises(ConfigError, match="'p.velocity'.*one value or 7"):
        bad = {'velocity_rad_s': LimitOverride('p.velocity', (1.0, 2.0))}
        panda(locked_joints=FINGERS, limit_overrides=bad)


NO_LIMIT = """<robot name="t">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="elbow" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="2" effort="5"/></joint>
  <joint name="ee_joint" type="fixed"><parent link="l2"/><child link="tip"/>
    <origin xyz="1 0 0"/></joint>
</robot>
"""


def test_a_joint_without_limits_is_an_error_naming_it(tmp_path):
    path = tmp_path / 'nolimit.urdf'
    path.write_text(NO_LIMIT)
    overrides = {'velocity_rad_s': LimitOverride('node.velocity_limit_rad_s')}
    with pytest.raises(ConfigError) as err:
        RobotModel.from_urdf(path, 'tip', None)
    message = str(err.value)
    assert "['spin']" in message and 'velocity limit' in message and '\n' not in message
    given = {
        'velocity_rad_s': LimitOverride('node.velocity_limit_rad_s', (1.0,)),
        'effort_nm': LimitOverride('node.torque_limit_nm', (3.0, 4.0)),
    }
    description = RobotDescription.load(path)
    with pytest.raises(ConfigError, match="'node.velocity_limit_rad_s'.*'spin'"):
        RobotModel.from_description(description, 'tip', None, limit_overrides=overrides)
    robot = RobotModel.from_description(description, 'tip', None, limit_overrides=given)
    assert robot.limits.velocity_rad_s.tolist() == [1.0, 1.0]
    assert robot.limits.effort_nm.tolist() == [3.0, 4.0]


def test_a_mimic_joint_follows_its_locked_leader_and_is_never_free():
    robot = panda(locked_joints=FINGERS)
    assert dict(robot.locked_joints) == {'panda_finger_joint1': 0.02, 'panda_finger_joint2': 0.02}
    assert robot.nv == 7
    with pytest.raises(ModelError, match="mimic joint 'panda_finger_joint2' follows"):
        panda()
    with pytest.raises(ModelError, match="unknown locked joints \\['nose'\\]"):
        panda(locked_joints={'nose': 0.0, **FINGERS})
    with pytest.raises(ModelError, match='outside its URDF limits'):
        panda(locked_joints={'panda_finger_joint1': 0.37})


def full_placements(x_full: np.ndarray) -> tuple[pin.Model, pin.Data]:
    full = RobotDescription.load(PANDA.urdf_path()).build_model()
    data = full.createData()
    pin.framesForwardKinematics(full, data, x_full)
    return full, data


@settings(max_examples=20, deadline=None)
@given(x=arrays(float, 6, elements=st.floats(-1.5, 1.5, allow_nan=False)))
def test_reduced_model_places_frames_as_the_full_model_with_the_locked_values(x):
    locked = {'panda_joint3': 0.5, **FINGERS}
    robot = panda(locked_joints=locked)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(x))
    x_full = np.concatenate([x[:2], [0.5], x[2:], [0.02, 0.02]])
    full, data_full = full_placements(x_full)
    for name in ('panda_hand_tcp', 'panda_leftfinger', 'panda_rightfinger', 'panda_link7'):
        placed = data.oMf[robot.model.getFrameId(name)]
        assert np.allclose(placed.homogeneous, data_full.oMf[full.getFrameId(name)].homogeneous)


def test_collision_geometry_is_attached_to_the_reduced_model():
    robot = panda(locked_joints=FINGERS)
    geometry = robot.collision_geometry()
    full = RobotDescription.load(PANDA.urdf_path())
    assert len(geometry.geometryObjects) == len(
        full.build_geometry(full.build_model()).geometryObjects
    )
    x = np.linspace(-0.5, 0.5, 7)
    data, gdata = robot.create_data(), pin.GeometryData(geometry)
    pin.forwardKinematics(robot.model, data, x)
    pin.updateGeometryPlacements(robot.model, data, geometry, gdata)
    full_model, data_full = full_placements(np.concatenate([x, [0.02, 0.02]]))
    full_geometry = full.build_geometry(full_model)
    gdata_full = pin.GeometryData(full_geometry)
    pin.updateGeometryPlacements(full_model, data_full, full_geometry, gdata_full)
    for k in range(len(geometry.geometryObjects)):
        assert np.allclose(gdata.oMg[k].homogeneous, gdata_full.oMg[k].homogeneous)
