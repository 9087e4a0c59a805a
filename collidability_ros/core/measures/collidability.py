"""The collidability measure of Choi and Kim (eq. 10-39), vectorised over link-obstacle pairs.

For link ellipsoid i and obstacle sphere j the obstacle centre relative to the link centre,
``x_c``, and the predicted relative velocity ``v_c = v_WO - J_lin_i qdot_d`` (the link centre
moving under the primary task alone, ``qdot_d = J^+ xdot_d``) are expressed in the link's
ellipsoid frame and normalised by the expanded semi-axes ``(a+r, b+r, b+r)``: ``u = Q x_c``,
``w = Q v_c``. The expanded ellipsoid is then the unit sphere. With ``n = |u|``,
``rho = sqrt(n^2 - 1)``, the half-angle of the tangent cone ``alpha = asin(1/n)`` and the miss
angle ``phi = angle(w, -u) - alpha``:

- ``CONE`` (``phi <= 0``, eq. 16): the ray hits; ``d_p = t_p |v_c|`` with ``t_p`` the first root
  of eq. 17; ``c = 1/d_p``.
- ``SPLINE`` (``0 < phi <= phi_max``): ``c = h(phi/phi_max) / d_b``, with ``d_b`` the
  predicted distance along the grazing ray and ``h(s) = 1 - 3 s^2 + 2 s^3`` (eq. 29-31 with
  ``gdot(0) = 0``, see READING_NOTES).
- ``FAR`` (``phi > phi_max``): ``c = 0``.

Cases the paper leaves undefined, each with a defined behaviour:

- ``CONTACT`` (``n <= 1``, obstacle centre inside the expanded ellipsoid): ``c = c_max (2 - n)``
  with ``c_max = 1/distance_floor_m``; its gradient pushes the pair apart, whatever the motion.
- Vanishing distance: ``1/d`` is replaced by ``1/sqrt(d^2 + eps^2)`` with
  ``eps = distance_floor_m``, so ``c <= c_max`` outside contact and ``c`` is continuous
  into contact along the cone.
- ``STILL`` (relative speed below ``still_speed_m_s``): the value fades out with a smoothstep of
  the speed, reaching 0 at zero speed (no motion, no predicted collision).

The value is continuous across the cone boundary and across ``phi_max``; the gradient is large
near the cone boundary (``d_p`` has an infinite slope there) and is bounded by clamping the
square root of the discriminant at ``sqrt_floor``. That is ``transition='paper'``: the gradient
jumps where a pair crosses the boundary. ``transition='smooth'`` (beyond the paper) blends, for
``-band_eff < phi <= 0``, the cone value into the spline's value extended into the cone
(``h = 1``, i.e. ``1/d_b`` along the grazing ray): ``c = c_cone + S(x) (1/d_b - c_cone)`` with
``S(x) = x^2 (3 - 2x)``, ``x = 1 + phi/band_eff`` and ``band_eff = min(transition_band_rad,
alpha/2)`` (so the band never reaches the cone's axis, where ``phi`` is not differentiable).
At ``phi = 0`` the two branches agree in value and ``S' = 0``, ``1 - S`` vanishes faster than
the cone gradient grows, so the gradient is continuous; at ``-band_eff``, ``S = S' = 0``.

Gradients: ``'exact'`` differentiates the whole ``C(q)``, including the motion of the ellipsoid
axes and of ``v_c`` through ``J_lin_i(q) J^+(q)``; it matches central finite differences.
``'paper'`` is eq. 35-39: only the predicted contact point on the link moves.

Implementation: the formulas above are evaluated pair by pair in one compiled loop
(:func:`._kernels.collidability_pairs`, Numba), which also accumulates the gradient; this
module validates, allocates the results and calls it. Vectorised numpy was ~300 µs for the
paper arm's 8 pairs, nearly all of it per-operation overhead; the loop is a few µs and linear
in the number of pairs (``bench/bench_controller.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .._compiled import call_kernel, lazy_kernels
from ..exceptions import ConfigError, NumericalError
from ..model.obstacles import SphereObstacles
from ..model.robot import EllipsoidKinematics

__all__ = [
    'Region',
    'CollidabilityParams',
    'PrimaryMotion',
    'PairDetails',
    'MeasureResult',
    'primary_motion',
    'collidability',
]

kernels = lazy_kernels(__package__)


class Region(IntEnum):
    """Where a link-obstacle pair falls (reported per pair)."""

    FAR = 0
    SPLINE = 1
    CONE = 2
    CONTACT = 3
    STILL = 4


@dataclass(frozen=True)
class CollidabilityParams:
    """Parameters of the collidability measure.

    Attributes:
        phi_max_rad: Angular width of the spline beyond the collision cone [rad], in (0, pi/2).
        distance_floor_m: Smoothing floor of the predicted distance [m]; ``1/floor`` caps ``c``.
        still_speed_m_s: Relative speed below which a pair fades out [m/s].
        sqrt_floor: Floor of the normalised discriminant's square root in the gradient [1].
        gradient: ``'exact'`` or ``'paper'`` (eq. 35-39).
        transition: ``'paper'`` (the measure as published: its gradient jumps at the cone
            boundary) or ``'smooth'`` (C1 there: the cone value is blended into the spline's
            grazing value over ``transition_band_rad`` inside the cone; needs the exact
            gradient).
        transition_band_rad: Width of that band [rad], > 0 (capped at half the cone's
            half-angle per pair).
    """

    phi_max_rad: float = 0.5
    distance_floor_m: float = 1e-3
    still_speed_m_s: float = 1e-3
    sqrt_floor: float = 1e-3
    gradient: str = 'exact'
    transition: str = 'paper'
    transition_band_rad: float = 0.1

    def __post_init__(self) -> None:
        if not 0.0 < self.phi_max_rad < 0.5 * np.pi:
            raise ConfigError('phi_max_rad', self.phi_max_rad, 'a number in (0, pi/2) [rad]')
        for name in ('distance_floor_m', 'still_speed_m_s', 'sqrt_floor'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(name, value, 'a finite number > 0')
        if self.gradient not in ('exact', 'paper'):
            raise ConfigError('gradient', self.gradient, "'exact' or 'paper'")
        if self.transition not in ('paper', 'smooth'):
            raise ConfigError('transition', self.transition, "'paper' or 'smooth'")
        if self.transition == 'smooth' and self.gradient != 'exact':
            raise ConfigError('gradient', self.gradient, "'exact' with transition 'smooth'")
        band = self.transition_band_rad
        if not (np.isfinite(band) and 0.0 < band < 0.5 * np.pi):
            raise ConfigError('transition_band_rad', band, 'a number in (0, pi/2) [rad]')


@dataclass(frozen=True)
class PrimaryMotion:
    """Joint velocity of the primary task alone and its derivative.

    Attributes:
        qdot_d: ``J^+ xdot_d`` [rad/s], shape (n,).
        dqdot_d_dq: ``d qdot_d / d q`` [1/s], shape (n, n); the damping is held constant.
    """

    qdot_d: np.ndarray
    dqdot_d_dq: np.ndarray


@dataclass(frozen=True)
class PairDetails:
    """Per link-obstacle pair results, each of shape (L, N).

    Attributes:
        region: :class:`Region` codes.
        value: ``c_ij`` [1/m].
        predicted_distance_m: ``d_p`` in the cone, ``d_b`` outside, 0 in contact [m].
        miss_angle_rad: ``phi`` (negative inside the cone) [rad].
    """

    region: np.ndarray
    value: np.ndarray
    predicted_distance_m: np.ndarray
    miss_angle_rad: np.ndarray


@dataclass(frozen=True)
class MeasureResult:
    """A scalar measure, its gradient with respect to q, and per-pair details.

    Attributes:
        value: The measure [1/m for distance measures].
        gradient: ``d value / d q``, shape (n,).
        pairs: Per-pair details, or ``None`` for measures without pairs.
    """

    value: float
    gradient: np.ndarray
    pairs: PairDetails | None = None


def primary_motion(
    J: np.ndarray,
    J_ang: np.ndarray,
    xdot_d: np.ndarray,
    damping: float = 0.0,
    with_derivative: bool = True,
) -> PrimaryMotion:
    """``qdot_d = J^+ xdot_d`` with ``J^+ = J^T (J J^T + damping^2 I)^-1``, and its derivative.

    ``d qdot_d / dq = Y - J^T A^-1 (B + J Y)`` with ``A = J J^T + damping^2 I``,
    ``B = d(J v)/dq`` at ``v = qdot_d`` and ``Y = d(J^T y)/dq`` at ``y = A^-1 xdot_d`` (chain
    Hessian contractions of :mod:`.hessian`); compiled in :mod:`._kernels`.

    Args:
        J: Translational Jacobian of the end effector, world axes, shape (3, n).
        J_ang: Angular Jacobian of the end-effector body, world axes, shape (3, n).
        xdot_d: Desired end-effector velocity [m/s], shape (3,).
        damping: Damping of the pseudoinverse [m] (held constant in the derivative).
        with_derivative: Compute ``d qdot_d / d q`` (needed by the exact gradient).
    """
    n = J.shape[1]
    qdot_d = np.empty(n)
    dqdot = np.empty((n, n))
    args = (J, J_ang, xdot_d)
    ok = call_kernel(
        kernels().primary_motion, args, float(damping), with_derivative, qdot_d, dqdot
    )
    if not ok:
        raise NumericalError(f'J J^T + damping^2 I is singular (damping={damping})')
    return PrimaryMotion(qdot_d, dqdot)


def collidability(
    kin: EllipsoidKinematics,
    obstacles: SphereObstacles,
    motion: PrimaryMotion,
    params: CollidabilityParams,
) -> MeasureResult:
    """Collidability measure ``C(q, t) = sum_ij c_ij`` and its gradient with respect to q.

    One compiled loop over the link-obstacle pairs (:func:`._kernels.collidability_pairs`)
    evaluates every pair's value, region, distance, miss angle and partials and accumulates
    the gradient; its cost grows linearly with the number of pairs.

    Args:
        kin: Link ellipsoid poses and Jacobians at q.
        obstacles: Obstacle states at the evaluation time.
        motion: Primary-task joint velocity (and its derivative for the exact gradient).
        params: Measure parameters.
    """
    n_links, n_obs = len(kin.a), obstacles.count
    nv = kin.J_lin.shape[-1]
    grid = (n_links, n_obs)
    if n_obs == 0 or n_links == 0:
        empty = np.zeros(grid)
        pairs = PairDetails(empty.astype(np.int8), empty, empty, empty)
        return MeasureResult(0.0, np.zeros(nv), pairs)
    gradient = np.empty(nv)
    value, distance, phi = np.empty(grid), np.empty(grid), np.empty(grid)
    region = np.empty(grid, dtype=np.int8)
    arrays = (
        kin.p_WC, kin.R_WE, kin.J_lin, kin.J_ang, kin.a, kin.b,
        obstacles.p_WO, obstacles.v_WO, obstacles.radius, motion.qdot_d, motion.dqdot_d_dq,
    )  # fmt: skip
    scalars = (
        params.phi_max_rad,
        params.distance_floor_m,
        params.still_speed_m_s,
        params.sqrt_floor,
        params.gradient == 'paper',
        params.transition == 'smooth',
        params.transition_band_rad,
    )
    outputs = (gradient, value, region, distance, phi)
    total = call_kernel(kernels().collidability_pairs, arrays, *scalars, *outputs)
    return MeasureResult(total, gradient, PairDetails(region, value, distance, phi))
