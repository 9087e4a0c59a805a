"""Reference SNS (Flacco et al. 2015, Algorithm 1) in plain numpy, for the tests of core.laws.sns.

The Python loop :func:`collidability_ros.core.laws.sns.sns_velocity` ran before it moved into one
compiled kernel, with the task scaling and the null scale written out in numpy here (the
package's compiled :func:`.saturation.saturate_bounds` and damped pseudoinverse are tested on
their own, against numpy references, in their test files).
"""

from __future__ import annotations

import numpy as np

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.laws.pseudoinverse import damped_pseudoinverse
from collidability_ros.core.laws.saturation import saturate_bounds
from collidability_ros.core.laws.sns import SNSResult

__all__ = ['task_scaling', 'max_feasible_step_bounds', 'sns_reference']


def task_scaling(a, b, lower, upper) -> tuple[float, int]:
    """Largest s in [0, 1] with ``lower <= s a + b <= upper`` (-1 if none), and its joint.

    The joint is the first whose upper ratio is the smallest (-1 when s = 1).
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        hi = np.where(a > 0.0, (upper - b) / a, (lower - b) / a)
        lo = np.where(a > 0.0, (lower - b) / a, (upper - b) / a)
    moving = (a > 0.0) | (a < 0.0)
    hi = np.where(moving & ~np.isnan(hi), hi, np.inf)
    lo = np.where(moving & ~np.isnan(lo), lo, 0.0)
    s_max, critical = float(hi.min(initial=np.inf)), int(np.argmin(hi)) if hi.size else -1
    s_min = max(0.0, float(lo.max(initial=0.0)))
    if s_max >= 1.0:
        s_max, critical = 1.0, -1
    still = ~moving & ~((lower <= b) & (b <= upper))
    if still.any() or s_min > s_max or s_max < 0.0:
        return -1.0, critical
    return s_max, critical


def max_feasible_step_bounds(base, direction, lower, upper) -> float:
    """Largest k in [0, 1] with ``lower <= base + k direction <= upper`` (0 on a NaN ratio)."""
    moving = direction != 0.0
    if not moving.any():
        return 1.0
    d = direction[moving]
    ratio = (np.where(d > 0.0, upper[moving], lower[moving]) - base[moving]) / d
    if np.isnan(ratio).any():
        return 0.0
    return float(np.clip(ratio.min(), 0.0, 1.0))


def sns_reference(J, xdot, g, lower, upper, pinv, threshold, max_damping) -> SNSResult:
    """:func:`collidability_ros.core.laws.sns.sns_velocity`, the loop written out in numpy."""
    m, n = J.shape
    r = pinv.J_pinv @ xdot
    zero_inside = bool(np.all((lower <= 0.0) & (0.0 <= upper)))
    if not zero_inside or np.all((lower <= r) & (r <= upper)):
        z = pinv.null_projector @ g
        sat = saturate_bounds(r, z, lower, upper)
        return SNSResult(sat.command, r, z, sat.task_scale, sat.null_scale, (), sat.infeasible)
    weight = np.ones(n)
    q_sat = np.zeros(n)
    order: list[int] = []
    current = pinv
    a, b = r, np.zeros(n)
    best = None
    floor = min(threshold, pinv.sigma_min)
    while True:
        s, critical = task_scaling(a, b, lower, upper)
        if s > (best[0] if best is not None else -1.0):
            best = (s, a, b, weight.copy(), current, tuple(order))
        if s >= 1.0 or critical < 0 or len(order) + 1 > n - m:
            break
        weight[critical] = 0.0
        q_sat[critical] = upper[critical] if a[critical] > 0.0 else lower[critical]
        order.append(critical)
        try:
            reduced = damped_pseudoinverse(J * weight, threshold, max_damping)
        except InputError:  # rank deficient with damping disabled
            break
        if reduced.sigma_min < floor:
            break
        current = reduced
        a = reduced.J_pinv @ xdot
        b = q_sat - reduced.J_pinv @ (J @ q_sat)
        b[weight == 0.0] = q_sat[weight == 0.0]
        a[weight == 0.0] = 0.0
    s, a, b, weight, current, order_best = best
    qdot_task = a + b if s == 1.0 else s * a + b
    if len(order_best) == 0:
        z = current.null_projector @ g
    else:
        z = weight * (current.null_projector @ (weight * g))
    k = max_feasible_step_bounds(qdot_task, z, lower, upper)
    command = np.clip(qdot_task + k * z, lower, upper)
    return SNSResult(command, qdot_task, z, s, k, order_best, False)
