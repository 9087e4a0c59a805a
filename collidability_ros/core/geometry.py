"""Clearances of the robot's own collision geometry (the URDF's meshes and primitives).

The controller avoids obstacles with link ellipsoids; whether the *robot* kept clear is a
question about its collision geometry. :class:`RobotGeometry` holds a Pinocchio
``GeometryModel`` attached to the robot's model and answers, at a configuration q:

- :meth:`RobotGeometry.obstacle_clearances`: signed distance between every collision object and
  every obstacle sphere (coal; meshes as triangle soups, exact on the surface, negative when
  the sphere crosses it);
- :meth:`RobotGeometry.self_clearances`: signed distance between pairs of objects: the SRDF's
  enabled pairs (``pin.removeCollisionPairs``) when an SRDF is given, else every pair on
  links that are neither the same, nor parent and child. Pairs of meshes use their convex
  hulls by default (mesh-mesh distances cost ~2 ms a pair, hulls ~10 us; a hull contains
  its mesh, so the hull clearance is a lower bound of the mesh clearance);
- :meth:`RobotGeometry.plane_clearances`: signed distance of each object's lowest point to a
  plane ``n.x = d`` (the lowest of the points of :func:`.ellipsoid_fit.shape_points`: exact
  for meshes and boxes, within the circumscribed polygons for round primitives).

:func:`clearance_series` evaluates a run's recorded configurations at a stride, then every tick
around each coarse minimum and at the ellipsoid-clearance minimum, so that the reported minimum
is the minimum over every tick up to the motion within one stride of a local minimum.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from .conventional import _REQUEST
from .ellipsoid_fit import convex_hull_points, shape_points
from .exceptions import ConfigError, ModelError

__all__ = ['RobotGeometry', 'ClearanceSeries', 'clearance_series']


def _transform(M: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(M.rotation, M.translation)


def _convex(shape):
    """The convex hull of a mesh (coal), the shape itself otherwise."""
    if isinstance(shape, coal.BVHModelBase):
        points = convex_hull_points(np.asarray(shape.vertices()))
        vertices = coal.StdVec_Vec3s()
        vertices.extend(points)
        return coal.ConvexBase.convexHull(vertices, False, 'Qt')
    return shape


@dataclass(frozen=True)
class RobotGeometry:
    """A robot's collision geometry and the pairs checked for self-clearance.

    Build it with :meth:`from_models` or :meth:`of`. Not modified after construction; each
    query creates (or is given) its own ``pin.Data`` and ``pin.GeometryData``.

    Attributes:
        model: The kinematic model the geometry is attached to.
        geom_model: Its collision geometry.
        self_pairs: Object index pairs (i, j) checked for self-clearance.
        self_shape: ``'convex'`` (hulls of meshes for self-clearance) or ``'mesh'``.
        object_names: Name of each collision object.
    """

    model: pin.Model
    geom_model: pin.GeometryModel
    self_pairs: tuple[tuple[int, int], ...]
    self_shape: str = 'convex'

    def __post_init__(self) -> None:
        if self.self_shape not in ('convex', 'mesh'):
            raise ConfigError('self_shape', self.self_shape, "'convex' or 'mesh'")
        objects = self.geom_model.geometryObjects
        # Per object: points in its own frame whose lowest one is its lowest point (plane).
        lowest = tuple(convex_hull_points(shape_points(o.geometry)) for o in objects)
        shapes = tuple(
            _convex(o.geometry) if self.self_shape == 'convex' else o.geometry for o in objects
        )
        object.__setattr__(self, '_points', lowest)
        object.__setattr__(self, '_self_shapes', shapes)

    @property
    def object_names(self) -> tuple[str, ...]:
        """Names of the collision objects, in index order."""
        return tuple(o.name for o in self.geom_model.geometryObjects)

    @property
    def count(self) -> int:
        """Number of collision objects."""
        return len(self.geom_model.geometryObjects)

    @classmethod
    def from_models(
        cls,
        model: pin.Model,
        geom_model: pin.GeometryModel,
        srdf_path: str | Path | None = None,
        self_shape: str = 'convex',
    ) -> RobotGeometry:
        """The geometry with its self-clearance pairs (SRDF's enabled pairs, else non-adjacent)."""
        objects = geom_model.geometryObjects
        if srdf_path is not None:
            checked = geom_model.copy()
            checked.addAllCollisionPairs()
            try:
                pin.removeCollisionPairs(model, checked, str(srdf_path))
            except (RuntimeError, ValueError) as err:
                raise ModelError(f'cannot read the SRDF {srdf_path}: {err}') from err
            candidates = [(p.first, p.second) for p in checked.collisionPairs]
        else:
            candidates = [(i, j) for i in range(len(objects)) for j in range(i + 1, len(objects))]
        pairs = []
        for i, j in candidates:
            ji, jj = objects[i].parentJoint, objects[j].parentJoint
            if objects[i].parentFrame == objects[j].parentFrame or ji == jj:
                continue  # rigidly attached: their distance cannot change
            if srdf_path is None and (model.parents[ji] == jj or model.parents[jj] == ji):
                continue
            pairs.append((min(i, j), max(i, j)))
        return cls(model, geom_model, tuple(sorted(set(pairs))), self_shape)

    @classmethod
    def of(cls, robot, srdf_path: str | Path | None = None) -> RobotGeometry | None:
        """The collision geometry of a :class:`~.robot.RobotModel`, or None if it has none.

        ``srdf_path`` defaults to the robot description's SRDF.
        """
        getter = getattr(robot, 'collision_geometry', None)
        if getter is None:
            return None
        try:
            geom_model = getter()
        except ModelError:
            return None
        if len(geom_model.geometryObjects) == 0:
            return None
        srdf = srdf_path if srdf_path is not None else getattr(robot, 'srdf_path', None)
        return cls.from_models(robot.model, geom_model, srdf)

    def placements(self, q: np.ndarray, data=None, geom_data=None) -> list[pin.SE3]:
        """World placement of every collision object at configuration q."""
        data = self.model.createData() if data is None else data
        geom_data = self.geom_model.createData() if geom_data is None else geom_data
        pin.updateGeometryPlacements(self.model, data, self.geom_model, geom_data, q)
        return [pin.SE3(M) for M in geom_data.oMg]

    def obstacle_clearances(
        self, placements: list[pin.SE3], p_WO: np.ndarray, radius_m: np.ndarray
    ) -> np.ndarray:
        """Signed distance [m] of each object to each sphere, shape (G, N)."""
        p_WO = np.asarray(p_WO, dtype=float).reshape(-1, 3)
        out = np.empty((self.count, len(p_WO)))
        result = coal.DistanceResult()
        spheres = [coal.Sphere(float(r)) for r in np.asarray(radius_m).reshape(-1)]
        poses = [coal.Transform3s(np.eye(3), p) for p in p_WO]
        for i, obj in enumerate(self.geom_model.geometryObjects):
            pose = _transform(placements[i])
            for j, sphere in enumerate(spheres):
                result.clear()
                out[i, j] = coal.distance(obj.geometry, pose, sphere, poses[j], _REQUEST, result)
        return out

    def self_clearances(self, placements: list[pin.SE3]) -> np.ndarray:
        """Signed distance [m] of each checked object pair, shape (P,)."""
        out = np.empty(len(self.self_pairs))
        result = coal.DistanceResult()
        shapes = self._self_shapes
        for k, (i, j) in enumerate(self.self_pairs):
            result.clear()
            out[k] = coal.distance(
                shapes[i],
                _transform(placements[i]),
                shapes[j],
                _transform(placements[j]),
                _REQUEST,
                result,
            )
        return out

    def plane_clearances(
        self, placements: list[pin.SE3], normal: np.ndarray, offset_m: float
    ) -> np.ndarray:
        """Signed distance [m] of each object's lowest point to ``n.x = d``, shape (G,).

        Objects fixed to the world (the base, mounted on the plane) are +inf.
        """
        n = np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        out = np.full(self.count, np.inf)
        for i, points in enumerate(self._points):
            if self.geom_model.geometryObjects[i].parentJoint == 0:
                continue  # fixed to the world (the base stands on the plane): +inf
            M = placements[i]
            # n.(R p + t) = (R^T n).p + n.t
            out[i] = float(np.min(points @ (M.rotation.T @ n)) + n @ M.translation) - offset_m
        return out


@dataclass(frozen=True)
class ClearanceSeries:
    """Clearances of the robot's geometry along a run (NaN at ticks not evaluated).

    Attributes:
        obstacle_m: Smallest object-sphere distance per tick and obstacle [m], (T, N).
        self_m: Smallest self-clearance per tick [m], (T,) (NaN everywhere without pairs).
        plane_m: Smallest object-plane distance per tick [m], (T,) (empty without a plane).
        evaluated: Ticks at which the obstacle and self clearances were evaluated, (T,).
    """

    obstacle_m: np.ndarray
    self_m: np.ndarray
    plane_m: np.ndarray
    evaluated: np.ndarray


def clearance_series(
    geometry: RobotGeometry,
    configurations: np.ndarray,
    obstacle_p_W: np.ndarray,
    obstacle_radius_m: np.ndarray,
    stride: int = 10,
    also: tuple[int, ...] = (),
    plane: tuple[np.ndarray, float] | None = None,
) -> ClearanceSeries:
    """Clearances of a run: every ``stride`` ticks, then densely around each coarse minimum.

    Args:
        geometry: The robot's collision geometry.
        configurations: Pinocchio configurations q per tick, (T, nq).
        obstacle_p_W: Obstacle centres per tick [m], (T, N, 3).
        obstacle_radius_m: Obstacle radii [m], (N,).
        stride: Coarse evaluation stride [ticks] (1: every tick).
        also: Ticks evaluated in any case (e.g. the ellipsoid-clearance minimum).
        plane: ``(normal, offset_m)`` of a keep-out plane, evaluated at every tick (cheap).
    """
    if stride < 1:
        raise ConfigError('stride', stride, 'an integer >= 1 [ticks]')
    T = len(configurations)
    N = int(np.asarray(obstacle_radius_m).size)
    obstacle = np.full((T, N), np.nan)
    self_m = np.full(T, np.nan)
    plane_m = np.full(T, np.nan) if plane is not None else np.zeros(0)
    evaluated = np.zeros(T, dtype=bool)
    data, geom_data = geometry.model.createData(), geometry.geom_model.createData()
    has_pairs = bool(geometry.self_pairs)

    def evaluate(k: int) -> None:
        if evaluated[k]:
            return
        evaluated[k] = True
        M = geometry.placements(configurations[k], data, geom_data)
        if N:
            obstacle[k] = geometry.obstacle_clearances(M, obstacle_p_W[k], obstacle_radius_m).min(
                axis=0
            )
        if has_pairs:
            self_m[k] = float(np.min(geometry.self_clearances(M)))

    coarse = list(range(0, T, stride)) + ([T - 1] if T else [])
    for k in coarse + [k for k in also if 0 <= k < T]:
        evaluate(k)
    # Refine around each coarse minimum: per obstacle and for the self-clearance.
    series = [obstacle[:, j] for j in range(N)] + ([self_m] if has_pairs else [])
    for values in series:
        if not np.any(np.isfinite(values)):
            continue
        centre = int(np.nanargmin(values))
        for k in range(max(0, centre - stride), min(T, centre + stride + 1)):
            evaluate(k)
    if plane is not None:
        normal, offset = plane
        for k in range(T):
            M = geometry.placements(configurations[k], data, geom_data)
            plane_m[k] = float(np.min(geometry.plane_clearances(M, normal, offset)))
    return ClearanceSeries(obstacle, self_m, plane_m, evaluated)
