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
square root of the discriminant at ``sqrt_floor``.

Gradients: ``'exact'`` differentiates the whole ``C(q)``, including the motion of the ellipsoid
axes and of ``v_c`` through ``J_lin_i(q) J^+(q)``; it matches central finite differences.
``'paper'`` is eq. 35-39: only the predicted contact point on the link moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .exceptions import ConfigError, NumericalError
from .hessian import point_hessian
from .obstacles import SphereObstacles
from .robot import EllipsoidKinematics

__all__ = [
    'Region',
    'CollidabilityParams',
    'PrimaryMotion',
    'PairDetails',
    'MeasureResult',
    'primary_motion',
    'collidability',
]

_TINY = 1e-12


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
    """

    phi_max_rad: float = 0.5
    distance_floor_m: float = 1e-3
    still_speed_m_s: float = 1e-3
    sqrt_floor: float = 1e-3
    gradient: str = 'exact'

    def __post_init__(self) -> None:
        if not 0.0 < self.phi_max_rad < 0.5 * np.pi:
            raise ConfigError('phi_max_rad', self.phi_max_rad, 'a number in (0, pi/2) [rad]')
        for name in ('distance_floor_m', 'still_speed_m_s', 'sqrt_floor'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(name, value, 'a finite number > 0')
        if self.gradient not in ('exact', 'paper'):
            raise ConfigError('gradient', self.gradient, "'exact' or 'paper'")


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

    Args:
        J: Translational Jacobian of the end effector, world axes, shape (3, n).
        J_ang: Angular Jacobian of the end-effector body, world axes, shape (3, n).
        xdot_d: Desired end-effector velocity [m/s], shape (3,).
        damping: Damping of the pseudoinverse [m] (held constant in the derivative).
        with_derivative: Compute ``d qdot_d / d q`` (needed by the exact gradient).
    """
    A = J @ J.T + damping**2 * np.eye(J.shape[0])
    try:
        y = np.linalg.solve(A, xdot_d)
    except np.linalg.LinAlgError as err:
        raise NumericalError(f'J J^T + damping^2 I is singular (damping={damping})') from err
    qdot_d = J.T @ y
    n = J.shape[1]
    if not with_derivative:
        return PrimaryMotion(qdot_d, np.zeros((n, n)))
    H = point_hessian(J, J_ang)  # H[r, i, k] = d J[r, i] / d q_k
    B = np.einsum('rik,i->rk', H, qdot_d)  # d(J v)/dq at v = qdot_d
    Y = np.einsum('r,rik->ik', y, H)  # d(J^T y)/dq at fixed y
    dqdot = Y - J.T @ np.linalg.solve(A, B + J @ Y)
    return PrimaryMotion(qdot_d, dqdot)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum('...i,...i->...', x, y)


def _norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(x, x))


def collidability(
    kin: EllipsoidKinematics,
    obstacles: SphereObstacles,
    motion: PrimaryMotion,
    params: CollidabilityParams,
) -> MeasureResult:
    """Collidability measure ``C(q, t) = sum_ij c_ij`` and its gradient with respect to q.

    Args:
        kin: Link ellipsoid poses and Jacobians at q.
        obstacles: Obstacle states at the evaluation time.
        motion: Primary-task joint velocity (and its derivative for the exact gradient).
        params: Measure parameters.
    """
    n_links, n_obs = len(kin.a), obstacles.count
    nv = kin.J_lin.shape[-1]
    if n_obs == 0 or n_links == 0:
        empty = np.zeros((n_links, n_obs))
        pairs = PairDetails(empty.astype(np.int8), empty, empty, empty)
        return MeasureResult(0.0, np.zeros(nv), pairs)

    # Pair geometry in world, then in the ellipsoid frames (L, N, 3).
    r = obstacles.radius[None, :]
    semi = np.stack(
        np.broadcast_arrays(kin.a[:, None] + r, kin.b[:, None] + r, kin.b[:, None] + r), axis=-1
    )
    inv_semi = 1.0 / semi
    x_c = obstacles.p_WO[None, :, :] - kin.p_WC[:, None, :]
    v_link = kin.J_lin @ motion.qdot_d  # (L, 3)
    v_c = obstacles.v_WO[None, :, :] - v_link[:, None, :]
    R = kin.R_WE
    u = np.einsum('lki,lnk->lni', R, x_c) * inv_semi
    w = np.einsum('lki,lnk->lni', R, v_c) * inv_semi

    f = _pair_function(u, w, semi, params)

    # Back to world frame: gradients with respect to x_c and v_c.
    gx_W = np.einsum('lik,lnk->lni', R, f.dc_du * inv_semi)
    gv_W = np.einsum('lik,lnk->lni', R, f.dc_dw * inv_semi)

    if params.gradient == 'exact':
        gradient = _exact_gradient(kin, motion, x_c, v_c, gx_W, gv_W)
    else:
        gradient = _paper_gradient(kin, R, semi, f, gx_W)
    pairs = PairDetails(f.region, f.value, f.distance, f.phi)
    return MeasureResult(float(f.value.sum()), gradient, pairs)


@dataclass(frozen=True)
class _PairFunction:
    """Per-pair value and partial derivatives in normalised coordinates."""

    value: np.ndarray
    dc_du: np.ndarray
    dc_dw: np.ndarray
    region: np.ndarray
    distance: np.ndarray
    phi: np.ndarray
    # Paper-gradient ingredients: link contact point (normalised) and the vector it moves along.
    u_point: np.ndarray
    paper_direction: np.ndarray
    paper_scale: np.ndarray


def _pair_function(
    u: np.ndarray, w: np.ndarray, semi: np.ndarray, params: CollidabilityParams
) -> _PairFunction:
    """c(u, w) for every pair with its partials; all regions computed, then selected."""
    eps = params.distance_floor_m
    c_max = 1.0 / eps
    phi_max = params.phi_max_rad

    n_raw = _norm(u)
    contact = n_raw <= 1.0
    n = np.maximum(n_raw, 1.0 + 1e-9)
    rho = np.sqrt(n * n - 1.0)
    u_hat = u / n[..., None]
    w_norm = _norm(w)
    w_safe = np.maximum(w_norm, _TINY)
    w_hat = w / w_safe[..., None]
    s = _dot(w_hat, u)
    gamma = np.clip(s / n, -1.0, 1.0)
    sin_beta = np.sqrt(np.maximum(1.0 - gamma * gamma, 0.0))
    beta = np.arctan2(sin_beta, -gamma)
    sin_alpha = 1.0 / n
    cos_alpha = rho / n
    alpha = np.arcsin(sin_alpha)
    phi = beta - alpha
    in_cone = phi <= 0.0
    in_spline = (phi > 0.0) & (phi <= phi_max)

    def project(g: np.ndarray) -> np.ndarray:
        """Gradient with respect to w_hat -> with respect to w."""
        return (g - _dot(g, w_hat)[..., None] * w_hat) / w_safe[..., None]

    def floored(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inv = 1.0 / np.sqrt(d * d + eps * eps)
        return inv, -d * inv**3

    # Cone: first root of |u + t w|^2 = 1, distance along the ray in metres.
    sq = np.sqrt(np.maximum(s * s - rho * rho, 0.0))
    sq_safe = np.maximum(sq, params.sqrt_floor)[..., None]
    tau = -s - sq
    m_cone = np.maximum(_norm(semi * w_hat), _TINY)
    d_cone = tau * m_cone
    c_cone, dc_dd_cone = floored(d_cone)
    dtau_du = -w_hat - (s[..., None] * w_hat - u) / sq_safe
    dtau_dwh = -u - s[..., None] * u / sq_safe
    dm_dwh = semi * semi * w_hat / m_cone[..., None]
    dd_du_cone = m_cone[..., None] * dtau_du
    dd_dw_cone = project(m_cone[..., None] * dtau_dwh + tau[..., None] * dm_dwh)

    # Spline: grazing ray at angle alpha from -u, in the plane of (u, w).
    z = w_hat - gamma[..., None] * u_hat
    sin_beta_safe = np.maximum(sin_beta, _TINY)[..., None]
    e_hat = z / sin_beta_safe
    wb = -cos_alpha[..., None] * u_hat + sin_alpha[..., None] * e_hat
    m_b = np.maximum(_norm(semi * wb), _TINY)
    d_b = rho * m_b
    g0, dg0_dd = floored(d_b)
    sp = np.clip(phi / phi_max, 0.0, 1.0)
    h = 1.0 - 3.0 * sp**2 + 2.0 * sp**3
    dh_dphi = (-6.0 * sp + 6.0 * sp**2) / phi_max
    rho_safe = np.maximum(rho, 1e-9)[..., None]
    dalpha_du = -u_hat / (n[..., None] * rho_safe)
    dphi_du = e_hat / n[..., None] - dalpha_du
    dphi_dw = (u_hat - gamma[..., None] * w_hat) / (w_safe[..., None] * sin_beta_safe)
    mu = semi * semi * wb / m_b[..., None]
    mu_e = _dot(mu, e_hat)
    nu = (mu - mu_e[..., None] * e_hat) / sin_beta_safe
    P_mu = mu - _dot(mu, u_hat)[..., None] * u_hat
    P_nu = nu - _dot(nu, u_hat)[..., None] * u_hat
    coef_alpha = sin_alpha * _dot(mu, u_hat) + cos_alpha * mu_e
    n3 = n[..., None]
    dmb_du = (
        coef_alpha[..., None] * dalpha_du
        - cos_alpha[..., None] * P_mu / n3
        + sin_alpha[..., None]
        * (-_dot(nu, u_hat)[..., None] * z / n3 - gamma[..., None] * P_nu / n3)
    )
    dmb_dw = project(sin_alpha[..., None] * P_nu)
    ddb_du = m_b[..., None] * u / rho_safe + rho[..., None] * dmb_du
    ddb_dw = rho[..., None] * dmb_dw
    c_spline = g0 * h
    dc_du_spline = (g0 * dh_dphi)[..., None] * dphi_du + (h * dg0_dd)[..., None] * ddb_du
    dc_dw_spline = (g0 * dh_dphi)[..., None] * dphi_dw + (h * dg0_dd)[..., None] * ddb_dw

    # Select by region.
    value = np.where(in_cone, c_cone, np.where(in_spline, c_spline, 0.0))
    dc_du = np.where(
        in_cone[..., None],
        dc_dd_cone[..., None] * dd_du_cone,
        np.where(in_spline[..., None], dc_du_spline, 0.0),
    )
    dc_dw = np.where(
        in_cone[..., None],
        dc_dd_cone[..., None] * dd_dw_cone,
        np.where(in_spline[..., None], dc_dw_spline, 0.0),
    )
    distance = np.where(in_cone, d_cone, d_b)
    region = np.where(in_cone, Region.CONE, np.where(in_spline, Region.SPLINE, Region.FAR))

    # Still: fade out with a smoothstep of the relative speed |v_c| = |semi * w|.
    speed = _norm(semi * w)
    x = np.clip(speed / params.still_speed_m_s, 0.0, 1.0)
    weight = x * x * (3.0 - 2.0 * x)
    dweight_dspeed = 6.0 * x * (1.0 - x) / params.still_speed_m_s
    dspeed_dw = semi * semi * w / np.maximum(speed, _TINY)[..., None]
    dc_dw = weight[..., None] * dc_dw + (value * dweight_dspeed)[..., None] * dspeed_dw
    dc_du = weight[..., None] * dc_du
    value = weight * value
    region = np.where(weight < 1.0, Region.STILL, region)

    # Contact: obstacle centre inside the expanded ellipsoid.
    u_dir = u / np.maximum(n_raw, _TINY)[..., None]
    value = np.where(contact, c_max * (2.0 - n_raw), value)
    dc_du = np.where(contact[..., None], -c_max * u_dir, dc_du)
    dc_dw = np.where(contact[..., None], 0.0, dc_dw)
    region = np.where(contact, Region.CONTACT, region).astype(np.int8)
    distance = np.where(contact, 0.0, distance)

    # Paper gradient (eq. 35-39): contact point on the link and the direction it is pushed.
    u_point = np.where(in_cone[..., None], u + tau[..., None] * w_hat, u + rho[..., None] * wb)
    cos_phi = _dot(w_hat, wb)
    sin_phi = np.maximum(np.sin(np.maximum(phi, 0.0)), 1e-9)
    spline_dir = -(w_hat - cos_phi[..., None] * wb) / (rho_safe * sin_phi[..., None])
    paper_direction = np.where(in_cone[..., None], w_hat, spline_dir)
    paper_scale = weight * np.where(in_cone, dc_dd_cone, np.where(in_spline, g0 * dh_dphi, 0.0))
    return _PairFunction(
        value, dc_du, dc_dw, region, distance, phi, u_point, paper_direction, paper_scale
    )


def _exact_gradient(
    kin: EllipsoidKinematics,
    motion: PrimaryMotion,
    x_c: np.ndarray,
    v_c: np.ndarray,
    gx_W: np.ndarray,
    gv_W: np.ndarray,
) -> np.ndarray:
    """Chain rule through x_c, v_c and the ellipsoid axes; sums over obstacles first."""
    GX = gx_W.sum(axis=1)  # (L, 3)
    GV = gv_W.sum(axis=1)
    torque_like = (np.cross(x_c, gx_W) + np.cross(v_c, gv_W)).sum(axis=1)
    J_lin, J_ang = kin.J_lin, kin.J_ang
    H = point_hessian(J_lin, J_ang)  # (L, 3, n, n)
    A = np.einsum('lrik,i->lrk', H, motion.qdot_d)  # d(J_lin_i qdot_d)/dq
    grad = -np.einsum('lrk,lr->k', J_lin, GX)
    grad -= np.einsum('lrk,lr->k', J_ang, torque_like)
    grad -= np.einsum('lrk,lr->k', A, GV)
    grad -= motion.dqdot_d_dq.T @ np.einsum('lrk,lr->k', J_lin, GV)
    return grad


def _paper_gradient(
    kin: EllipsoidKinematics,
    R: np.ndarray,
    semi: np.ndarray,
    f: _PairFunction,
    gx_W: np.ndarray,
) -> np.ndarray:
    """Eq. 35-39: move only the predicted (or boundary) contact point with the link."""
    # Point on the link ellipsoid (the link's own semi-axes) in world, relative to its centre.
    semi_link = np.stack(np.broadcast_arrays(kin.a[:, None], kin.b[:, None], kin.b[:, None]), -1)
    semi_link = np.broadcast_to(semi_link, semi.shape)
    r_point = np.einsum('lik,lnk->lni', R, semi_link * f.u_point)
    in_cone = (f.region == Region.CONE)[..., None]
    # Cone: the distance grows along v_c (world); spline: eq. 39's d(phi)/d(point), Q^T applied.
    v_dir = np.einsum('lik,lnk->lni', R, semi * f.paper_direction)
    v_dir /= np.maximum(_norm(v_dir), _TINY)[..., None]
    phi_dir = np.einsum('lik,lnk->lni', R, f.paper_direction / semi)
    direction_W = np.where(in_cone, v_dir, phi_dir)
    g_point = f.paper_scale[..., None] * direction_W
    contact = f.region == Region.CONTACT
    g_point = np.where(contact[..., None], -gx_W, g_point)
    r_point = np.where(contact[..., None], 0.0, r_point)
    G = g_point.sum(axis=1)
    T = np.cross(r_point, g_point).sum(axis=1)
    return np.einsum('lrk,lr->k', kin.J_lin, G) + np.einsum('lrk,lr->k', kin.J_ang, T)
