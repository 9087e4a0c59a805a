"""The conventional measure: sum over pairs of the inverse exact minimum distance.

Distances between each link ellipsoid and each obstacle sphere are exact, from coal (the
collision library that ships with Pinocchio). :func:`clearances` is also what safety checks and
metrics use: the expanded-ellipsoid test of the collidability measure is not conservative.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np

from ..model.geometry import _REQUEST
from ..model.obstacles import SphereObstacles
from ..model.robot import EllipsoidKinematics
from .collidability import MeasureResult, PairDetails, Region

__all__ = ['ConventionalParams', 'Clearances', 'clearances', 'conventional']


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


_REQUEST.gjk_max_iterations = 512


def clearances(kin: EllipsoidKinematics, obstacles: SphereObstacles) -> Clearances:
    """Exact ellipsoid-sphere distances for every pair (coal, one call a pair)."""
    n_links, n_obs = len(kin.a), obstacles.count
    distance = np.empty((n_links, n_obs))
    normal = np.zeros((n_links, n_obs, 3))
    nearest = np.zeros((n_links, n_obs, 3))
    spheres = [coal.Sphere(float(r)) for r in obstacles.radius]
    sphere_poses = [coal.Transform3s(np.eye(3), p) for p in obstacles.p_WO]
    result = coal.DistanceResult()
    for i in range(n_links):
        ellipsoid = coal.Ellipsoid(float(kin.a[i]), float(kin.b[i]), float(kin.b[i]))
        pose = coal.Transform3s(kin.R_WE[i], kin.p_WC[i])
        for j in range(n_obs):
            result.clear()
            distance[i, j] = coal.distance(
                ellipsoid, pose, spheres[j], sphere_poses[j], _REQUEST, result
            )
            normal[i, j] = result.normal
            nearest[i, j] = result.getNearestPoint1()
    _replace_failed_penetrations(kin, obstacles, distance, normal, nearest)
    return Clearances(distance, normal, nearest)


def _replace_failed_penetrations(kin, obstacles, distance, normal, nearest) -> None:
    """Deep penetrations where coal's EPA gives up (-DBL_MAX): estimate from the centres.

    The estimate is ``(|Q x_c| - 1) (b + r)``, negative inside the expanded ellipsoid, with the
    normal along the centre line; only the sign matters that deep.
    """
    failed = ~np.isfinite(distance) | (distance < -1e3)
    if not np.any(failed):
        return
    for i, j in zip(*np.nonzero(failed), strict=True):
        x_c = obstacles.p_WO[j] - kin.p_WC[i]
        r = obstacles.radius[j]
        semi = np.array([kin.a[i] + r, kin.b[i] + r, kin.b[i] + r])
        depth = np.linalg.norm(kin.R_WE[i].T @ x_c / semi)
        distance[i, j] = (depth - 1.0) * (kin.b[i] + r)
        norm = np.linalg.norm(x_c)
        normal[i, j] = x_c / norm if norm > 0.0 else np.array([0.0, 0.0, 1.0])
        nearest[i, j] = kin.p_WC[i]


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
    T = np.cross(r_point, g_point).sum(axis=1)
    gradient = np.einsum('lrk,lr->k', kin.J_lin, G) + np.einsum('lrk,lr->k', kin.J_ang, T)
    if obstacles.count == 0:
        gradient = np.zeros(nv)
    region = np.where(penetrating, Region.CONTACT, Region.CONE).astype(np.int8)
    pairs = PairDetails(region, value, np.maximum(d, 0.0), np.zeros_like(d))
    return MeasureResult(float(value.sum()), gradient, pairs)
