"""Compiled kernels of the laws (Numba; private): pseudoinverse, Sat, SNS and the law steps.

Called by :mod:`.pseudoinverse`, :mod:`.saturation`, :mod:`.sns`, :mod:`.task`,
:mod:`.kinematic_law` and :mod:`.dynamic_law` through their lazy ``kernels()``
(:func:`.._compiled.lazy_kernels`). Conventions and the shared helpers:
:mod:`.._kernel_math`.
"""

from __future__ import annotations

import math

from numba import float64, int64, njit, types
import numpy as np

from .._kernel_math import _IM, _IV, _M, _OPTIONS, _V, _helper

__all__ = [
    'damping_from_sigma_min',
    'damped_pseudoinverse',
    'max_feasible_step',
    'SATURATION_OK',
    'SATURATION_INFEASIBLE',
    'SATURATION_NOT_FINITE',
    'SATURATION_BAD_BOUND',
    'saturate',
    'kinematic_scale_step',
    'dynamic_parts',
    'on_bound',
    'max_feasible_step_bounds',
    'saturate_bounds',
    'bounds_contain',
    'all_within',
    'task_scaling',
    'all_finite',
    'SNS_OK',
    'SNS_FALLBACK',
    'SNS_BAD_THRESHOLD',
    'SNS_BAD_MAX_DAMPING',
    'sns',
    'NO_SNS',
    'kinematic_bounded_step',
    'saturate_joint_rows',
    'dynamic_bounded_step',
]


# --- damped pseudoinverse (one-sided Jacobi SVD) -------------------------------------------------


@njit(float64(float64, float64, float64), **_OPTIONS)
def damping_from_sigma_min(sigma_min, threshold, max_damping):
    """λ = λ_max sqrt(1 - (σ_min/ε)²) for σ_min < ε, else 0 (see :mod:`.pseudoinverse`)."""
    if sigma_min >= threshold:
        return 0.0
    ratio = sigma_min / threshold
    return max_damping * math.sqrt(1.0 - ratio * ratio)


@njit(float64(_IM, float64, float64, _M, _M, _V), **_OPTIONS)
def damped_pseudoinverse(J, threshold, max_damping, J_pinv, null_projector, sigma):
    """``J^+ = V diag(σ/(σ²+λ²)) U^T`` and ``I - J^+ J`` into the outputs; returns λ.

    The SVD is one-sided Jacobi (Hestenes) on the m rows of J (m <= n): plane rotations
    ``A <- G^T A``, ``U <- U G`` until the rows of A are orthogonal to working precision; then
    ``J = U A``, ``σ_i = |A_i|`` and ``V^T`` has rows ``A_i / σ_i``, so that
    ``J^+ = sum_i A_i^T U_i^T / (σ_i² + λ²)`` (no division by σ_i: rank-deficient rows are
    exactly zero). Jacobi is accurate to a few ulp in each singular value; for m = 3 it
    converges in 3-6 sweeps. Returns -1.0 when J is rank deficient and damping is disabled,
    -2.0 when J is not finite.
    """
    m, n = J.shape
    A = J.copy()
    U = np.eye(m)
    for _sweep in range(100):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = beta = gamma = 0.0
                for k in range(n):
                    alpha += A[p, k] * A[p, k]
                    beta += A[q, k] * A[q, k]
                    gamma += A[p, k] * A[q, k]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(n):
                    ap, aq = A[p, k], A[q, k]
                    A[p, k] = c * ap - s * aq
                    A[q, k] = s * ap + c * aq
                for k in range(m):
                    up, uq = U[k, p], U[k, q]
                    U[k, p] = c * up - s * uq
                    U[k, q] = s * up + c * uq
        if not rotated:
            break
    # Singular values in decreasing order (selection sort of the row norms).
    order = np.arange(m)
    norms = np.empty(m)
    for i in range(m):
        acc = 0.0
        for k in range(n):
            acc += A[i, k] * A[i, k]
        norms[i] = math.sqrt(acc)
    for i in range(m):
        best = i
        for j in range(i + 1, m):
            if norms[order[j]] > norms[order[best]]:
                best = j
        order[i], order[best] = order[best], order[i]
        sigma[i] = norms[order[i]]
    if not math.isfinite(sigma[0] + sigma[m - 1]):
        return -2.0
    sigma_min = sigma[m - 1]
    lam = damping_from_sigma_min(sigma_min, threshold, max_damping)
    if lam == 0.0 and sigma_min == 0.0:
        return -1.0
    lam2 = lam * lam
    for k in range(n):
        for r in range(m):
            J_pinv[k, r] = 0.0
    for i in range(m):
        row = order[i]
        scale = 1.0 / (sigma[i] * sigma[i] + lam2)
        for k in range(n):
            a_k = A[row, k] * scale
            for r in range(m):
                J_pinv[k, r] += a_k * U[r, row]
    for k in range(n):
        for c in range(n):
            acc = 0.0
            for r in range(m):
                acc += J_pinv[k, r] * J[r, c]
            null_projector[k, c] = (1.0 if k == c else 0.0) - acc
    return lam


# --- saturation (eq. 41 and 63 with task scaling) ------------------------------------------------


@njit(float64(_IV, _IV, _IV), **_OPTIONS)
def max_feasible_step(base, direction, bound):
    """Largest ``k in [0, 1]`` with ``|base_i + k direction_i| <= bound_i`` (see .saturation).

    A NaN ratio gives 0 (as the minimum of ratios containing NaN would).
    """
    k = math.inf
    moving = False
    for i in range(direction.shape[0]):
        d = direction[i]
        if d != 0.0:
            moving = True
            ratio = (math.copysign(bound[i], d) - base[i]) / d
            if math.isnan(ratio):
                return 0.0
            if ratio < k:
                k = ratio
    if not moving or k >= 1.0:
        return 1.0
    return k if k > 0.0 else 0.0


@_helper
def _clip(x, bound):
    """Clip x to [-bound, bound]; NaN stays NaN."""
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


SATURATION_OK = 0
SATURATION_INFEASIBLE = 1
SATURATION_NOT_FINITE = 2
SATURATION_BAD_BOUND = 3


@njit(types.Tuple((float64, float64, int64))(_IV, _IV, _IV, _IV, types.boolean, _V), **_OPTIONS)
def saturate(r, z, bound, bias, has_bias, command):
    """``command = clip(r_s + k z)`` with task scale s and null scale k (see .saturation).

    Returns ``(s, k, status)``, status one of the ``SATURATION_*`` codes: infeasible (the bias
    alone violates a bound; command is the bias clipped, s = k = 0), not finite (command), or a
    bound that is not > 0 (nothing computed).
    """
    n = r.shape[0]
    for i in range(n):
        if not bound[i] > 0.0:
            return 0.0, 0.0, SATURATION_BAD_BOUND
    r_s = np.empty(n)
    if not has_bias:
        s = max_feasible_step(np.zeros(n), r, bound)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else s * r[i]
    else:
        infeasible = False
        for i in range(n):
            if abs(bias[i]) > bound[i]:
                infeasible = True
        if infeasible:
            status = SATURATION_INFEASIBLE
            for i in range(n):
                command[i] = _clip(bias[i], bound[i])
                if not math.isfinite(command[i]):
                    status = SATURATION_NOT_FINITE
            return 0.0, 0.0, status
        d = np.empty(n)
        for i in range(n):
            d[i] = r[i] - bias[i]
        s = max_feasible_step(bias, d, bound)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else bias[i] + s * d[i]
    k = max_feasible_step(r_s, z, bound)
    status = SATURATION_OK
    for i in range(n):
        command[i] = _clip(r_s[i] + k * z[i], bound[i])
        if not math.isfinite(command[i]):
            status = SATURATION_NOT_FINITE
    return s, k, status


@_helper
def _kinematic_parts(
    J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
):
    """The kinematic law's parts before Sat, in a fixed loop order.

    ``e = x_d - p_WE``, ``xdot_cmd = xdot_d + gain e``, ``qdot_R = J^+ xdot_cmd`` and
    ``qdot_N = (I - J^+ J) g``.
    """
    m, n = x_d.shape[0], g.shape[0]
    for i in range(m):
        e[i] = x_d[i] - p_WE[i]
        xdot_cmd[i] = xdot_d[i] + gain * e[i]
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += J_pinv[j, i] * xdot_cmd[i]
        qdot_R[j] = acc
        acc = 0.0
        for i in range(n):
            acc += null_projector[j, i] * g[i]
        qdot_N[j] = acc


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IM, _IM, _IV, _IV, _IV, float64, _IV, _IV, float64, _V, _V, _V, _V, _V, _V, int64[::1]
    ),
    **_OPTIONS,
)
def kinematic_scale_step(
    J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, bound, rtol,
    e, xdot_cmd, qdot_R, qdot_N, applied, command, at_bound,
):  # fmt: skip
    """The kinematic law with the paper's symmetric Sat, from the error to the bounded command.

    :func:`_kinematic_parts`, then ``command`` and the scales as :func:`saturate` without
    bias, ``applied = k qdot_N``, and ``at_bound[:count]`` the joints whose command is on
    ``+-bound`` within ``rtol (1 + bound)`` (as ``saturation.joints_on_bound``): one call for
    what took about a dozen numpy operations. Returns ``(s, k, status, count)``; with a status
    other than ``SATURATION_OK`` neither ``applied`` nor ``at_bound`` is written (count 0).
    """
    _kinematic_parts(
        J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
    )
    s, k, status = saturate(qdot_R, qdot_N, bound, bound, False, command)
    count = 0
    if status == SATURATION_OK:
        for j in range(g.shape[0]):
            applied[j] = k * qdot_N[j]
            tol = rtol * (1.0 + abs(bound[j]))
            if command[j] >= bound[j] - tol or command[j] <= -bound[j] + tol:
                at_bound[count] = j
                count += 1
    return s, k, status, count


@njit(
    types.void(
        _IM, _IM, _IM, _IV, _IM, _IV, _IV, _IV, _IV,
        _IV, _IV, _IV, _IV, _IV, float64, float64, float64,
        _V, _V, _V, _V, _V, _V, _V, _V, _V, _V, _V,
    ),
    **_OPTIONS,
)  # fmt: skip
def dynamic_parts(
    J_pinv, P, M, nle, Jdot, Jdot_v, v_WE, v, p_WE,
    x_d, xdot_d, xddot_d, g, gdot, position_gain, velocity_gain, nullspace_gain,
    e, edot, a, qddot_R, tau_R, qdot_R, qdot_N, edot_N, inner, phi_N, tau_N,
):  # fmt: skip
    """The dynamic law's parts before Sat (eq. 53-58; see ``dynamic_law.dynamic_step``).

    ``e = x_d - p_WE``, ``edot = xdot_d - v_WE``,
    ``a = xddot_d + K_v edot + K_p e - Jdot v``, ``qddot_R = J^+ a``, ``tau_R = M qddot_R + N``;
    ``qdot_R = J^+ v_WE``, ``qdot_N = P v``, ``edot_N = P g - qdot_N``,
    ``inner = gdot + Jdot^T (J^+)^T (qdot_R - g) + K_N edot_N``, ``phi_N = P inner``,
    ``tau_N = M phi_N``, with ``P = I - J^+ J``: one call for about twenty numpy operations.
    """
    m, n = x_d.shape[0], v.shape[0]
    for i in range(m):
        e[i] = x_d[i] - p_WE[i]
        edot[i] = xdot_d[i] - v_WE[i]
        a[i] = xddot_d[i] + velocity_gain * edot[i] + position_gain * e[i] - Jdot_v[i]
    for j in range(n):
        acc_a = acc_v = 0.0
        for i in range(m):
            acc_a += J_pinv[j, i] * a[i]
            acc_v += J_pinv[j, i] * v_WE[i]
        qddot_R[j], qdot_R[j] = acc_a, acc_v
    y = np.zeros(m)  # (J^+)^T (qdot_R - g)
    for j in range(n):
        d = qdot_R[j] - g[j]
        for i in range(m):
            y[i] += J_pinv[j, i] * d
    for j in range(n):
        acc_tau = acc_v = acc_g = acc_c = 0.0
        for k in range(n):
            acc_tau += M[j, k] * qddot_R[k]
            acc_v += P[j, k] * v[k]
            acc_g += P[j, k] * g[k]
        for i in range(m):
            acc_c += Jdot[i, j] * y[i]
        tau_R[j] = acc_tau + nle[j]
        qdot_N[j] = acc_v
        edot_N[j] = acc_g - acc_v
        inner[j] = gdot[j] + acc_c + nullspace_gain * edot_N[j]
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += P[j, k] * inner[k]
        phi_N[j] = acc
    for j in range(n):
        acc = 0.0
        for k in range(n):
            acc += M[j, k] * phi_N[k]
        tau_N[j] = acc


@njit(int64(_IV, _IV, _IV, float64, int64[::1]), **_OPTIONS)
def on_bound(command, lower, upper, rtol, out):
    """The joints on a bound, into ``out[:count]`` (count returned).

    Joint i is on a bound when ``command_i >= upper_i - tol`` or ``<= lower_i + tol``, with
    ``tol = rtol (1 + |bound|)`` (``saturation.joints_on_bound``).
    """
    count = 0
    for i in range(command.shape[0]):
        hi, lo = upper[i], lower[i]
        if command[i] >= hi - rtol * (1.0 + abs(hi)) or command[i] <= lo + rtol * (1.0 + abs(lo)):
            out[count] = i
            count += 1
    return count


@njit(float64(_IV, _IV, _IV, _IV), **_OPTIONS)
def max_feasible_step_bounds(base, direction, lower, upper):
    """Largest ``k in [0, 1]`` with ``lower_i <= base_i + k direction_i <= upper_i``.

    The asymmetric form of :func:`max_feasible_step`: the same loop with ``upper_i`` for
    ``d_i > 0`` and ``lower_i`` for ``d_i < 0`` in place of ``copysign(b_i, d_i)``, so that
    ``lower = -bound, upper = bound`` gives bit-identical ratios (copysign is exact).
    """
    k = math.inf
    moving = False
    for i in range(direction.shape[0]):
        d = direction[i]
        if d != 0.0:
            moving = True
            ratio = ((upper[i] if d > 0.0 else lower[i]) - base[i]) / d
            if math.isnan(ratio):
                return 0.0
            if ratio < k:
                k = ratio
    if not moving or k >= 1.0:
        return 1.0
    return k if k > 0.0 else 0.0


@_helper
def _clip_bounds(x, lower, upper):
    """Clip x to [lower, upper]; NaN stays NaN."""
    if x > upper:
        return upper
    if x < lower:
        return lower
    return x


@njit(
    types.Tuple((float64, float64, int64))(_IV, _IV, _IV, _IV, _IV, types.boolean, _V),
    **_OPTIONS,
)
def saturate_bounds(r, z, lower, upper, bias, has_bias, command):
    """:func:`saturate` with asymmetric bounds ``lower <= command <= upper`` (see .saturation).

    Without a bias the unscalable part is 0, which must lie in the bounds (else infeasible, as
    for a bias outside them). Returns ``(s, k, status)`` with the ``SATURATION_*`` codes;
    ``SATURATION_BAD_BOUND`` when some ``lower_i > upper_i`` or a bound is NaN.
    """
    n = r.shape[0]
    for i in range(n):
        if not lower[i] <= upper[i]:
            return 0.0, 0.0, SATURATION_BAD_BOUND
    infeasible = False
    for i in range(n):
        b = bias[i] if has_bias else 0.0
        if b > upper[i] or b < lower[i]:
            infeasible = True
    if infeasible:
        status = SATURATION_INFEASIBLE
        for i in range(n):
            command[i] = _clip_bounds(bias[i] if has_bias else 0.0, lower[i], upper[i])
            if not math.isfinite(command[i]):
                status = SATURATION_NOT_FINITE
        return 0.0, 0.0, status
    r_s = np.empty(n)
    if not has_bias:
        s = max_feasible_step_bounds(np.zeros(n), r, lower, upper)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else s * r[i]
    else:
        d = np.empty(n)
        for i in range(n):
            d[i] = r[i] - bias[i]
        s = max_feasible_step_bounds(bias, d, lower, upper)
        for i in range(n):
            r_s[i] = r[i] if s == 1.0 else bias[i] + s * d[i]
    k = max_feasible_step_bounds(r_s, z, lower, upper)
    status = SATURATION_OK
    for i in range(n):
        command[i] = _clip_bounds(r_s[i] + k * z[i], lower[i], upper[i])
        if not math.isfinite(command[i]):
            status = SATURATION_NOT_FINITE
    return s, k, status


@njit(int64(_IV, _IV, _IV), **_OPTIONS)
def bounds_contain(x, lower, upper):
    """0: 0 is outside ``[lower, upper]``; 1: 0 inside, x outside; 2: both inside (SNS test)."""
    n = x.shape[0]
    for i in range(n):
        if not (lower[i] <= 0.0 <= upper[i]):
            return 0
    for i in range(n):
        if not (lower[i] <= x[i] <= upper[i]):
            return 1
    return 2


@njit(types.boolean(_IV, _IV, _IV), **_OPTIONS)
def all_within(x, lower, upper):
    """True when ``lower_i <= x_i <= upper_i`` for every i (NaN: False)."""
    for i in range(x.shape[0]):
        if not (lower[i] <= x[i] <= upper[i]):
            return False
    return True


@njit(types.Tuple((float64, int64))(_IV, _IV, _IV, _IV), **_OPTIONS)
def task_scaling(a, b, lower, upper):
    """SNS task scale: largest s in [0, 1] with ``lower <= s a + b <= upper`` (see .sns).

    Returns ``(s, critical)``: s = -1 when no s in [0, 1] is feasible; critical is the joint
    whose bound limits s (the smallest upper ratio), -1 when s = 1 (no joint limits it).
    """
    s_max = math.inf
    s_min = 0.0
    critical = -1
    infeasible = False
    for i in range(a.shape[0]):
        ai = a[i]
        if ai > 0.0:
            up = (upper[i] - b[i]) / ai
            low = (lower[i] - b[i]) / ai
        elif ai < 0.0:
            up = (lower[i] - b[i]) / ai
            low = (upper[i] - b[i]) / ai
        else:
            if not (lower[i] <= b[i] <= upper[i]):
                infeasible = True
            continue
        if up < s_max:
            s_max = up
            critical = i
        if low > s_min:
            s_min = low
    if s_max >= 1.0:
        s_max = 1.0
        critical = -1
    if infeasible or s_min > s_max or s_max < 0.0:
        return -1.0, critical
    return s_max, critical


@njit(types.boolean(_IV), **_OPTIONS)
def all_finite(x):
    """True when every entry of x is finite (``np.isfinite(x).all()`` without its overhead)."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


# --- saturation in the null space (Flacco et al. 2015, Algorithm 1) -----------------------------

# Status codes of :func:`sns`.
SNS_OK = 0
SNS_FALLBACK = 1
SNS_BAD_THRESHOLD = 2
SNS_BAD_MAX_DAMPING = 3


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IM, _IV, _IV, _IV, _IV, _IV, _IM, float64, float64, float64, _V, _V, _V, int64[::1]
    ),
    **_OPTIONS,
)
def sns(
    J,
    xdot,
    g,
    lower,
    upper,
    r,
    null_projector,
    sigma_min,
    threshold,
    max_damping,
    command,
    qdot_task,
    qdot_null,
    order,
):
    """The whole SNS velocity of :func:`.sns.sns_velocity` in one call (see :mod:`.sns`).

    ``r = J^+ xdot`` (the caller's product), ``null_projector`` and ``sigma_min`` come from
    the damped pseudoinverse of J. Writes the command, the task part and the null-space term
    (shape (n,)) and the saturated joints in the order saturated (the first ``count`` entries
    of ``order``, shape (n,)). Returns ``(s, k, count, status)``, status one of:
    ``SNS_OK``; ``SNS_FALLBACK`` when 0 is outside the bounds or r breaks no bound (nothing
    written: the caller applies the paper's Sat); ``SNS_BAD_THRESHOLD`` or
    ``SNS_BAD_MAX_DAMPING`` when a reduced pseudoinverse was needed with parameters
    :func:`.pseudoinverse.damped_pseudoinverse` rejects (nothing valid written).
    """
    m, n = J.shape
    if bounds_contain(r, lower, upper) != 1:
        # 0 outside the bounds (infeasible), or no bound broken by the task: the paper's Sat.
        return 0.0, 0.0, 0, SNS_FALLBACK
    weight = np.ones(n)
    q_sat = np.zeros(n)
    a = r.copy()
    b = np.zeros(n)
    count = 0
    # The current reduced pseudoinverse of J W (its null projector N is used at the end).
    JW = np.empty((m, n))
    red_pinv = np.empty((n, m))
    red_null = np.empty((n, n))
    red_sigma = np.empty(m)
    Jq = np.empty(m)
    # Algorithm 1's s*: the largest scale met, with its task parts, weights, N and joint count
    # (no copy of N while no joint is saturated: it is then the full J's).
    best_s = -1.0
    best_a, best_b, best_w = np.empty(n), np.empty(n), np.empty(n)
    best_null = np.empty((n, n))
    best_count = 0
    floor = sigma_min if sigma_min < threshold else threshold
    while True:
        s, critical = task_scaling(a, b, lower, upper)
        if s > best_s:
            best_s, best_count = s, count
            for i in range(n):
                best_a[i], best_b[i], best_w[i] = a[i], b[i], weight[i]
                if count > 0:
                    for c in range(n):
                        best_null[i, c] = red_null[i, c]
        if s >= 1.0 or critical < 0 or count + 1 > n - m:
            break
        # Saturate the most critical joint at the bound it hits, remove it from the task.
        weight[critical] = 0.0
        q_sat[critical] = upper[critical] if a[critical] > 0.0 else lower[critical]
        order[count] = critical
        count += 1
        if not threshold > 0.0:
            return 0.0, 0.0, 0, SNS_BAD_THRESHOLD
        if not max_damping >= 0.0:
            return 0.0, 0.0, 0, SNS_BAD_MAX_DAMPING
        for c in range(m):
            for i in range(n):
                JW[c, i] = J[c, i] * weight[i]
        lam = damped_pseudoinverse(JW, threshold, max_damping, red_pinv, red_null, red_sigma)
        if lam < 0.0:  # rank deficient with damping disabled, or not finite
            break
        if red_sigma[m - 1] < floor:  # the remaining joints lost rank: keep the best so far
            break
        for c in range(m):
            acc = 0.0
            for i in range(n):
                acc += J[c, i] * q_sat[i]
            Jq[c] = acc
        for i in range(n):
            if weight[i] == 0.0:  # exact: (J W)^+ has zero rows there
                a[i] = 0.0
                b[i] = q_sat[i]
                continue
            acc_a = 0.0
            acc_b = 0.0
            for c in range(m):
                acc_a += red_pinv[i, c] * xdot[c]
                acc_b += red_pinv[i, c] * Jq[c]
            a[i] = acc_a
            b[i] = q_sat[i] - acc_b
    s = best_s
    for i in range(n):
        qdot_task[i] = best_a[i] + best_b[i] if s == 1.0 else s * best_a[i] + best_b[i]
    # z = W N (W g): the null-space term on the free joints only.
    for i in range(n):
        acc = 0.0
        if best_count == 0:
            for c in range(n):
                acc += null_projector[i, c] * g[c]
            qdot_null[i] = acc
            continue
        for c in range(n):
            acc += best_null[i, c] * (best_w[c] * g[c])
        qdot_null[i] = best_w[i] * acc
    k = max_feasible_step_bounds(qdot_task, qdot_null, lower, upper)
    for i in range(n):
        command[i] = _clip_bounds(qdot_task[i] + k * qdot_null[i], lower[i], upper[i])
    return s, k, best_count, SNS_OK


NO_SNS = -1
"""``sns_status`` of :func:`kinematic_bounded_step` when SNS was not asked for."""


@njit(
    types.Tuple((float64, float64, int64, int64, int64, int64))(
        _IM, _IM, _IM, _IV, _IV, _IV, float64, _IV, _IV, _IV, types.boolean,
        float64, float64, float64, float64,
        _V, _V, _V, _V, _V, _V, _V, int64[::1], int64[::1],
    ),
    **_OPTIONS,
)  # fmt: skip
def kinematic_bounded_step(
    J, J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, lower, upper, use_sns,
    sigma_min, threshold, max_damping, rtol,
    e, xdot_cmd, qdot_R, qdot_N, command, qdot_task, qdot_null, order, at_bound,
):  # fmt: skip
    """The kinematic law with bounds ``lower <= command <= upper``, from the error on.

    :func:`_kinematic_parts`; then with ``use_sns`` :func:`sns` (its fallback, and without
    ``use_sns`` the whole Sat: :func:`saturate_bounds` on ``qdot_R, qdot_N``); then the
    joints on a bound into ``at_bound[:on_count]`` as :func:`on_bound`. Returns ``(s, k,
    status, sns_status, sns_count, on_count)``: ``status`` a ``SATURATION_*`` code (OK after
    SNS), ``sns_status`` an ``SNS_*`` code or :data:`NO_SNS`; SNS's joints are
    ``order[:sns_count]`` and its task and null parts ``qdot_task``, ``qdot_null`` when
    ``sns_status`` is ``SNS_OK``. Nothing is valid after a bad bound or parameter.
    """
    _kinematic_parts(
        J_pinv, null_projector, x_d, xdot_d, p_WE, gain, g, e, xdot_cmd, qdot_R, qdot_N
    )
    sns_status, sns_count = NO_SNS, 0
    s = k = 0.0
    status = SATURATION_OK
    if use_sns:
        s, k, sns_count, sns_status = sns(
            J, xdot_cmd, g, lower, upper, qdot_R, null_projector, sigma_min, threshold,
            max_damping, command, qdot_task, qdot_null, order,
        )  # fmt: skip
        if sns_status == SNS_BAD_THRESHOLD or sns_status == SNS_BAD_MAX_DAMPING:
            return 0.0, 0.0, status, sns_status, 0, 0
    if sns_status != SNS_OK:
        s, k, status = saturate_bounds(qdot_R, qdot_N, lower, upper, qdot_R, False, command)
        if status == SATURATION_BAD_BOUND or status == SATURATION_NOT_FINITE:
            return s, k, status, sns_status, 0, 0
    on_count = on_bound(command, lower, upper, rtol, at_bound)
    return s, k, status, sns_status, sns_count, on_count


@njit(
    types.Tuple((float64, float64, int64, int64))(
        _IV,
        _IV,
        _IV,
        _IV,
        _IM,
        _IV,
        _IV,
        _IV,
        _IV,
        _IV,
        types.boolean,
        float64,
        _V,
        _V,
        _V,
        _V,
        int64[::1],
    ),
    **_OPTIONS,
)
def saturate_joint_rows(
    tau_task,
    qddot_task,
    tau_null,
    qddot_null,
    M,
    nle,
    a_base,
    bound,
    a_lo,
    a_hi,
    torques,
    rtol,
    command,
    null_rows,
    lower,
    upper,
    at_bound,
):
    """The dynamic law's Sat of the stacked rows ``[τ; θddot]``, and the joints on a bound.

    Stacks the rows ``r = [τ_task; θddot_task]``, ``z = [τ_null; θddot_null]`` (written into
    ``null_rows``, shape (2n,)), the base ``[N + M a_base; a_base]`` and the bounds
    ``[-τ_max; a_lo] <= rows <= [τ_max; a_hi]`` (into ``lower``, ``upper``, shape (2n,)) and
    runs :func:`saturate_bounds` on them into ``command`` (2n). With ``torques`` the torque
    rows are computed here, ``τ_task = M θddot_task + N`` and ``τ_null = M θddot_null`` (the
    ``tau_*`` inputs are then not read). Then the joints whose torque or acceleration row is
    on a bound, as :func:`.saturation.joints_on_bound` with ``rtol`` decides it (same
    operations), in increasing order into the first ``count`` entries of ``at_bound`` (n).
    Returns ``(s, k, status, count)`` with the status of :func:`saturate_bounds`.
    """
    n = qddot_task.shape[0]
    r, base = np.empty(2 * n), np.empty(2 * n)
    for i in range(n):
        t_base, t_task, t_null = 0.0, 0.0, 0.0
        for c in range(n):
            t_base += M[i, c] * a_base[c]
            if torques:
                t_task += M[i, c] * qddot_task[c]
                t_null += M[i, c] * qddot_null[c]
        if torques:
            r[i], null_rows[i] = t_task + nle[i], t_null
        else:
            r[i], null_rows[i] = tau_task[i], tau_null[i]
        r[n + i], null_rows[n + i] = qddot_task[i], qddot_null[i]
        base[i], base[n + i] = nle[i] + t_base, a_base[i]
        lower[i], lower[n + i] = -bound[i], a_lo[i]
        upper[i], upper[n + i] = bound[i], a_hi[i]
    s, k, status = saturate_bounds(r, null_rows, lower, upper, base, True, command)
    count = 0
    if status == SATURATION_BAD_BOUND:
        return s, k, status, count
    for j in range(n):
        for i in (j, n + j):
            tol_hi = rtol * (1.0 + abs(upper[i]))
            tol_lo = rtol * (1.0 + abs(lower[i]))
            if command[i] >= upper[i] - tol_hi or command[i] <= lower[i] + tol_lo:
                at_bound[count] = j
                count += 1
                break
    return s, k, status, count


@njit(
    types.Tuple((float64, float64, int64, int64, int64, int64, float64))(
        _IM, _IM, _IM, _IM, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV, _IV,
        types.boolean, float64, float64, float64, float64,
        _V, _V, _V, _V, int64[::1], int64[::1],
    ),
    **_OPTIONS,
)  # fmt: skip
def dynamic_bounded_step(
    J, J_pinv, P, M, nle, a, inner, qddot_R, tau_R, phi_N, tau_N, bound, a_lo, a_hi,
    use_sns, sigma_min, threshold, max_damping, rtol,
    command, null_rows, lower, upper, at_bound, order,
):  # fmt: skip
    """The dynamic law with acceleration bounds ``a_lo <= θddot <= a_hi``, after its parts.

    With ``use_sns`` and ``qddot_R`` outside the bounds, SNS on the accelerations relative to
    the braking base ``a_b = clip(0, a_lo, a_hi)`` (task ``a - J a_b``, null vector ``inner``,
    bounds ``a_lo - a_b, a_hi - a_b``; its fallback the bounded Sat, as
    ``sns.sns_velocity``), then :func:`saturate_joint_rows` on the stacked rows (the torque
    rows from SNS's accelerations). Returns ``(s, k, status, sns_status, sns_count, count,
    sns_scale)``: ``status`` of :func:`saturate_joint_rows`, or of the fallback's Sat when that
    failed (``sns_status`` ``SNS_FALLBACK``); ``sns_status`` an ``SNS_*`` code or
    :data:`NO_SNS`; SNS's joints ``order[:sns_count]``, the joints on a bound
    ``at_bound[:count]``, ``sns_scale`` SNS's task scale (1 without SNS).
    """
    m, n = a.shape[0], a_lo.shape[0]
    a_brake = np.empty(n)
    for i in range(n):
        a_brake[i] = min(max(a_lo[i], 0.0), a_hi[i])
    qddot_task, qddot_null = qddot_R.copy(), phi_N.copy()
    torques = use_sns and not all_within(qddot_R, a_lo, a_hi)
    sns_status, sns_count, sns_scale = NO_SNS, 0, 1.0
    if torques:
        xdot, r = np.empty(m), np.empty(n)
        lo, hi = np.empty(n), np.empty(n)
        for i in range(m):
            acc = a[i]
            for j in range(n):
                acc -= J[i, j] * a_brake[j]
            xdot[i] = acc
        for j in range(n):
            lo[j], hi[j] = a_lo[j] - a_brake[j], a_hi[j] - a_brake[j]
            acc = 0.0
            for i in range(m):
                acc += J_pinv[j, i] * xdot[i]
            r[j] = acc
        task, null, scratch = np.empty(n), np.empty(n), np.empty(n)
        s, k, sns_count, sns_status = sns(
            J, xdot, inner, lo, hi, r, P, sigma_min, threshold, max_damping,
            scratch, task, null, order,
        )  # fmt: skip
        if sns_status == SNS_BAD_THRESHOLD or sns_status == SNS_BAD_MAX_DAMPING:
            return 0.0, 0.0, SATURATION_OK, sns_status, 0, 0, 0.0
        if sns_status == SNS_FALLBACK:  # the bounded Sat of r and (I - J^+ J) inner
            for j in range(n):
                acc = 0.0
                for c in range(n):
                    acc += P[j, c] * inner[c]
                null[j] = acc
            s, k, status = saturate_bounds(r, null, lo, hi, r, False, scratch)
            if status == SATURATION_BAD_BOUND or status == SATURATION_NOT_FINITE:
                return 0.0, 0.0, status, sns_status, 0, 0, 0.0
            task[:] = r
            sns_count = 0
        sns_scale = s
        for j in range(n):
            qddot_task[j], qddot_null[j] = a_brake[j] + task[j], null[j]
    s, k, status, count = saturate_joint_rows(
        tau_R, qddot_task, tau_N, qddot_null, M, nle, a_brake, bound, a_lo, a_hi, torques,
        rtol, command, null_rows, lower, upper, at_bound,
    )  # fmt: skip
    return s, k, status, sns_status, sns_count, count, sns_scale
