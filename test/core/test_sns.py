"""Tests of collidability_ros.core.sns: saturation in the null space (Flacco et al. 2015)."""

from hypothesis import assume, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.saturation import saturate_bounds
from collidability_ros.core.sns import sns_velocity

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


@settings(max_examples=3000, deadline=None)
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
