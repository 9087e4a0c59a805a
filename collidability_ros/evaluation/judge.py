"""An independent judge of closed-loop runs on a real arm, on the URDF's own meshes and limits.

The judge of ``collidability_check`` and of the closed-loop tests (test/closed_loop). It keeps
its own code path, so that it judges the controller rather than repeating it: it loads the URDF
itself with Pinocchio and coal (``pin.buildModelFromUrdf``, ``pin.buildGeomFromUrdf`` with the
package directories given), reads the joint limits from the URDF's XML (``<limit lower upper
velocity effort>``, continuous joints without a position limit, as the URDF specification
says), moves the spheres by their own uniform motion, and checks a run's joint trajectory:

- clearance to every sphere on the URDF's collision geometry (``coal.distance`` against
  ``coal.Sphere``), at a dense stride plus every tick near a close approach;
- no joint outside its URDF position limit; commanded velocity (kinematic law) and commanded
  torque (dynamic law) within the URDF limits; for the dynamic law, no velocity clamp left to
  the plant (the judge's own ``pin.aba`` step predicts the velocity the torque produces);
- no collision geometry below the keep-out plane (``coal.Halfspace``; the geometry fixed to the
  world, the base, is left out);
- no self-collision between the SRDF's enabled pairs, the pairs of the same or adjacent joints
  left out as MoveIt does (convex hulls give a lower bound of the distance; a pair whose hulls
  touch is checked on the meshes).

For the kinematic law the judge does not take the plant's trajectory on trust: it integrates
the commanded joint velocities itself from the run's first state (``pin.integrate`` on the model
it loaded, one control period per tick: :meth:`Judge.integrated_angles`), checks that
trajectory, and reports how far the plant's trajectory is from it
(``Verdict.max_trajectory_gap_rad``; a gap above ``TRAJECTORY_GAP_RAD`` is a problem: the plant
did not do what was commanded, e.g. clipped a velocity).

For comparing a run's own metrics, :meth:`Judge.min_plane_clearance` measures against any plane
(the one a parameter file configures) and :meth:`Judge.min_pair_clearance` over any pair set,
e.g. :meth:`Judge.enabled_pairs`: the SRDF's enabled pairs with the adjacent links kept.

Nothing here imports ``collidability_ros``: a run is read through the fields of its
``RunResult`` (``info.joint_names``, ``info.law``, ``info.control_period_s``, ``t_s``, ``q``,
``qdot``, ``tau``, ``command``) alone. Which files a parameter file names is
:mod:`.judged_setup`'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import importlib.metadata
import math
from pathlib import Path
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin

__all__ = [
    'UrdfJointLimit',
    'Sphere',
    'Verdict',
    'Judge',
    'read_urdf_limits',
    'example_robot_data_share',
    'TRAJECTORY_GAP_RAD',
    'angles_of',
]

# Ticks either side of a stride sample are re-checked one by one when the sample's clearance is
# below the distance a link point and a sphere can close in one stride at this relative speed
# [m/s]: link points and the scenes' spheres move well under it, so a contact between two
# samples cannot hide behind a larger clearance.
MAX_RELATIVE_SPEED_M_S = 5.0
# The reported clearance is the mesh distance at the closest approaches: the ticks whose hull
# clearance is within this band [m] of the run's smallest, at most _MESH_TICKS of them.
_MESH_BAND_M = 0.01
_MESH_TICKS = 60
#: Largest gap [rad or m] between the plant's trajectory and the judge's integration of the
#: kinematic law's commands that is rounding (the plant integrates the same motion in
#: ``steps_per_joint_state`` sub-steps: a few ulp per tick).
TRAJECTORY_GAP_RAD = 1e-6


def angles_of(q_run: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """The run's positions (T, nq) as one angle per joint (T, n), n = ``len(continuous)``.

    As they are when there is one column per joint; otherwise each continuous joint's
    Pinocchio (cos, sin) pair becomes its angle (atan2).
    """
    q_run = np.atleast_2d(np.asarray(q_run, float))
    if q_run.shape[1] == len(continuous):
        return q_run
    columns, k = [], 0
    for is_continuous in continuous:
        if is_continuous:
            columns.append(np.arctan2(q_run[:, k + 1], q_run[:, k]))
            k += 2
        else:
            columns.append(q_run[:, k])
            k += 1
    return np.column_stack(columns)


def _unit_sphere(count: int = 64) -> np.ndarray:
    """``count`` points spread over the unit sphere (a Fibonacci lattice), (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = np.pi * (1.0 + 5.0**0.5) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack((r * np.cos(phi), r * np.sin(phi), z))


def _surface_points(shape) -> np.ndarray:
    """Points on a coal shape's surface, in its own frame, whose convex hull is close to it."""
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), float).reshape(-1, 3)
    if isinstance(shape, coal.Box):
        signs = np.array([[(i >> j & 1) * 2 - 1 for j in range(3)] for i in range(8)], float)
        return signs * np.asarray(shape.halfSide, float)
    if isinstance(shape, coal.Sphere):
        return shape.radius * _unit_sphere()
    if isinstance(shape, coal.Cylinder | coal.Capsule):
        angle = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
        ring = np.column_stack((np.cos(angle), np.sin(angle), np.zeros_like(angle)))
        rims = [shape.radius * ring + [0.0, 0.0, z] for z in (-shape.halfLength, shape.halfLength)]
        if isinstance(shape, coal.Capsule):
            cap = shape.radius * _unit_sphere()
            lift = np.where(cap[:, 2:] >= 0.0, shape.halfLength, -shape.halfLength)
            rims.append(cap + lift * [0.0, 0.0, 1.0])
        return np.vstack(rims)
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_, float), np.asarray(shape.aabb_local.max_, float)
    return np.array([[(lo, hi)[i >> j & 1][j] for j in range(3)] for i in range(8)])


def example_robot_data_share() -> Path:
    """The ``share`` directory that holds ``example-robot-data/robots`` (its package dir)."""
    dist = importlib.metadata.distribution('example-robot-data')
    return Path(str(dist.locate_file('cmeel.prefix/share')))


@dataclass(frozen=True)
class UrdfJointLimit:
    """A joint's ``<limit>`` as the URDF states it (position bounds infinite if continuous)."""

    lower: float
    upper: float
    velocity: float
    effort: float
    continuous: bool


def read_urdf_limits(urdf_path: str | Path) -> dict[str, UrdfJointLimit]:
    """Every moving joint's limits, parsed from the URDF XML (not through Pinocchio)."""
    root = ET.parse(str(urdf_path)).getroot()
    limits = {}
    for joint in root.iter('joint'):
        kind = joint.get('type')
        if kind in (None, 'fixed'):
            continue
        limit = joint.find('limit')
        if limit is None:
            continue
        continuous = kind == 'continuous'
        limits[joint.get('name')] = UrdfJointLimit(
            lower=-math.inf if continuous else float(limit.get('lower', 0.0)),
            upper=math.inf if continuous else float(limit.get('upper', 0.0)),
            velocity=float(limit.get('velocity')),
            effort=float(limit.get('effort')),
            continuous=continuous,
        )
    return limits


@dataclass(frozen=True)
class Sphere:
    """A sphere in uniform motion: centre ``p0_W + v_W t`` [m], radius [m]."""

    name: str
    p0_W: np.ndarray
    v_W: np.ndarray
    radius_m: float

    def at(self, t_s: float) -> np.ndarray:
        return np.asarray(self.p0_W, float) + np.asarray(self.v_W, float) * t_s


@dataclass(frozen=True)
class Verdict:
    """What the judge found in one run (lengths [m], angles [rad], ratios [1]).

    ``plant_velocity_clamps`` counts ticks where the applied torque, through the judge's own
    forward dynamics, would have driven a joint past its URDF velocity (the plant then clamps);
    ``max_predicted_velocity_ratio`` is the largest such predicted ``|v| / limit`` (dynamic law).
    ``max_trajectory_gap_rad`` is the largest gap between the plant's joint positions and the
    judge's own integration of the commanded velocities (kinematic law; NaN for the dynamic
    law), whose trajectory the clearance, plane, self-collision and position checks then use.
    """

    min_clearance_m: float
    min_clearance_where: str
    min_plane_clearance_m: float
    min_self_clearance_m: float
    self_collided: bool
    max_position_excess_rad: float
    worst_position_joint: str
    max_velocity_ratio: float
    max_torque_ratio: float
    plant_velocity_clamps: int
    max_predicted_velocity_ratio: float = float('nan')
    max_trajectory_gap_rad: float = float('nan')

    @property
    def collided(self) -> bool:
        return self.min_clearance_m <= 0.0

    def problems(self) -> list[str]:
        """Every broken safety condition, one line each (empty: the run is safe)."""
        out = []
        if self.collided:
            out.append(f'collision: {self.min_clearance_m:.4f} m ({self.min_clearance_where})')
        if self.max_position_excess_rad > 1e-9:
            out.append(
                f'{self.worst_position_joint} {self.max_position_excess_rad:.4f} rad past limit'
            )
        if self.max_velocity_ratio > 1.0 + 1e-9:
            out.append(f'velocity {self.max_velocity_ratio:.4f} x its URDF limit')
        if self.max_torque_ratio > 1.0 + 1e-9:
            out.append(f'torque {self.max_torque_ratio:.4f} x its URDF limit')
        if self.plant_velocity_clamps:
            out.append(f'{self.plant_velocity_clamps} ticks of velocity clamped by the plant')
        if self.min_plane_clearance_m < 0.0:
            out.append(f'a link {-self.min_plane_clearance_m:.4f} m through the plane')
        if self.self_collided:
            out.append('self-collision')
        if self.max_trajectory_gap_rad > TRAJECTORY_GAP_RAD:
            out.append(
                f'the plant moved {self.max_trajectory_gap_rad:.2e} rad away from the commands'
            )
        return out


class Judge:
    """The URDF's own geometry and limits, and the checks of a run against them.

    Args:
        urdf_path: The robot's URDF.
        srdf_path: Its SRDF (disabled pairs removed from the self-collision check), or None.
        package_dirs: Where ``package://`` mesh URIs resolve.
        locked: Joints held fixed during the run (name to value [rad or m]); the run's
            trajectory carries the others.
        plane_normal: Normal of the keep-out plane, pointing into the free side (normalised);
            None: no plane (its clearance is +inf).
        plane_offset_m: The plane is ``normal . p = offset``.
        gravity_m_s2: Gravity of the plant (for the dynamic law's clamp check).
    """

    def __init__(
        self,
        urdf_path: str | Path,
        srdf_path: str | Path | None,
        package_dirs: Sequence[str | Path],
        locked: Mapping[str, float] | None = None,
        plane_normal: Sequence[float] | None = (0.0, 0.0, 1.0),
        plane_offset_m: float = 0.0,
        gravity_m_s2: Sequence[float] = (0.0, 0.0, -9.81),
    ) -> None:
        dirs = [str(p) for p in package_dirs]
        self.model = pin.buildModelFromUrdf(str(urdf_path))
        self.model.gravity = pin.Motion(np.asarray(gravity_m_s2, float), np.zeros(3))
        self.geom = pin.buildGeomFromUrdf(
            self.model, str(urdf_path), pin.GeometryType.COLLISION, package_dirs=dirs
        )
        self.data = self.model.createData()
        self.geom_data = self.geom.createData()
        self.limits = read_urdf_limits(urdf_path)
        self.locked = dict(locked or {})
        self.plane = None
        if plane_normal is not None:
            n = np.asarray(plane_normal, float)
            self.plane = coal.Halfspace(n / np.linalg.norm(n), float(plane_offset_m))
        # Moving geometry only: the base sits on the plane by construction.
        self.plane_geometry = [
            k for k, obj in enumerate(self.geom.geometryObjects) if obj.parentJoint != 0
        ]
        self._self_pairs = self._enabled_pairs(srdf_path)
        self._hulls = [self._hull(obj.geometry) for obj in self.geom.geometryObjects]
        self._reduced = self._reduced_model()

    @property
    def self_pairs(self) -> list[tuple[int, int]]:
        """The object pairs of the verdict's self-collision check (adjacent links left out)."""
        return list(self._self_pairs)

    # Model bookkeeping -------------------------------------------------------------------

    def _enabled_pairs(self, srdf_path) -> list[tuple[int, int]]:
        self.geom.addAllCollisionPairs()
        if srdf_path is not None:
            pin.removeCollisionPairs(self.model, self.geom, str(srdf_path))
        parents = self.model.parents
        pairs = []
        for pair in self.geom.collisionPairs:
            a = self.geom.geometryObjects[pair.first].parentJoint
            b = self.geom.geometryObjects[pair.second].parentJoint
            if a == b or parents[a] == b or parents[b] == a:
                continue
            pairs.append((pair.first, pair.second))
        return pairs

    @staticmethod
    def _hull(shape):
        if isinstance(shape, coal.BVHModelBase):
            shape.buildConvexHull(True, 'Qt')
            return shape.convex
        return shape

    def _reduced_model(self) -> pin.Model:
        ids = [self.model.getJointId(name) for name in self.locked]
        if not ids:
            return self.model
        reduced = pin.buildReducedModel(self.model, ids, self.full_configuration({}))
        reduced.gravity = self.model.gravity
        return reduced

    def full_configuration(self, angles: Mapping[str, float]) -> np.ndarray:
        """The full model's configuration from joint angles by name (locked joints filled in)."""
        q = pin.neutral(self.model)
        values = {**self.locked, **angles}
        for j in range(1, self.model.njoints):
            name = self.model.names[j]
            joint = self.model.joints[j]
            if name not in values:
                continue
            value = float(values[name])
            if joint.nq == 2:
                q[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
            else:
                q[joint.idx_q] = value
        return q

    def angles(self, joint_names: Sequence[str], q_run: np.ndarray) -> np.ndarray:
        """The run's positions as one angle per joint, (T, n).

        A continuous joint given as a Pinocchio (cos, sin) pair is turned into its angle.
        """
        joints = self.model.joints
        return angles_of(q_run, [joints[self.model.getJointId(n)].nq == 2 for n in joint_names])

    def _place(self, angles: Mapping[str, float]) -> None:
        q = self.full_configuration(angles)
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.geom_data)

    def _transform(self, k: int) -> coal.Transform3s:
        M = self.geom_data.oMg[k]
        return coal.Transform3s(M.rotation, M.translation)

    # Geometric checks at one configuration -----------------------------------------------

    def sphere_clearances(
        self, angles: Mapping[str, float], centres, radii, hulls: bool = False, only=None
    ) -> np.ndarray:
        """Distance [m] of every collision object (rows) to every sphere (columns).

        ``hulls``: on the objects' convex hulls, a lower bound of the mesh distance (fast).
        ``only``: a boolean mask (objects, spheres) of the pairs to compute (others: +inf).
        """
        self._place(angles)
        request = coal.DistanceRequest()
        shapes = self._hulls if hulls else [obj.geometry for obj in self.geom.geometryObjects]
        out = np.full((len(shapes), len(radii)), math.inf)
        for k, shape in enumerate(shapes):
            T = self._transform(k)
            for s, (centre, radius) in enumerate(zip(centres, radii, strict=True)):
                if only is not None and not only[k, s]:
                    continue
                result = coal.DistanceResult()
                out[k, s] = coal.distance(
                    shape,
                    T,
                    coal.Sphere(float(radius)),
                    coal.Transform3s(np.eye(3), np.asarray(centre, float)),
                    request,
                    result,
                )
        return out

    def plane_clearance(self, angles: Mapping[str, float], plane=None) -> float:
        """Signed distance [m] of the lowest moving collision object to the keep-out plane.

        ``plane``: a ``coal.Halfspace`` instead of the judge's own (+inf if neither is set).
        """
        clearances = self.plane_clearances(angles, plane)
        return float(min(clearances.values(), default=math.inf))

    def plane_clearances(self, angles: Mapping[str, float], plane=None) -> dict[int, float]:
        """Signed distance [m] of every moving collision object (by index) to the plane.

        ``plane``: a ``coal.Halfspace`` instead of the judge's own (empty if neither is set).
        """
        plane = self.plane if plane is None else plane
        if plane is None:
            return {}
        self._place(angles)
        request, identity = coal.DistanceRequest(), coal.Transform3s()
        out = {}
        for k in self.plane_geometry:
            result = coal.DistanceResult()
            # The convex hull's lowest point is a mesh vertex: the same distance, faster.
            out[k] = coal.distance(
                self._hulls[k],
                self._transform(k),
                plane,
                identity,
                request,
                result,
            )
        return out

    # The geometry itself, for the static checks ---------------------------------------------

    @property
    def object_names(self) -> tuple[str, ...]:
        """The collision objects' names, in the order of every per-object array."""
        return tuple(obj.name for obj in self.geom.geometryObjects)

    def hull_volumes_m3(self) -> np.ndarray:
        """Volume [m^3] of every collision object's convex hull (a primitive's own)."""
        return np.array([float(hull.computeVolume()) for hull in self._hulls])

    def hull_vertices_W(self, angles: Mapping[str, float], k: int) -> np.ndarray:
        """Points on object ``k``'s surface in the world [m], (m, 3), that span its hull.

        A mesh's convex-hull vertices, a box's eight corners; a sphere, cylinder or capsule
        sampled on its surface (every point is on the shape, so an ellipsoid that contains
        the shape contains them).
        """
        self._place(angles)
        p_G = _surface_points(self._hulls[k])
        M = self.geom_data.oMg[k]
        return p_G @ M.rotation.T + M.translation

    def frame_placement(self, angles: Mapping[str, float], frame: str) -> pin.SE3:
        """Placement of a frame of the URDF (a link's, by name) in the world."""
        if not self.model.existFrame(frame):
            raise KeyError(frame)
        q = self.full_configuration(angles)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.model.getFrameId(frame))

    def self_clearance(self, angles: Mapping[str, float]) -> tuple[float, bool]:
        """(smallest enabled-pair distance [m], whether some pair's meshes touch).

        The distance is taken between convex hulls, a lower bound of the meshes' distance; a
        pair whose hulls touch is checked on the meshes themselves.
        """
        self._place(angles)
        request = coal.DistanceRequest()
        best, contact = math.inf, False
        for a, b in self._self_pairs:
            Ta, Tb = self._transform(a), self._transform(b)
            result = coal.DistanceResult()
            d = coal.distance(self._hulls[a], Ta, self._hulls[b], Tb, request, result)
            if d <= 0.0:
                collision = coal.CollisionResult()
                coal.collide(
                    self.geom.geometryObjects[a].geometry,
                    Ta,
                    self.geom.geometryObjects[b].geometry,
                    Tb,
                    coal.CollisionRequest(),
                    collision,
                )
                contact = contact or collision.isCollision()
            best = min(best, d)
        return best, contact

    def enabled_pairs(self, srdf_path: str | Path | None) -> list[tuple[int, int]]:
        """The SRDF's enabled pairs of collision objects, adjacent links included.

        Only pairs on one rigid body of the run's model are left out (their distance cannot
        change): the same joint once the locked joints are welded to their parents. Without an
        SRDF: every such pair of links that are not parent and child.
        """
        geom = self.geom.copy()
        geom.addAllCollisionPairs()
        if srdf_path is not None:
            pin.removeCollisionPairs(self.model, geom, str(srdf_path))
        parents = self.model.parents

        def body(k: int) -> int:
            joint = self.geom.geometryObjects[k].parentJoint
            while joint != 0 and self.model.names[joint] in self.locked:
                joint = parents[joint]
            return joint

        pairs = []
        for pair in geom.collisionPairs:
            a, b = body(pair.first), body(pair.second)
            if a == b or (srdf_path is None and (parents[a] == b or parents[b] == a)):
                continue
            pairs.append((pair.first, pair.second))
        return pairs

    def pair_clearance(self, angles: Mapping[str, float], pairs) -> float:
        """Smallest distance [m] between the convex hulls of the given object pairs."""
        self._place(angles)
        request, best = coal.DistanceRequest(), math.inf
        for a, b in pairs:
            result = coal.DistanceResult()
            d = coal.distance(
                self._hulls[a],
                self._transform(a),
                self._hulls[b],
                self._transform(b),
                request,
                result,
            )
            best = min(best, d)
        return best

    # A whole run ---------------------------------------------------------------------------

    def run_angles(self, result) -> tuple[tuple[str, ...], np.ndarray]:
        """The run's joint names and its positions as one angle per joint, (T, n)."""
        names = tuple(result.info.joint_names)
        return names, self.angles(names, result.q)

    def min_plane_clearance(
        self, result, normal: Sequence[float], offset_m: float, stride: int = 10
    ) -> float:
        """Smallest distance [m] of a moving collision object to the plane ``n.p = offset``.

        Every ``stride`` ticks, then every tick within one stride of the smallest sample: an
        upper bound of the minimum over every tick, equal to it when the minimum is in that
        neighbourhood.
        """
        names, q = self.run_angles(result)
        n = np.asarray(normal, float)
        plane = coal.Halfspace(n / np.linalg.norm(n), float(offset_m))

        def at(k: int) -> float:
            return self.plane_clearance(dict(zip(names, q[k], strict=True)), plane)

        coarse = {k: at(k) for k in range(0, len(q), stride)}
        k0 = min(coarse, key=coarse.get)
        fine = [at(k) for k in range(max(0, k0 - stride), min(len(q), k0 + stride + 1))]
        return float(min(min(coarse.values()), *fine))

    def min_pair_clearance(self, result, pairs, stride: int = 20) -> float:
        """Smallest hull distance [m] over ``pairs`` at every ``stride``-th tick of a run."""
        names, q = self.run_angles(result)
        return float(
            min(
                self.pair_clearance(dict(zip(names, q[k], strict=True)), pairs)
                for k in range(0, len(q), stride)
            )
        )

    def judge(
        self,
        result,
        spheres: Sequence[Sphere],
        stride: int = 10,
        self_stride: int = 20,
    ) -> Verdict:
        """Check a run (a ``RunResult``) against the URDF and the spheres' own motion."""
        names = tuple(result.info.joint_names)
        q_plant = self.angles(names, result.q)
        gap = math.nan
        q = q_plant
        if result.info.law == 'kinematic':
            q = self.integrated_angles(result)
            gap = float(np.max(np.abs(q - q_plant)))
        t = np.asarray(result.t_s, float)
        ticks = len(t)
        radii = [s.radius_m for s in spheres]

        def at(k: int) -> dict[str, float]:
            return dict(zip(names, q[k], strict=True))

        # Sphere clearance on the convex hulls (a lower bound of the mesh distance): a dense
        # stride, then every tick around a close sample.
        def hull(k: int) -> np.ndarray:
            return self.sphere_clearances(at(k), [s.at(t[k]) for s in spheres], radii, hulls=True)

        bound = {k: hull(k) for k in sorted(set(range(0, ticks, stride)) | {ticks - 1})}
        dt_s = float(t[1] - t[0]) if ticks > 1 else 0.0
        refine_below_m = MAX_RELATIVE_SPEED_M_S * stride * dt_s
        for k0 in [k for k, c in bound.items() if c.min() < refine_below_m]:
            for k in range(max(0, k0 - stride), min(ticks, k0 + stride + 1)):
                if k not in bound:
                    bound[k] = hull(k)
        # On the meshes: every pair whose hulls touch (a contact needs one), and every object at
        # the closest approaches (hull clearance within _MESH_BAND_M of the smallest).
        lowest = min(c.min() for c in bound.values())
        near = [k for k, c in bound.items() if c.min() <= lowest + _MESH_BAND_M]
        near = near[:: max(1, len(near) // _MESH_TICKS)]
        mesh = {}
        for k, c in bound.items():
            only = c <= 0.0
            if k in near:
                only = np.ones_like(only)
            if only.any():
                mesh[k] = self.sphere_clearances(
                    at(k), [s.at(t[k]) for s in spheres], radii, only=only
                )
        k_min = min(mesh, key=lambda k: mesh[k].min())
        obj, sph = (int(i) for i in np.unravel_index(np.argmin(mesh[k_min]), mesh[k_min].shape))
        where = (
            f'{self.geom.geometryObjects[obj].name} to {spheres[sph].name} at t = {t[k_min]:.3f} s'
        )
        plane = min(
            (self.plane_clearance(at(k)) for k in range(0, ticks, stride)), default=math.inf
        )
        self_min, self_hit = math.inf, False
        for k in range(0, ticks, self_stride):
            d, hit = self.self_clearance(at(k))
            self_min, self_hit = min(self_min, d), self_hit or hit
        excess, worst = self._position_excess(names, q)
        plant_excess, plant_worst = self._position_excess(names, q_plant)
        if plant_excess > excess:
            excess, worst = plant_excess, plant_worst
        velocity_ratio, torque_ratio, clamps, predicted = self._rates(result, names, q_plant)
        return Verdict(
            min_clearance_m=float(mesh[k_min].min()),
            min_clearance_where=where,
            min_plane_clearance_m=float(plane),
            min_self_clearance_m=float(self_min),
            self_collided=self_hit,
            max_position_excess_rad=excess,
            worst_position_joint=worst,
            max_velocity_ratio=velocity_ratio,
            max_torque_ratio=torque_ratio,
            plant_velocity_clamps=clamps,
            max_predicted_velocity_ratio=predicted,
            max_trajectory_gap_rad=gap,
        )

    def integrated_angles(self, result) -> np.ndarray:
        """The kinematic law's commands integrated by the judge, (T, n) one angle per joint.

        From the run's first state, ``q_{k+1} = pin.integrate(q_k, command_k dt)`` on the
        judge's own model (locked joints welded), ``dt`` the control period: the trajectory
        the commands produce, whatever the plant reported. A continuous joint's angle is
        unwrapped along the run (it starts at the run's first angle).
        """
        names, q_run = self.run_angles(result)
        model = self._reduced
        command = np.asarray(result.command, float)
        dt = float(result.info.control_period_s)
        columns = [model.joints[model.getJointId(n)].idx_v for n in names]
        q = self._reduced_configuration(names, q_run[0])
        out = np.empty((len(q_run), len(names)))
        v = np.zeros(model.nv)
        for k in range(len(q_run)):
            out[k] = self._angles_of_configuration(names, q)
            v[columns] = command[k]
            q = pin.integrate(model, q, v * dt)
        continuous = [model.joints[model.getJointId(n)].nq == 2 for n in names]
        for i, is_continuous in enumerate(continuous):
            if is_continuous:
                out[:, i] = np.unwrap(out[:, i]) + (q_run[0, i] - out[0, i])
        return out

    def _angles_of_configuration(self, names, q) -> np.ndarray:
        model = self._reduced
        out = np.empty(len(names))
        for i, name in enumerate(names):
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 2:
                out[i] = math.atan2(q[joint.idx_q + 1], q[joint.idx_q])
            else:
                out[i] = q[joint.idx_q]
        return out

    def _position_excess(self, names, q) -> tuple[float, str]:
        worst, worst_name = 0.0, ''
        for i, name in enumerate(names):
            lim = self.limits[name]
            over = max(float(np.max(q[:, i] - lim.upper)), float(np.max(lim.lower - q[:, i])))
            if over > worst:
                worst, worst_name = over, name
        for name, value in self.locked.items():
            lim = self.limits[name]
            over = max(value - lim.upper, lim.lower - value)
            if over > worst:
                worst, worst_name = over, name
        return worst, worst_name

    def _rates(self, result, names, q) -> tuple[float, float, int, float]:
        velocity = np.array([self.limits[n].velocity for n in names])
        effort = np.array([self.limits[n].effort for n in names])
        if result.info.law == 'kinematic':
            ratio = float(np.max(np.abs(result.command) / velocity))
            return ratio, math.nan, 0, math.nan
        ratio = float(np.max(np.abs(result.qdot) / velocity))
        torque = float(np.max(np.abs(result.command) / effort))
        # The velocity the applied torque produces over one control period, by the judge's own
        # forward dynamics: above the limit means the plant clamped it.
        model = self._reduced
        data = model.createData()
        dt = float(result.info.control_period_s)
        clamps, predicted = 0, 0.0
        for k in range(len(q) - 1):
            qk = self._reduced_configuration(names, q[k])
            a = pin.aba(model, data, qk, result.qdot[k], result.tau[k])
            v_next = result.qdot[k] + a * dt
            predicted = max(predicted, float(np.max(np.abs(v_next) / velocity)))
            if np.any(np.abs(v_next) > velocity * (1.0 + 1e-6) + 1e-9):
                clamps += 1
        return ratio, torque, clamps, predicted

    def _reduced_configuration(self, names, angles_row) -> np.ndarray:
        model = self._reduced
        q = pin.neutral(model)
        for name, value in zip(names, angles_row, strict=True):
            joint = model.joints[model.getJointId(name)]
            if joint.nq == 2:
                q[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
            else:
                q[joint.idx_q] = value
        return q
