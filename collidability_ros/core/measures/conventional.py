"""The conventional measure: sum over pairs of the inverse exact minimum distance.

Distances between each link ellipsoid and each obstacle sphere are exact (closed form up to a
bisection, compiled). :func:`clearances` is also what safety checks and metrics use: the
expanded-ellipsoid test of the collidability measure is not conservative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._compiled import as_kernel_array, call_kernel, lazy_kernels
from ..model.obstacles import SphereObstacles
from ..model.robot import EllipsoidKinematics
from .collidability import MeasureResult, PairDetails, Region

__all__ = ['ConventionalParams', 'Clearances', 'clearances', 'clearance_series', 'conventional']

kernels = lazy_kernels(__package__)

# The permutation symbol: (a x b)_i = eps_ijk a_j b_k (one einsum instead of np.cross's moves).
_LEVI_CIVITA = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_i, _j, _k], _LEVI_CIVITA[_i, _k, _j] = 1.0, -1.0


@dataclass(frozen=True)
class ConventionalParams:
    """Parameters of the conventional measure.

    Attributes:
        distance_floor_m: Smoothing floor [m]: ``1/d`` becomes ``1/sqrt(d^2 + floor^2)``.
    """

    distance_floor_m: float = 1e-3


@dataclass(frozen=True)
class Clearances:
    """Exact signed distances between link ellipsoids and obstacle spheres.

    Attributes:
        distance_m: Signed distance, negative in penetration [m], shape (L, N).
        normal_W: Unit direction from the link's nearest point to the obstacle's, (L, N, 3).
        p_W_link: Nearest point on each link ellipsoid, world [m], shape (L, N, 3).
    """

    distance_m: np.ndarray
    normal_W: np.ndarray
    p_W_link: np.ndarray


def clearances(kin: EllipsoidKinematics, obstacles: SphereObstacles) -> Clearances:
    """Exact ellipsoid-sphere distances for every pair.

    Each sphere's centre against each link's spheroid, in closed form up to one root found by
    bisection (:func:`._kernels.ellipsoid_sphere_distances`): distances agree with coal's GJK
    to 2e-10 m when apart and are exact in penetration, where coal's EPA was off by up to
    10 cm on the Panda's link ellipsoids (checked against a dense surface sampling).
    """
    n_links, n_obs = len(kin.a), obstacles.count
    distance = np.empty((n_links, n_obs))
    normal = np.empty((n_links, n_obs, 3))
    nearest = np.empty((n_links, n_obs, 3))
    if n_links and n_obs:
        arrays = (kin.p_WC, kin.R_WE, kin.a, kin.b, obstacles.p_WO, obstacles.radius)
        call_kernel(kernels().ellipsoid_sphere_distances, arrays, distance, normal, nearest)
    return Clearances(distance, normal, nearest)


def clearance_series(
    p_WC: np.ndarray,
    R_WE: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    p_WO: np.ndarray,
    radius_m: np.ndarray,
) -> np.ndarray:
    """Exact link-ellipsoid to sphere distances along a run [m], shape (T, L, N).

    Tick by tick the numbers of :func:`clearances` (the same compiled distances,
    about a microsecond a tick for the Panda's links and two spheres).

    Args:
        p_WC: Ellipsoid centres per tick [m], (T, L, 3).
        R_WE: Ellipsoid axes per tick, (T, L, 3, 3).
        a: Semi-axes along [m], (L,).
        b: Semi-axes across [m], (L,).
        p_WO: Sphere centres per tick [m], (T, N, 3).
        radius_m: Sphere radii per tick [m], (T, N).
    """
    T, L = p_WC.shape[:2]
    N = radius_m.shape[1] if radius_m.ndim == 2 else 0
    distance = np.empty((T, L, N))
    if not (T and L and N):
        return distance
    p_WC, R_WE = as_kernel_array(p_WC), as_kernel_array(R_WE)
    p_WO, radius_m = as_kernel_array(p_WO), as_kernel_array(radius_m)
    a, b = as_kernel_array(a), as_kernel_array(b)
    normal, nearest = np.empty((L, N, 3)), np.empty((L, N, 3))
    kernel = kernels().ellipsoid_sphere_distances
    for k in range(T):
        kernel(p_WC[k], R_WE[k], a, b, p_WO[k], radius_m[k], distance[k], normal, nearest)
    return distance


def conventional(
    kin: EllipsoidKinematics, obstacles: SphereObstacles, params: ConventionalParams
) -> MeasureResult:
    """``C = sum_ij 1/d_ij`` (floored) with ``dC/dq`` (envelope theorem on the nearest points).

    In penetration (``d <= 0``) the value keeps growing linearly with depth and the gradient
    keeps pushing along the separating normal.
    """
    nv = kin.J_lin.shape[-1]
    cl = clearances(kin, obstacles)
    d = cl.distance_m
    eps = params.distance_floor_m
    inv = 1.0 / np.sqrt(d * d + eps * eps)
    penetrating = d <= 0.0
    value = np.where(penetrating, (1.0 - d / eps) / eps, inv)
    dc_dd = np.where(penetrating, -1.0 / eps**2, -d * inv**3)
    # d(d_ij)/dq = -normal . J_point(link nearest point): the link point moves, the sphere not.
    g_point = -(dc_dd[..., None] * cl.normal_W)  # dC/d(link point), world
    r_point = cl.p_W_link - kin.p_WC[:, None, :]
    G = g_point.sum(axis=1)
    T = np.einsum('abc,lnb,lnc->la', _LEVI_CIVITA, r_point, g_point)  # sum_n r x g
    gradient = np.einsum('lrk,lr->k', kin.J_lin, G) + np.einsum('lrk,lr->k', kin.J_ang, T)
    if obstacles.count == 0:
        gradient = np.zeros(nv)
    region = np.where(penetrating, Region.CONTACT, Region.CONE).astype(np.int8)
    pairs = PairDetails(region, value, np.maximum(d, 0.0), np.zeros_like(d))
    return MeasureResult(float(value.sum()), gradient, pairs)
