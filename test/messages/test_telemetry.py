"""Telemetry layout: pack/unpack round trip and layout errors."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.laws.safety import SafetyConfig
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.messages import conversions as conv
from collidability_ros.messages import telemetry
from collidability_ros.recording.schemas import jazzy_typestore
from collidability_ros.recording.wire import telemetry_from_msg
from collidability_ros.runtime import serialize_message

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def test_round_trip_of_a_real_controller_output():
    scenario = load_scenario(CONFIG / 'paper_dynamic.yaml')
    controller = RedundancyController(scenario.controller.robot, scenario.controller.controller)
    out = controller.step(0.0, scenario.plant.q0, np.zeros(4), scenario.tracker.scripted)
    dims, data = telemetry.pack(out, 12.5, 4)
    decoded = telemetry.unpack(dims, data)
    assert decoded.scalars['measure_value'] == out.measure.value
    assert decoded.scalars['controller_step_us'] == 12.5
    assert np.array_equal(decoded.qdot_N, out.qdot_N)
    assert np.array_equal(decoded.pair_region, out.measure.pairs.region)
    assert np.array_equal(decoded.pair_distance_m, out.measure.pairs.predicted_distance_m)


def test_wrong_layout_is_named():
    with pytest.raises(InputError, match='layout'):
        telemetry.unpack([('nope', 1, 1)], [0.0])
    with pytest.raises(InputError, match='telemetry.data'):
        telemetry.unpack([(b, 9, 4) for b in telemetry.BLOCKS], [0.0] * 3)


def test_joint_saturation_block_and_legacy_layout():
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'redundancy_controller': {'saturation': 'sns'}}
    )
    controller = RedundancyController(scenario.controller.robot, scenario.controller.controller)
    out = controller.step(0.0, scenario.plant.q0, np.zeros(4), scenario.tracker.scripted)
    dims, data = telemetry.pack(out, 1.0, 4)
    codes = telemetry.unpack(dims, data).joint_saturation
    expected = np.zeros(4, dtype=np.int8)
    expected[list(out.saturated_joints)] = telemetry.JOINT_ON_BOUND
    expected[list(out.sns_joints)] = telemetry.JOINT_SNS
    np.testing.assert_array_equal(codes, expected)
    # A recording from before the block existed: four blocks, no joint_saturation.
    legacy = telemetry.unpack(dims[:4], data[: sum(d[1] for d in dims[:4])])
    assert legacy.joint_saturation.size == 0
    assert np.array_equal(legacy.qdot_N, out.qdot_N)


# --- SNS on a real arm: the joint_saturation block of a saturated step (issue 8) ---------------


def _reference_velocity_bounds(theta, lower, upper, v_max, margin, braking, dt):
    """The kinematic law's joint velocity bounds, written from core/model/limits.py's docstring.

    Per joint, with ``d = U - m - θ`` (m at most a quarter of the range): ``hi = min(v_max,
    sqrt(2 b d), d / dt)`` for d >= 0, 0 in the margin, a motion back beyond the limit; the
    mirror image at the lower limit.
    """

    def side(dist, past, v):
        if dist >= 0.0:
            return min(v, math.sqrt(2.0 * braking * dist), dist / dt)
        return 0.0 if past <= 0.0 else -min(v, math.sqrt(2.0 * braking * past), past / dt)

    lo, hi = np.empty(len(theta)), np.empty(len(theta))
    for j, (t, L, U, v) in enumerate(zip(theta, lower, upper, v_max, strict=True)):
        m = min(margin, 0.25 * (U - L))
        hi[j] = side(U - m - t, t - U, v)
        lo[j] = -side(t - (L + m), L - t, v)
    return lo, hi


@pytest.mark.parametrize(
    ('vector', 'scaled'),
    [
        ([0.0, 0.0, -1.0], False),  # joint 2 held by SNS, joint 5 on its velocity limit, s = 1
        ([-1.0, 0.0, 0.0], True),  # joint 2 held by SNS and still infeasible: s < 1
    ],
)
def test_sns_step_of_the_panda_is_carried_by_the_telemetry_message(vector, scaled):
    """A Panda step with joint 2 inside its margin and a fast task: SNS holds joint 2 at 0.

    The step's saturation codes must mark exactly the joints whose command sits on a bound
    (bounds recomputed here from the limits), JOINT_SNS for those SNS took out of the task, and
    survive the message (CDR as the recorder stores it) and the recorder's decoder; the task
    scale s must satisfy ``J q̇ = s ẋ`` with a Jacobian computed here.
    """
    # The law's own step (the file's safety filter off: its change is not the law's bound).
    overrides = {'trajectory.vector': vector, 'safety.enabled': False}
    scenario = load_scenario(CONFIG / 'panda_kinematic.yaml', {'redundancy_controller': overrides})
    cfg = scenario.controller.controller
    assert cfg.kinematic.saturation == 'sns' and cfg.joint_limits.enabled  # as the file says
    robot = scenario.controller.robot
    controller = RedundancyController(robot, cfg)
    limits = robot.limits
    q = np.array(scenario.plant.q0, dtype=float)  # 7 revolute joints: q holds the angles
    q[1] = limits.upper_rad[1] - 0.02  # inside the 0.05 rad margin: no further up
    out = controller.step(0.0, q, np.zeros(7), scenario.tracker.scripted)

    jl = cfg.joint_limits
    lo, hi = _reference_velocity_bounds(
        q,
        limits.lower_rad,
        limits.upper_rad,
        cfg.kinematic.velocity_limit,
        jl.position_margin_rad,
        jl.braking_deceleration_rad_s2,
        cfg.control_period_s,
    )
    cmd = out.command
    tol = 1e-9 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
    assert np.all(cmd >= lo - tol) and np.all(cmd <= hi + tol)
    on_bound = (np.abs(cmd - lo) <= tol) | (np.abs(cmd - hi) <= tol)
    # The scene does what the test needs: SNS holds joint 2, another joint only sits on a bound.
    assert 1 in out.sns_joints and hi[1] == 0.0
    assert np.any(on_bound & ~np.isin(np.arange(7), out.sns_joints))
    assert (out.task_scale < 1.0) == scaled

    n_links = len(robot.ellipsoids)
    msg = conv.telemetry_msg(out, 42.0, n_links)
    raw = serialize_message(msg)
    stored = jazzy_typestore().deserialize_cdr(bytes(raw), 'std_msgs/msg/Float64MultiArray')
    for decoded in (telemetry_from_msg(msg), telemetry_from_msg(stored)):
        codes = decoded.joint_saturation
        assert codes.shape == (7,)
        np.testing.assert_array_equal(codes != telemetry.JOINT_FREE, on_bound)
        sns = np.flatnonzero(codes == telemetry.JOINT_SNS)
        assert sorted(out.sns_joints) == sns.tolist()
        assert set(np.flatnonzero(codes == telemetry.JOINT_ON_BOUND)).isdisjoint(sns)
        assert decoded.scalars['task_scale'] == out.task_scale
        assert decoded.scalars['null_scale'] == out.null_scale
        assert decoded.scalars['controller_step_us'] == 42.0
        np.testing.assert_array_equal(decoded.qdot_N, out.qdot_N)

    # s as the message says: the command realises s times the commanded task velocity.
    model = robot.model
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert out.damping == 0.0
    s = decoded.scalars['task_scale']
    xdot = out.law.xdot_cmd
    np.testing.assert_allclose(J @ cmd, s * xdot, atol=1e-9 * np.linalg.norm(xdot))


def test_safety_block_carries_the_filters_step_and_is_nan_when_off():
    scenario = load_scenario(CONFIG / 'panda_kinematic.yaml')
    settings = scenario.controller
    on = dataclasses.replace(settings.controller, safety=SafetyConfig())
    off = dataclasses.replace(settings.controller, safety=None)
    n_links = len(settings.robot.ellipsoids)
    # The shipped sphere placed on link 4's ellipsoid centre: the filter constrains it.
    data = settings.robot.create_data()
    pin.framesForwardKinematics(settings.robot.model, data, scenario.plant.q0)
    p = data.oMf[settings.robot.ellipsoid_frame_ids[3]].translation
    spheres = SphereObstacles([p + [0.0, 0.15, 0.0]], [[0.0, -0.3, 0.0]], [0.05])
    v = np.zeros(settings.robot.nv)
    out = RedundancyController(settings.robot, on).step(0.0, scenario.plant.q0, v, spheres)
    decoded = telemetry.unpack(*telemetry.pack(out, 1.0, n_links))
    assert decoded.safety == {
        'status': out.safety.status,
        'active_rows': out.safety.active_rows,
        'min_distance_m': out.safety.min_distance_m,
        'max_violation_m_s': out.safety.max_violation_m_s,
        'task_change': out.safety.task_change,
    }
    assert decoded.safety['active_rows'] > 0
    out = RedundancyController(settings.robot, off).step(0.0, scenario.plant.q0, v, spheres)
    dims, data_ = telemetry.pack(out, 1.0, n_links)
    assert all(math.isnan(x) for x in telemetry.unpack(dims, data_).safety.values())
    # A recording from before the block existed: five blocks, no safety.
    legacy = telemetry.unpack(dims[:5], data_[: sum(d[1] for d in dims[:5])])
    assert legacy.safety == {}
