"""Tests of collidability_ros.core.model.limits: the JointLimits contract and joint coordinates."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.model.limits import (
    JointLimits,
    continuous_joint_mask,
    joint_positions,
    limits_from_model,
)

ROBOTS = Path(pin.__file__).parents[4] / 'share/example-robot-data/robots'


def _model(relative: str) -> pin.Model:
    """A Pinocchio model of an example-robot-data URDF (as parsed, fingers included)."""
    return pin.buildModelFromUrdf(str(ROBOTS / relative))


def test_kinova_continuous_joints_are_angles_and_unbounded():
    model = _model('kinova_description/robots/kinova.urdf')
    mask = continuous_joint_mask(model)
    # kinova.urdf: joints 1, 4 and 6 are type="continuous" (issue 8, item 9).
    np.testing.assert_array_equal(mask, [True, False, False, True, False, True])
    angles = np.array([1.57, 3.0, 4.7, -2.0, 2.4, 3.1])
    q = pin.neutral(model)
    for joint, angle in zip(model.joints[1:], angles, strict=True):
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q[joint.idx_q] = angle
    np.testing.assert_allclose(joint_positions(model, q), angles, atol=1e-12)
    limits = limits_from_model(model)
    assert np.all(np.isinf(limits.lower_rad[mask])) and np.all(np.isinf(limits.upper_rad[mask]))
    assert np.all(np.isfinite(limits.lower_rad[~mask]))
    np.testing.assert_array_equal(limits.position_bounded, ~mask)


def test_joint_coordinates_follow_each_model_object_even_when_its_memory_is_reused():
    """Joint kinds are read once per model object: a new model never gets an old one's."""
    kinova = ROBOTS / 'kinova_description/robots/kinova.urdf'
    ur5 = ROBOTS / 'ur_description/urdf/ur5_robot.urdf'
    expected = {kinova: [True, False, False, True, False, True], ur5: [False] * 6}
    ids = set()
    for k in range(12):  # models dropped at once: their ids are soon given out again
        path = (kinova, ur5)[k % 2]
        model = pin.buildModelFromUrdf(str(path))
        ids.add(id(model))
        np.testing.assert_array_equal(continuous_joint_mask(model), expected[path])
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        assert joint_positions(model, q).shape == (model.nv,)
        del model
    assert len(ids) < 12  # the case this test is about did happen


def test_panda_limits_match_the_urdf_text():
    model = _model('panda_description/urdf/panda.urdf')
    limits = limits_from_model(model)
    # panda.urdf, panda_joint2: <limit lower="-1.7628" upper="1.7628" velocity="2.1750"/>
    assert limits.lower_rad[1] == -1.7628 and limits.upper_rad[1] == 1.7628
    assert limits.effort_nm[4] == 12.0 and limits.velocity_rad_s[0] == 2.175
    q = pin.randomConfiguration(model)
    np.testing.assert_array_equal(joint_positions(model, q), q)


@pytest.mark.parametrize(
    'field, value',
    [
        ('lower_rad', [0.0, 2.0]),
        ('upper_rad', [1.0, -np.inf]),
        ('lower_rad', [np.nan, 0.0]),
        ('velocity_rad_s', [1.0, 0.0]),
        ('effort_nm', [1.0, np.inf]),
        ('upper_rad', [1.0]),
    ],
)
def test_invalid_limits_name_the_field(field, value):
    args = dict(
        lower_rad=[-1.0, -1.0], upper_rad=[1.0, 1.0], velocity_rad_s=[1.0, 1.0], effort_nm=[1, 1]
    )
    args[field] = value
    with pytest.raises(ConfigError, match=field):
        JointLimits(**args)


def test_arrays_are_read_only():
    limits = JointLimits([-1.0], [1.0], [2.0], [3.0])
    with pytest.raises(ValueError):
        limits.lower_rad[0] = 0.0


# --- command bounds from the limits (issue 8) ----------------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from collidability_ros.core.model.limits import (  # noqa: E402
    JointLimitConfig,
    acceleration_bounds,
    joint_range_gradient,
    velocity_bounds,
)


@st.composite
def joint_states(draw):
    """Random limits, positions near (and sometimes beyond) them, margins, periods."""
    n = draw(st.integers(1, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    lower = rng.uniform(-3.0, 0.5, n)
    upper = lower + rng.uniform(0.01, 6.0, n)
    continuous = rng.random(n) < 0.15
    lower[continuous], upper[continuous] = -np.inf, np.inf
    span = np.where(continuous, 1.0, upper - lower)
    base = np.where(continuous, 0.0, lower)
    # Positions mostly inside, a fifth of them within 1e-4 of a limit, some just beyond.
    theta = base + span * rng.uniform(-0.05, 1.05, n)
    near = rng.random(n) < 0.2
    theta[near] = np.where(rng.random(near.sum()) < 0.5, lower[near], upper[near]) + rng.uniform(
        -1e-4, 1e-4, near.sum()
    )
    theta = np.where(continuous, rng.uniform(-4, 4, n), theta)
    v_max = rng.uniform(0.1, 4.0, n)
    config = JointLimitConfig(
        position_margin_rad=float(draw(st.sampled_from([0.0, 1e-3, 0.05, 0.3]))),
        braking_deceleration_rad_s2=float(10.0 ** rng.uniform(-1, 2)),
    )
    dt = float(10.0 ** rng.uniform(-4, -1.5))
    limits = JointLimits(lower, upper, v_max, np.ones(n))
    return limits, theta, v_max, dt, config, rng


@settings(max_examples=1000, deadline=None)
@given(state=joint_states())
def test_one_period_of_any_bounded_velocity_never_crosses_a_limit(state):
    limits, theta, v_max, dt, config, rng = state
    lo, hi = velocity_bounds(limits, theta, v_max, dt, config)
    lower, upper = limits.lower_rad, limits.upper_rad
    assert np.all(lo <= hi) and np.all(-v_max <= lo) and np.all(hi <= v_max)
    inside = (lower <= theta) & (theta <= upper)
    assert np.all((lo[inside] <= 0.0) & (hi[inside] >= 0.0))
    # Beyond a limit the bounds only allow motion back.
    above, below = theta > upper, theta < lower
    assert np.all(hi[above] < 0.0) and np.all(lo[below] > 0.0)
    # Rounding of theta + qdot dt: a few ulp of the coordinate (margin 0 reaches the limit).
    ulp = 4 * np.finfo(float).eps * np.maximum(np.abs(theta), 1.0)
    for qdot in (lo, hi, lo + rng.random(lo.size) * (hi - lo)):
        after = theta + qdot * dt
        assert np.all(after[inside] <= upper[inside] + ulp[inside])
        assert np.all(after[inside] >= lower[inside] - ulp[inside])
        # Beyond a limit: back towards the range, never further out, never past the other.
        assert np.all(after[above] < theta[above]) and np.all(after[below] > theta[below])
        assert np.all(after[above] >= lower[above]) and np.all(after[below] <= upper[below])
    free = ~limits.position_bounded
    np.testing.assert_array_equal(hi[free], v_max[free])
    np.testing.assert_array_equal(lo[free], -v_max[free])


@settings(max_examples=400, deadline=None)
@given(state=joint_states(), push=st.sampled_from(['up', 'down', 'random']))
def test_acceleration_bounds_keep_limits_and_always_leave_a_way_to_stop(state, push):
    """Closed loop of the semi-implicit Euler step with any acceleration the bounds allow."""
    limits, theta, v_max, dt, config, rng = state
    lower, upper = limits.lower_rad, limits.upper_rad
    theta = np.clip(theta, lower, upper)  # start inside the limits, at rest
    v = np.zeros_like(theta)
    b = config.braking_deceleration_rad_s2
    ulp = 8 * np.finfo(float).eps * (np.abs(theta) + 1.0)
    for _ in range(300):
        lo, hi = acceleration_bounds(limits, theta, v, dt, config, v_max)
        assert np.all(lo <= hi)
        # The deceleration the bounds demand stays within (1 + sqrt 5) b (module docstring).
        demand = np.maximum(np.maximum(lo, 0.0), np.maximum(-hi, 0.0))
        assert np.all(demand <= (1.0 + np.sqrt(5.0)) * b * (1 + 1e-9) + 1e-9 / dt)
        if push == 'up':
            a = hi
        elif push == 'down':
            a = lo
        else:
            a = lo + rng.random(lo.size) * (hi - lo)
        v = v + a * dt
        theta = theta + v * dt
        assert np.all(theta <= upper + ulp) and np.all(theta >= lower - ulp)
        assert np.all(np.abs(v) <= v_max * (1 + 1e-12))


def test_pushed_joint_approaches_its_margin_and_stops():
    limits = JointLimits([-1.0], [1.0], [2.0], [1.0])
    config = JointLimitConfig(position_margin_rad=0.1, braking_deceleration_rad_s2=4.0)
    theta, v, dt = np.array([0.0]), np.array([0.0]), 1e-3
    for _ in range(3000):
        lo, hi = acceleration_bounds(limits, theta, v, dt, config)
        v = v + hi * dt
        theta = theta + v * dt
    # Ends at rest within a hair of the margin, never past it.
    assert 0.9 - 1e-3 < theta[0] <= 0.9 + 1e-12 and abs(v[0]) < 1e-2


def test_joint_range_gradient_matches_finite_differences_of_the_criterion():
    limits = JointLimits([-1.0, 0.0, -np.inf], [2.0, 0.5, np.inf], [1.0] * 3, [1.0] * 3)

    def criterion(theta):  # Liégeois 1977, over the two bounded joints
        mid = np.array([0.5, 0.25])
        span = np.array([3.0, 0.5])
        return -np.sum(((theta[:2] - mid) / span) ** 2) / (2 * 2)

    theta = np.array([1.3, 0.1, 7.0])
    h = 1e-6
    fd = [(criterion(theta + h * e) - criterion(theta - h * e)) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(joint_range_gradient(limits, theta), fd, atol=1e-9)


@pytest.mark.parametrize(
    'field, value',
    [('position_margin_rad', -0.1), ('braking_deceleration_rad_s2', 0.0), ('enabled', 'yes')],
)
def test_invalid_joint_limit_config_names_the_parameter(field, value):
    with pytest.raises(ConfigError, match=f'joint_limits.{field}'):
        JointLimitConfig(**{field: value})


# --- closed loop on the Panda: a strong null-space push towards the limits ----------------------

import xml.etree.ElementTree as ET  # noqa: E402

from collidability_ros.core.control.controller import (  # noqa: E402
    ControllerConfig,
    RedundancyController,
    TrajectorySpec,
)
from collidability_ros.core.laws.dynamic_law import DynamicLawConfig  # noqa: E402
from collidability_ros.core.laws.kinematic_law import KinematicLawConfig  # noqa: E402
from collidability_ros.core.model.obstacles import SphereObstacles  # noqa: E402
from collidability_ros.core.model.robot import RobotModel  # noqa: E402
from collidability_ros.core.plant.plant import Plant, PlantConfig  # noqa: E402

PANDA_URDF = ROBOTS / 'panda_description/urdf/panda.urdf'
PANDA_ARM = [f'panda_joint{i}' for i in range(1, 8)]
PANDA_QR = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, np.pi / 4])


def urdf_limits(path: Path, joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the named joints, read from the URDF text (not through Pinocchio)."""
    root = ET.parse(path).getroot()
    by_name = {j.get('name'): j.find('limit') for j in root.iter('joint')}
    lower = np.array([float(by_name[name].get('lower')) for name in joints])
    upper = np.array([float(by_name[name].get('upper')) for name in joints])
    return lower, upper


def panda_loop(law: str, enabled: bool, saturation: str = 'scale', seconds: float = 2.0):
    """Closed loop: no measure, a strong push away from mid-range (alpha_joint_limits < 0)."""
    robot = RobotModel.from_urdf(
        PANDA_URDF,
        'panda_hand',
        None,
        locked_joints={'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
    )
    assert robot.joint_names == tuple(PANDA_ARM)
    limits = robot.limits
    kinematic = dynamic = None
    if law == 'kinematic':
        kinematic = KinematicLawConfig(20.0, tuple(limits.velocity_rad_s), saturation=saturation)
    else:
        dynamic = DynamicLawConfig(
            400.0, 40.0, 20.0, tuple(limits.effort_nm), saturation=saturation
        )
    cfg = ControllerConfig(
        law,
        'none',
        0.0,
        0.0,
        1e-3,
        TrajectorySpec('constant_velocity', (0.0, -0.1, 0.0), seconds),
        kinematic=kinematic,
        dynamic=dynamic,
        joint_limits=JointLimitConfig(enabled=enabled),
        alpha_joint_limits=-3000.0,  # |g| of several rad/s towards the nearest limit
    )
    controller = RedundancyController(robot, cfg)
    plant_cfg = PlantConfig(
        1e-3,
        'velocity' if law == 'kinematic' else 'torque',
        (0.0, 0.0, -9.81),
        torque_limit_nm=tuple(limits.effort_nm),
        velocity_limit_rad_s=tuple(limits.velocity_rad_s),
    )
    plant = Plant(robot.model, plant_cfg, PANDA_QR, None, 'panda_hand')
    none = SphereObstacles(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    state, q, outputs = plant.state, [], []
    for _ in range(int(round(seconds / 1e-3))):
        out = controller.step(state.t, state.q, state.v, none)
        state = plant.step(out.command)
        q.append(state.q.copy())
        outputs.append(out)
    return np.array(q), outputs


@pytest.mark.parametrize(
    'law, saturation',
    [('kinematic', 'scale'), ('kinematic', 'sns'), ('dynamic', 'scale'), ('dynamic', 'sns')],
)
def test_panda_pushed_towards_its_limits_never_crosses_them(law, saturation):
    lower, upper = urdf_limits(PANDA_URDF, PANDA_ARM)
    q, outputs = panda_loop(law, True, saturation)
    excess = np.maximum(q - upper, lower - q)
    assert excess.max() <= 0.0, f'joint past its URDF limit by {excess.max():.3g} rad'
    # The push is real: some joint ends within twice the default margin (0.05 rad) of a limit.
    assert np.minimum(upper - q[-1], q[-1] - lower).min() < 0.1
    assert not any(out.infeasible for out in outputs)
    # And without the limits the same push drives joints far past them (the test can fail).
    q_free, _ = panda_loop(law, False, saturation, seconds=1.0)
    assert np.maximum(q_free - upper, lower - q_free).max() > 0.2


# --- parameters ----------------------------------------------------------------------------------

from collidability_ros.core.config.scenario import load_scenario  # noqa: E402

PAPER_KINEMATIC = Path(__file__).parents[3] / 'config' / 'paper_kinematic.yaml'


@pytest.mark.parametrize(
    'name, value, allowed',
    [
        ('joint_limits.position_margin_rad', -0.1, '>= 0'),
        ('joint_limits.braking_deceleration_rad_s2', 0.0, '> 0'),
        ('joint_limits.enabled', 'yes', 'bool'),
        ('saturation', 'clip', "'scale', 'sns'"),
        ('alpha_joint_limits', 1, 'double'),
    ],
)
def test_bad_joint_limit_parameters_name_the_parameter_value_and_allowed(name, value, allowed):
    with pytest.raises(ConfigError) as err:
        load_scenario(PAPER_KINEMATIC, {'redundancy_controller': {name: value}})
    message = str(err.value)
    assert name in message and repr(value) in message and allowed in message
    assert '\n' not in message


def test_joint_limit_parameters_reach_the_controller():
    given = {
        'joint_limits.position_margin_rad': 0.1,
        'joint_limits.braking_deceleration_rad_s2': 2.0,
        'saturation': 'sns',
        'alpha_joint_limits': 0.5,
    }
    cfg = load_scenario(PAPER_KINEMATIC, {'redundancy_controller': given}).controller.controller
    assert cfg.joint_limits == JointLimitConfig(True, 0.1, 2.0)
    assert cfg.kinematic.saturation == 'sns' and cfg.alpha_joint_limits == 0.5
    dynamic = {'law': 'dynamic', 'saturation': 'sns'}
    overrides = {'redundancy_controller': dynamic, 'simulated_plant': {'mode': 'torque'}}
    cfg = load_scenario(PAPER_KINEMATIC, overrides).controller.controller
    assert cfg.dynamic.saturation == 'sns'
