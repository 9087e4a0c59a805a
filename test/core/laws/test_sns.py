"""Tests of collidability_ros.core.laws.sns: saturation in the null space (Flacco et al. 2015)."""

from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from sns_reference import sns_reference

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.laws.saturation import saturate_bounds
from collidability_ros.core.laws.sns import sns_velocity

EPS, LAMBDA = 0.05, 0.05  # the law's default pseudoinverse parameters


@st.composite
def tasks(draw):
    """(J, xdot, g, lower, upper): a 3-D task on 4-9 joints, 0 within the velocity bounds."""
    n = draw(st.integers(4, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    J = rng.normal(size=(3, n)) * 10.0 ** rng.uniform(0.0, 0.5)
    lower = -rng.uniform(0.0, 2.0, n)
    upper = rng.uniform(0.0, 2.0, n)
    lower[rng.random(n) < 0.15] = 0.0  # joints at a margin: one direction only
    xdot = rng.normal(size=3) * 10.0 ** rng.uniform(-1, 1)
    g = rng.normal(size=n) * 10.0 ** rng.uniform(-2, 1)
    return J, xdot, g, lower, upper


@st.composite
def general_tasks(draw):
    """(J, xdot, g, lower, upper, max_damping): m = 3 or 6 on m-9 joints, any conditioning.

    J may be near singular (a column scaled down, two rows nearly parallel) so that the
    reductions meet damped and rank-losing pseudoinverses; the bounds contain 0, some only on
    one side, some on neither (both 0) or unbounded on one side.
    """
    m = draw(st.sampled_from([3, 6]))
    n = draw(st.integers(m, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    J = rng.normal(size=(m, n)) * 10.0 ** rng.uniform(-1.0, 0.5)
    if rng.random() < 0.3:
        J[:, rng.integers(n)] *= 10.0 ** rng.uniform(-6, -1)
    if rng.random() < 0.2:
        J[1] = J[0] + 10.0 ** rng.uniform(-6, -2) * rng.normal(size=n)
    lower = -rng.uniform(0.0, 2.0, n)
    upper = rng.uniform(0.0, 2.0, n)
    lower[rng.random(n) < 0.15] = 0.0
    upper[rng.random(n) < 0.1] = 0.0
    upper[rng.random(n) < 0.05] = np.inf
    xdot = rng.normal(size=m) * 10.0 ** rng.uniform(-1, 1)
    g = rng.normal(size=n) * 10.0 ** rng.uniform(-2, 1)
    max_damping = draw(st.sampled_from([LAMBDA, 0.0]))
    return J, xdot, g, lower, upper, max_damping


@settings(max_examples=1000, deadline=None)
@given(task=general_tasks())
def test_compiled_sns_is_the_numpy_reference(task):
    """The one-kernel SNS equals Algorithm 1 written out in numpy (sns_reference.py)."""
    J, xdot, g, lower, upper, max_damping = task
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    res = sns_velocity(J, xdot, g, lower, upper, pinv, EPS, max_damping)
    ref = sns_reference(J, xdot, g, lower, upper, pinv, EPS, max_damping)
    assert res.sns_joints == ref.sns_joints and res.infeasible == ref.infeasible
    for x, y in ((res.command, ref.command), (res.qdot_task, ref.qdot_task)):
        np.testing.assert_allclose(x, y, rtol=1e-9, atol=1e-9 * (1.0 + np.abs(y).max()))
    g_scale = 1.0 + np.abs(g).max()
    np.testing.assert_allclose(res.qdot_null, ref.qdot_null, rtol=1e-9, atol=1e-9 * g_scale)
    assert res.task_scale == pytest.approx(ref.task_scale, rel=1e-9, abs=1e-12)
    # k of a null term that is rounding noise (m = n, or g along J^T) depends on the noise's
    # signs: compare the applied term there, k itself only for a null term above the noise.
    applied, applied_ref = res.null_scale * res.qdot_null, ref.null_scale * ref.qdot_null
    np.testing.assert_allclose(applied, applied_ref, rtol=1e-9, atol=1e-9 * g_scale)
    if np.abs(ref.qdot_null).max() > 1e-6 * g_scale:
        assert res.null_scale == pytest.approx(ref.null_scale, rel=1e-9, abs=1e-9)
    # Whatever the conditioning: within the bounds, saturated joints on theirs, scales in [0, 1].
    assert np.all(lower <= res.command) and np.all(res.command <= upper)
    assert 0.0 <= res.task_scale <= 1.0 and 0.0 <= res.null_scale <= 1.0
    for j in res.sns_joints:
        assert res.command[j] in (lower[j], upper[j]) and res.qdot_null[j] == 0.0
    assert len(set(res.sns_joints)) == len(res.sns_joints) <= max(J.shape[1] - J.shape[0], 0)


@settings(max_examples=800, deadline=None)
@given(task=general_tasks())
def test_undamped_sns_realises_the_scaled_task_and_its_null_term_does_not_leak(task):
    """Where the pseudoinverse SNS keeps (of J W) is undamped: ``J q̇_task = s ẋ``, ``J z = 0``."""
    J, xdot, g, lower, upper, max_damping = task
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    res = sns_velocity(J, xdot, g, lower, upper, pinv, EPS, max_damping)
    assume(not res.infeasible)
    weight = np.ones(J.shape[1])
    weight[list(res.sns_joints)] = 0.0
    assume(damped_pseudoinverse(J * weight, EPS, LAMBDA).damping == 0.0)
    scale = np.linalg.norm(J) * (np.abs(res.qdot_task).max() + np.abs(xdot).max() + 1.0)
    np.testing.assert_allclose(J @ res.qdot_task, res.task_scale * xdot, atol=1e-9 * scale)
    null_scale = np.linalg.norm(J) * (np.abs(res.qdot_null).max() + np.abs(g).max())
    np.testing.assert_allclose(J @ res.qdot_null, 0.0, atol=1e-9 * null_scale)
    # The command is the task part plus k z; the final clip moves it by rounding only.
    applied = res.qdot_task + res.null_scale * res.qdot_null
    np.testing.assert_allclose(res.command, applied, atol=1e-12 * (1.0 + np.abs(applied).max()))


def test_a_reduction_with_a_bad_parameter_raises_as_the_pseudoinverse_would():
    # The first reduction happens only when a bound is broken: the parameters are checked there.
    J, xdot = np.array([[1.0, 1.0, 1.0]]), np.array([3.0])
    lower, upper = np.full(3, -2.0), np.array([0.5, 2.0, 2.0])
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    with pytest.raises(ConfigError, match='max_damping'):
        sns_velocity(J, xdot, np.zeros(3), lower, upper, pinv, EPS, -1.0)
    with pytest.raises(ConfigError, match='singular_value_threshold'):
        sns_velocity(J, xdot, np.zeros(3), lower, upper, pinv, 0.0, LAMBDA)
    # No broken bound: no reduction, no check (as before).
    res = sns_velocity(J, 0.1 * xdot, np.zeros(3), lower, upper, pinv, EPS, -1.0)
    assert res.sns_joints == () and res.task_scale == 1.0


@settings(max_examples=1000, deadline=None)
@given(task=tasks())
def test_sns_never_breaks_a_bound_and_keeps_the_task_direction_exactly(task):
    J, xdot, g, lower, upper = task
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    assume(pinv.damping == 0.0)
    res = sns_velocity(J, xdot, g, lower, upper, pinv, EPS, LAMBDA)
    assert np.all(lower <= res.command) and np.all(res.command <= upper)
    assert 0.0 <= res.task_scale <= 1.0 and 0.0 <= res.null_scale <= 1.0
    # J q̇ = s ẋ: the task is kept exactly (scaled only as a whole), the null term does not leak.
    scale = np.linalg.norm(J) * (np.abs(upper).max() + np.abs(lower).max()) + np.linalg.norm(xdot)
    np.testing.assert_allclose(J @ res.command, res.task_scale * xdot, atol=1e-9 * scale)
    if res.task_scale == 1.0:
        np.testing.assert_allclose(J @ res.command, xdot, atol=1e-9 * scale)
    # Saturated joints sit on their bound and the null term leaves them there.
    for j in res.sns_joints:
        assert res.command[j] in (lower[j], upper[j])
        assert res.qdot_null[j] == 0.0
    assert len(set(res.sns_joints)) == len(res.sns_joints) <= J.shape[1] - 3
    # Never more task scaling than the paper's Sat with the same bounds.
    plain = saturate_bounds(pinv.J_pinv @ xdot, pinv.null_projector @ g, lower, upper)
    assert res.task_scale >= plain.task_scale


@settings(max_examples=1000, deadline=None)
@given(task=tasks())
def test_without_a_broken_bound_sns_is_the_papers_sat(task):
    J, xdot, g, lower, upper = task
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    r = pinv.J_pinv @ xdot
    assume(np.all((lower <= r) & (r <= upper)))
    res = sns_velocity(J, xdot, g, lower, upper, pinv, EPS, LAMBDA)
    plain = saturate_bounds(r, pinv.null_projector @ g, lower, upper)
    assert res.sns_joints == () and res.task_scale == 1.0
    np.testing.assert_array_equal(res.command, plain.command)
    assert res.null_scale == plain.null_scale


def test_sns_saturates_the_critical_joint_and_keeps_the_task_by_hand():
    # One task row on three joints: the minimum-norm solution [1, 1, 1] breaks joint 0's bound
    # 0.5; SNS holds joint 0 at 0.5 and shares the remaining 2.5 between joints 1 and 2.
    J, xdot = np.array([[1.0, 1.0, 1.0]]), np.array([3.0])
    lower, upper = np.full(3, -2.0), np.array([0.5, 2.0, 2.0])
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    res = sns_velocity(J, xdot, np.zeros(3), lower, upper, pinv, EPS, LAMBDA)
    assert res.sns_joints == (0,) and res.task_scale == 1.0
    np.testing.assert_allclose(res.command, [0.5, 1.25, 1.25], rtol=1e-14)
    assert saturate_bounds(pinv.J_pinv @ xdot, np.zeros(3), lower, upper).task_scale == 0.5
    # Infeasible even with saturation (max 0.5 + 2 + 2 = 4.5 < 6): scaled, never beyond bounds.
    res = sns_velocity(J, 2 * xdot, np.zeros(3), lower, upper, pinv, EPS, LAMBDA)
    assert res.task_scale == pytest.approx(0.75, rel=1e-14)
    np.testing.assert_allclose(res.command, [0.5, 2.0, 2.0], rtol=1e-14)


def test_sns_realises_almost_every_feasible_task_that_task_scaling_slows_down():
    """Random tasks ``ẋ = J q*`` with q* inside the bounds: SNS keeps s = 1 nearly always.

    The basic SNS is greedy, not optimal (Flacco et al. 2015 give Opt-SNS for that): on 3000
    such tasks an LP found 1611 feasible, SNS executed 1604 of them exactly, task scaling 844.
    """
    rng = np.random.default_rng(7)
    exact = scaled_exact = count = 0
    for _ in range(400):
        n = int(rng.integers(5, 9))
        J = rng.normal(size=(3, n))
        pinv = damped_pseudoinverse(J, EPS, LAMBDA)
        if pinv.damped:
            continue
        lower, upper = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n)
        q_star = lower + rng.uniform(0.0, 1.0, n) * (upper - lower)
        xdot = J @ q_star  # feasible by construction
        r = pinv.J_pinv @ xdot
        if np.all((lower <= r) & (r <= upper)):
            continue  # the minimum-norm solution is feasible: nothing to show
        count += 1
        res = sns_velocity(J, xdot, np.zeros(n), lower, upper, pinv, EPS, LAMBDA)
        exact += res.task_scale == 1.0
        scaled_exact += saturate_bounds(r, np.zeros(n), lower, upper).task_scale == 1.0
    assert count > 50 and scaled_exact == 0
    assert exact >= 0.9 * count


def test_zero_outside_the_bounds_falls_back_to_the_smallest_motion_back():
    J = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 0.0]])
    lower, upper = np.array([0.2, -1, -1, -1]), np.ones(4)
    pinv = damped_pseudoinverse(J, EPS, LAMBDA)
    res = sns_velocity(J, np.ones(3), np.ones(4), lower, upper, pinv, EPS, LAMBDA)
    assert res.infeasible and res.task_scale == 0.0
    np.testing.assert_array_equal(res.command, [0.2, 0.0, 0.0, 0.0])
