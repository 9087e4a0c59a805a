"""Damped pseudoinverse of a full-row-rank task Jacobian and its null-space projector.

For an m x n Jacobian J (m <= n) with singular value decomposition ``J = U diag(σ) V^T``,

    J^+ = J^T (J J^T + λ² I)^{-1} = V diag(σ / (σ² + λ²)) U^T,

with the damping λ chosen from the smallest singular value σ_min (Nakamura and Hanafusa;
Maciejewski and Klein; Chiaverini's variable damping):

    λ² = (1 - (σ_min / ε)²) λ_max²   if σ_min < ε,    λ² = 0 otherwise.

Away from singularities (σ_min >= ε) this is the exact Moore-Penrose pseudoinverse: J J^+ = I,
and ``N = I - J^+ J`` is the orthogonal projector onto the null space of J. Near them the
damping bounds the gain: ``|J^+| = max σ / (σ² + λ²) <= min(1/σ_min, 1/(2λ))``; with
``λ_max = ε`` (the defaults) this is ``|J^+| <= 1/ε`` for every J, rank deficient or not, and
λ is continuous in σ_min (zero at σ_min = ε).

What damping does to the null space (λ > 0)
-------------------------------------------
``J^+ J = V diag(σ² / (σ² + λ²)) V^T`` is no longer a projector, so:

- ``J J^+ = U diag(σ² / (σ² + λ²)) U^T != I``: the primary task is under-realised along the
  weak direction (a tracking error the feedback has to absorb);
- ``N = I - J^+ J`` is still symmetric but not idempotent, and
  ``J N = U diag(σ λ² / (σ² + λ²)) V^T != 0``: a null-space term ``N g`` leaks into the task
  with task velocity ``|J N g| <= (λ / 2) |g|`` (the maximum of ``σ λ² / (σ² + λ²)`` over σ).
  :attr:`DampedPseudoinverse.null_leak_gain` reports that gain for the current J.

The proofs of the paper (Propositions 2 and 3) assume ``J J^+ = I``; they hold only where the
damping is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collidability_ros.core._compiled import as_kernel_array, call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError, InputError

__all__ = [
    'DEFAULT_SINGULAR_VALUE_THRESHOLD',
    'DEFAULT_MAX_DAMPING',
    'DampedPseudoinverse',
    'damped_pseudoinverse',
    'damping_from_sigma_min',
    'pseudoinverse_for',
]

kernels = lazy_kernels(__package__)

DEFAULT_SINGULAR_VALUE_THRESHOLD = 0.05
"""ε: smallest singular value of J [m/rad] below which damping starts."""

DEFAULT_MAX_DAMPING = 0.05
"""λ_max: damping [m/rad] reached at σ_min = 0."""


@dataclass(frozen=True)
class DampedPseudoinverse:
    """A damped pseudoinverse and what a caller needs to judge it.

    Attributes:
        J_pinv: J^+, shape (n, m) [rad/m for a position task].
        null_projector: I - J^+ J, shape (n, n) (exact null-space projector iff damping == 0).
        damping: λ >= 0 [m/rad]; 0 means J^+ is the exact Moore-Penrose pseudoinverse.
        sigma_min: Smallest singular value σ_min of J [m/rad].
        singular_values: σ of J, shape (m,), in decreasing order [m/rad].
    """

    J_pinv: np.ndarray
    null_projector: np.ndarray
    damping: float
    sigma_min: float
    singular_values: np.ndarray

    @property
    def damped(self) -> bool:
        """True when λ > 0, i.e. J J^+ != I and I - J^+ J is not a projector."""
        return self.damping > 0.0

    @property
    def null_leak_gain(self) -> float:
        """Gain of ``g -> J (I - J^+ J) g`` [m/rad]: 0 undamped, at most λ/2 damped."""
        lam2 = self.damping**2
        if lam2 == 0.0:
            return 0.0
        s = self.singular_values
        return float(np.max(s * lam2 / (s * s + lam2)))


def damping_from_sigma_min(sigma_min: float, threshold: float, max_damping: float) -> float:
    """λ [m/rad] for a smallest singular value σ_min (see the module docstring)."""
    return kernels().damping_from_sigma_min(float(sigma_min), float(threshold), float(max_damping))


def damped_pseudoinverse(
    J: np.ndarray,
    threshold: float = DEFAULT_SINGULAR_VALUE_THRESHOLD,
    max_damping: float = DEFAULT_MAX_DAMPING,
) -> DampedPseudoinverse:
    """Damped pseudoinverse ``J^+ = J^T (J J^T + λ² I)^{-1}`` of an m x n Jacobian (m <= n).

    Computed from a one-sided Jacobi SVD in one compiled call
    (:func:`._kernels.damped_pseudoinverse`; numpy's SVD alone cost ~9 µs of call overhead).

    Args:
        J: Task Jacobian, shape (m, n), m <= n.
        threshold: ε [m/rad], > 0: damping is applied when σ_min < ε.
        max_damping: λ_max [m/rad], >= 0: damping at σ_min = 0 (0 disables damping).

    Returns:
        The pseudoinverse, the projector I - J^+ J, λ and the extreme singular values.
    """
    if not threshold > 0.0:
        raise ConfigError('singular_value_threshold', threshold, 'a number > 0 [m/rad]')
    if not max_damping >= 0.0:
        raise ConfigError('max_damping', max_damping, 'a number >= 0 [m/rad]')
    if J.ndim != 2 or J.shape[0] > J.shape[1]:
        raise InputError('J', J.shape, 'expected an m x n matrix with m <= n')
    m, n = J.shape
    J_pinv, null_projector, sigma = np.empty((n, m)), np.empty((n, n)), np.empty(m)
    outputs = (J_pinv, null_projector, sigma)
    limits = (float(threshold), float(max_damping))
    lam = call_kernel(kernels().damped_pseudoinverse, (J,), *limits, *outputs)
    if lam < 0.0:
        J = as_kernel_array(J)  # reported as the kernel read it (float64)
        if lam == -2.0:
            raise InputError('J', J, 'not finite')
        raise InputError('J', J, 'rank deficient and damping disabled (max_damping == 0)')
    return DampedPseudoinverse(J_pinv, null_projector, lam, float(sigma[-1]), sigma)


def pseudoinverse_for(
    J: np.ndarray, pinv: DampedPseudoinverse | None, threshold: float, max_damping: float
) -> DampedPseudoinverse:
    """The pseudoinverse a control law uses for J: ``pinv`` if given, else computed here.

    A given ``pinv`` is trusted to be of J with these parameters; only its shape is checked.

    Raises:
        InputError: ``pinv`` is not of shape J^T, or (computing it) as
            :func:`damped_pseudoinverse`.
        ConfigError: as :func:`damped_pseudoinverse`.
    """
    if pinv is None:
        return damped_pseudoinverse(J, threshold, max_damping)
    if pinv.J_pinv.shape != J.T.shape:
        raise InputError('pinv', pinv.J_pinv.shape, f'J^+ of shape {J.T.shape}')
    return pinv
