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

from collidability_ros.core._compiled import call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.laws.pseudoinverse import DampedPseudoinverse
from collidability_ros.core.laws.saturation import saturate_bounds

__all__ = ['SNSResult', 'sns_velocity']

kernels = lazy_kernels(__package__)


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

    The iteration (task scaling, saturation of the critical joint, reduced damped
    pseudoinverse of J W, best scale so far, null-space term and null scale, final clip) runs
    in one compiled call, :func:`._kernels.sns` (the Python loop cost ~40-100 µs a call on the
    Panda, most of it per-operation overhead; ``test/core/sns_reference.py`` keeps it as the
    tests' reference).

    Args:
        J: Task Jacobian, shape (m, n) [m/rad].
        xdot: Task velocity command, shape (m,) [m/s].
        g: Null-space vector, shape (n,) [rad/s].
        lower: Lower velocity bounds, shape (n,) [rad/s].
        upper: Upper velocity bounds, shape (n,) [rad/s], ``lower <= upper``.
        pinv: Damped pseudoinverse of J (with ``threshold`` and ``max_damping``).
        threshold: ε of the damped pseudoinverse [m/rad].
        max_damping: λ_max of the damped pseudoinverse [m/rad].

    Raises:
        InputError, NumericalError: as :func:`.saturation.saturate_bounds` where SNS falls back
            to the paper's Sat (0 outside the bounds, or no bound broken).
        ConfigError: a reduced pseudoinverse was needed and ``threshold`` is not > 0 or
            ``max_damping`` not >= 0 (as :func:`.pseudoinverse.damped_pseudoinverse`).
    """
    n = J.shape[1]
    r = pinv.J_pinv @ xdot
    command, qdot_task, qdot_null = np.empty(n), np.empty(n), np.empty(n)
    order = np.empty(n, dtype=np.int64)
    K = kernels()
    arrays = (J, xdot, g, lower, upper, r, pinv.null_projector)
    outputs = (command, qdot_task, qdot_null, order)
    s, k, count, status = call_kernel(
        K.sns, arrays, pinv.sigma_min, threshold, max_damping, *outputs
    )
    if status == K.SNS_FALLBACK:
        # 0 outside the bounds (infeasible), or no bound broken by the task: the paper's Sat.
        z = pinv.null_projector @ g
        sat = saturate_bounds(r, z, lower, upper)
        return SNSResult(sat.command, r, z, sat.task_scale, sat.null_scale, (), sat.infeasible)
    if status == K.SNS_BAD_THRESHOLD:
        raise ConfigError('singular_value_threshold', threshold, 'a number > 0 [m/rad]')
    if status == K.SNS_BAD_MAX_DAMPING:
        raise ConfigError('max_damping', max_damping, 'a number >= 0 [m/rad]')
    return SNSResult(command, qdot_task, qdot_null, s, k, tuple(order[:count].tolist()), False)
