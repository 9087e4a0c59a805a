"""Property tests of collidability_ros.core.laws.saturation (eq. 41, eq. 63, task scaling)."""

from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.exceptions import InputError, NumericalError
from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.laws.saturation import (
    max_feasible_step,
    max_feasible_step_bounds,
    saturate,
    saturate_bounds,
)


@st.composite
def problems(draw, biased=False):
    """(r, z, bound, bias) with random n, magnitudes across several decades."""
    n = draw(st.integers(1, 9))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    scale = 10.0 ** draw(st.integers(-2, 3))
    bound = scale * rng.uniform(0.1, 2.0, n)
    r = scale * rng.normal(size=n) * 10.0 ** rng.uniform(-2, 1, n)
    z = scale * rng.normal(size=n) * 10.0 ** rng.uniform(-3, 2)
    z[rng.random(n) < 0.2] = 0.0
    bias = scale * rng.normal(size=n) * 10.0 ** rng.uniform(-2, 0.5) if biased else None
    return r, z, bound, bias


@settings(max_examples=1000, deadline=None)
@given(problem=problems())
def test_velocity_sat_bounds_always_hold_and_scales_are_in_unit_interval(problem):
    r, z, bound, _ = problem
    res = saturate(r, z, bound)
    assert np.all(np.abs(res.command) <= bound)
    assert 0.0 <= res.task_scale <= 1.0 and 0.0 <= res.null_scale <= 1.0
    assert not res.infeasible
    np.testing.assert_allclose(
        res.command, res.task_scale * r + res.null_scale * z, rtol=1e-12, atol=1e-12 * bound.max()
    )
    assert res.saturated == (res.task_scale < 1.0 or res.null_scale < 1.0)
    # The final clip only removes rounding: at most 4 eps |b_i| (module docstring).
    unclipped = res.task_scale * r + res.null_scale * z
    assert np.all(np.abs(res.command - unclipped) <= 4 * np.finfo(float).eps * bound)


@settings(max_examples=1000, deadline=None)
@given(problem=problems())
def test_feasible_task_is_left_intact(problem):
    r, z, bound, _ = problem
    r = np.clip(r, -bound, bound)
    res = saturate(r, z, bound)
    assert res.task_scale == 1.0
    r_part = res.command - res.null_scale * z
    np.testing.assert_allclose(r_part, r, rtol=1e-13, atol=1e-13 * bound.max())
    if np.all(np.abs(r + z) <= bound):
        assert res.null_scale == 1.0
        np.testing.assert_array_equal(res.command, r + z)


@st.composite
def saturating_problems(draw):
    """(r, z, bound, None) that must saturate, drawn half and half.

    Either r within the bounds and z pushing r + z past one (null scale < 1), or r itself
    past one (task scale < 1).
    """
    n = draw(st.integers(1, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    scale = 10.0 ** draw(st.integers(-2, 3))
    bound = scale * rng.uniform(0.1, 2.0, n)
    i = int(rng.integers(n))
    if draw(st.booleans()):
        r = bound * rng.uniform(-0.9, 0.9, n)
        z = scale * rng.normal(size=n) * 10.0 ** rng.uniform(-3, 0)
        # component i of r + z ends beyond its bound by 1 % to 10x the bound
        z[i] = np.sign(rng.normal() or 1.0) * bound[i] * (1.0 + 10.0 ** rng.uniform(-2, 1))
        z[i] -= r[i]
    else:
        r = scale * rng.normal(size=n)
        r[i] = np.sign(rng.normal() or 1.0) * bound[i] * (1.0 + 10.0 ** rng.uniform(-2, 1))
        z = scale * rng.normal(size=n) * 10.0 ** rng.uniform(-3, 0)
    return r, z, bound, None


def test_null_scale_is_maximal():
    """A slightly larger null scale (or task scale, when the null term is 0) violates a bound.

    Both branches are reached (counted): the random problems and ones drawn to saturate.
    """
    reached = {'null': 0, 'task': 0}

    @settings(max_examples=1000, deadline=None)
    @given(problem=st.one_of(problems(), saturating_problems()))
    def maximal(problem):
        r, z, bound, _ = problem
        res = saturate(r, z, bound)
        if res.null_scale < 1.0:
            reached['null'] += 1
            event('null scale < 1')
            bigger = res.task_scale * r + (res.null_scale + 1e-6) * z
            assert np.any(np.abs(bigger) > bound * (1 + 1e-12))
        if res.task_scale < 1.0:
            reached['task'] += 1
            event('task scale < 1')
            assert np.any(np.abs((res.task_scale + 1e-6) * r) > bound)

    maximal()
    # A few hundred of each in 2000 examples (measured: 1305 and 1100).
    assert reached['null'] >= 200 and reached['task'] >= 200, reached


@settings(max_examples=1000, deadline=None)
@given(problem=problems(biased=True))
def test_torque_sat_scales_only_the_scalable_part_and_flags_infeasible_bias(problem):
    r, z, bound, bias = problem
    res = saturate(r, z, bound, bias=bias)
    assert np.all(np.abs(res.command) <= bound)
    assert 0.0 <= res.task_scale <= 1.0 and 0.0 <= res.null_scale <= 1.0
    if np.any(np.abs(bias) > bound):
        assert res.infeasible and res.task_scale == 0.0 and res.null_scale == 0.0
        np.testing.assert_array_equal(res.command, np.clip(bias, -bound, bound))
        return
    assert not res.infeasible
    expected = bias + res.task_scale * (r - bias) + res.null_scale * z
    np.testing.assert_allclose(res.command, expected, rtol=1e-10, atol=1e-10 * bound.max())
    if np.all(np.abs(r) <= bound):
        assert res.task_scale == 1.0
        np.testing.assert_allclose(res.command - res.null_scale * z, r, atol=1e-13 * bound.max())


@settings(max_examples=1000, deadline=None)
@given(
    n=st.integers(3, 8),
    seed=st.integers(0, 2**31),
    r_scale=st.floats(0.01, 30.0),
    g_scale=st.floats(0.01, 300.0),
)
def test_saturated_null_term_stays_in_the_null_space(n, seed, r_scale, g_scale):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3, n))
    p = damped_pseudoinverse(J)
    assume(p.damping == 0.0)
    bound = rng.uniform(0.5, 3.0, n)
    r = p.J_pinv @ (r_scale * rng.normal(size=3))
    z = p.null_projector @ (g_scale * rng.normal(size=n))
    res = saturate(r, z, bound)
    # J (command - s r) = k J N g = 0: the null-space part never disturbs the task.
    residual = J @ (res.command - res.task_scale * r)
    assert np.linalg.norm(residual) <= 1e-9 * (1 + np.linalg.norm(z)) * np.linalg.norm(J)
    # And the task velocity is the scaled command: J command = s J r.
    np.testing.assert_allclose(J @ res.command, res.task_scale * (J @ r), atol=1e-8 * g_scale)


def test_paper_formula_would_reverse_the_null_term_when_the_task_alone_is_infeasible():
    r, z, bound = np.array([4.0, 0.0]), np.array([1.0, 1.0]), np.array([3.0, 3.0])
    k_paper = min(1.0, min((np.sign(z) * bound - r) / z))
    assert k_paper < 0.0  # eq. 41 as printed: negative scale, |r + k z| = 5 > 3.
    res = saturate(r, z, bound)
    assert res.task_scale == pytest.approx(0.75)
    assert res.null_scale == 0.0
    np.testing.assert_allclose(res.command, [3.0, 0.0])


def test_max_feasible_step_edge_cases():
    b = np.array([1.0, 2.0])
    assert max_feasible_step(np.zeros(2), np.zeros(2), b) == 1.0
    assert max_feasible_step(np.array([1.0, 0.0]), np.array([1.0, 0.0]), b) == 0.0
    assert max_feasible_step(np.array([1.0, 0.0]), np.array([-1.0, 0.0]), b) == 1.0
    assert max_feasible_step(np.zeros(2), np.array([0.0, 4.0]), b) == 0.5
    assert saturate(np.ones(2), np.ones(2), np.array([np.inf, np.inf])).null_scale == 1.0


@pytest.mark.filterwarnings('ignore:invalid value encountered:RuntimeWarning')
def test_invalid_inputs():
    one = np.ones(3)
    with pytest.raises(InputError):
        saturate(one, np.ones(2), one)
    with pytest.raises(InputError):
        saturate(one, one, np.array([1.0, 0.0, 1.0]))
    with pytest.raises(NumericalError):
        saturate(np.array([np.nan, 0.0, 0.0]), one, one)
    with pytest.raises(NumericalError):
        saturate(one * 0.1, np.array([np.inf, 0.0, 0.0]), one)
    with pytest.raises(NumericalError):
        saturate(one * 0.1, one, one, bias=np.array([np.nan, 0.0, 0.0]))


# --- asymmetric bounds (joint position limits, issue 8) ------------------------------------------


@st.composite
def asymmetric_problems(draw, biased=False, zero_inside=True):
    """(r, z, lower, upper, bias): bounds of any sign; 0 inside them when ``zero_inside``."""
    r, z, bound, bias = draw(problems(biased=biased))
    n = r.size
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    width = bound * rng.uniform(0.05, 2.0, n)
    if zero_inside:
        lower = -width * rng.uniform(0.0, 1.0, n)
        lower[rng.random(n) < 0.2] = 0.0  # a joint at its margin: no motion that way
    else:
        lower = bound * rng.uniform(-1.5, 1.0, n)
    upper = lower + width
    upper[rng.random(n) < 0.1] = np.inf
    return r, z, lower, upper, bias


@settings(max_examples=1000, deadline=None)
@given(problem=problems(biased=False), biased=st.booleans(), seed=st.integers(0, 2**31))
def test_symmetric_bounds_give_the_papers_sat_bit_for_bit(problem, biased, seed):
    r, z, bound, _ = problem
    bias = None
    if biased:
        bias = np.random.default_rng(seed).normal(size=r.size) * bound * 0.7
    paper = saturate(r, z, bound, bias=bias)
    general = saturate_bounds(r, z, -bound, bound, bias=bias)
    np.testing.assert_array_equal(general.command, paper.command)
    assert general.task_scale == paper.task_scale and general.null_scale == paper.null_scale
    assert general.infeasible == paper.infeasible and general.saturated == paper.saturated
    base = np.clip(r, -bound, bound)
    assert max_feasible_step_bounds(base, z, -bound, bound) == max_feasible_step(base, z, bound)


@settings(max_examples=1000, deadline=None)
@given(problem=asymmetric_problems(), biased=st.booleans())
def test_asymmetric_sat_keeps_every_bound_and_is_maximal(problem, biased):
    r, z, lower, upper, _ = problem
    bias = None
    if biased:  # a bias inside the bounds (the dynamic law's braking base)
        bias = lower + (np.minimum(upper, lower + 10.0) - lower) * 0.5
    res = saturate_bounds(r, z, lower, upper, bias=bias)
    assert np.all(lower <= res.command) and np.all(res.command <= upper)
    assert not res.infeasible
    assert 0.0 <= res.task_scale <= 1.0 and 0.0 <= res.null_scale <= 1.0
    beta = np.zeros_like(r) if bias is None else bias
    expected = beta + res.task_scale * (r - beta) + res.null_scale * z
    scale = np.abs(np.concatenate((r, z, beta))).max() + 1.0
    np.testing.assert_allclose(res.command, expected, rtol=1e-10, atol=1e-10 * scale)
    # Maximality: a slightly larger scale breaks some bound (beyond rounding).
    tol = 1e-13 * scale
    if res.null_scale < 1.0:
        bigger = expected + 1e-6 * z
        assert np.any((bigger > upper + tol) | (bigger < lower - tol))
    if res.task_scale < 1.0:
        bigger = beta + (res.task_scale + 1e-6) * (r - beta)
        assert np.any((bigger > upper + tol) | (bigger < lower - tol))


@settings(max_examples=1000, deadline=None)
@given(problem=asymmetric_problems(zero_inside=False))
def test_zero_outside_the_bounds_is_infeasible_and_moves_back_least(problem):
    r, z, lower, upper, _ = problem
    res = saturate_bounds(r, z, lower, upper)
    outside = np.any((lower > 0.0) | (upper < 0.0))
    assert res.infeasible == outside
    assert np.all(lower <= res.command) and np.all(res.command <= upper)
    if outside:
        np.testing.assert_array_equal(res.command, np.clip(0.0, lower, upper))


def test_asymmetric_example_by_hand():
    # Joint 0 may only move in [-0.5, 0]; the task asks +1 there: s = 0, and z pushes back.
    lower, upper = np.array([-0.5, -2.0]), np.array([0.0, 2.0])
    res = saturate_bounds(np.array([1.0, 1.0]), np.array([-1.0, 0.0]), lower, upper)
    assert res.task_scale == 0.0 and res.null_scale == 0.5
    np.testing.assert_array_equal(res.command, [-0.5, 0.0])
    with pytest.raises(InputError):
        saturate_bounds(np.ones(2), np.ones(2), upper, lower)
