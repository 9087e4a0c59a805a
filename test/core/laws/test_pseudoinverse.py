"""Tests of collidability_ros.core.laws.pseudoinverse: exact off singularities, bounded near."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.core.laws.pseudoinverse import (
    DEFAULT_MAX_DAMPING,
    DEFAULT_SINGULAR_VALUE_THRESHOLD,
    damped_pseudoinverse,
    damping_from_sigma_min,
)

EPS = DEFAULT_SINGULAR_VALUE_THRESHOLD


def jacobian_with_singular_values(sigma, n, seed):
    """A random m x n matrix with the given singular values (m = len(sigma))."""
    rng = np.random.default_rng(seed)
    m = len(sigma)
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(sigma) @ V[:, :m].T


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(3, 8),
    seed=st.integers(0, 2**31),
    sigma=st.lists(st.floats(EPS * 1.001, 5.0), min_size=3, max_size=3),
)
def test_exact_moore_penrose_away_from_singularities(n, seed, sigma):
    J = jacobian_with_singular_values(sorted(sigma, reverse=True), n, seed)
    p = damped_pseudoinverse(J)
    assert p.damping == 0.0 and not p.damped and p.null_leak_gain == 0.0
    np.testing.assert_allclose(J @ p.J_pinv, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(p.J_pinv, np.linalg.pinv(J), atol=1e-9)
    N = p.null_projector
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-9)
    np.testing.assert_allclose(N @ N, N, atol=1e-9)
    np.testing.assert_allclose(N, N.T, atol=1e-12)
    np.testing.assert_allclose(p.sigma_min, min(sigma), rtol=1e-9)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(3, 8),
    seed=st.integers(0, 2**31),
    sigma_small=st.floats(0.0, EPS * 0.999),
    sigma_big=st.lists(st.floats(EPS, 5.0), min_size=2, max_size=2),
)
def test_damped_near_singularities_with_bounded_gain_and_leak(n, seed, sigma_small, sigma_big):
    sigma = [*sorted(sigma_big, reverse=True), sigma_small]
    J = jacobian_with_singular_values(sigma, n, seed)
    p = damped_pseudoinverse(J)
    lam = p.damping
    assert lam > 0.0 and p.damped
    ratio = p.sigma_min / EPS
    np.testing.assert_allclose(lam**2, (1 - ratio**2) * DEFAULT_MAX_DAMPING**2, rtol=1e-6)
    # The gain bound of the module docstring (λ_max = ε by default): |J^+| <= 1/ε.
    assert np.linalg.norm(p.J_pinv, 2) <= 1.0 / EPS * (1 + 1e-9)
    # The definition J^T (J J^T + λ² I)^{-1}.
    np.testing.assert_allclose(
        p.J_pinv, J.T @ np.linalg.inv(J @ J.T + lam**2 * np.eye(3)), rtol=1e-6, atol=1e-9
    )
    # What damping does to the null space: leak |J N g| <= null_leak_gain |g| <= λ/2 |g|.
    N = p.null_projector
    leak = np.linalg.norm(J @ N, 2)
    np.testing.assert_allclose(leak, p.null_leak_gain, rtol=1e-6, atol=1e-12)
    assert p.null_leak_gain <= lam / 2 * (1 + 1e-9)
    np.testing.assert_allclose(N, N.T, atol=1e-12)


def test_rank_deficient_jacobian_gets_full_damping_and_finite_inverse():
    J = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    p = damped_pseudoinverse(J)
    assert p.sigma_min == 0.0
    assert p.damping == pytest.approx(DEFAULT_MAX_DAMPING)
    assert np.isfinite(p.J_pinv).all()
    np.testing.assert_allclose(p.J_pinv[:, 2], 0.0)


def test_damping_is_continuous_at_the_threshold():
    assert damping_from_sigma_min(EPS, EPS, 0.1) == 0.0
    assert damping_from_sigma_min(EPS * (1 - 1e-9), EPS, 0.1) < 1e-5
    assert damping_from_sigma_min(0.0, EPS, 0.1) == 0.1


def test_invalid_arguments():
    J = np.eye(3, 4)
    with pytest.raises(ConfigError):
        damped_pseudoinverse(J, threshold=0.0)
    with pytest.raises(ConfigError):
        damped_pseudoinverse(J, max_damping=-1.0)
    with pytest.raises(InputError):
        damped_pseudoinverse(np.eye(4, 3))
    with pytest.raises(InputError):
        damped_pseudoinverse(np.zeros((3, 4)), max_damping=0.0)
