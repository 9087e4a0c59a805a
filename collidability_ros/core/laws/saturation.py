"""Saturation of a range-space command plus a null-space term (eq. 41 and eq. 63).

The paper commands ``u = r + Sat(z)``: ``r`` is the range-space (primary task) part, ``z`` the
null-space part, and

    Sat(z) = k z,    k = min(1, min_{z_i != 0} (sgn(z_i) b_i - r_i) / z_i),

the largest step along ``z`` that keeps every ``|u_i| <= b_i``. The formula assumes that ``r``
alone respects the bound (reading notes): otherwise ``k`` turns negative, reverses the
null-space term and still violates the bound. Here the primary task is scaled first, as in the
saturation-in-the-null-space schemes (Flacco, De Luca and Khatib):

1. Task scale s: the largest ``s in [0, 1]`` with ``|β_i + s (r_i - β_i)| <= b_i`` for all i,
   where β is the part of the command that cannot be scaled (0 for velocities; the bias
   ``N(q, v)`` for torques). If β alone violates a bound (e.g. gravity exceeds the torque limit)
   no s works: s = 0, the command is β clipped to the bound and ``infeasible`` is set.
2. Null scale k: eq. 41/63 applied to the scaled range part ``r_s = β + s (r - β)``, clamped to
   ``[0, 1]``.

Both steps are the same operation, :func:`max_feasible_step`.

Asymmetric bounds (joint position limits, issue 8): :func:`saturate_bounds` bounds the command
by ``lower_i <= u_i <= upper_i`` with ``lower <= upper``, the same two steps with
``sgn(z_i) b_i`` replaced by ``upper_i`` (z_i > 0) or ``lower_i`` (z_i < 0). Then 0 need not be
within the bounds (a joint beyond its position margin may only move back): without a bias,
``infeasible`` is set when 0 is outside them and the command is 0 clipped to the bounds (the
smallest motion back). With ``lower = -bound, upper = bound`` it is the paper's Sat exactly:
the ratios are the same floating-point operations (tested bit for bit against
:func:`saturate`).

Floating point: the two scales are exact ratios, so the bound can only be missed by rounding of
``r_s + k z`` (a few ulp of b). The command is clipped to ``[-b, b]`` at the end, so
``|u_i| <= b_i`` holds exactly; the clip moves a component by at most ``4 eps |b_i|`` (eps is
the machine epsilon), far below any physical resolution. When ``s == 1`` the range part is
returned untouched (``r_s`` is ``r`` itself, not ``β + (r - β)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collidability_ros.core._compiled import call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError, InputError, NumericalError

__all__ = [
    'SaturationResult',
    'max_feasible_step',
    'max_feasible_step_bounds',
    'saturate',
    'saturate_bounds',
    'joints_on_bound',
    'raise_on_status',
    'ON_BOUND_RTOL',
]

kernels = lazy_kernels(__package__)

ON_BOUND_RTOL = 1e-9
"""Relative tolerance of :func:`joints_on_bound`: the scales are exact ratios, so a command on a
bound can sit a few ulp inside it."""


@dataclass(frozen=True)
class SaturationResult:
    """The bounded command ``u = β + s (r - β) + k z`` and how it was obtained.

    Attributes:
        command: u, shape (n,), with ``|u_i| <= b_i`` for every i (units of the bound).
        task_scale: s in [0, 1]; 1 means the primary task is executed unchanged.
        null_scale: k in [0, 1]; the fraction of the null-space term applied.
        infeasible: True when the unscalable part β alone violates a bound (s = 0, clipped).
        saturated: True when anything was scaled or clipped (s < 1, k < 1 or infeasible).
    """

    command: np.ndarray
    task_scale: float
    null_scale: float
    infeasible: bool
    saturated: bool


def max_feasible_step(base: np.ndarray, direction: np.ndarray, bound: np.ndarray) -> float:
    """Largest ``k in [0, 1]`` with ``|base_i + k direction_i| <= bound_i`` for all i.

    This is the scale of eq. 41/63, ``min(1, min_{d_i != 0} (sgn(d_i) b_i - base_i) / d_i)``,
    clamped to [0, 1]: 0 when ``base`` is already on (or beyond) a bound that ``direction``
    pushes out of. It is exactly 1 when ``base + direction`` is within the bounds (the ratios
    are then >= 1 in floating point too: rounding is monotonic).

    Args:
        base: Starting point, shape (n,), assumed inside the bounds.
        direction: Step direction, shape (n,).
        bound: Symmetric bounds b > 0, shape (n,).
    """
    return call_kernel(kernels().max_feasible_step, (base, direction, bound))


def max_feasible_step_bounds(
    base: np.ndarray, direction: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> float:
    """Largest ``k in [0, 1]`` with ``lower_i <= base_i + k direction_i <= upper_i`` for all i.

    The asymmetric :func:`max_feasible_step` (same clamping, same exactness at 1).
    """
    return call_kernel(kernels().max_feasible_step_bounds, (base, direction, lower, upper))


def saturate(
    r: np.ndarray,
    z: np.ndarray,
    bound: np.ndarray,
    bias: np.ndarray | None = None,
) -> SaturationResult:
    """Bound ``r + z`` componentwise by ``bound``, scaling the task first, then the null term.

    Both steps and the final clip run in one compiled call (:func:`._kernels.saturate`; the
    numpy version spent ~15 µs in per-operation overhead for n = 7).

    Args:
        r: Range-space part, shape (n,) (joint velocity [rad/s] or torque [N m]); for torques
            it includes the bias: ``τ_R = M J^+ a + N``.
        z: Null-space part, shape (n,), same unit.
        bound: Bounds b, shape (n,), every entry > 0 (``inf`` for unbounded), same unit.
        bias: β, the part of r that must not be scaled (``N(q, v)`` for torques); None for 0.

    Returns:
        The command and the scales (see :class:`SaturationResult`).

    Raises:
        InputError: shapes differ or a bound is not > 0.
        NumericalError: r, z or bias is not finite (detected on the command: NaN propagates
            through the scales and the clip, and an infinite input yields 0 * inf = NaN).
    """
    _check_inputs(r, z, bound, bias)
    command = np.empty(r.shape)
    args = (r, z, bound, r if bias is None else bias)
    s, k, status = call_kernel(kernels().saturate, args, bias is not None, command)
    if status == kernels().SATURATION_BAD_BOUND:
        raise InputError('bound', bound, 'every bound must be > 0')
    if status == kernels().SATURATION_NOT_FINITE:
        raise NumericalError(f'non-finite saturated command {command}')
    if status == kernels().SATURATION_INFEASIBLE:
        return SaturationResult(command, 0.0, 0.0, True, True)
    return SaturationResult(command, s, k, False, s < 1.0 or k < 1.0)


def saturate_bounds(
    r: np.ndarray,
    z: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    bias: np.ndarray | None = None,
) -> SaturationResult:
    """Bound ``r + z`` componentwise by ``[lower, upper]``: task scale first, then null scale.

    Args:
        r: Range-space part, shape (n,) (or stacked constraint rows, see the dynamic law).
        z: Null-space part, shape (n,), same unit.
        lower: Lower bounds, shape (n,) (``-inf`` for none).
        upper: Upper bounds, shape (n,), ``lower <= upper`` (``inf`` for none).
        bias: β, the part of r that must not be scaled; None for 0.

    Returns:
        The command with ``lower_i <= u_i <= upper_i`` and the scales; ``infeasible`` when β
        (or 0 without a bias) is outside the bounds: the command is then β clipped.

    Raises:
        InputError: shapes differ or some ``lower_i > upper_i`` (or NaN).
        NumericalError: r, z or bias is not finite.
    """
    _check_inputs(r, z, lower, bias)
    if upper.shape != r.shape:
        raise InputError('upper', upper.shape, f'expected shape {r.shape}')
    command = np.empty(r.shape)
    args = (r, z, lower, upper, r if bias is None else bias)
    s, k, status = call_kernel(kernels().saturate_bounds, args, bias is not None, command)
    if status == kernels().SATURATION_BAD_BOUND:
        raise InputError('lower, upper', (lower, upper), 'need lower <= upper per entry')
    if status == kernels().SATURATION_NOT_FINITE:
        raise NumericalError(f'non-finite saturated command {command}')
    if status == kernels().SATURATION_INFEASIBLE:
        return SaturationResult(command, 0.0, 0.0, True, True)
    return SaturationResult(command, s, k, False, s < 1.0 or k < 1.0)


def joints_on_bound(
    command: np.ndarray, lower: np.ndarray, upper: np.ndarray, rtol: float = ON_BOUND_RTOL
) -> np.ndarray:
    """Indices i where ``command_i`` is on ``lower_i`` or ``upper_i`` within ``rtol (1 + |b|)``.

    The scales are exact ratios, so a command on a bound can sit a few ulp inside it. One
    compiled loop (:func:`._kernels.on_bound`; six numpy operations cost ~5 µs for n = 7).
    """
    out = np.empty(np.shape(command)[0], dtype=np.int64)
    count = call_kernel(kernels().on_bound, (command, lower, upper), float(rtol), out)
    return out[:count]


def _check_inputs(r, z, bound, bias) -> None:
    """Shapes agree (cheap: n is the number of joints); bounds are checked in the kernel."""
    if r.ndim != 1 or r.shape != z.shape or r.shape != bound.shape:
        raise InputError('r, z, bound', (r.shape, z.shape, bound.shape), 'need equal (n,) shapes')
    if bias is not None and bias.shape != r.shape:
        raise InputError('bias', bias.shape, f'expected shape {r.shape}')


def raise_on_status(
    status: int, sns_status: int, threshold: float, max_damping: float, bounds, command
) -> None:
    """Raise for the statuses of a law's compiled Sat (``SATURATION_*``, ``SNS_*``).

    Args:
        status: The saturation status.
        sns_status: The SNS status (``NO_SNS`` without SNS).
        threshold: ε of the law's pseudoinverse [m/rad] (named when SNS rejected it).
        max_damping: λ_max of the law's pseudoinverse [m/rad] (likewise).
        bounds: ``(lower, upper)`` as the kernel saw them (named on a bad bound).
        command: The command the kernel wrote (shown when it is not finite).

    Raises:
        ConfigError: SNS needed a reduced pseudoinverse with a bad ε or λ_max.
        InputError: some ``lower_i > upper_i``.
        NumericalError: the command is not finite.
    """
    k = kernels()
    if sns_status == k.SNS_BAD_THRESHOLD:
        raise ConfigError('singular_value_threshold', threshold, 'a number > 0 [m/rad]')
    if sns_status == k.SNS_BAD_MAX_DAMPING:
        raise ConfigError('max_damping', max_damping, 'a number >= 0 [m/rad]')
    if status == k.SATURATION_BAD_BOUND:
        raise InputError('lower, upper', bounds, 'need lower <= upper per entry')
    if status == k.SATURATION_NOT_FINITE:
        raise NumericalError(f'non-finite saturated command {command}')
