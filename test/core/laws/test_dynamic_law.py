"""Tests of collidability_ros.core.laws.dynamic_law: identities, Proposition 3, tracking.

Closed loop: the law at 1 kHz on the paper arm in the torque-mode plant (same model, gravity
-9.81 m/s^2 along -z), K_p = 100 /s^2, K_v = 20 /s (critically damped, ω = 10 rad/s),
K_N = 10 /s, |τ_i| <= 300 N m, start at rest 7 cm off the target, or with a perturbed joint
velocity. Unsaturated, ``e(t) = (e0 + (ω e0 + edot0) t) exp(-ω t)``: below 1 mm after 0.63 s
from rest (measured 0.627 s, 0.626 s with the smooth g below); with the perturbed start
velocity (|edot0| = 1.1 m/s, peak |τ_i| 299.8 N m) 0.831 s (0.832 s with g).
|edot_N| decays as exp(-K_N t) (Proposition 3), as (1 - K_N dt)^k in discrete time.
"""

from pathlib import Path

from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core._compiled import lazy_kernels
from collidability_ros.core.commands.trajectory import BangBangLine, ConstantVelocityLine
from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.core.laws.dynamic_law import (
    DynamicLawConfig,
    dynamic_step,
    gravity_compensation_with_damping,
)
from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.laws.saturation import joints_on_bound, saturate_bounds
from collidability_ros.core.laws.sns import sns_velocity
from collidability_ros.core.laws.task import compute_task_state
from collidability_ros.core.plant.plant import Plant, PlantConfig

PAPER_ARM = Path(__file__).parents[3] / 'collidability_ros' / 'description' / 'paper_arm.urdf'
DT = 1e-3
TAU_MAX = 300.0
KP, KV, KN = 100.0, 20.0, 10.0

kernels = lazy_kernels('collidability_ros.core.laws')


def paper_arm():
    """The paper arm when its URDF is present, else the sample manipulator."""
    if PAPER_ARM.exists():
        model = pin.buildModelFromUrdf(str(PAPER_ARM))
        return model, model.getFrameId('ee'), np.array([0.2, -1.3, 0.3, 2.0])
    model = pin.buildSampleModelManipulator()
    return model, model.getFrameId('effector_body'), np.array([0.2, -1.3, 0.3, 2.0, 0.2, 0.1])


MODEL, FID, Q_START = paper_arm()
N_JOINTS = MODEL.nv
_J0 = pin.computeFrameJacobian(MODEL, MODEL.createData(), Q_START, FID, pin.LOCAL_WORLD_ALIGNED)
N0 = np.linalg.svd(_J0[:3])[2][-1]  # spans the null space of J at the start
_RNG = np.random.default_rng(7)
B = 0.3 * _RNG.normal(size=(N_JOINTS, N_JOINTS)) / np.sqrt(N_JOINTS)
PHASE = _RNG.uniform(0, 2 * np.pi, N_JOINTS)


def smooth_g(q, v, amplitude=0.5):
    """g(q) = a (n_0 + B sin(q + φ)) [rad/s] and its time derivative a B (cos(q + φ) v)."""
    return amplitude * (N0 + B @ np.sin(q + PHASE)), amplitude * B @ (np.cos(q + PHASE) * v)


def zero_g(q, v):
    """G = 0, gdot = 0."""
    return np.zeros(N_JOINTS), np.zeros(N_JOINTS)


def config(tau_max=TAU_MAX):
    """The law's configuration for the tests."""
    return DynamicLawConfig(KP, KV, KN, (tau_max,) * N_JOINTS)


def start_position():
    """p_WE at Q_START [m]."""
    data = MODEL.createData()
    return compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID, False).p_WE


def run(trajectory, seconds, g_fn=zero_g, v0=None, cfg=None):
    """Closed loop on the torque-mode plant; returns (times, commands, states)."""
    cfg = cfg or config()
    plant = Plant(MODEL, PlantConfig(time_step_s=DT), Q_START, v0, FID)
    data = MODEL.createData()
    times, commands, states = [], [], []
    state = plant.state
    for _ in range(int(round(seconds / DT))):
        task = compute_task_state(MODEL, data, state.q, state.v, FID)
        x_d, xdot_d, xddot_d = trajectory.sample(state.t)
        g, gdot = g_fn(state.q, state.v)
        cmd = dynamic_step(cfg, task, x_d, xdot_d, xddot_d, g, gdot)
        times.append(state.t)
        commands.append(cmd)
        state = plant.step(cmd.tau)
        states.append(state)
    return np.array(times), commands, states


def first_time_below(times, values, level):
    """First time after which ``values`` stays below ``level`` [s] (inf if never)."""
    above = np.nonzero(np.asarray(values) >= level)[0]
    if above.size == 0:
        return times[0]
    return times[above[-1] + 1] if above[-1] + 1 < len(times) else np.inf


def test_unsaturated_torque_realises_the_task_and_null_space_accelerations():
    rng = np.random.default_rng(0)
    data, ref = MODEL.createData(), MODEL.createData()
    cfg = config(tau_max=1e6)
    for _ in range(20):
        q = Q_START + 0.2 * rng.normal(size=N_JOINTS)
        v = rng.normal(size=N_JOINTS)
        task = compute_task_state(MODEL, data, q, v, FID)
        x_d, xdot_d, xddot_d = task.p_WE + 0.01 * rng.normal(size=3), *rng.normal(size=(2, 3))
        g, gdot = smooth_g(q, v)
        cmd = dynamic_step(cfg, task, x_d, xdot_d, xddot_d, g, gdot)
        assert not cmd.saturated and cmd.damping == 0.0
        a = pin.aba(MODEL, ref, q, v, cmd.tau)
        # Task: J a + Jdot v = xddot_d + K_v edot + K_p e (eq. 42 and 53).
        e, edot = x_d - task.p_WE, xdot_d - task.J @ v
        np.testing.assert_allclose(
            task.J @ a + task.Jdot_v, xddot_d + KV * edot + KP * e, atol=1e-8
        )
        # Null space: (I - J^+ J) a = φ_N, the law of eq. 55 evaluated independently.
        J_pinv = np.linalg.pinv(task.J)
        P = np.eye(N_JOINTS) - J_pinv @ task.J
        edot_N = P @ g - P @ v
        phi_N = P @ (gdot + (J_pinv @ task.Jdot).T @ (J_pinv @ task.J @ v - g) + KN * edot_N)
        np.testing.assert_allclose(P @ a, phi_N, atol=1e-8)
        np.testing.assert_allclose(cmd.edot_N, edot_N, atol=1e-12)
        np.testing.assert_allclose(cmd.qdot_N, P @ v, atol=1e-12)
        pinv = damped_pseudoinverse(task.J)
        again = dynamic_step(cfg, task, x_d, xdot_d, xddot_d, g, gdot, pinv)
        np.testing.assert_array_equal(again.tau, cmd.tau)
        np.testing.assert_allclose(cmd.tau, cmd.tau_R + cmd.tau_N, atol=1e-9)


@pytest.mark.parametrize(
    ('g_fn', 'perturbed', 'settle_s'),
    [(zero_g, False, 0.66), (smooth_g, False, 0.66), (zero_g, True, 0.9), (smooth_g, True, 0.9)],
    ids=['g=0', 'g=smooth', 'g=0,v0', 'g=smooth,v0'],
)
def test_tracking_error_converges_and_torques_stay_bounded(g_fn, perturbed, settle_s):
    offset = np.array([0.04, -0.03, 0.05])
    hold = ConstantVelocityLine(tuple(start_position() + offset), (0.0, 0.0, 0.0), 1.0)
    v0 = 0.5 * np.random.default_rng(1).normal(size=N_JOINTS) if perturbed else None
    times, commands, states = run(hold, 1.5, g_fn, v0)
    errors = [np.linalg.norm(c.tracking_error) for c in commands]
    assert first_time_below(times, errors, 1e-3) < settle_s
    # Residual at 1.5 s: 4e-7 m (g = 0), 1.1e-5 m with the ~0.5 rad/s self-motion of g (O(dt)).
    assert errors[-1] < (1e-4 if g_fn is smooth_g else 1e-5)
    for cmd, state in zip(commands, states, strict=True):
        assert np.all(np.abs(cmd.tau) <= TAU_MAX)
        assert not state.torque_clipped


def test_null_space_velocity_error_decays_at_rate_k_n():
    """Proposition 3: d|edot_N|/dt = -K_N |edot_N| (unsaturated, J J^+ = I).

    At 1 kHz the discrete decay is (1 - K_N dt) per step (the law acts on the state at the
    start of each step): measured within 0.4 % of it over 0.5 s (2.1 % off exp(-K_N t)).
    """
    hold = ConstantVelocityLine(tuple(start_position()), (0.0, 0.0, 0.0), 1.0)
    v0 = 0.5 * np.random.default_rng(2).normal(size=N_JOINTS)
    times, commands, _ = run(hold, 0.5, smooth_g, v0)
    norms = np.array([c.edot_N_norm for c in commands])
    assert not any(c.saturated for c in commands) and norms[0] > 0.1
    steps = np.arange(len(norms))
    np.testing.assert_allclose(norms, norms[0] * (1 - KN * DT) ** steps, rtol=0.01)
    np.testing.assert_allclose(norms, norms[0] * np.exp(-KN * times), rtol=0.03)


def test_large_null_space_vector_saturates_without_breaking_the_bounds():
    """G of amplitude 8 rad/s along a bang-bang line: Sat active, bound held, task kept.

    Measured: k = 0 at times, task scale >= 0.86, max tracking error 2.9 mm. (At 12 rad/s the
    self-motion speeds up until N(q, v) alone exceeds the bound: flagged infeasible.)
    """
    traj = BangBangLine(tuple(start_position()), (-1.0, 1.0, 0.0), 0.5, 1.0)
    times, commands, states = run(traj, 1.5, lambda q, v: smooth_g(q, v, amplitude=8.0))
    assert any(c.null_scale < 1.0 for c in commands)
    for cmd, state in zip(commands, states, strict=True):
        assert np.all(np.abs(cmd.tau) <= TAU_MAX)
        assert 0.0 <= cmd.null_scale <= 1.0 and 0.0 <= cmd.task_scale <= 1.0
        assert not state.torque_clipped
    assert max(np.linalg.norm(c.tracking_error) for c in commands) < 1e-2


def test_gravity_beyond_the_bound_is_flagged_infeasible():
    q = np.zeros(MODEL.nq)  # stretched horizontally: G_2 = 10 g (0.5 + 1.5 + 2.5) = 441 N m
    data = MODEL.createData()
    task = compute_task_state(MODEL, data, q + 1e-3 * np.arange(MODEL.nq), np.zeros(N_JOINTS), FID)
    assert np.max(np.abs(task.nle)) > TAU_MAX
    cmd = dynamic_step(config(), task, task.p_WE, np.zeros(3), np.zeros(3), *zero_g(q, q))
    assert cmd.infeasible and cmd.saturated and cmd.task_scale == 0.0
    np.testing.assert_allclose(cmd.tau, np.clip(task.nle, -TAU_MAX, TAU_MAX))


def test_gravity_compensation_with_damping_holds_and_brakes():
    data = MODEL.createData()
    v = np.full(N_JOINTS, 0.3)
    safe = gravity_compensation_with_damping(MODEL, data, Q_START, v, 10.0, TAU_MAX)
    G = pin.computeGeneralizedGravity(MODEL, MODEL.createData(), Q_START)
    np.testing.assert_allclose(safe.tau, G - 10.0 * v)
    assert not safe.clipped
    # With τ = G - D v the kinetic energy obeys dK/dt = -v^T D v: it decreases monotonically.
    # Measured for D = 100 N m s/rad over 2 s: K from 7.8 J to 0.048 J, no clipping.
    plant = Plant(MODEL, PlantConfig(), Q_START, v, FID)
    kinetic = [pin.computeKineticEnergy(MODEL, data, Q_START, v)]
    for _ in range(2000):
        s = plant.state
        safe = gravity_compensation_with_damping(MODEL, data, s.q, s.v, 100.0, TAU_MAX)
        assert not safe.clipped
        s = plant.step(safe.tau)
        kinetic.append(pin.computeKineticEnergy(MODEL, data, s.q, s.v))
    assert np.all(np.diff(kinetic) < 0.0)
    assert kinetic[-1] < 0.01 * kinetic[0]
    heavy = gravity_compensation_with_damping(MODEL, data, np.zeros(MODEL.nq), 0 * v, 1.0, 300.0)
    assert heavy.clipped and np.all(np.abs(heavy.tau) <= 300.0)


def test_configuration_validation_and_inputs():
    with pytest.raises(ConfigError):
        DynamicLawConfig(0.0, 1.0, 1.0, (300.0,) * 4)
    with pytest.raises(ConfigError):
        DynamicLawConfig(1.0, -1.0, 1.0, (300.0,) * 4)
    with pytest.raises(ConfigError):
        DynamicLawConfig(1.0, 1.0, float('inf'), (300.0,) * 4)
    with pytest.raises(ConfigError):
        DynamicLawConfig(1.0, 1.0, 1.0, ())
    cfg = DynamicLawConfig(100, 20, 10, [300] * 4)
    assert cfg.torque_limit_nm == (300.0,) * 4 and cfg.position_gain_per_s2 == 100.0
    data = MODEL.createData()
    kin = compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID, False)
    z3, zn = np.zeros(3), np.zeros(N_JOINTS)
    with pytest.raises(InputError):
        dynamic_step(config(), kin, z3, z3, z3, zn, zn)
    task = compute_task_state(MODEL, data, Q_START, np.zeros(N_JOINTS), FID)
    with pytest.raises(InputError):
        dynamic_step(config(), task, z3, z3, z3, zn, np.zeros(N_JOINTS + 1))
    with pytest.raises(ConfigError):
        dynamic_step(DynamicLawConfig(1, 1, 1, (1.0,) * (N_JOINTS + 1)), task, z3, z3, z3, zn, zn)


# --- joint position and velocity limits (issue 8) ------------------------------------------------

from collidability_ros.core.model.limits import (  # noqa: E402
    JointLimitConfig,
    JointLimits,
    acceleration_bounds,
    velocity_bounds,
)

VMAX = 3.0


@st.composite
def states_near_limits(draw):
    """A paper-arm state moving within its braking profile, near tight limits, and a task."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    q = Q_START + rng.uniform(-0.5, 0.5, N_JOINTS)
    lower = q - rng.uniform(0.0, 0.4, N_JOINTS) * (rng.random(N_JOINTS) > 0.3)
    upper = np.maximum(q + rng.uniform(0.0, 0.4, N_JOINTS) * (rng.random(N_JOINTS) > 0.3), q)
    upper = np.maximum(upper, lower + 1e-3)
    limits = JointLimits(lower, upper, np.full(N_JOINTS, VMAX), np.full(N_JOINTS, TAU_MAX))
    jl = JointLimitConfig(
        position_margin_rad=float(rng.choice([0.0, 0.02])),
        braking_deceleration_rad_s2=float(10 ** rng.uniform(-0.5, 0.7)),
    )
    # A velocity that met the bounds one period ago (the closed loop's invariant).
    lo, hi = velocity_bounds(limits, q, np.full(N_JOINTS, VMAX), DT, jl)
    v = lo + rng.uniform(0, 1, N_JOINTS) * (hi - lo)
    offset = rng.normal(size=3) * 10 ** rng.uniform(-2, -0.5)
    g = rng.normal(size=N_JOINTS) * 10 ** rng.uniform(-1, 1)
    return q, v, limits, jl, offset, g


@st.composite
def states_on_a_limit(draw):
    """A paper-arm state at rest with one joint on a position limit, the others free.

    That joint may only accelerate away from its limit: a task that pushes it on makes SNS
    hold it on its bound while the other three joints keep the full task (task scale 1).
    """
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    q = Q_START + rng.uniform(-0.5, 0.5, N_JOINTS)
    j = int(rng.integers(N_JOINTS))
    lower, upper = q - 1.0, q + 1.0
    if rng.random() < 0.5:
        upper[j] = q[j]
    else:
        lower[j] = q[j]
    limits = JointLimits(lower, upper, np.full(N_JOINTS, VMAX), np.full(N_JOINTS, TAU_MAX))
    jl = JointLimitConfig(position_margin_rad=0.0, braking_deceleration_rad_s2=2.0)
    offset = rng.normal(size=3) * 10 ** rng.uniform(-2.5, -1.5)
    g = rng.normal(size=N_JOINTS) * 10 ** rng.uniform(-1, 0)
    return q, np.zeros(N_JOINTS), limits, jl, offset, g


def test_torque_within_acceleration_bounds_keeps_the_plant_inside_its_limits():
    """Stopping condition: the plant's step (its own ABA) never leaves the limits.

    With SNS at full task scale, every joint it saturated is on its acceleration bound: that
    branch is reached (counted) by the states with a joint on a position limit.
    """
    reached = {'exact task': 0, 'sns joint on its bound': 0}

    @settings(max_examples=1000, deadline=None)
    @given(
        state=st.one_of(states_near_limits(), states_on_a_limit()),
        mode=st.sampled_from(['scale', 'sns']),
    )
    def inside(state, mode):
        q, v, limits, jl, offset, g = state
        task = compute_task_state(MODEL, MODEL.createData(), q, v, FID)
        bounds = acceleration_bounds(limits, q, v, DT, jl)
        x_d, zero = task.p_WE + offset, np.zeros(3)
        cfg = DynamicLawConfig(KP, KV, KN, (TAU_MAX,) * N_JOINTS, saturation=mode)
        cmd = dynamic_step(cfg, task, x_d, zero, zero, g, g, None, bounds)
        assume(not cmd.infeasible)
        assert np.all(np.abs(cmd.tau) <= TAU_MAX)
        plant = Plant(MODEL, PlantConfig(time_step_s=DT), q, v, FID)
        after = plant.step(cmd.tau)
        lo, hi = bounds
        tol = 1e-7 * (1.0 + np.abs(lo) + np.abs(hi))  # ABA vs the law's M and N: rounding only
        assert np.all(after.a >= lo - tol) and np.all(after.a <= hi + tol)
        slack = 1e-9
        assert np.all(after.q <= limits.upper_rad + slack)
        assert np.all(after.q >= limits.lower_rad - slack)
        assert np.all(np.abs(after.v) <= VMAX + slack)
        if mode == 'sns' and cmd.task_scale == 1.0 and cmd.damping == 0.0:
            # The task acceleration is realised exactly (the null term does not leak into it).
            reached['exact task'] += 1
            scale = 1.0 + np.abs(cmd.task_acceleration).max() + np.abs(after.a).max()
            np.testing.assert_allclose(task.J @ after.a, cmd.task_acceleration, atol=1e-8 * scale)
        if cmd.task_scale == 1.0 and cmd.sns_joints:  # (a scale < 1 blends them)
            reached['sns joint on its bound'] += 1
            event('SNS joints at full task scale')
            for j in cmd.sns_joints:
                assert min(abs(after.a[j] - lo[j]), abs(after.a[j] - hi[j])) <= tol[j]

    inside()
    assert reached['exact task'] >= 50 and reached['sns joint on its bound'] >= 20, reached


@settings(max_examples=500, deadline=None)
@given(state=states_near_limits())
def test_the_bounded_sns_law_is_sns_velocity_then_the_stacked_sat(state):
    """The law's bounded SNS branch (one compiled call) against its public parts.

    The composition the law spelled out in numpy before it was compiled: SNS
    (:func:`.sns.sns_velocity`) on the accelerations relative to the braking base when the
    task alone breaks a bound, then the stacked Sat of ``[τ; θddot]``.
    """
    q, v, limits, jl, offset, g = state
    task = compute_task_state(MODEL, MODEL.createData(), q, v, FID)
    a_lo, a_hi = acceleration_bounds(limits, q, v, DT, jl)
    cfg = DynamicLawConfig(KP, KV, KN, (TAU_MAX,) * N_JOINTS, saturation='sns')
    pinv = damped_pseudoinverse(task.J, cfg.singular_value_threshold, cfg.max_damping)
    x_d, zero = task.p_WE + offset, np.zeros(3)
    cmd = dynamic_step(cfg, task, x_d, zero, zero, g, g, pinv, (a_lo, a_hi))
    # The parts before Sat in numpy (eq. 53-55, gdot = g as passed above).
    J_pinv, P, n = pinv.J_pinv, pinv.null_projector, N_JOINTS
    a = cmd.task_acceleration
    qddot_R = J_pinv @ a
    inner = g + task.Jdot.T @ (J_pinv.T @ (J_pinv @ task.v_WE - g)) + KN * (P @ g - P @ v)
    tau_R, phi_N = task.M @ qddot_R + task.nle, P @ inner
    a_brake = np.minimum(np.maximum(a_lo, 0.0), a_hi)
    qddot_task, qddot_null, scale, joints = qddot_R, phi_N, 1.0, ()
    torques = not np.all((a_lo <= qddot_R) & (qddot_R <= a_hi))
    if torques:
        res = sns_velocity(
            task.J, a - task.J @ a_brake, inner, a_lo - a_brake, a_hi - a_brake, pinv,
            cfg.singular_value_threshold, cfg.max_damping,
        )  # fmt: skip
        qddot_task, qddot_null = a_brake + res.qdot_task, res.qdot_null
        scale, joints = res.task_scale, res.sns_joints
    rows = np.empty(2 * n), np.empty(2 * n), np.empty(2 * n), np.empty(2 * n)
    on = np.empty(n, dtype=np.int64)
    arrays = (tau_R, qddot_task, task.M @ phi_N, qddot_null, task.M, task.nle, a_brake)
    s, k, status, count = kernels().saturate_joint_rows(
        *arrays, np.full(n, TAU_MAX), a_lo, a_hi, torques, 1e-9, *rows, on
    )
    assert cmd.sns_joints == joints
    assert cmd.saturated_joints == tuple(on[:count].tolist())
    assert cmd.infeasible == (status == kernels().SATURATION_INFEASIBLE)
    np.testing.assert_allclose(cmd.tau, rows[0][:n], rtol=1e-9, atol=1e-9 * TAU_MAX)
    np.testing.assert_allclose(cmd.task_scale, scale * s, rtol=1e-9, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(state=states_near_limits())
def test_wide_acceleration_bounds_reproduce_the_papers_law_bit_for_bit(state):
    q, v, _, _, offset, g = state
    task = compute_task_state(MODEL, MODEL.createData(), q, v, FID)
    x_d = task.p_WE + offset
    paper = dynamic_step(config(), task, x_d, np.zeros(3), np.zeros(3), g, g)
    wide = (np.full(N_JOINTS, -1e12), np.full(N_JOINTS, 1e12))
    general = dynamic_step(config(), task, x_d, np.zeros(3), np.zeros(3), g, g, None, wide)
    np.testing.assert_array_equal(general.tau, paper.tau)
    assert (general.task_scale, general.null_scale) == (paper.task_scale, paper.null_scale)
    assert general.infeasible == paper.infeasible


def test_a_joint_too_fast_for_its_limit_is_braked_by_the_base():
    # Joint 0 0.1 rad before its limit, 2 mrad/s faster than the braking profile
    # sqrt(2 b d) allows: the law must decelerate it by 2 rad/s^2 (= b) this period
    # (joint 0's inertia is 73.5 kg m^2 here: 147 N m of the 300 available).
    limits = JointLimits(
        Q_START - 1.0, Q_START + np.array([0.1, 1, 1, 1]), np.full(4, VMAX), np.full(4, TAU_MAX)
    )
    jl = JointLimitConfig(position_margin_rad=0.0, braking_deceleration_rad_s2=2.0)
    v = np.array([np.sqrt(0.4) + 2e-3, 0.0, 0.0, 0.0])
    task = compute_task_state(MODEL, MODEL.createData(), Q_START, v, FID)
    bounds = acceleration_bounds(limits, Q_START, v, DT, jl)
    assert bounds[1][0] == pytest.approx(-2.0, rel=1e-9)  # must brake
    zero3, zero4 = np.zeros(3), np.zeros(4)
    cmd = dynamic_step(config(), task, task.p_WE, zero3, zero3, zero4, zero4, None, bounds)
    plant = Plant(MODEL, PlantConfig(time_step_s=DT), Q_START, v, FID)
    after = plant.step(cmd.tau)
    # The task (hold still) would let joint 0 coast on; the law scales it to brake in time.
    assert not cmd.infeasible and cmd.task_scale < 1.0
    assert after.a[0] <= -2.0 + 1e-9 and after.v[0] <= np.sqrt(2 * 2.0 * 0.1) + 1e-12


def test_sns_keeps_a_task_acceleration_that_task_scaling_slows_down():
    # Joint 0 may not accelerate (its bound is 0 both ways): scaling stops the whole task,
    # SNS holds joint 0 and accelerates the others.
    task = compute_task_state(MODEL, MODEL.createData(), Q_START, np.zeros(4), FID)
    x_d = task.p_WE + np.array([0.02, 0.02, 0.0])
    lo, hi = np.array([0.0, -50, -50, -50]), np.array([0.0, 50, 50, 50])
    zero3, zero4 = np.zeros(3), np.zeros(4)
    scaled = dynamic_step(config(), task, x_d, zero3, zero3, zero4, zero4, None, (lo, hi))
    cfg = DynamicLawConfig(KP, KV, KN, (TAU_MAX,) * N_JOINTS, saturation='sns')
    sns = dynamic_step(cfg, task, x_d, zero3, zero3, zero4, zero4, None, (lo, hi))
    assert scaled.task_scale == 0.0
    assert sns.task_scale == 1.0 and sns.sns_joints == (0,)
    qddot = np.linalg.solve(task.M, sns.tau - task.nle)
    assert abs(qddot[0]) < 1e-9
    np.testing.assert_allclose(task.J @ qddot, sns.task_acceleration, atol=1e-8)


@settings(max_examples=1000, deadline=None)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 9), torques=st.booleans())
def test_the_dynamic_laws_stacked_sat_kernel_is_saturate_bounds_and_joints_on_bound(
    seed, n, torques
):
    """``_kernels.saturate_joint_rows`` (the dynamic law's limits branch) is the numpy form.

    That is :func:`.saturation.saturate_bounds` on ``[τ; θddot]`` with the base
    ``[N + M a_b; a_b]`` and the joints of :func:`.saturation.joints_on_bound` folded modulo n;
    with ``torques`` the torque rows are ``M θddot + N`` and ``M θddot_N``. Bit for bit when
    there is nothing to multiply by M (a_b = 0 and the torque rows given: the paper's case).
    """
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    nle = rng.normal(size=n) * 10.0
    tau_task, tau_null = rng.normal(size=n) * 20.0, rng.normal(size=n) * 20.0
    qddot_task, qddot_null = rng.normal(size=n) * 50.0, rng.normal(size=n) * 50.0
    bound = rng.uniform(1.0, 40.0, n)
    a_lo, a_hi = -rng.uniform(0.0, 60.0, n), rng.uniform(0.0, 60.0, n)
    braking = rng.random() < 0.5
    if braking:
        a_lo[rng.random(n) < 0.3] = rng.uniform(0.0, 10.0)  # 0 outside: the base brakes
        a_hi = np.maximum(a_hi, a_lo)
    a_base = np.minimum(np.maximum(a_lo, 0.0), a_hi)
    if rng.random() < 0.3:  # some rows start on their bound
        tau_task[0], qddot_task[-1] = bound[0], a_hi[-1]
    if torques:  # the torque rows of the accelerations (what the kernel computes)
        tau_task, tau_null = M @ qddot_task + nle, M @ qddot_null
    rows_r = np.concatenate((tau_task, qddot_task))
    rows_z = np.concatenate((tau_null, qddot_null))
    base = np.concatenate((nle + M @ a_base, a_base))
    lower, upper = np.concatenate((-bound, a_lo)), np.concatenate((bound, a_hi))
    sat = saturate_bounds(rows_r, rows_z, lower, upper, bias=base)
    on = sorted(set((joints_on_bound(sat.command, lower, upper) % n).tolist()))
    command, z, lo, hi = np.empty(2 * n), np.empty(2 * n), np.empty(2 * n), np.empty(2 * n)
    joints = np.empty(n, dtype=np.int64)
    arrays = (tau_task, qddot_task, tau_null, qddot_null, M, nle, a_base, bound, a_lo, a_hi)
    outputs = (command, z, lo, hi, joints)
    s, k, status, count = kernels().saturate_joint_rows(*arrays, torques, 1e-9, *outputs)
    np.testing.assert_array_equal(lo, lower)
    np.testing.assert_array_equal(hi, upper)
    assert (status == kernels().SATURATION_INFEASIBLE) == sat.infeasible
    assert joints[:count].tolist() == on
    if not (braking or torques):
        np.testing.assert_array_equal(command, sat.command)
        np.testing.assert_array_equal(z, rows_z)
        assert (s, k) == (sat.task_scale, sat.null_scale)
    else:
        scale = 1e-12 * (1.0 + np.abs(rows_r).max() + np.abs(rows_z).max())
        np.testing.assert_allclose(command, sat.command, atol=scale)
        np.testing.assert_allclose(z, rows_z, atol=scale)
        assert s == pytest.approx(sat.task_scale, abs=1e-12)
        assert k == pytest.approx(sat.null_scale, abs=1e-12)
