"""A static keep-out half-space (floor, table) as a null-space term.

The allowed side of the plane is ``{x : n.x >= d}`` (unit normal n in W pointing into the free
side, offset d [m]). The lowest point of link ellipsoid i along n is its support point
``p*_i = c_i - s_i`` with ``s_i = R_i D m_i / |m_i|``, ``m_i = D R_i^T n``, ``D = diag(a, b, b)``;
its signed distance to the plane is

    h_i = n.c_i - d - |D R_i^T n|

and, moving the link with joint velocity qdot (centre velocity ``J_lin qdot``, angular
velocity ``J_ang qdot``), ``dh_i/dq = n^T J_lin_i + (n x s_i)^T J_ang_i`` (the support point
moves as a point of the link: envelope theorem on the support function).

The term ``P(q) = sum_i c(h_i)`` uses the same inverse-distance barrier as the obstacle terms
(:func:`inverse_distance_barrier`), zero beyond an influence distance; the controller adds
``alpha_plane grad P`` to g (``alpha_plane < 0`` descends P, pushing links away from the plane).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._compiled import call_kernel, lazy_kernels
from ..exceptions import ConfigError
from ..model.robot import EllipsoidKinematics

__all__ = [
    'PlaneParams',
    'PlaneTermResult',
    'inverse_distance_barrier',
    'ellipsoid_plane_distance',
    'plane_term',
]

kernels = lazy_kernels(__package__)


@dataclass(frozen=True)
class PlaneParams:
    """The keep-out plane and its barrier.

    Attributes:
        normal: Unit normal in W, pointing into the allowed side (normalised on construction).
        offset_m: d in ``n.x >= d`` [m].
        distance_floor_m: Smoothing floor eps [m]: ``1/h`` becomes ``1/sqrt(h^2 + eps^2)``.
        influence_distance_m: Links farther than this from the plane contribute nothing [m].
    """

    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    offset_m: float = 0.0
    distance_floor_m: float = 1e-3
    influence_distance_m: float = 0.1
    _normal: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not (np.isfinite(norm) and norm > 1e-9):
            raise ConfigError('plane.normal', list(self.normal), 'a non-zero 3-vector')
        object.__setattr__(self, 'normal', tuple(float(x) for x in n / norm))
        object.__setattr__(self, '_normal', np.array(self.normal))  # the kernel's operand
        if not np.isfinite(self.offset_m):
            raise ConfigError('plane.offset_m', self.offset_m, 'a finite number [m]')
        for name in ('distance_floor_m', 'influence_distance_m'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f'plane.{name}', value, 'a finite number > 0 [m]')


@dataclass(frozen=True)
class PlaneTermResult:
    """The plane term at one configuration.

    Attributes:
        value: ``P = sum_i c(h_i)`` [1/m].
        gradient: ``dP/dq``, shape (n,).
        distance_m: ``h_i``, signed distance of each link ellipsoid to the plane [m], (L,).
    """

    value: float
    gradient: np.ndarray
    distance_m: np.ndarray


def inverse_distance_barrier(
    h: np.ndarray, floor_m: float, influence_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Barrier ``c(h)`` and ``dc/dh`` of signed distances h [m] (arrays of any shape).

    ``f(h) = 1/sqrt(h^2 + eps^2)`` for h > 0 and its linear continuation
    ``(1 - h/eps)/eps`` in penetration (growing with depth, as the conventional measure);
    ``c = f(h) - f(h0) - f'(h0) (h - h0)`` below the influence distance h0 and 0 above, so that
    c and its slope vanish at h0 (no jump in g when a link enters the influence zone).
    """
    h = np.asarray(h, dtype=float)
    eps, h0 = float(floor_m), float(influence_m)
    inv = 1.0 / np.sqrt(h * h + eps * eps)
    f = np.where(h > 0.0, inv, (1.0 - h / eps) / eps)
    df = np.where(h > 0.0, -h * inv**3, -1.0 / eps**2)
    inv0 = 1.0 / np.sqrt(h0 * h0 + eps * eps)
    f0, df0 = inv0, -h0 * inv0**3
    active = h < h0
    value = np.where(active, f - f0 - df0 * (h - h0), 0.0)
    slope = np.where(active, df - df0, 0.0)
    return value, slope


def ellipsoid_plane_distance(
    kin: EllipsoidKinematics, normal: np.ndarray, offset_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances ``h_i`` [m], (L,), and their gradients ``dh_i/dq``, (L, n)."""
    n = np.asarray(normal, dtype=float)
    semi = np.column_stack((kin.a, kin.b, kin.b))  # D as rows, (L, 3)
    m = semi * np.einsum('lji,j->li', kin.R_WE, n)  # D R^T n, (L, 3)
    norm = np.linalg.norm(m, axis=1)
    s = np.einsum('lij,lj->li', kin.R_WE, semi * m) / norm[:, None]  # centre to support, W
    h = kin.p_WC @ n - offset_m - norm
    torque_axis = np.cross(n, s)  # (n x s_i), (L, 3)
    grad = np.einsum('j,ljk->lk', n, kin.J_lin) + np.einsum('lj,ljk->lk', torque_axis, kin.J_ang)
    return h, grad


def plane_term(kin: EllipsoidKinematics, params: PlaneParams) -> PlaneTermResult:
    """``P(q) = sum_i c(h_i)`` over the link ellipsoids, with its exact gradient.

    One compiled loop over the links (:func:`._kernels.plane_links`), the same formulas
    as :func:`ellipsoid_plane_distance` and :func:`inverse_distance_barrier`.
    """
    nv, n_links = kin.J_lin.shape[-1], len(kin.a)
    if n_links == 0:
        return PlaneTermResult(0.0, np.zeros(nv), np.zeros(0))
    gradient, distance = np.empty(nv), np.empty(n_links)
    arrays = (
        kin.p_WC, kin.R_WE, kin.J_lin, kin.J_ang, kin.a, kin.b, params._normal,
    )  # fmt: skip
    scalars = (params.offset_m, params.distance_floor_m, params.influence_distance_m)
    value = call_kernel(kernels().plane_links, arrays, *scalars, gradient, distance)
    return PlaneTermResult(float(value), gradient, distance)
