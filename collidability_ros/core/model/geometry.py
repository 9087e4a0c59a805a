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

:func:`clearance_series` gives a run's exact minimum obstacle clearance over every tick: convex
hulls (which contain their meshes, so their distances are lower bounds) at every tick, then mesh
distances only for the (tick, object) candidates whose hull bound is below the smallest mesh
distance found.
"""

from __future__ import annotations

from dataclasses import dataclass
import heapq
from pathlib import Path
import weakref

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, ModelError
from .ellipsoid_fit import convex_hull_points, shape_points

__all__ = ['RobotGeometry', 'ClearanceSeries', 'clearance_series', 'geometry_of']

# The exact-distance request the clearances, measures and filter share.
_REQUEST = coal.DistanceRequest()
# GJK stops at this duality gap [m]; the default (1e-6) is too coarse for gradients.
_REQUEST.gjk_tolerance = 1e-10
_REQUEST.epa_tolerance = 1e-10


def _transform(M: pin.SE3 | coal.Transform3s) -> coal.Transform3s:
    """A placement as coal takes it (a coal transform is passed through)."""
    if isinstance(M, coal.Transform3s):
        return M
    return coal.Transform3s(M.rotation, M.translation)


_SPHERES: dict[float, coal.Sphere] = {}


def _sphere(radius_m: float) -> coal.Sphere:
    """A coal sphere of this radius, built once."""
    sphere = _SPHERES.get(radius_m)
    if sphere is None:
        sphere = _SPHERES.setdefault(radius_m, coal.Sphere(radius_m))
    return sphere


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
        hulls = tuple(_convex(o.geometry) for o in objects)
        shapes = hulls if self.self_shape == 'convex' else tuple(o.geometry for o in objects)
        object.__setattr__(self, '_points', lowest)
        object.__setattr__(self, '_hulls', hulls)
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

    def hull(self, i: int):
        """Object i's convex hull (a mesh's; a primitive itself), which contains the object."""
        return self._hulls[i]

    def support_points(self, i: int) -> np.ndarray:
        """Points in object i's frame whose convex hull contains it, shape (P, 3) [m].

        Exact vertices for meshes and boxes, circumscribed polygons for round primitives: the
        lowest of them along a direction is the object's lowest point (within those polygons).
        """
        return self._points[i]

    def is_mesh(self, i: int) -> bool:
        """Object i is a mesh (its hull is only a bound of it)."""
        return isinstance(self.geom_model.geometryObjects[i].geometry, coal.BVHModelBase)

    def obstacle_clearances(
        self,
        placements: list[pin.SE3],
        p_WO: np.ndarray,
        radius_m: np.ndarray,
        hulls: bool = False,
    ) -> np.ndarray:
        """Signed distance [m] of each object to each sphere, shape (G, N).

        ``hulls``: meshes as their convex hulls (a lower bound of the mesh distance, ~10x
        cheaper); primitives are exact either way.
        """
        p_WO = np.asarray(p_WO, dtype=float).reshape(-1, 3)
        out = np.empty((self.count, len(p_WO)))
        result = coal.DistanceResult()
        spheres = [_sphere(float(r)) for r in np.asarray(radius_m).reshape(-1)]
        poses = [coal.Transform3s(np.eye(3), p) for p in p_WO]
        shapes = self._hulls if hulls else [o.geometry for o in self.geom_model.geometryObjects]
        for i, shape in enumerate(shapes):
            pose = _transform(placements[i])
            for j, sphere in enumerate(spheres):
                result.clear()
                out[i, j] = coal.distance(shape, pose, sphere, poses[j], _REQUEST, result)
        return out

    def object_sphere_distance(
        self, i: int, placement: pin.SE3, p_WO: np.ndarray, radius_m: float
    ) -> float:
        """Signed distance [m] of object i (as it is: mesh or primitive) to one sphere."""
        result = coal.DistanceResult()
        return float(
            coal.distance(
                self.geom_model.geometryObjects[i].geometry,
                _transform(placement),
                _sphere(float(radius_m)),
                coal.Transform3s(np.eye(3), np.asarray(p_WO, dtype=float)),
                _REQUEST,
                result,
            )
        )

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


# The collision geometry of each robot model seen in this process (a sweep's runs share the
# base scenario's robot): id -> (weak reference to the robot, its geometry or None).
_GEOMETRIES: dict[int, tuple[weakref.ref, RobotGeometry | None]] = {}


def geometry_of(robot) -> RobotGeometry | None:
    """``RobotGeometry.of(robot)``, built once per robot object (both are not modified)."""
    cached = _GEOMETRIES.get(id(robot))
    if cached is not None and cached[0]() is robot:
        return cached[1]
    geometry = RobotGeometry.of(robot)
    try:
        _GEOMETRIES[id(robot)] = (weakref.ref(robot), geometry)
    except TypeError:  # not weakly referenceable: not cached
        pass
    return geometry


@dataclass(frozen=True)
class ClearanceSeries:
    """Clearances of the robot's geometry along a run.

    Attributes:
        obstacle_m: Smallest object-sphere distance per tick and obstacle [m], (T, N): exact
            (meshes as meshes) at the ticks where it was resolved, NaN elsewhere; its minimum
            over the run (and over t > 0) is the minimum over every tick.
        obstacle_lower_m: A lower bound of it at every tick (meshes as their convex hulls,
            which contain them) [m], (T, N).
        self_m: Smallest self-clearance [m], (T,), at the evaluated ticks (NaN elsewhere and
            everywhere without pairs).
        plane_m: Smallest object-plane distance per tick [m], (T,) (empty without a plane).
        evaluated: Ticks at which the self-clearance was evaluated, (T,).
        mesh_queries: Number of mesh-sphere distances the exact minima needed.
    """

    obstacle_m: np.ndarray
    obstacle_lower_m: np.ndarray
    self_m: np.ndarray
    plane_m: np.ndarray
    evaluated: np.ndarray
    mesh_queries: int = 0


# Margin [m] between a bounding-sphere bound and the smallest distance found, below which the
# object's hull is queried in any case (coal's distances are exact far below it).
_BOUND_MARGIN_M = 1e-6


class _Placements:
    """The coal transforms of the objects per tick, each built on first use."""

    def __init__(self, H_WG: np.ndarray) -> None:
        self._H = H_WG
        self._cache: dict[tuple[int, int], coal.Transform3s] = {}

    def object(self, k: int, i: int) -> coal.Transform3s:
        tf = self._cache.get((k, i))
        if tf is None:
            H = self._H[k, i]
            tf = self._cache[k, i] = coal.Transform3s(H[:3, :3], H[:3, 3])
        return tf

    def tick(self, k: int) -> list[coal.Transform3s]:
        return [self.object(k, i) for i in range(self._H.shape[1])]


def clearance_series(
    geometry: RobotGeometry,
    configurations: np.ndarray,
    obstacle_p_W: np.ndarray,
    obstacle_radius_m: np.ndarray,
    stride: int = 10,
    also: tuple[int, ...] = (),
    plane: tuple[np.ndarray, float] | None = None,
    t_s: np.ndarray | None = None,
    minimum_only: bool = False,
) -> ClearanceSeries:
    """Clearances of a run, with the exact minimum over every tick at a fraction of the cost.

    Obstacles: at every tick the distance of every object's convex hull to every sphere
    (GJK, ~10 us a pair), a lower bound of the mesh's distance since the hull contains the mesh
    (primitives are their own hull: exact). Then, per obstacle, the (tick, object) candidates in
    increasing hull distance get their mesh distance (a BVH query, ~0.1-2 ms) until the next
    hull distance is no smaller than the smallest mesh distance found: that is the exact
    minimum over every tick and object; the same for the ticks with t > 0 when ``t_s`` is given.
    A tick's exact value is kept where every object whose hull is closer than it was resolved.

    ``minimum_only`` (for sweeps, which keep the minima alone): the hull distances too are
    computed only where they can matter, in increasing order of a bound below them (the
    distance to a sphere around the hull, :func:`_sphere_bounds`). The same candidates get
    their mesh distance, so the minima (over every tick and over t > 0) and the ticks where
    they are reached are those of the full series; fewer other ticks are resolved and
    ``obstacle_lower_m`` holds the bound where the hull was not needed.

    Self-clearance (convex hulls by default, see :class:`RobotGeometry`): every ``stride``
    ticks, at ``also``, then at every tick within one stride of the coarse minimum. Plane:
    every tick (object vertices, cheap).

    Args:
        geometry: The robot's collision geometry.
        configurations: Pinocchio configurations q per tick, (T, nq).
        obstacle_p_W: Obstacle centres per tick [m], (T, N, 3).
        obstacle_radius_m: Obstacle radii [m], (N,).
        stride: Self-clearance evaluation stride [ticks] (1: every tick).
        also: Ticks where the self-clearance is evaluated in any case.
        plane: ``(normal, offset_m)`` of a keep-out plane.
        t_s: Tick times [s], (T,), for the minimum over t > 0.
        minimum_only: Compute the hull distances only where the minima need them (above).
    """
    if stride < 1:
        raise ConfigError('stride', stride, 'an integer >= 1 [ticks]')
    T = len(configurations)
    radius = np.asarray(obstacle_radius_m, dtype=float).reshape(-1)
    N, G = radius.size, geometry.count
    # Object poses per tick, as arrays (plane, bounds) and as coal transforms (built once a
    # tick and object for every coal query of the series).
    data, geom_data = geometry.model.createData(), geometry.geom_model.createData()
    H_WG = np.empty((T, G, 4, 4))
    for k in range(T):
        pin.updateGeometryPlacements(
            geometry.model, data, geometry.geom_model, geom_data, configurations[k]
        )
        for i, M in enumerate(geom_data.oMg):
            H_WG[k, i] = M.np
    placements = _Placements(H_WG)

    subsets = [np.arange(T)]
    if t_s is not None:
        subsets.append(np.flatnonzero(np.asarray(t_s) > 0.0))
    subsets = [ticks for ticks in subsets if ticks.size]
    exact = np.full((T, G, N), np.nan)
    queries = 0

    def resolve(k: int, i: int, j: int) -> float:
        nonlocal queries
        if np.isnan(exact[k, i, j]):
            exact[k, i, j] = geometry.object_sphere_distance(
                i, placements.object(k, i), obstacle_p_W[k, j], radius[j]
            )
            queries += geometry.is_mesh(i)
        return exact[k, i, j]

    if minimum_only and N and G:
        lower = _sphere_bounds(geometry, H_WG, obstacle_p_W, radius) - _BOUND_MARGIN_M
        hull = np.full((T, G, N), np.nan)
        for j in range(N):
            for ticks in subsets:
                _search_minimum(
                    geometry, placements, obstacle_p_W, radius, j, ticks, lower, hull, resolve
                )
        lower = np.where(np.isnan(hull), lower, hull)
    else:
        # Obstacles: hull lower bounds at every tick, then mesh distances where they can matter.
        lower = np.full((T, G, N), np.inf)
        if N and G:
            for k in range(T):
                lower[k] = geometry.obstacle_clearances(
                    placements.tick(k), obstacle_p_W[k], radius, hulls=True
                )
        for j in range(N):
            for ticks in subsets:
                bounds = lower[ticks, :, j]
                best = np.inf
                for flat in np.argsort(bounds, axis=None):
                    k, i = ticks[flat // G], int(flat % G)
                    if not lower[k, i, j] < best:
                        break
                    best = min(best, resolve(k, i, j))
    if G:
        resolved = np.min(np.where(np.isnan(exact), np.inf, exact), axis=1)  # (T, N)
        closer_unresolved = np.isnan(exact) & (lower < resolved[:, None, :])
        unknown = np.any(closer_unresolved, axis=1) | np.isinf(resolved)
        obstacle = np.where(unknown, np.nan, resolved)
        obstacle_lower = lower.min(axis=1)
    else:
        obstacle, obstacle_lower = np.full((T, N), np.nan), np.full((T, N), np.inf)

    # Self-clearance at a stride, refined around its coarse minimum.
    self_m = np.full(T, np.nan)
    evaluated = np.zeros(T, dtype=bool)
    if geometry.self_pairs and T:

        def evaluate(k: int) -> None:
            if not evaluated[k]:
                evaluated[k] = True
                self_m[k] = float(np.min(geometry.self_clearances(placements.tick(k))))

        for k in [*range(0, T, stride), T - 1, *(k for k in also if 0 <= k < T)]:
            evaluate(k)
        centre = int(np.nanargmin(self_m))
        for k in range(max(0, centre - stride), min(T, centre + stride + 1)):
            evaluate(k)

    plane_m = np.zeros(0)
    if plane is not None:
        plane_m = _plane_series(geometry, H_WG, *plane)
    return ClearanceSeries(obstacle, obstacle_lower, self_m, plane_m, evaluated, queries)


def _sphere_bounds(
    geometry: RobotGeometry, H_WG: np.ndarray, p_WO: np.ndarray, radius_m: np.ndarray
) -> np.ndarray:
    """Lower bounds of the hull distances [m], (T, G, N): to a sphere containing each hull.

    Each hull lies in the ball around its local bounding box (coal's ``aabb_center``,
    ``aabb_radius``), so an obstacle sphere clear of the ball, ``|p - c| - R - r > 0``, is at
    least that far from the hull, and coal's distance of separated shapes (GJK) is no smaller
    than the true one beyond rounding. Pairs that may touch get no bound (-inf): coal's
    penetration depths (EPA) need not be geometric.
    """
    centre_G, extent = [], []
    for shape in geometry._hulls:
        shape.computeLocalAABB()
        centre_G.append(np.array(shape.aabb_center))
        extent.append(float(shape.aabb_radius))
    c_W = np.einsum('tgij,gj->tgi', H_WG[:, :, :3, :3], np.array(centre_G)) + H_WG[:, :, :3, 3]
    gap = np.linalg.norm(p_WO[:, None, :, :] - c_W[:, :, None, :], axis=-1)
    clear = gap - np.array(extent)[None, :, None] - radius_m[None, None, :]
    return np.where(clear > _BOUND_MARGIN_M, clear, -np.inf)


def _search_minimum(geometry, placements, p_WO, radius, j, ticks, lower, hull, resolve) -> None:
    """Resolve, for obstacle j over ``ticks``, what the full series' search resolves.

    Best first over three levels of (tick, object) candidates, ties to the higher level: a
    bound (``lower``) is replaced by the hull distance (cached in ``hull``), a hull distance by
    the exact one (``resolve``); the first exact distance to come first is the minimum. The
    hulls come in increasing order as in the full series' sort (a bound never exceeds its
    hull distance), so the same candidates get their exact distance: those whose hull
    distance is below the smallest exact distance found before them.
    """
    G = lower.shape[1]
    keys = lower[ticks, :, j]
    order = np.argsort(keys, axis=None, kind='stable')
    heap: list[tuple[float, int, int, int]] = []
    result = coal.DistanceResult()
    eye = np.eye(3)
    next_bound = 0
    while True:
        bound = keys.flat[order[next_bound]] if next_bound < order.size else np.inf
        if heap and heap[0][0] <= bound:
            value, level, k, i = heapq.heappop(heap)
            if level == _EXACT:
                return
            heapq.heappush(heap, (resolve(k, i, j), _EXACT, k, i))
        elif next_bound < order.size:
            flat = int(order[next_bound])
            next_bound += 1
            k, i = int(ticks[flat // G]), flat % G
            if np.isnan(hull[k, i, j]):
                result.clear()
                hull[k, i, j] = coal.distance(
                    geometry._hulls[i],
                    placements.object(k, i),
                    _sphere(float(radius[j])),
                    coal.Transform3s(eye, p_WO[k, j]),
                    _REQUEST,
                    result,
                )
            heapq.heappush(heap, (float(hull[k, i, j]), _HULL, k, i))
        else:
            return


# Levels of a candidate in _search_minimum's heap: lower first on equal distances.
_EXACT, _HULL = 0, 1


def _plane_series(
    geometry: RobotGeometry, H_WG: np.ndarray, normal: np.ndarray, offset_m: float
) -> np.ndarray:
    """Smallest object-plane distance per tick [m], (T,), from object poses (T, G, 4, 4).

    :meth:`RobotGeometry.plane_clearances` of every tick at once (equal to rounding: the
    products are summed by matrix products rather than per tick).
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    lowest = np.full(len(H_WG), np.inf)
    for i, points in enumerate(geometry._points):
        if geometry.geom_model.geometryObjects[i].parentJoint == 0:
            continue  # fixed to the world (the base stands on the plane): +inf
        # n.(R p + t) = (R^T n).p + n.t, per tick
        w = np.swapaxes(H_WG[:, i, :3, :3], 1, 2) @ n  # (T, 3)
        height = np.min(points @ w.T, axis=0) + H_WG[:, i, :3, 3] @ n - offset_m
        lowest = np.minimum(lowest, height)
    return lowest
