"""Saturation in the Null Space (SNS) for the kinematic law (and the dynamic law's accelerations).

Flacco, De Luca and Khatib, "Control of redundant robots under hard joint constraints:
saturation in the null space", IEEE T-RO 31(3), 2015, Algorithm 1 (one task). When the
range-space velocity ``J^+ xdot`` alone breaks a joint bound, task scaling (the paper's Sat, see
:mod:`.saturation`) slows the whole task down. SNS instead fixes the most critical joint at the
bound it hits, removes it from the task (its column of J zeroed: ``J W``, ``W`` diagonal with
0 for saturated joints) and solves the task with the other joints:

    q̇ = q̇_sat + (J W)^+ (s ẋ - J q̇_sat)

where ``q̇_sat`` holds the saturated joints' bound values (0 elsewhere). It repeats while a
bound is broken and enough joints remain (at least m = rank of the task, and the reduced
Jacobian does not lose rank: its smallest singular value stays above the damping threshold,
or above the full J's if that one is already damped). The task is scaled (s < 1) only if no
such set of saturated joints makes it feasible; then the largest scale met over the
iterations is used, with its joint set (Algorithm 1's ``s*``). Since the first iteration is
the plain task scaling, SNS never scales the task more than :func:`.saturation.saturate_bounds`.

The null-space term of the law is then applied on the remaining joints only,
``z = W (I - (J W)^+ J W) g``, which leaves the task and the saturated joints unchanged
(``J z = 0`` and ``z_j = 0``), scaled by the null scale k of eq. 41 within the bounds.

The routine is written for velocities but only needs bounds that contain 0 on a joint vector
with ``J q = x``: the dynamic law calls it for joint accelerations about its braking base
(:mod:`.dynamic_law`).

Exactness: where the reduced pseudoinverse is undamped, ``J q̇ = s ẋ`` holds to rounding (the
zeroed columns give zero rows of ``(J W)^+``). Bounds: the returned command is within
``[lower, upper]`` (final clip, as in :mod:`.saturation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collidability_ros.core._compiled import call_kernel, kernels
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.pseudoinverse import DampedPseudoinverse, damped_pseudoinverse
from collidability_ros.core.saturation import max_feasible_step_bounds, saturate_bounds

__all__ = ['SNSResult', 'sns_velocity']


@dataclass(frozen=True)
class SNSResult:
    """A bounded joint velocity from SNS.

    Attributes:
        command: q̇ with ``lower <= q̇ <= upper``, shape (n,) [rad/s].
        qdot_task: The task part ``q̇_sat + (J W)^+ (s ẋ - J q̇_sat)``, shape (n,) [rad/s].
        qdot_null: The null-space term on the free joints before the null scale, shape (n,).
        task_scale: s in [0, 1].
        null_scale: k in [0, 1].
        sns_joints: Joints removed from the task and held at a bound, in the order saturated.
        infeasible: 0 was outside the bounds (a joint beyond its limit): the command is the
            smallest motion back (:func:`.saturation.saturate_bounds`), no SNS.
    """

    command: np.ndarray
    qdot_task: np.ndarray
    qdot_null: np.ndarray
    task_scale: float
    null_scale: float
    sns_joints: tuple[int, ...]
    infeasible: bool


def _task_scaling(a, b, lower, upper) -> tuple[float, int]:
    """Largest s in [0, 1] with ``lower <= s a + b <= upper``, and the joint that limits it.

    Returns (-1, j) when no s in [0, 1] is feasible; j = -1 when no joint limits s below 1
    (one compiled loop, :func:`._kernels.task_scaling`). b may sit a rounding error outside a
    bound of 0: its interval then starts just above 0.
    """
    s, critical = call_kernel(kernels().task_scaling, (a, b, lower, upper))
    return float(s), int(critical)


def sns_velocity(
    J: np.ndarray,
    xdot: np.ndarray,
    g: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    pinv: DampedPseudoinverse,
    threshold: float,
    max_damping: float,
) -> SNSResult:
    """The SNS joint velocity for the task ``J q̇ = ẋ`` and the null-space vector g.

    Args:
        J: Task Jacobian, shape (m, n) [m/rad].
        xdot: Task velocity command, shape (m,) [m/s].
        g: Null-space vector, shape (n,) [rad/s].
        lower: Lower velocity bounds, shape (n,) [rad/s].
        upper: Upper velocity bounds, shape (n,) [rad/s], ``lower <= upper``.
        pinv: Damped pseudoinverse of J (with ``threshold`` and ``max_damping``).
        threshold: ε of the damped pseudoinverse [m/rad].
        max_damping: λ_max of the damped pseudoinverse [m/rad].
    """
    m, n = J.shape
    r = pinv.J_pinv @ xdot
    contained = call_kernel(kernels().bounds_contain, (r, lower, upper))
    if contained != 1:
        # 0 outside the bounds (infeasible), or no bound broken by the task: the paper's Sat.
        z = pinv.null_projector @ g
        sat = saturate_bounds(r, z, lower, upper)
        result = (sat.command, r, z, sat.task_scale, sat.null_scale, (), sat.infeasible)
        return SNSResult(*result)
    weight = np.ones(n)
    q_sat = np.zeros(n)
    order: list[int] = []
    current = pinv
    a, b = r, np.zeros(n)
    best = None
    floor = min(threshold, pinv.sigma_min)
    while True:
        s, critical = _task_scaling(a, b, lower, upper)
        if s > (best[0] if best is not None else -1.0):
            best = (s, a, b, weight.copy(), current, tuple(order))
        if s >= 1.0 or critical < 0 or len(order) + 1 > n - m:
            break
        # Saturate the most critical joint at the bound it hits, remove it from the task.
        weight[critical] = 0.0
        q_sat[critical] = upper[critical] if a[critical] > 0.0 else lower[critical]
        order.append(critical)
        JW = J * weight
        try:
            reduced = damped_pseudoinverse(JW, threshold, max_damping)
        except InputError:  # rank deficient with damping disabled
            break
        if reduced.sigma_min < floor:  # the remaining joints lost rank: keep the best so far
            break
        current = reduced
        a = reduced.J_pinv @ xdot
        b = q_sat - reduced.J_pinv @ (J @ q_sat)
        b[weight == 0.0] = q_sat[weight == 0.0]  # exact: (J W)^+ has zero rows there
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
