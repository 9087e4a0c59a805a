"""Message conversions of the nodes (in process, no DDS): identities and rejections."""

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.model.description import NAMED_ROBOTS, RobotDescription
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.messages import conversions as conv
from collidability_ros.messages.telemetry import unpack
from collidability_ros.runtime.msgs import JointState, Marker, MarkerArray

KINEMATIC = Path(__file__).resolve().parents[2] / 'config' / 'paper_kinematic.yaml'
T_NS = 1_797_000_000_123_456_789  # a wall-clock stamp: ns resolution must survive


@pytest.fixture(scope='module')
def scenario():
    return load_scenario(KINEMATIC)


def test_time_round_trip_keeps_nanoseconds():
    assert conv.stamp_ns(conv.time_msg(T_NS)) == T_NS
    assert conv.stamp_ns(conv.time_msg(0)) == 0


def test_welded_joints_are_published_at_rest_and_read_back_ignored(scenario):
    order = conv.JointOrder(scenario.plant.robot.joint_names)
    q, v, tau = np.array([0.1, 0.2, 0.3, 0.4]), np.arange(4.0), np.full(4, 2.0)
    fixed = {'finger_joint1': 0.04, 'finger_joint2': 0.04}
    msg = conv.joint_state_msg(order, T_NS, q, v, tau, fixed)
    assert msg.name == [*order.names, *fixed]
    assert msg.position[4:] == [0.04, 0.04] and msg.velocity[4:] == msg.effort[4:] == [0.0, 0.0]
    _, q2, v2 = conv.parse_joint_state(order, msg, T_NS, 0.1)
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(v2, v)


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
    from collidability_ros.core.control.controller import RedundancyController

    cs = scenario.controller
    out = RedundancyController(cs.robot, cs.controller).step(
        0.0, scenario.plant.q0, scenario.plant.v0, scenario.tracker.scripted
    )
    msg = conv.telemetry_msg(out, 12.5, len(cs.robot.ellipsoids))
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    decoded = unpack(dims, list(msg.data))
    assert decoded.scalars['controller_step_us'] == 12.5
    np.testing.assert_array_equal(decoded.pair_region, out.measure.pairs.region)


# Joint arrays whose names arrive in model order take a fast path; bad ones must still raise
# the general path's InputError (field, value and problem).

NAN, INF = float('nan'), float('inf')
NAMES4 = ('joint1', 'joint2', 'joint3', 'joint4')
NAMES7 = tuple(f'panda_joint{i}' for i in range(1, 8))


def _raised(fn, *args, **kwargs) -> InputError:
    with pytest.raises(InputError) as info:
        fn(*args, **kwargs)
    return info.value


def _outcome(fn, *args):
    """``('ok', arrays as lists)`` or ``('error', field, problem, repr of the value)``."""
    try:
        out = fn(*args)
    except InputError as err:
        return 'error', err.field, err.problem, repr(err.value)
    return 'ok', {k: (x.dtype, x.shape, x.tolist()) for k, x in out.items()}


@pytest.mark.parametrize(
    ('change', 'field', 'value', 'problem'),
    [
        ({'position': [0.0, INF, 0.0, 0.0]}, 'position', [0.0, INF, 0.0, 0.0], 'NaN or Inf'),
        ({'velocity': [0.0, 0.0, 0.0, -INF]}, 'velocity', [0.0, 0.0, 0.0, -INF], 'NaN or Inf'),
        ({'position': [0.0] * 3}, 'position', 3, 'expected 4 values, one per name'),
        ({'velocity': [0.0] * 5}, 'velocity', 5, 'expected 4 values, one per name'),
        ({'velocity': []}, 'velocity', 0, 'expected 4 values, one per name'),
    ],
)
def test_joint_state_in_model_order_rejects_bad_arrays(change, field, value, problem):
    order = conv.JointOrder(NAMES4)
    msg = conv.joint_state_msg(order, T_NS, np.zeros(4), np.zeros(4), np.zeros(4))
    for key, values in change.items():
        setattr(msg, key, values)
    err = _raised(conv.parse_joint_state, order, msg, None, 0.1)
    assert (err.field, err.value, err.problem) == (f'joint_states.{field}', value, problem)


def test_joint_state_in_model_order_rejects_nan():
    order = conv.JointOrder(NAMES4)
    msg = conv.joint_state_msg(order, T_NS, np.zeros(4), np.zeros(4), np.zeros(4))
    msg.position = [0.0, 0.0, NAN, 0.0]
    err = _raised(conv.parse_joint_state, order, msg, None, 0.1)
    assert (err.field, err.problem) == ('joint_states.position', 'NaN or Inf')
    assert np.isnan(err.value[2]) and err.value[:2] == [0.0, 0.0]


@pytest.mark.parametrize(('mode', 'field'), [('velocity', 'velocity'), ('effort', 'effort')])
def test_command_in_model_order_rejects_bad_arrays(mode, field):
    order = conv.JointOrder(NAMES4)
    law = 'kinematic' if mode == 'velocity' else 'dynamic'
    msg = conv.command_msg(order, T_NS, np.ones(4), law)
    t_ns, command = conv.parse_command(order, msg, mode)
    assert t_ns == T_NS and command.tolist() == [1.0] * 4
    setattr(msg, field, [1.0, NAN, 1.0, 1.0])
    err = _raised(conv.parse_command, order, msg, mode)
    assert (err.field, err.problem) == (f'joint_command.{field}', 'NaN or Inf')
    setattr(msg, field, [1.0] * 3)
    err = _raised(conv.parse_command, order, msg, mode)
    assert (err.field, err.value) == (f'joint_command.{field}', 3)
    assert err.problem == 'expected 4 values, one per name'


def test_arrays_and_names_are_not_shared_with_messages():
    order = conv.JointOrder(NAMES4)
    q = np.array([0.1, 0.2, 0.3, 0.4])
    position = order.reorder('joint_states', list(NAMES4), {'position': q})['position']
    position[0] = 9.0
    assert q[0] == 0.1
    first, second = (conv.joint_state_msg(order, T_NS, q, q, q) for _ in range(2))
    first.name.append('gripper')
    assert second.name == list(NAMES4) and order.names == NAMES4
    assert conv.command_msg(order, T_NS, q, 'kinematic').name == list(NAMES4)


_any_float = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([NAN, INF, -INF])


@settings(max_examples=300)
@given(names=st.sampled_from([NAMES4, NAMES7]), data=st.data())
def test_model_order_fast_path_matches_the_general_path(names, data):
    order = conv.JointOrder(names)
    arrays = {}
    for field in ('position', 'velocity'):
        # Often the right length, so that the finiteness check is reached.
        k = data.draw(st.just(len(names)) | st.integers(0, 8))
        arrays[field] = data.draw(st.lists(_any_float, min_size=k, max_size=k))
    fast = _outcome(order.reorder, 'joint_states', list(names), arrays)
    assert fast == _outcome(order._reorder_checked, 'joint_states', list(names), arrays)


@settings(max_examples=200)
@given(
    names=st.sampled_from([NAMES4, NAMES7]),
    data=st.data(),
)
def test_reordered_names_give_the_arrays_of_model_order(names, data):
    order = conv.JointOrder(names)
    n = len(names)
    finite = st.floats(allow_nan=False, allow_infinity=False)
    q = np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))
    v = np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))
    perm = data.draw(st.permutations(range(n)))
    msg = JointState(name=[names[i] for i in perm], position=q[perm].tolist())
    msg.velocity = v[perm].tolist()
    msg.header.stamp = conv.time_msg(T_NS)
    in_order = conv.joint_state_msg(order, T_NS, q, v, np.zeros(n))
    for parsed in (
        conv.parse_joint_state(order, msg, T_NS, 0.1),
        conv.parse_joint_state(order, in_order, T_NS, 0.1),
    ):
        assert parsed[0] == T_NS
        np.testing.assert_array_equal(parsed[1], q)
        np.testing.assert_array_equal(parsed[2], v)


# Obstacle markers are checked with plain floats; the errors and tolerances are those of the
# numpy checks they replace (np.isfinite, np.allclose).


def _markers(scenario) -> MarkerArray:
    """SPHERE 0 (centre (2.6, -0.5, 0.2), diameter 0.5), ARROW 0, SPHERE 1, ARROW 1."""
    return conv.spheres_to_markers(scenario.tracker.scripted, T_NS, 'world')


def _scale(i, *xyz):
    def change(msg):
        s = msg.markers[i].scale
        s.x, s.y, s.z = xyz

    return change


def _position(i, *xyz):
    def change(msg):
        p = msg.markers[i].pose.position
        p.x, p.y, p.z = xyz

    return change


def _arrow_point(i, k, *xyz):
    def change(msg):
        p = msg.markers[i].points[k]
        p.x, p.y, p.z = xyz

    return change


def _drop(i):
    def change(msg):
        del msg.markers[i]

    return change


def _one_point(msg):
    msg.markers[1].points = msg.markers[1].points[:1]


SPHERE0 = 'obstacles[obstacles/0]'
ARROW0 = 'obstacles[obstacle_velocities/0]'
CENTRE0 = [2.6, -0.5, 0.2]
MARKER_CASES = {
    'inf_scale': (
        _scale(0, 0.5, INF, 0.5),
        f'{SPHERE0}.pose/scale',
        (CENTRE0, [0.5, INF, 0.5]),
        'NaN/Inf',
    ),
    'inf_centre': (
        _position(2, 0.1, -INF, 0.2),
        'obstacles[obstacles/1].pose/scale',
        ([0.1, -INF, 0.2], [0.5, 0.5, 0.5]),
        'NaN/Inf',
    ),
    'unequal_scale': (
        _scale(0, 0.5, 0.5, 0.5 * (1 + 3e-9)),
        f'{SPHERE0}.scale',
        [0.5, 0.5, 0.5 * (1 + 3e-9)],
        'expected equal diameters > 0',
    ),
    'zero_scale': (_scale(0, 0.0, 0.0, 0.0), f'{SPHERE0}.scale', [0.0] * 3, 'expected equal'),
    'negative_scale': (_scale(0, -0.5, -0.5, -0.5), f'{SPHERE0}.scale', [-0.5] * 3, 'expected'),
    'no_arrow': (_drop(1), SPHERE0, 0, "no ARROW marker (ns 'obstacle_velocities') with this id"),
    'one_point': (_one_point, f'{ARROW0}.points', 1, 'expected 2 points'),
    'inf_arrow_end': (
        _arrow_point(1, 1, 2.0, -0.5, INF),
        f'{ARROW0}.points',
        [2.0, -0.5, INF],
        'NaN/Inf',
    ),
    # The value is the end point even when the start is the bad one.
    'inf_arrow_start': (
        _arrow_point(1, 0, INF, -0.5, 0.2),
        f'{ARROW0}.points',
        [2.0, -0.5, 0.2],
        'NaN/Inf',
    ),
    'arrow_off_centre': (
        _arrow_point(1, 0, 2.6, -0.5, 0.2 + 2e-9),
        f'{ARROW0}.points[0]',
        [2.6, -0.5, 0.2 + 2e-9],
        f'arrow does not start at the sphere centre {CENTRE0}',
    ),
}


@pytest.mark.parametrize('case', MARKER_CASES)
def test_bad_obstacle_markers_name_field_value_and_problem(scenario, case):
    change, field, value, problem = MARKER_CASES[case]
    msg = _markers(scenario)
    change(msg)
    err = _raised(conv.markers_to_spheres, msg, T_NS, 0.1)
    assert (err.field, err.value) == (field, value)
    assert err.problem.startswith(problem), err.problem


def test_nan_in_obstacle_markers_is_rejected(scenario):
    for change, field in [
        (_scale(0, NAN, 0.5, 0.5), f'{SPHERE0}.pose/scale'),
        (_position(0, 2.6, NAN, 0.2), f'{SPHERE0}.pose/scale'),
        (_arrow_point(1, 1, NAN, -0.5, 0.2), f'{ARROW0}.points'),
        (_arrow_point(1, 0, 2.6, -0.5, NAN), f'{ARROW0}.points'),
    ]:
        msg = _markers(scenario)
        change(msg)
        err = _raised(conv.markers_to_spheres, msg, T_NS, 0.1)
        assert (err.field, err.problem) == (field, 'NaN/Inf')


def test_detections_ignore_arrows(scenario):
    msg = _markers(scenario)
    _arrow_point(1, 0, NAN, NAN, NAN)(msg)
    _, back = conv.markers_to_spheres(msg, T_NS, 0.1, require_velocity=False)
    np.testing.assert_array_equal(back.p_WO, scenario.tracker.scripted.p_WO)
    np.testing.assert_array_equal(back.v_WO, np.zeros((2, 3)))
    assert not np.signbit(back.v_WO).any()


_near_tolerance = st.sampled_from([1e-9, -1e-9, 0.0]) | st.floats(-3e-9, 3e-9)


@settings(max_examples=300)
@given(
    # 1e9: a diameter whose tolerance and d + tolerance are exact, to hit the boundary itself.
    d=st.floats(1e-6, 1e3) | st.just(1e9),
    rel=st.tuples(_near_tolerance, _near_tolerance),
)
def test_diameter_tolerance_is_that_of_np_allclose(scenario, d, rel):
    scale = [d, d + rel[0] * d, d + rel[1] * d]
    msg = _markers(scenario)
    _scale(0, *scale)(msg)
    accepted = np.allclose(np.array(scale), np.array(scale)[0], rtol=1e-9, atol=0.0)
    if accepted:
        _, back = conv.markers_to_spheres(msg, T_NS, 0.1)
        assert back.radius[0] == 0.5 * d
    else:
        assert _raised(conv.markers_to_spheres, msg, T_NS, 0.1).field == f'{SPHERE0}.scale'


@settings(max_examples=300)
@given(
    centre=st.tuples(*[st.floats(-10.0, 10.0)] * 3),
    offset=st.tuples(*[_near_tolerance] * 3),
    velocity=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
    age_ns=st.integers(0, 10**9),
)
def test_arrow_start_tolerance_and_propagation_are_those_of_numpy(
    scenario, centre, offset, velocity, age_ns
):
    start = [c + o for c, o in zip(centre, offset, strict=True)]
    end = [s + u for s, u in zip(start, velocity, strict=True)]
    msg = _markers(scenario)
    _position(0, *centre)(msg)
    _arrow_point(1, 0, *start)(msg)
    _arrow_point(1, 1, *end)(msg)
    msg.markers[0].header.stamp = conv.time_msg(T_NS - age_ns)
    c, a, b = np.array(centre), np.array(start), np.array(end)
    if np.allclose(a, c, rtol=0.0, atol=1e-9):
        t_ns, back = conv.markers_to_spheres(msg, T_NS, 0.1)
        assert t_ns == T_NS
        np.testing.assert_array_equal(back.v_WO[0], b - a)
        np.testing.assert_array_equal(back.p_WO[0], c + age_ns * 1e-9 * (b - a))
    else:
        err = _raised(conv.markers_to_spheres, msg, T_NS, 0.1)
        assert (err.field, err.value) == (f'{ARROW0}.points[0]', start)


# --- joint_states of real robots (issue 8): extra joints, missing joints, continuous joints ----


@settings(max_examples=150, deadline=None)
@given(names=st.sampled_from([NAMES4, NAMES7]), data=st.data())
def test_extra_joints_of_a_real_robot_are_ignored_in_any_order(names, data):
    order = conv.JointOrder(names)
    n = len(names)
    extras = data.draw(
        st.lists(st.sampled_from(['finger_1', 'finger_2', 'left_arm_1', 'head_pan']), unique=True)
    )
    finite = st.floats(-10.0, 10.0, allow_nan=False)
    all_names = list(names) + extras
    position = data.draw(st.lists(finite, min_size=len(all_names), max_size=len(all_names)))
    velocity = data.draw(st.lists(finite, min_size=len(all_names), max_size=len(all_names)))
    perm = data.draw(st.permutations(range(len(all_names))))
    msg = JointState(
        name=[all_names[i] for i in perm],
        position=[position[i] for i in perm],
        velocity=[velocity[i] for i in perm],
    )
    msg.header.stamp = conv.time_msg(T_NS)
    _, q, v = conv.parse_joint_state(order, msg, T_NS, 0.1)
    assert q.tolist() == position[:n] and v.tolist() == velocity[:n]


def test_missing_joints_are_named_in_one_line():
    order = conv.JointOrder(NAMES4)
    msg = JointState(name=['finger', NAMES4[2], NAMES4[0]], position=[0.0] * 3)
    msg.velocity = [0.0] * 3
    err = _raised(conv.parse_joint_state, order, msg, None, 0.1)
    assert err.field == 'joint_states.name'
    assert f'missing joints {[NAMES4[1], NAMES4[3]]}' in err.problem and '\n' not in str(err)


def test_commands_still_reject_unknown_joints():
    order = conv.JointOrder(NAMES4)
    msg = JointState(name=[*NAMES4, 'finger'], velocity=[0.0] * 5)
    with pytest.raises(InputError, match='unknown joint names'):
        conv.parse_command(order, msg, 'velocity')


def test_continuous_joints_carry_one_angle_per_name():
    model = RobotDescription.load(NAMED_ROBOTS['kinova'].urdf_path()).build_model()
    names = tuple(model.names[1:])
    order = conv.JointOrder(names, model)
    angles = np.array([2.5, 1.0, 2.0, -3.0, 1.5, 0.25])
    q = pin.integrate(model, pin.neutral(model), angles)  # continuous ones: (cos, sin)
    assert q.shape == (9,)
    msg = conv.joint_state_msg(order, T_NS, q, np.ones(6), np.zeros(6))
    assert len(msg.name) == len(msg.position) == 6
    np.testing.assert_allclose(msg.position, angles, atol=1e-12)
    _, q_back, _ = conv.parse_joint_state(order, msg, T_NS, 0.1)
    np.testing.assert_allclose(pin.difference(model, q, q_back), 0.0, atol=1e-12)
