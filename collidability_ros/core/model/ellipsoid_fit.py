"""Tight link ellipsoids from a robot's collision geometry.

Two fits of a point set P (the vertices of a link's collision meshes, or points that bound its
primitive shapes):

- :func:`mvee`: the minimum-volume enclosing ellipsoid (general, three semi-axes), Khachiyan's
  algorithm (L. G. Khachiyan, "Rounding of polytopes in the real number model of
  computation", Math. Oper. Res. 21(2), 1996; the barycentric-coordinate form of
  M. J. Todd and E. A. Yildirim, Discrete Appl. Math. 155, 2007), run on the convex-hull
  vertices and then scaled so that every point is inside.
- :func:`enclosing_prolate`: the smallest *prolate* (spheroid) ellipsoid ``(a, b, b)`` found
  around each principal axis of the MVEE, because the measures' kernels take one semi-axis
  ``a`` along the link and one ``b`` across it. For an axis ``u`` and a centre ``c`` every point
  gives ``s = u.(p - c)`` and ``r = |p - c - s u|``; containment is ``s^2 X + r^2 Y <= 1`` with
  ``X = 1/a^2`` and ``Y = 1/b^2``, linear in ``(X, Y)``, and the volume ``a b^2`` is minimal
  where ``1/2 log X + log Y`` is maximal: with ``Y(X) = min_i (1 - s_i^2 X)/r_i^2`` that is a
  concave function of X alone, maximised by golden-section search.

Both fits contain every input point by construction (each is finally scaled by the largest
normalised radius of the points). The containment of a primitive shape follows from the
convexity of the ellipsoid: box corners are exact; cylinder and capsule rims are replaced by the
circumscribed regular polygons; spheres by a point set whose convex hull contains the sphere.

:func:`fit_link_ellipsoids` groups the geometry objects of a Pinocchio ``GeometryModel`` per
link (the default; one ellipsoid per link is what the measures expect), per parent joint, or per
object, and reports each ellipsoid's volume against the convex hull of its points.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib

import coal
import numpy as np
import pinocchio as pin

from .._compiled import lazy_kernels
from ..exceptions import ConfigError, ModelError
from .ellipsoid import LinkEllipsoid

__all__ = [
    'GROUPINGS',
    'EnclosingEllipsoid',
    'ProlateFit',
    'FitReport',
    'shape_points',
    'convex_hull_points',
    'convex_hull_volume',
    'mvee',
    'enclosing_prolate',
    'fit_link_ellipsoids',
]

kernels = lazy_kernels(__package__, '_fit_kernels')

GROUPINGS = ('link', 'joint', 'object')
_RING = 32  # sides of the polygon that replaces a circle (circumscribed, so it contains it)


@dataclass(frozen=True)
class EnclosingEllipsoid:
    """A general ellipsoid ``{p : (p - c)^T A (p - c) <= 1}``.

    Attributes:
        center: Centre c [m], shape (3,).
        shape_matrix: A, symmetric positive definite [1/m^2], shape (3, 3).
        semi_axes_m: Semi-axes, largest first [m], shape (3,).
        axes: Unit principal axes as columns, in the order of ``semi_axes_m``, shape (3, 3).
    """

    center: np.ndarray
    shape_matrix: np.ndarray
    semi_axes_m: np.ndarray
    axes: np.ndarray

    @property
    def volume_m3(self) -> float:
        """``4/3 pi a b c`` [m^3]."""
        return float(4.0 / 3.0 * np.pi * np.prod(self.semi_axes_m))


@dataclass(frozen=True)
class ProlateFit:
    """A prolate ellipsoid: centre, long-axis direction and semi-axes ``(a, b, b)``.

    Attributes:
        center: Centre [m], shape (3,).
        axis: Unit direction of the semi-axis ``a``, shape (3,).
        a: Semi-axis along ``axis`` [m].
        b: Semi-axis across it [m].
    """

    center: np.ndarray
    axis: np.ndarray
    a: float
    b: float

    @property
    def volume_m3(self) -> float:
        """``4/3 pi a b^2`` [m^3]."""
        return float(4.0 / 3.0 * np.pi * self.a * self.b * self.b)

    def normalised_radius(self, points: np.ndarray) -> np.ndarray:
        """``sqrt(s^2/a^2 + r^2/b^2)`` of each point: <= 1 inside."""
        d = np.asarray(points, dtype=float).reshape(-1, 3) - self.center
        s = d @ self.axis
        r2 = np.maximum(np.einsum('ij,ij->i', d, d) - s * s, 0.0)
        return np.sqrt(s * s / self.a**2 + r2 / self.b**2)


@dataclass(frozen=True)
class FitReport:
    """How tight one fitted link ellipsoid is.

    Attributes:
        name: Ellipsoid name.
        frame: Link frame it moves with.
        objects: Names of the geometry objects it encloses.
        volume_m3: Volume of the fitted prolate ellipsoid [m^3].
        mvee_volume_m3: Volume of the general minimum-volume enclosing ellipsoid [m^3].
        hull_volume_m3: Volume of the convex hull of the objects' points [m^3].
        semi_axes_m: ``(a, b)`` of the fitted ellipsoid [m].
    """

    name: str
    frame: str
    objects: tuple[str, ...]
    volume_m3: float
    mvee_volume_m3: float
    hull_volume_m3: float
    semi_axes_m: tuple[float, float]

    @property
    def volume_ratio(self) -> float:
        """Fitted volume over convex-hull volume (>= 1)."""
        return self.volume_m3 / self.hull_volume_m3 if self.hull_volume_m3 > 0 else float('inf')


def _circle(radius: float, z: float) -> np.ndarray:
    """Vertices of the regular polygon circumscribing a circle of ``radius`` at height z."""
    angles = np.arange(_RING) * 2.0 * np.pi / _RING
    rho = radius / np.cos(np.pi / _RING)
    return np.column_stack((rho * np.cos(angles), rho * np.sin(angles), np.full(_RING, z)))


def _sphere(radius: float, center: np.ndarray | None = None) -> np.ndarray:
    """Points whose convex hull contains the sphere: rings of circumscribed polygons.

    In a meridian plane the profile through the points at polar angles ``pi k / K`` scaled by
    ``1/cos(pi/(2K))`` has chords tangent to the circle, so its solid of revolution (a stack
    of frusta) contains the sphere; each ring circle is then replaced by its circumscribed
    polygon, whose convex hull with the next one contains that frustum.
    """
    bands = 16
    scale = 1.0 / np.cos(np.pi / (2 * bands))
    points = [np.array([[0.0, 0.0, radius * scale], [0.0, 0.0, -radius * scale]])]
    for k in range(1, bands):
        theta = np.pi * k / bands
        ring = _circle(radius * np.sin(theta) * scale, radius * np.cos(theta) * scale)
        points.append(ring)
    out = np.vstack(points)
    return out if center is None else out + center


def shape_points(shape) -> np.ndarray:
    """Points of a coal shape, in its own frame, whose convex hull contains the shape [m].

    Meshes give their vertices (Pinocchio has applied the URDF's mesh scale); boxes their
    corners; cylinders and capsules circumscribed polygons (and spheres at a capsule's ends);
    spheres and ellipsoids points of a circumscribed polyhedron.
    """
    if isinstance(shape, coal.BVHModelBase):
        return np.asarray(shape.vertices(), dtype=float).reshape(-1, 3)
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return signs * h
    if isinstance(shape, coal.Sphere):
        return _sphere(float(shape.radius))
    if isinstance(shape, coal.Ellipsoid):
        return _sphere(1.0) * np.asarray(shape.radii, dtype=float)
    if isinstance(shape, coal.Cylinder):
        r, h = float(shape.radius), float(shape.halfLength)
        return np.vstack((_circle(r, -h), _circle(r, h)))
    if isinstance(shape, coal.Capsule):
        r, h = float(shape.radius), float(shape.halfLength)
        return np.vstack((_sphere(r, np.array([0, 0, -h])), _sphere(r, np.array([0, 0, h]))))
    if isinstance(shape, coal.Cone):
        r, h = float(shape.radius), float(shape.halfLength)
        return np.vstack((_circle(r, -h), [[0.0, 0.0, h]]))
    kind = type(shape).__name__
    raise ModelError(f'cannot fit an ellipsoid to a collision shape of type {kind}')


def _hull(points: np.ndarray):
    """Coal's convex hull (qhull) of the points, or None when they are flat or too few."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) < 4:
        return None
    centred = points - points.mean(axis=0)
    extent = float(np.max(np.abs(centred))) if len(points) else 0.0
    sv = np.linalg.svd(centred, compute_uv=False)
    if extent <= 0.0 or sv[-1] <= 1e-9 * max(sv[0], 1e-300):
        return None
    vertices = coal.StdVec_Vec3s()
    vertices.extend(points)
    try:
        return coal.ConvexBase.convexHull(vertices, True, 'Qt')
    except (RuntimeError, ValueError):
        return None


def convex_hull_points(points: np.ndarray) -> np.ndarray:
    """The convex-hull vertices of the points (all of them when the hull is degenerate)."""
    hull = _hull(points)
    if hull is None:
        return np.asarray(points, dtype=float).reshape(-1, 3)
    return np.asarray(hull.points(), dtype=float).reshape(-1, 3)


def convex_hull_volume(points: np.ndarray) -> float:
    """Volume of the convex hull of the points [m^3] (0 when they are flat)."""
    hull = _hull(points)
    return 0.0 if hull is None else float(hull.computeVolume())


def mvee(points: np.ndarray, tolerance: float = 3e-3, max_iterations: int = 20000):
    """Minimum-volume enclosing ellipsoid of the points (Khachiyan), containing all of them.

    Args:
        points: Points [m], shape (n, 3), not all in one plane.
        tolerance: Stop at a ``(1 + tolerance)``-approximate optimum: when no point has a
            normalised squared radius above ``(1 + tolerance)`` times the current ellipsoid's
            (Todd and Yildirim's criterion; with their away steps, which take weight off the
            points deepest inside and make the iteration converge linearly) [1].
        max_iterations: Iteration cap (the result still contains every point).

    Returns:
        :class:`EnclosingEllipsoid`.
    """
    P = convex_hull_points(points)
    n, d = P.shape
    if n <= d:
        raise ModelError(f'an enclosing ellipsoid needs at least {d + 1} points, got {n}')
    Qt = np.column_stack((P, np.ones(n)))  # lifted points as rows, (n, d + 1)
    u = np.empty(n)
    if kernels().khachiyan_weights(Qt, float(tolerance), int(max_iterations), u) < 0:
        raise ModelError('points are degenerate (flat) for an ellipsoid')
    c = P.T @ u
    cov = (P.T * u) @ P - np.outer(c, c)
    A = np.linalg.inv(cov) / d
    # Khachiyan stops at an approximate optimum: scale so that every input point is inside.
    diff = np.asarray(points, dtype=float).reshape(-1, 3) - c
    worst = float(np.max(np.einsum('ij,jk,ik->i', diff, A, diff)))
    A = A / max(worst, 1e-300)
    eigval, eigvec = np.linalg.eigh(A)  # ascending eigenvalues: largest semi-axis first
    semi = 1.0 / np.sqrt(eigval)
    return EnclosingEllipsoid(c, A, semi, eigvec)


def _best_prolate_for_axis(points: np.ndarray, center: np.ndarray, axis: np.ndarray):
    """Smallest ``(a, b, b)`` ellipsoid with this centre and axis that contains the points."""
    d = points - center
    s = d @ axis
    r2 = np.maximum(np.einsum('ij,ij->i', d, d) - s * s, 0.0)
    s2 = s * s
    scale = max(float(np.max(s2)), float(np.max(r2)), 1e-300)
    s2, r2 = s2 / scale, r2 / scale  # unit-free: keeps the search well conditioned
    across = r2 > 1e-12
    if not np.any(across):
        return None

    def y_of(x: float) -> float:
        return float(np.min((1.0 - s2[across] * x) / r2[across]))

    def objective(x: float) -> float:
        y = y_of(x)
        return 0.5 * np.log(x) + np.log(y) if x > 0.0 and y > 0.0 else -np.inf

    hi = 1.0 / max(float(np.max(s2)), 1e-12)
    lo, golden = 0.0, 0.5 * (np.sqrt(5.0) - 1.0)
    x1, x2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
    f1, f2 = objective(x1), objective(x2)
    for _ in range(200):
        if f1 < f2:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + golden * (hi - lo)
            f2 = objective(x2)
        else:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - golden * (hi - lo)
            f1 = objective(x1)
        if hi - lo <= 1e-13 * hi:
            break
    x = x1 if f1 >= f2 else x2
    y = y_of(x)
    if not (x > 0.0 and y > 0.0):
        return None
    a, b = np.sqrt(scale / x), np.sqrt(scale / y)
    # Round-off of the search: scale up so that every point is inside.
    worst = float(np.sqrt(np.max(s * s / a**2 + (r2 * scale) / b**2)))
    factor = max(worst, 1.0)
    return ProlateFit(center.copy(), axis.copy(), float(a * factor), float(b * factor))


def enclosing_prolate(points: np.ndarray, general: EnclosingEllipsoid | None = None) -> ProlateFit:
    """The smallest prolate ellipsoid ``(a, b, b)`` around an MVEE principal axis containing P.

    Candidates: each of the MVEE's three principal axes, with the MVEE centre and with the
    centre moved along the axis to the middle of the points' extent; the smallest volume wins.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    general = mvee(P) if general is None else general
    hull = convex_hull_points(P)
    best: ProlateFit | None = None
    for k in range(3):
        axis = general.axes[:, k]
        s = (hull - general.center) @ axis
        centres = (general.center, general.center + 0.5 * (s.max() + s.min()) * axis)
        for center in centres:
            fit = _best_prolate_for_axis(hull, center, axis)
            if fit is not None and (best is None or fit.volume_m3 < best.volume_m3):
                best = fit
    if best is None:
        raise ModelError('points are degenerate (collinear) for a prolate ellipsoid')
    worst = float(np.max(best.normalised_radius(P)))
    if worst > 1.0:
        best = ProlateFit(best.center, best.axis, best.a * worst, best.b * worst)
    return best


# Fits by the bytes of their points: a scenario builds the same robot for the controller and
# the plant, and a sweep for every run; the fit is a pure function of the points.
_FITS: dict[bytes, tuple[EnclosingEllipsoid, ProlateFit, float]] = {}
_FITS_MAX = 512


def _fit_points(p_L: np.ndarray) -> tuple[EnclosingEllipsoid, ProlateFit, float]:
    """``(MVEE, prolate fit, hull volume)`` of the points, computed once per point set."""
    key = hashlib.sha1(np.ascontiguousarray(p_L).tobytes()).digest()
    cached = _FITS.get(key)
    if cached is None:
        general = mvee(p_L)
        cached = (general, enclosing_prolate(p_L, general), convex_hull_volume(p_L))
        if len(_FITS) >= _FITS_MAX:
            _FITS.clear()
        _FITS[key] = cached
    return cached


def fit_link_ellipsoids(
    model: pin.Model,
    geom_model: pin.GeometryModel,
    margin: float = 1.0,
    group: str = 'link',
    include_fixed: bool = False,
) -> tuple[tuple[LinkEllipsoid, ...], tuple[FitReport, ...]]:
    """Prolate ellipsoids enclosing the collision geometry, one per link (or joint, or object).

    Args:
        model: The kinematic model the geometry is attached to (not modified).
        geom_model: Its collision geometry (``pin.buildGeomFromUrdf``).
        margin: Scale factor on both semi-axes (>= 1 inflates).
        group: ``'link'`` (one per body frame), ``'joint'`` (one per moving joint: all links
            rigidly attached to it) or ``'object'`` (one per geometry object).
        include_fixed: Also fit geometry attached to the world (the fixed base).

    Returns:
        The ellipsoids and one :class:`FitReport` per ellipsoid.
    """
    if group not in GROUPINGS:
        raise ConfigError('robot.ellipsoids.group', group, ', '.join(map(repr, GROUPINGS)))
    if not (np.isfinite(margin) and margin > 0.0):
        raise ConfigError('robot.ellipsoids.margin', margin, 'a number > 0')
    groups: dict[str, list] = {}
    for obj in geom_model.geometryObjects:
        frame = model.frames[obj.parentFrame]
        if obj.parentJoint == 0 and not include_fixed:
            continue
        key = {'link': frame.name, 'joint': model.names[obj.parentJoint], 'object': obj.name}
        groups.setdefault(key[group], []).append(obj)
    ellipsoids, reports = [], []
    for key, objects in groups.items():
        # The ellipsoid moves with the frame of the first object of the group.
        frame_id = objects[0].parentFrame
        frame = model.frames[frame_id]
        L_M_J = frame.placement.inverse()  # geometry placements are in the parent joint frame
        points = []
        for obj in objects:
            L_M_G = L_M_J * obj.placement
            p_G = shape_points(obj.geometry)
            points.append(p_G @ L_M_G.rotation.T + L_M_G.translation)
        p_L = np.vstack(points)
        try:
            general, fit, hull_volume = _fit_points(p_L)
        except ModelError as err:
            names = [o.name for o in objects]
            raise ModelError(f'cannot fit an ellipsoid to {names}: {err}') from err
        name = frame.name if group != 'object' else key
        ellipsoid = LinkEllipsoid(
            name=name,
            frame=frame.name,
            p_LC=fit.center,
            axis_L=fit.axis,
            a=margin * fit.a,
            b=margin * fit.b,
        )
        ellipsoids.append(ellipsoid)
        reports.append(
            FitReport(
                name=name,
                frame=frame.name,
                objects=tuple(o.name for o in objects),
                volume_m3=fit.volume_m3 * margin**3,
                mvee_volume_m3=general.volume_m3,
                hull_volume_m3=hull_volume,
                semi_axes_m=(ellipsoid.a, ellipsoid.b),
            )
        )
    return tuple(ellipsoids), tuple(reports)
