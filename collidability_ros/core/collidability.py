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
from .hessian import cross, hessian_along_left, jacobian_derivative_along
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
    B = jacobian_derivative_along(J, J_ang, qdot_d)  # d(J v)/dq at v = qdot_d
    Y = hessian_along_left(J, J_ang, y)  # d(J^T y)/dq at fixed y
    dqdot = Y - J.T @ np.linalg.solve(A, B + J @ Y)
    return PrimaryMotion(qdot_d, dqdot)


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return (x * y).sum(axis=-1)


def _norm(x: np.ndarray) -> np.ndarray:
    return np.sqrt((x * x).sum(axis=-1))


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

    # Pair geometry in world, then in the ellipsoid frames, flattened to P = L N pairs.
    r = obstacles.radius[None, :, None]
    semi = np.empty((n_links, n_obs, 3))
    semi[..., 0:1] = kin.a[:, None, None] + r
    semi[..., 1:] = kin.b[:, None, None] + r
    x_c = obstacles.p_WO[None, :, :] - kin.p_WC[:, None, :]
    v_link = kin.J_lin @ motion.qdot_d  # (L, 3)
    v_c = obstacles.v_WO[None, :, :] - v_link[:, None, :]
    R = kin.R_WE
    u = (x_c @ R) / semi  # x_c @ R = R^T x_c per pair
    w = (v_c @ R) / semi

    shape = (n_links * n_obs, 3)
    f = _pair_function(
        u.reshape(shape), w.reshape(shape), semi.reshape(shape), params, params.gradient
    )

    # Back to world frame: gradients with respect to x_c and v_c (R d/dx_L, per pair).
    gx_W = (f.dc_du.reshape(u.shape) / semi) @ np.swapaxes(R, 1, 2)
    gv_W = (f.dc_dw.reshape(u.shape) / semi) @ np.swapaxes(R, 1, 2)

    if params.gradient == 'exact':
        gradient = _exact_gradient(kin, motion, x_c, v_c, gx_W, gv_W)
    else:
        gradient = _paper_gradient(kin, R, semi, f, gx_W)
    grid = (n_links, n_obs)
    pairs = PairDetails(
        f.region.reshape(grid),
        f.value.reshape(grid),
        f.distance.reshape(grid),
        f.phi.reshape(grid),
    )
    return MeasureResult(float(f.value.sum()), gradient, pairs)


@dataclass(frozen=True)
class _PairFunction:
    """Per-pair value and partial derivatives in normalised coordinates, shapes (P,), (P, 3)."""

    value: np.ndarray
    dc_du: np.ndarray
    dc_dw: np.ndarray
    region: np.ndarray
    distance: np.ndarray
    phi: np.ndarray
    # Paper-gradient ingredients: link contact point (normalised) and the vector it moves along.
    u_point: np.ndarray | None
    paper_direction: np.ndarray | None
    paper_scale: np.ndarray | None


def _floored(d: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """``1/sqrt(d^2 + eps^2)`` and its derivative with respect to d."""
    inv = 1.0 / np.sqrt(d * d + eps * eps)
    return inv, -d * inv**3


def _pair_function(
    u: np.ndarray, w: np.ndarray, semi: np.ndarray, params: CollidabilityParams, mode: str
) -> _PairFunction:
    """c(u, w) and its partials for every pair; each region is computed on its pairs only."""
    eps = params.distance_floor_m
    phi_max = params.phi_max_rad
    count = len(u)

    n_raw = _norm(u)
    contact = n_raw <= 1.0
    n = np.maximum(n_raw, 1.0 + 1e-9)
    rho = np.sqrt(n * n - 1.0)
    u_hat = u / n[:, None]
    w_norm = _norm(w)
    w_safe = np.maximum(w_norm, _TINY)
    w_hat = w / w_safe[:, None]
    gamma = np.clip(_dot(w_hat, u_hat), -1.0, 1.0)
    sin_beta = np.sqrt(np.maximum(1.0 - gamma * gamma, 0.0))
    sin_alpha = 1.0 / n
    phi = np.arctan2(sin_beta, -gamma) - np.arcsin(sin_alpha)
    in_cone = (phi <= 0.0) & ~contact
    in_spline = (phi > 0.0) & (phi <= phi_max) & ~contact

    value = np.zeros(count)
    dc_du = np.zeros((count, 3))
    dc_dw = np.zeros((count, 3))
    distance = np.zeros(count)
    region = np.full(count, Region.FAR, dtype=np.int8)
    paper = mode == 'paper'
    u_point = np.zeros((count, 3)) if paper else None
    paper_direction = np.zeros((count, 3)) if paper else None
    paper_scale = np.zeros(count) if paper else None

    def project(g, wh, ws):
        """Gradient with respect to w_hat -> with respect to w."""
        return (g - _dot(g, wh)[:, None] * wh) / ws[:, None]

    idx = np.flatnonzero(in_cone)
    if idx.size:
        # Cone: first root of |u + t w|^2 = 1; distance along the ray in metres.
        uc, wh, ws, sc, rc = u[idx], w_hat[idx], w_safe[idx], semi[idx], rho[idx]
        s = _dot(wh, uc)
        sq = np.sqrt(np.maximum(s * s - rc * rc, 0.0))
        sq_safe = np.maximum(sq, params.sqrt_floor)[:, None]
        tau = -s - sq
        m = np.maximum(_norm(sc * wh), _TINY)
        d = tau * m
        c, dc_dd = _floored(d, eps)
        dtau_du = -wh - (s[:, None] * wh - uc) / sq_safe
        dtau_dwh = -uc - s[:, None] * uc / sq_safe
        dd_dwh = m[:, None] * dtau_dwh + tau[:, None] * (sc * sc * wh / m[:, None])
        value[idx] = c
        dc_du[idx] = dc_dd[:, None] * m[:, None] * dtau_du
        dc_dw[idx] = dc_dd[:, None] * project(dd_dwh, wh, ws)
        distance[idx] = d
        region[idx] = Region.CONE
        if paper:
            u_point[idx] = uc + tau[:, None] * wh
            paper_direction[idx] = wh
            paper_scale[idx] = dc_dd

    idx = np.flatnonzero(in_spline | (~in_cone & ~contact & paper))
    idx = np.flatnonzero(in_spline) if not paper else idx
    if idx.size:
        # Spline: grazing ray at angle alpha from -u, in the plane of (u, w).
        uh, wh, ws, sc = u_hat[idx], w_hat[idx], w_safe[idx], semi[idx]
        nn, rr, ga, sb = n[idx, None], rho[idx, None], gamma[idx, None], sin_beta[idx, None]
        sin_a, cos_a = 1.0 / nn, rr / nn
        sb_safe = np.maximum(sb, _TINY)
        z = wh - ga * uh
        e_hat = z / sb_safe
        wb = -cos_a * uh + sin_a * e_hat
        m_b = np.maximum(_norm(sc * wb), _TINY)[:, None]
        d_b = rr * m_b
        g0, dg0_dd = _floored(d_b, eps)
        sp = np.clip(phi[idx, None] / phi_max, 0.0, 1.0)
        h = 1.0 - 3.0 * sp**2 + 2.0 * sp**3
        dh_dphi = (-6.0 * sp + 6.0 * sp**2) / phi_max
        rr_safe = np.maximum(rr, 1e-9)
        dalpha_du = -uh / (nn * rr_safe)
        dphi_du = e_hat / nn - dalpha_du
        dphi_dw = (uh - ga * wh) / (ws[:, None] * sb_safe)
        mu = sc * sc * wb / m_b
        mu_u, mu_e = _dot(mu, uh)[:, None], _dot(mu, e_hat)[:, None]
        nu = (mu - mu_e * e_hat) / sb_safe
        nu_u = _dot(nu, uh)[:, None]
        P_mu, P_nu = mu - mu_u * uh, nu - nu_u * uh
        dmb_du = (sin_a * mu_u + cos_a * mu_e) * dalpha_du - cos_a * P_mu / nn
        dmb_du -= sin_a * (nu_u * z + ga * P_nu) / nn
        dmb_dw = project(sin_a * P_nu, wh, ws)
        ddb_du = m_b * u[idx] / rr_safe + rr * dmb_du
        keep = in_spline[idx]
        value[idx] = np.where(keep, (g0 * h)[:, 0], 0.0)
        grad_u = g0 * dh_dphi * dphi_du + h * dg0_dd * ddb_du
        grad_w = g0 * dh_dphi * dphi_dw + h * dg0_dd * rr * dmb_dw
        dc_du[idx] = np.where(keep[:, None], grad_u, 0.0)
        dc_dw[idx] = np.where(keep[:, None], grad_w, 0.0)
        distance[idx] = d_b[:, 0]
        region[idx] = np.where(keep, Region.SPLINE, Region.FAR)
        if paper:
            u_point[idx] = u[idx] + rr * wb
            cos_phi = _dot(wh, wb)[:, None]
            sin_phi = np.maximum(np.sin(np.maximum(phi[idx, None], 0.0)), 1e-9)
            paper_direction[idx] = -(wh - cos_phi * wb) / (rr_safe * sin_phi)
            paper_scale[idx] = np.where(keep, (g0 * dh_dphi)[:, 0], 0.0)

    # Still: fade out with a smoothstep of the relative speed |v_c| = |semi * w|.
    speed = _norm(semi * w)
    slow = np.flatnonzero((speed < params.still_speed_m_s) & ~contact)
    if slow.size:
        x = speed[slow] / params.still_speed_m_s
        weight = x * x * (3.0 - 2.0 * x)
        dweight = 6.0 * x * (1.0 - x) / params.still_speed_m_s
        dspeed_dw = semi[slow] ** 2 * w[slow] / np.maximum(speed[slow], _TINY)[:, None]
        dc_dw[slow] = weight[:, None] * dc_dw[slow] + (value[slow] * dweight)[:, None] * dspeed_dw
        dc_du[slow] *= weight[:, None]
        value[slow] *= weight
        region[slow] = Region.STILL
        if paper:
            paper_scale[slow] *= weight

    # Contact: obstacle centre inside the expanded ellipsoid; push apart whatever the motion.
    idx = np.flatnonzero(contact)
    if idx.size:
        c_max = 1.0 / eps
        value[idx] = c_max * (2.0 - n_raw[idx])
        dc_du[idx] = -c_max * u[idx] / np.maximum(n_raw[idx], _TINY)[:, None]
        region[idx] = Region.CONTACT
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
    torque_like = (cross(x_c, gx_W) + cross(v_c, gv_W)).sum(axis=1)
    J_lin, J_ang = kin.J_lin, kin.J_ang
    A = jacobian_derivative_along(J_lin, J_ang, motion.qdot_d)  # d(J_lin_i qdot_d)/dq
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
    grid = semi.shape
    u_point = f.u_point.reshape(grid)
    direction = f.paper_direction.reshape(grid)
    region = f.region.reshape(grid[:2])
    # Point on the link ellipsoid (the link's own semi-axes) in world, relative to its centre.
    semi_link = np.empty(grid)
    semi_link[..., 0] = kin.a[:, None]
    semi_link[..., 1:] = kin.b[:, None, None]
    Rt = np.swapaxes(R, 1, 2)
    r_point = (semi_link * u_point) @ Rt
    in_cone = (region == Region.CONE)[..., None]
    # Cone: the distance grows along v_c (world); spline: eq. 39's d(phi)/d(point), Q^T applied.
    v_dir = (semi * direction) @ Rt
    v_dir /= np.maximum(_norm(v_dir), _TINY)[..., None]
    phi_dir = (direction / semi) @ Rt
    direction_W = np.where(in_cone, v_dir, phi_dir)
    g_point = f.paper_scale.reshape(grid[:2])[..., None] * direction_W
    contact = (region == Region.CONTACT)[..., None]
    g_point = np.where(contact, -gx_W, g_point)
    r_point = np.where(contact, 0.0, r_point)
    G = g_point.sum(axis=1)
    T = cross(r_point, g_point).sum(axis=1)
    return np.einsum('lrk,lr->k', kin.J_lin, G) + np.einsum('lrk,lr->k', kin.J_ang, T)
