"""Tests of collidability_ros.core.laws.kinematic_law: identities and closed-loop tracking.

Closed loop: the law at 1 kHz on the paper arm in the velocity-mode plant (exact velocity
tracking), K_p = 10 /s, |θdot_i| <= 3 rad/s. Unsaturated, the error obeys edot = -K_p e, so a
7 cm initial error needs ln(0.07 / 1e-3) / K_p = 0.426 s to fall below 1 mm; measured 0.424 s
(the discrete loop contracts by 1 - K_p dt per step), 0.427 s with the smooth null-space vector
g below (self-motion ~1 rad/s). A 65 cm error starts with the task velocity scaled to 0.65
(bound active) and is below 1 mm after 0.655 s.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.commands.trajectory import ConstantVelocityLine
from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.core.laws.kinematic_law import KinematicLawConfig, kinematic_step
from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.laws.task import compute_task_state
from collidability_ros.core.plant.plant import Plant, PlantConfig

PAPER_ARM = Path(__file__).parents[3] / 'collidability_ros' / 'description' / 'paper_arm.urdf'
Q0 = np.array([0.3, -1.2, 0.4, 1.5])
DT = 1e-3
VMAX = 3.0


def paper_arm():
    """The paper arm (4 joints) when its URDF is present, else the sample manipulator."""
    if PAPER_ARM.exists():
        model = pin.buildModelFromUrdf(str(PAPER_ARM))
        return model, model.getFrameId('ee'), Q0
    model = pin.buildSampleModelManipulator()
    return model, model.getFrameId('effector_body'), np.array([0.3, -1.2, 0.4, 1.5, 0.2, 0.1])


MODEL, FID, Q_START = paper_arm()
N_JOINTS = MODEL.nv


def null_direction(q):
    """Unit vector spanning the null space of J(q) (one redundant degree of freedom)."""
    J = pin.computeFrameJacobian(MODEL, MODEL.createData(), q, FID, pin.LOCAL_WORLD_ALIGNED)
    return np.linalg.svd(J[:3])[2][-1]


N0 = null_direction(Q_START)


def smooth_g(q, amplitude=1.0, seed=7):
    """A smooth null-space vector g(q) = a (n_0 + B sin(q + φ)) [rad/s].

    n_0 spans the null space at the start, so that the self-motion is of size a at first; B is
    a random matrix of norm ~0.3 (g changes with q, like a manipulability gradient).
    """
    rng = np.random.default_rng(seed)
    B = 0.3 * rng.normal(size=(N_JOINTS, N_JOINTS)) / np.sqrt(N_JOINTS)
    phase = rng.uniform(0, 2 * np.pi, N_JOINTS)
    return amplitude * (N0 + B @ np.sin(q + phase))


def config(gain=10.0, vmax=VMAX):
    """The law's configuration for the tests."""
    return KinematicLawConfig(position_gain_per_s=gain, velocity_limit_rad_s=(vmax,) * N_JOINTS)


def run(trajectory, seconds, g_of_q=None, cfg=None):
    """Closed loop on the velocity-mode plant; returns (times, errors [m], commands)."""
    cfg = cfg or config()
    plant = Plant(MODEL, PlantConfig(time_step_s=DT, mode='velocity'), Q_START, None, FID)
    data = MODEL.createData()
    times, errors, commands = [], [], []
    state = plant.state
    for _ in range(int(round(seconds / DT))):
        task = compute_task_state(MODEL, data, state.q, state.v, FID, with_dynamics=False)
        x_d, xdot_d, _ = trajectory.sample(state.t)
        g = np.zeros(N_JOINTS) if g_of_q is None else g_of_q(state.q)
        cmd = kinematic_step(cfg, task, x_d, xdot_d, g)
        times.append(state.t)
        state = plant.step(cmd.qdot)
        errors.append(np.linalg.norm(cmd.tracking_error))
        commands.append(cmd)
    return np.array(times), np.array(errors), commands


def start_position():
    """p_WE at Q_START [m]."""
    data = MODEL.createData()
    return compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID, False).p_WE


def first_time_below(times, errors, level):
    """First time after which the error stays below ``level`` [s] (inf if never)."""
    above = np.nonzero(errors >= level)[0]
    if above.size == 0:
        return times[0]
    return times[above[-1] + 1] if above[-1] + 1 < len(times) else np.inf


@pytest.mark.parametrize('with_g', [False, True], ids=['g=0', 'g=smooth'])
def test_position_error_decays_exponentially(with_g):
    offset = np.array([0.04, -0.03, 0.05])
    hold = ConstantVelocityLine(tuple(start_position() + offset), (0.0, 0.0, 0.0), 1.0)
    times, errors, commands = run(hold, 1.0, smooth_g if with_g else None)
    e0 = np.linalg.norm(offset)
    t_mm = first_time_below(times, errors, 1e-3)
    predicted = np.log(e0 / 1e-3) / 10.0
    assert t_mm == pytest.approx(predicted, abs=0.01)
    # Residual at 1 s: 3.1e-6 m with g = 0 (e0 exp(-K_p t) = 3.2e-6 m); 2.5e-5 m with g, from
    # the O(dt) discretisation of the ~1 rad/s self-motion along the curved self-motion manifold.
    assert errors[-1] < (1e-4 if with_g else 1e-5)
    for cmd in commands:
        assert np.all(np.abs(cmd.qdot) <= VMAX)
        assert cmd.damping == 0.0
    if with_g:
        assert np.mean([np.linalg.norm(c.qdot_N_applied) for c in commands]) > 0.5


def test_moving_target_is_tracked_with_feedforward():
    line = ConstantVelocityLine(tuple(start_position()), (-0.3, 0.3, 0.0), 1.5)
    times, errors, commands = run(line, 1.5, smooth_g)
    # Exact velocity tracking plus feedforward: the error stays at the discretisation level.
    assert errors.max() < 0.3 * DT * 1.01 + 1e-9
    assert all(c.task_scale == 1.0 for c in commands)


def test_bounds_hold_under_a_large_null_space_vector():
    hold = ConstantVelocityLine(tuple(start_position()), (0.0, 0.0, 0.0), 1.0)
    times, errors, commands = run(hold, 1.0, lambda q: smooth_g(q, amplitude=40.0))
    assert any(c.null_scale < 1.0 for c in commands)
    for cmd in commands:
        assert np.all(np.abs(cmd.qdot) <= VMAX)
        assert 0.0 <= cmd.null_scale <= 1.0
    # The null-space motion does not disturb the task (undamped J^+).
    assert errors.max() < 1e-3


def test_infeasible_task_velocity_is_scaled_and_still_converges():
    far = ConstantVelocityLine(tuple(start_position() + [-0.5, 0.3, -0.3]), (0, 0, 0), 2.0)
    times, errors, commands = run(far, 2.0)
    assert commands[0].task_scale < 1.0
    for cmd in commands:
        assert np.all(np.abs(cmd.qdot) <= VMAX * (1 + 1e-12))
        # Scaling preserves the direction of J^+ xdot_cmd.
        np.testing.assert_allclose(cmd.qdot, cmd.task_scale * cmd.qdot_R, atol=1e-12)
    assert errors[-1] < 1e-3


def test_undamped_unsaturated_step_realises_the_commanded_task_velocity():
    rng = np.random.default_rng(0)
    data = MODEL.createData()
    cfg = config(vmax=1e3)
    for _ in range(20):
        q = Q_START + 0.2 * rng.normal(size=N_JOINTS)
        task = compute_task_state(MODEL, data, q, np.zeros(N_JOINTS), FID, False)
        x_d = task.p_WE + 0.01 * rng.normal(size=3)
        xdot_d = rng.normal(size=3)
        cmd = kinematic_step(cfg, task, x_d, xdot_d, rng.normal(size=N_JOINTS))
        assert cmd.task_scale == 1.0 and cmd.null_scale == 1.0 and cmd.damping == 0.0
        np.testing.assert_allclose(
            task.J @ cmd.qdot, xdot_d + 10.0 * (x_d - task.p_WE), atol=1e-10
        )
        np.testing.assert_allclose(task.J @ cmd.qdot_N, 0.0, atol=1e-10)
        np.testing.assert_allclose(cmd.qdot, cmd.qdot_R + cmd.qdot_N_applied, atol=1e-12)


def test_a_precomputed_pseudoinverse_gives_the_same_command():
    data = MODEL.createData()
    task = compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID, False)
    cfg, g = config(), smooth_g(Q_START)
    x_d = task.p_WE + 0.01
    pinv = damped_pseudoinverse(task.J, cfg.singular_value_threshold, cfg.max_damping)
    mine = kinematic_step(cfg, task, x_d, np.zeros(3), g, pinv)
    np.testing.assert_array_equal(mine.qdot, kinematic_step(cfg, task, x_d, np.zeros(3), g).qdot)
    with pytest.raises(InputError):
        kinematic_step(cfg, task, x_d, np.zeros(3), g, damped_pseudoinverse(np.eye(3, 5)))


def test_configuration_validation_and_input_shapes():
    with pytest.raises(ConfigError):
        KinematicLawConfig(position_gain_per_s=0.0, velocity_limit_rad_s=(3.0,) * 4)
    with pytest.raises(ConfigError):
        KinematicLawConfig(position_gain_per_s=1.0, velocity_limit_rad_s=(3.0, -1.0))
    with pytest.raises(ConfigError):
        KinematicLawConfig(position_gain_per_s=1.0, velocity_limit_rad_s=3.0)
    with pytest.raises(ConfigError):
        KinematicLawConfig(1.0, (3.0,) * 4, singular_value_threshold=-1.0)
    with pytest.raises(ConfigError):
        KinematicLawConfig(1.0, (3.0,) * 4, max_damping=float('nan'))
    cfg = KinematicLawConfig(1, [3, 3, 3, 3])
    assert cfg.velocity_limit_rad_s == (3.0,) * 4 and hash(cfg) == hash(config(1.0, 3.0))
    assert cfg == KinematicLawConfig(1.0, (3.0,) * 4)
    data = MODEL.createData()
    task = compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID, False)
    with pytest.raises(InputError):
        kinematic_step(config(), task, np.zeros(2), np.zeros(3), np.zeros(N_JOINTS))
    with pytest.raises(InputError):
        kinematic_step(config(), task, np.zeros(3), np.zeros(3), np.zeros(N_JOINTS + 1))
    with pytest.raises(ConfigError):
        kinematic_step(
            KinematicLawConfig(1.0, (3.0,) * (N_JOINTS + 1)),
            task,
            np.zeros(3),
            np.zeros(3),
            np.zeros(N_JOINTS),
        )


# --- joint position limits and SNS (issue 8) -----------------------------------------------------

from dataclasses import replace  # noqa: E402

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from collidability_ros.core.laws.saturation import joints_on_bound, saturate_bounds  # noqa: E402
from collidability_ros.core.laws.sns import sns_velocity  # noqa: E402
from collidability_ros.core.model.limits import JointLimitConfig, JointLimits, velocity_bounds  # noqa: E402


@st.composite
def states_near_limits(draw):
    """A paper-arm state, tight limits around it (some joints at or in the margin), a task."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    q = Q_START + rng.uniform(-0.5, 0.5, N_JOINTS)
    # Each joint's limits 0-0.3 rad away on either side; a third of them touching q.
    lower = q - rng.uniform(0.0, 0.3, N_JOINTS) * (rng.random(N_JOINTS) > 0.3)
    upper = q + rng.uniform(0.0, 0.3, N_JOINTS) * (rng.random(N_JOINTS) > 0.3)
    upper = np.maximum(upper, lower + 1e-3)
    limits = JointLimits(lower, upper, np.full(N_JOINTS, VMAX), np.ones(N_JOINTS))
    jl = JointLimitConfig(
        position_margin_rad=float(rng.choice([0.0, 0.01, 0.05])),
        braking_deceleration_rad_s2=float(10 ** rng.uniform(-0.5, 1.5)),
    )
    offset = rng.normal(size=3) * 10 ** rng.uniform(-2, 0)
    g = rng.normal(size=N_JOINTS) * 10 ** rng.uniform(-1, 1.5)
    return q, limits, jl, offset, g


@settings(max_examples=1500, deadline=None)
@given(state=states_near_limits(), mode=st.sampled_from(['scale', 'sns']))
def test_one_control_period_never_crosses_a_position_limit(state, mode):
    q, limits, jl, offset, g = state
    cfg = replace(config(), saturation=mode)
    data = MODEL.createData()
    task = compute_task_state(MODEL, data, q, np.zeros(N_JOINTS), FID, with_dynamics=False)
    theta = q  # all joints of the paper arm are revolute with nq = nv = 1
    bounds = velocity_bounds(limits, theta, cfg.velocity_limit, DT, jl)
    cmd = kinematic_step(cfg, task, task.p_WE + offset, np.zeros(3), g, bounds=bounds)
    after = q + cmd.qdot * DT  # the velocity-mode plant's step
    ulp = 4 * np.finfo(float).eps * np.maximum(np.abs(q), 1.0)
    assert np.all(after <= limits.upper_rad + ulp) and np.all(after >= limits.lower_rad - ulp)
    assert np.all(np.abs(cmd.qdot) <= VMAX)
    assert not cmd.infeasible
    if mode == 'sns' and cmd.task_scale == 1.0 and cmd.damping == 0.0:
        np.testing.assert_allclose(task.J @ cmd.qdot, cmd.xdot_cmd, atol=1e-9)
    lo, hi = bounds
    gap = np.minimum(hi - cmd.qdot, cmd.qdot - lo)
    on_bound = np.flatnonzero(gap <= 1e-9 * (1 + np.maximum(np.abs(lo), np.abs(hi))))
    assert cmd.saturated_joints == tuple(on_bound.tolist())
    if cmd.null_scale < 1.0:
        assert cmd.saturated_joints  # the null scale stops where some joint reaches a bound


@settings(max_examples=500, deadline=None)
@given(state=states_near_limits())
def test_symmetric_bounds_reproduce_the_papers_law_bit_for_bit(state):
    q, _, _, offset, g = state
    cfg = config()
    task = compute_task_state(MODEL, MODEL.createData(), q, np.zeros(N_JOINTS), FID, False)
    x_d = task.p_WE + offset
    paper = kinematic_step(cfg, task, x_d, np.zeros(3), g)
    bounds = (-cfg.velocity_limit, cfg.velocity_limit)
    general = kinematic_step(cfg, task, x_d, np.zeros(3), g, bounds=bounds)
    # The symmetric path is one compiled call, the general one numpy around saturate_bounds
    # and joints_on_bound: every field must agree, bit for bit.
    for field in dataclasses.fields(paper):
        ours, theirs = getattr(paper, field.name), getattr(general, field.name)
        if isinstance(ours, np.ndarray):
            np.testing.assert_array_equal(ours, theirs, err_msg=field.name)
        else:
            assert ours == theirs, field.name


@settings(max_examples=500, deadline=None)
@given(state=states_near_limits(), mode=st.sampled_from(['scale', 'sns']))
def test_the_bounded_law_is_its_saturation_applied_to_its_parts(state, mode):
    # The law's bounded path is one compiled call; the public saturations on its own parts
    # (xdot_cmd, qdot_R, qdot_N) must give the same command, scales and joints.
    q, limits, jl, offset, g = state
    cfg = replace(config(), saturation=mode)
    task = compute_task_state(MODEL, MODEL.createData(), q, np.zeros(N_JOINTS), FID, False)
    lower, upper = velocity_bounds(limits, q, cfg.velocity_limit, DT, jl)
    pinv = damped_pseudoinverse(task.J, cfg.singular_value_threshold, cfg.max_damping)
    cmd = kinematic_step(cfg, task, task.p_WE + offset, np.zeros(3), g, pinv, (lower, upper))
    if mode == 'sns':
        ref = sns_velocity(
            task.J, cmd.xdot_cmd, g, lower, upper, pinv, cfg.singular_value_threshold,
            cfg.max_damping,
        )  # fmt: skip
        command, null, joints = ref.command, ref.qdot_null, ref.sns_joints
        scales, infeasible = (ref.task_scale, ref.null_scale), ref.infeasible
    else:
        ref = saturate_bounds(cmd.qdot_R, cmd.qdot_N, lower, upper)
        command, null, joints = ref.command, cmd.qdot_N, ()
        scales, infeasible = (ref.task_scale, ref.null_scale), ref.infeasible
    np.testing.assert_allclose(cmd.qdot, command, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cmd.qdot_N_applied, scales[1] * null, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose((cmd.task_scale, cmd.null_scale), scales, rtol=1e-12, atol=1e-12)
    assert (cmd.sns_joints, cmd.infeasible) == (joints, infeasible)
    assert cmd.saturated_joints == tuple(joints_on_bound(cmd.qdot, lower, upper).tolist())


def test_sns_keeps_a_task_that_task_scaling_slows_down():
    # A 20 cm error at K_p = 10 asks 2 m/s: joint 0 would need 0.59 rad/s, allowed 0.2.
    cfg = config()
    task = compute_task_state(MODEL, MODEL.createData(), Q_START, np.zeros(4), FID, False)
    x_d = task.p_WE + np.array([0.0, 0.2, 0.0])
    lower, upper = np.full(4, -3.0), np.array([0.2, 3.0, 3.0, 3.0])
    bounds = (lower, upper)
    scaled = kinematic_step(cfg, task, x_d, np.zeros(3), np.zeros(4), bounds=bounds)
    sns = kinematic_step(
        replace(cfg, saturation='sns'), task, x_d, np.zeros(3), np.zeros(4), bounds=bounds
    )
    assert scaled.task_scale < 1.0
    assert sns.task_scale == 1.0 and sns.sns_joints == (0,) and sns.qdot[0] == 0.2
    assert np.all(sns.qdot >= lower) and np.all(sns.qdot <= upper)
    np.testing.assert_allclose(task.J @ sns.qdot, sns.task_scale * sns.xdot_cmd, atol=1e-9)


def test_saturation_mode_is_validated():
    with pytest.raises(ConfigError, match="'saturation'.*scale or sns"):
        replace(config(), saturation='clip')
