"""Message conversions of the nodes (in process, no DDS): identities and rejections."""

import numpy as np
import pinocchio as pin
import pytest
from system_helpers import KINEMATIC

from collidability_ros.core.config import load_scenario
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.obstacles import SphereObstacles
from collidability_ros.core.params import CONTROLLER
from collidability_ros.nodes import conversions as conv
from collidability_ros.nodes.parameters import descriptor
from collidability_ros.runtime.msgs import JointState, Marker, MarkerArray
from collidability_ros.telemetry import unpack

T_NS = 1_797_000_000_123_456_789  # a wall-clock stamp: ns resolution must survive


@pytest.fixture(scope='module')
def scenario():
    return load_scenario(KINEMATIC)


def test_time_round_trip_keeps_nanoseconds():
    assert conv.stamp_ns(conv.time_msg(T_NS)) == T_NS
    assert conv.stamp_ns(conv.time_msg(0)) == 0


def test_joint_state_is_reordered_by_name(scenario):
    order = conv.JointOrder(scenario.plant.robot.joint_names)
    q, v = np.array([0.1, 0.2, 0.3, 0.4]), np.array([-1.0, -2.0, -3.0, -4.0])
    msg = conv.joint_state_msg(order, T_NS, q, v, np.zeros(4))
    perm = [2, 0, 3, 1]
    shuffled = JointState(
        name=[msg.name[i] for i in perm],
        position=[msg.position[i] for i in perm],
        velocity=[msg.velocity[i] for i in perm],
    )
    shuffled.header.stamp = msg.header.stamp
    t_ns, q2, v2 = conv.parse_joint_state(order, shuffled, T_NS, 0.1)
    assert t_ns == T_NS
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(v2, v)
    with pytest.raises(InputError, match='missing joints'):
        conv.parse_joint_state(order, JointState(name=['joint1'], position=[0.0]), None, 0.1)
    with pytest.raises(InputError, match='duplicate'):
        conv.parse_joint_state(order, JointState(name=['joint1'] * 4), None, 0.1)


def test_obstacle_markers_round_trip(scenario):
    spheres = scenario.tracker.scripted
    t_ns, back = conv.markers_to_spheres(
        conv.spheres_to_markers(spheres, T_NS, 'world'), T_NS, 0.1
    )
    assert t_ns == T_NS and back.names == spheres.names
    np.testing.assert_array_equal(back.p_WO, spheres.p_WO)
    np.testing.assert_allclose(back.v_WO, spheres.v_WO, rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(back.radius, spheres.radius)


def test_no_obstacles_is_a_stamped_deleteall(scenario):
    msg = conv.spheres_to_markers(SphereObstacles.empty(), T_NS, 'world')
    assert [m.action for m in msg.markers] == [Marker.DELETEALL]
    t_ns, back = conv.markers_to_spheres(msg, T_NS, 0.1)
    assert t_ns == T_NS and back.count == 0


def test_spheres_at_different_stamps_are_brought_to_the_newest(scenario):
    spheres = scenario.tracker.scripted
    msg = conv.spheres_to_markers(spheres, T_NS, 'world')
    msg.markers[0].header.stamp = conv.time_msg(T_NS - 100_000_000)  # 0.1 s older sphere
    _, back = conv.markers_to_spheres(msg, T_NS, 0.1)
    np.testing.assert_allclose(back.p_WO[0], spheres.p_WO[0] + 0.1 * spheres.v_WO[0], atol=1e-12)


def test_wrong_frame_is_rejected(scenario):
    msg = conv.spheres_to_markers(scenario.tracker.scripted, T_NS, 'camera')
    with pytest.raises(InputError, match="expected 'world'"):
        conv.markers_to_spheres(msg, T_NS, 0.1)
    with pytest.raises(InputError, match='no SPHERE'):
        conv.markers_to_spheres(MarkerArray(markers=[Marker(type=Marker.ARROW)]), T_NS, 0.1)


def test_link_markers_are_oriented_and_scaled_ellipsoids(scenario):
    robot = scenario.plant.robot
    kin = robot.ellipsoid_kinematics(robot.create_data(), scenario.plant.q0)
    msg = conv.ellipsoid_markers(kin, T_NS, [e.name for e in robot.ellipsoids])
    assert len(msg.markers) == len(robot.ellipsoids)
    for i, m in enumerate(msg.markers):
        assert m.type == Marker.SPHERE and m.header.frame_id == 'world'
        assert (m.scale.x, m.scale.y, m.scale.z) == (2 * kin.a[i], 2 * kin.b[i], 2 * kin.b[i])
        o = m.pose.orientation
        R = pin.Quaternion(o.w, o.x, o.y, o.z).toRotationMatrix()
        np.testing.assert_allclose(R, kin.R_WE[i], atol=1e-12)  # marker x = long axis
        p = m.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], kin.p_WC[i], atol=0.0)


def test_telemetry_message_decodes_with_the_shared_layout(scenario):
    from collidability_ros.core.controller import RedundancyController

    cs = scenario.controller
    out = RedundancyController(cs.robot, cs.controller).step(
        0.0, scenario.plant.q0, scenario.plant.v0, scenario.tracker.scripted
    )
    msg = conv.telemetry_msg(out, 12.5, len(cs.robot.ellipsoids))
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    decoded = unpack(dims, list(msg.data))
    assert decoded.scalars['controller_step_us'] == 12.5
    np.testing.assert_array_equal(decoded.pair_region, out.measure.pairs.region)


def test_descriptors_carry_ranges_and_constraints():
    spec = CONTROLLER.spec('collidability.phi_max_rad')
    desc = descriptor(spec)
    assert desc.read_only and desc.description == spec.description
    rng = desc.floating_point_range[0]
    assert (rng.from_value, rng.to_value) == (0.0, 1.5707)
    assert desc.additional_constraints == spec.allowed()
    assert 'one of' in descriptor(CONTROLLER.spec('law')).additional_constraints
