"""Safety filter: a hard distance constraint on the robot's real geometry, after the law.

The paper's laws shape the null-space motion only; when the null space cannot carry a link out
of a sphere's way nothing stops the contact. The filter holds a control barrier function on
the signed distance ``d`` between every collision object of the URDF (its convex hull, which
contains the mesh, so a hull distance is a lower bound of the mesh distance) and every
obstacle sphere within the influence distance ``d_i``:

    ddot >= -gamma (d - d_s)        with  ddot = n^T (v_O - J_p v+)

where ``n`` is the unit normal from the robot's witness point to the sphere, ``J_p`` the point
Jacobian at the witness point, ``v_O`` the sphere's velocity and ``v+`` the joint velocity of
the next control sample. ``d_s`` is the margin kept. For the kinematic law ``v+`` is the
command itself; for the dynamic law it is the semi-implicit Euler step of the paper's
dynamics, ``v+ = v + T M^-1 (tau - N)``, so the same row is linear in tau.

With ``self_collision``, the same barrier holds the robot's self pairs (a, b) apart (the
checked pairs of links that are not parent and child, those the judge counts): ``ddot = n^T
(J_b(p_b) - J_a(p_a)) v+`` with the hulls' witness points and the unit normal from a towards
b (coal, hull against hull). With ``joint_limits``, each joint with a finite position limit
has ``v+_i <= gamma (q_max_i - m - q_i)`` and ``v+_i >= -gamma (q_i - q_min_i - m)``, made
only where the bound is below the joint's speed. Both are barrier rows like the others
(relaxed on an infeasible step); the law's own bounds stay hard.

Why this form for the torque law (and not an exponential CBF on ``dddot``): on the sampled
plant the next position follows from the next velocity, so the first-order barrier on ``v+``
is of relative degree one in tau and needs neither ``Jdot_p v`` nor the dropped curvature
term. Held at every sample it keeps the approach speed below ``gamma (d - d_s)``, so from one
sample to the next the allowed approach speed shrinks by about ``gamma`` times the approach
speed times T: the braking it asks grows with gamma and the approach speed, not with 1/T.

The filtered command is the closest one to the law's in a task-weighted norm,

    min  1/2 w_t |J dx|^2 + 1/2 w_n |(I - J^+ J) dx|^2 + 1/2 eps |dx|^2

(``dx`` the change of qdot, or of the joint acceleration ``M^-1 dtau`` for the torque law),
subject to the safety rows and the law's own bounds (velocity or torque, the joint-limit
rows): the null-space motion gives way first, the task only when it must (OSCBF's split).
When no command within the bounds satisfies every row, the rows share one slack whose square
outweighs the cost (the command within the hard bounds whose worst row is broken least) and
the step reports ``infeasible``; the bounds are never broken.

How it is computed: the rows (broad phase on bounding spheres, the exact sphere-to-hull
distances with their witness points and normals, ``n^T J_p`` from Pinocchio's joint Jacobians)
and the QP's data in compiled kernels (:mod:`._safety_kernels`, Numba, loaded at the first
filter built), the self pairs' hull-to-hull distances by compiled GJK (:mod:`._hull_kernels`)
where the hulls are apart; coal measures only shapes that are not polytopes (round primitives)
and hulls in contact (their penetration, by EPA). DAQP
solves the QP only when the law's command breaks a row, and the relaxed problem directly when
one row alone cannot be held within the bounds.

Objects fixed to the world (the base) and pairs whose normal no joint changes are measured but
are no rows: no command changes their distance. When a sphere breaks such a pair's barrier on
its own (``gamma (d - d_s) + n^T v_O < 0``) the step is reported infeasible with the command
otherwise filtered as usual, so a sphere driven into the base is never a silent collision.

What it does not guarantee: a sphere that approaches faster than the arm can retreat
(bounded speed or torque), a sphere driven into the fixed base (reported, not prevented), a
sphere the tracker sees late, and the linearisation error of one control period (keep ``d_s``
above the distance a point moves in one period).
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools

import coal
import daqp
import numpy as np
import pinocchio as pin

from .._compiled import lazy_kernels
from ..exceptions import ConfigError, ModelError, NumericalError
from ..measures.plane import PlaneParams
from ..model.geometry import RobotGeometry, geometry_of
from ..model.limits import joint_position_index, limits_from_model
from ..model.obstacles import SphereObstacles
from ..model.robot import RobotModel

__all__ = [
    'SafetyConfig',
    'SafetyRows',
    'SafetyResult',
    'SafetyFilter',
    'STATUS_NONE',
    'STATUS_DECELERATE',
    'STATUS_HALT',
    'ROW_PLANE',
    'ROW_SELF',
    'ROW_JOINT_LIMIT',
]

# MoveIt Servo's status codes (moveit_servo StatusCode): what the filter did to the command.
STATUS_NONE, STATUS_DECELERATE, STATUS_HALT = 0, 4, 5
# ``SafetyRows.obstacle_index`` of the rows that are not against a sphere (a sphere's is >= 0).
ROW_PLANE, ROW_SELF, ROW_JOINT_LIMIT = -1, -2, -3

# A nominal command that breaks no row by more than this is passed through unchanged [m/s].
_ROW_TOLERANCE = 1e-9
# Regularisation of the cost (relative to the null-space weight 1).
_EPS = 1e-6
# DAQP's exit flags (its include/constants.h): optimal, infeasible, and the two with which it
# stops unfinished on a hard problem (cycling, its iteration limit), seen with near-parallel
# rows of very different scales: such a problem is solved the relaxed way, which also finds
# whether it was feasible.
_DAQP_OK, _DAQP_INFEASIBLE = 1, -1
_DAQP_UNFINISHED = (-2, -4)
_DAQP_PRIMAL_TOLERANCE = 1e-6  # its default: a row broken by less is held [m/s]
# Weight of the shared slack's square against the cost's largest diagonal entry.
_SLACK_WEIGHT = 1e4
_DAQP_ACTIVE_LOWER = 3  # a constraint's sense: in the working set, at its lower bound
_INF = 1e30  # DAQP's "no bound"
# A row that no command within the bounds breaks by less than this [m/s] makes the problem
# infeasible without asking DAQP (its own feasibility tolerance is 1e-6).
_CERTAIN_M_S = 1e-5
_EYE3 = np.eye(3)
# Vertices this close to a face plane lie on that face [m].
_ON_FACE_M = 1e-10

# The compiled kernels, imported on first use: importing the core does not import Numba; the
# first filter built does (~0.1 s from the cache, a few seconds the first time it compiles).
_safety_kernels = lazy_kernels(__package__, '_safety_kernels')
_hull_kernels = lazy_kernels(__package__, '_hull_kernels')


@dataclass(frozen=True)
class SafetyConfig:
    """Parameters of the safety filter.

    Attributes:
        influence_distance_m: d_i: pairs farther apart are not constrained [m].
        margin_m: d_s: the distance the filter keeps [m] (>= 0, < d_i).
        gain_per_s: gamma of the barrier ``ddot >= -gamma (d - d_s)`` [1/s].
        task_weight: w_t of the change of the task motion in the cost (>= w_n = 1: the null
            space gives way first).
        plane: Also keep every collision object on the free side of the controller's keep-out
            plane (when one is configured), with the same barrier.
        self_collision: Also keep the robot's checked self-collision pairs apart (collision
            objects on links that are not parent and child; the SRDF's enabled pairs when the
            robot has one), with the same barrier.
        self_influence_distance_m: Self pairs farther apart are not constrained [m] (< 1).
        self_margin_m: d_s of the self rows: the distance kept between two links' hulls [m]
            (>= 0, < ``self_influence_distance_m``). Separate from ``margin_m``, which also
            covers the tracker's latency and a sphere's motion in one period.
        joint_limits: Also keep every joint with a finite position limit inside it, with the
            barrier ``qdot_i <= gamma (q_max_i - m - q_i)`` (and its mirror at ``q_min_i``).
        joint_limit_margin_rad: m of the joint-limit rows [rad, or m for a prismatic joint]
            (>= 0, < 1).
    """

    influence_distance_m: float = 0.3
    margin_m: float = 0.02
    gain_per_s: float = 5.0
    task_weight: float = 100.0
    plane: bool = True
    self_collision: bool = True
    # Pairs within 5 cm: wider than the 2 cm self margin plus what two links close on each other in
    # the few periods the barrier needs to react, and narrow enough that the checked pairs of
    # the shipped arms are outside it in their usual poses (no rows, no QP).
    self_influence_distance_m: float = 0.05
    self_margin_m: float = 0.02
    joint_limits: bool = True
    # Inside the law's own margin (joint_limits.position_margin_rad, 0.05 rad): with both on
    # the law's bounds keep the joint clear first; more than a joint moves in one 4 ms period
    # at 2.6 rad/s (0.01 rad).
    joint_limit_margin_rad: float = 0.02

    def __post_init__(self) -> None:
        for name in (
            'influence_distance_m',
            'margin_m',
            'gain_per_s',
            'task_weight',
            'self_influence_distance_m',
            'self_margin_m',
            'joint_limit_margin_rad',
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f'safety.{name}', value, 'a finite number')
            object.__setattr__(self, name, float(value))
        if not 0.0 < self.influence_distance_m < 10.0:
            raise ConfigError(
                'safety.influence_distance_m', self.influence_distance_m, 'a number in (0, 10) [m]'
            )
        if not 0.0 <= self.margin_m < self.influence_distance_m:
            raise ConfigError(
                'safety.margin_m',
                self.margin_m,
                f'a number >= 0 and < safety.influence_distance_m ({self.influence_distance_m:g}) '
                '[m]',
            )
        if not 0.0 < self.gain_per_s < 1e4:
            raise ConfigError('safety.gain_per_s', self.gain_per_s, 'a number in (0, 1e4) [1/s]')
        if not 1.0 <= self.task_weight < 1e8:
            raise ConfigError('safety.task_weight', self.task_weight, 'a number in [1, 1e8)')
        for name in ('plane', 'self_collision', 'joint_limits'):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f'safety.{name}', getattr(self, name), 'true or false')
        if not 0.0 < self.self_influence_distance_m < 1.0:
            raise ConfigError(
                'safety.self_influence_distance_m',
                self.self_influence_distance_m,
                'a number in (0, 1) [m]',
            )
        if not 0.0 <= self.self_margin_m < self.self_influence_distance_m:
            raise ConfigError(
                'safety.self_margin_m',
                self.self_margin_m,
                'a number >= 0 and < safety.self_influence_distance_m '
                f'({self.self_influence_distance_m:g}) [m]',
            )
        if not 0.0 <= self.joint_limit_margin_rad < 1.0:
            raise ConfigError(
                'safety.joint_limit_margin_rad',
                self.joint_limit_margin_rad,
                'a number in [0, 1) [rad]',
            )


@dataclass(frozen=True)
class SafetyRows:
    """The barrier rows at one state, ``A v+ <= b`` on the next sample's joint velocity.

    Built by :meth:`SafetyFilter.rows`, consumed by the two filters; tests inspect them.

    Rows in this order: sphere rows (by object, then sphere), plane rows, self rows (by pair),
    joint-limit rows (by joint, upper before lower).

    Attributes:
        A: One row per constrained pair, shape (m, nv) [m/rad]: ``n^T J_p`` (a sphere),
            ``-n^T J_p`` (the plane, ``n`` its normal), ``n^T (J_a(p_a) - J_b(p_b))`` (a self
            pair, ``n`` the unit normal from a's witness point ``p_a`` towards b's), ``e_i``
            (joint i's upper limit) or ``-e_i`` (its lower limit).
        b: ``gamma (d - d_s) + n^T v_O`` (sphere), ``gamma (d - d_s)`` (plane, self pair),
            ``gamma (q_max_i - m - q_i)`` or ``gamma (q_i - q_min_i - m)`` (joint limit),
            shape (m,) [m/s or rad/s].
        distance_m: Signed distance d of each row's pair [m], or a joint-limit row's distance
            ``q_max_i - q_i`` or ``q_i - q_min_i`` to its limit [rad], shape (m,).
        object_index: Collision object (index in the robot geometry) of each row, object a of
            a self pair, the velocity DoF i of a joint-limit row, shape (m,).
        obstacle_index: Sphere of each row; :data:`ROW_PLANE` (-1) for the plane,
            :data:`ROW_SELF` (-2) for a self pair, :data:`ROW_JOINT_LIMIT` (-3), shape (m,).
        min_distance_m: Smallest signed distance of any robot/sphere pair within the
            influence distance, rows or not (a pair the joints cannot move, such as the fixed
            base and a sphere, is not a row), and of a moving object and the plane [m]; inf
            when none.
        partner_index: Object b of each self row, -1 for the other rows, shape (m,); None when
            there is no self row.
        min_self_distance_m: Smallest signed distance of a self pair within the self influence
            distance [m]; inf when none (or ``self_collision`` off).
        unheld_m_s: Largest excess of the barrier of a robot/sphere pair no joint moves (an
            object fixed to the world, or a normal no joint changes), ``-(gamma (d - d_s) + n^T
            v_O)`` when positive: the sphere breaks it alone and no command can hold it [m/s];
            0 when none. Such a pair is no row, but it makes the step infeasible.
    """

    A: np.ndarray
    b: np.ndarray
    distance_m: np.ndarray
    object_index: np.ndarray
    obstacle_index: np.ndarray
    min_distance_m: float
    partner_index: np.ndarray | None = None
    min_self_distance_m: float = np.inf
    unheld_m_s: float = 0.0

    @property
    def count(self) -> int:
        """Number of rows."""
        return len(self.b)


@dataclass(frozen=True)
class SafetyResult:
    """What the filter did in one step.

    Attributes:
        command: The filtered command (the nominal array itself when unchanged), shape (nv,)
            [rad/s] or [N m].
        nominal: The law's command, shape (nv,).
        rows: The barrier rows it held.
        changed: The command differs from the nominal.
        infeasible: No command within the bounds holds every row, or a sphere breaks the
            barrier of a pair no joint moves (``rows.unheld_m_s``); ``command`` is the one
            within the bounds whose worst row is broken least.
        max_violation_m_s: Largest excess of a row's ``n^T J_p v+`` over its bound at the
            command, or of an unheld pair's (``rows.unheld_m_s``) [m/s] (0 unless infeasible,
            up to the solver's tolerance).
        command_change: ``|command - nominal|`` [rad/s] or [N m].
        task_change: How much of the task the change costs: ``|J dqdot|`` [m/s] (kinematic)
            or ``|J M^-1 dtau|`` [m/s^2] (dynamic).
    """

    command: np.ndarray
    nominal: np.ndarray
    rows: SafetyRows
    changed: bool = False
    infeasible: bool = False
    max_violation_m_s: float = 0.0
    command_change: float = 0.0
    task_change: float = 0.0

    @property
    def active_rows(self) -> int:
        """Number of pairs constrained this step."""
        return self.rows.count

    @property
    def min_distance_m(self) -> float:
        """Smallest signed distance of a pair within the influence distance [m] (inf: none)."""
        return self.rows.min_distance_m

    @property
    def status(self) -> int:
        """MoveIt Servo's code: 0 unchanged, 4 slowed for a collision, 5 halted (infeasible)."""
        if self.infeasible:
            return STATUS_HALT
        return STATUS_DECELERATE if self.changed else STATUS_NONE


class SafetyFilter:
    """The safety filter of one robot (see the module docstring).

    Args:
        robot: Robot model (its URDF collision geometry is what the filter keeps clear).
        config: Filter parameters.
        plane: The controller's keep-out plane, or None (``config.plane`` adds its rows).
        geometry: The robot's collision geometry; None builds it (once per robot object).

    Raises:
        ModelError: the robot has no collision geometry.
    """

    def __init__(
        self,
        robot: RobotModel,
        config: SafetyConfig,
        plane: PlaneParams | None = None,
        geometry: RobotGeometry | None = None,
    ) -> None:
        # (built once per robot object: one cache with the metrics)
        geometry = geometry_of(robot) if geometry is None else geometry
        if geometry is None:
            raise ModelError(
                'safety.enabled needs the robot collision geometry: a URDF with <collision> '
                'elements (robot.urdf)'
            )
        self.config = config
        self.geometry = geometry
        self.model = geometry.model
        objects = geometry.geom_model.geometryObjects
        # Every object, those fixed to the world too (the base): no joint changes their
        # distance, so they make no row, but a sphere that breaks their barrier on its own makes
        # the step infeasible (``SafetyRows.unheld_m_s``).
        self._objects = tuple(range(len(objects)))
        self._joints = tuple(int(objects[i].parentJoint) for i in self._objects)
        self._joint_ids = tuple(sorted(set(self._joints)))
        self._joint_row = np.array([self._joint_ids.index(j) for j in self._joints], dtype=int)
        self._H_JG = np.array([objects[i].placement.homogeneous for i in self._objects]).reshape(
            -1, 4, 4
        )
        self._hulls = tuple(geometry.hull(i) for i in self._objects)
        points = [geometry.support_points(i) for i in self._objects]
        self._points = tuple(points)
        # Bounding sphere of each object in its own frame (broad phase) [m].
        centres, radii = [], []
        for pts in points:
            c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
            centres.append(c)
            radii.append(float(np.max(np.linalg.norm(pts - c, axis=1))))
        self._c_G = np.array(centres).reshape(-1, 3)
        self._R_bound = np.array(radii)
        self._plane = plane if config.plane else None
        self._plane_args = (
            (_NO_NORMAL, 0.0, False)
            if self._plane is None
            else (_as_f8(np.array(self._plane.normal)), float(self._plane.offset_m), True)
        )
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._spheres: dict[float, coal.Sphere] = {}
        # The velocity DoFs that move each object (the columns of its joint's Jacobian).
        support = np.zeros((len(self._objects), self.model.nv), dtype=bool)
        for row, joint_id in enumerate(self._joints):
            for j in self.model.supports[joint_id][1:]:  # not 'universe'
                joint = self.model.joints[j]
                support[row, joint.idx_v : joint.idx_v + joint.nv] = True
        self._support = support
        # Polytopes (hulls of meshes, boxes): vertices, face planes and triangles, measured by
        # the compiled kernel; other shapes (round primitives) by coal.
        polytopes = [_polytope(h) for h in self._hulls]
        self._polytope = np.array([p is not None for p in polytopes], dtype=bool)
        self._arrays = (*_stacked(points, 3), *_polytope_arrays(polytopes))
        # Per (object, sphere) pair, the face of its last nearest point: tried first next time
        # (a hint for speed; the rows do not depend on it).
        self._hints = np.full((len(self._objects), 0), -1, dtype=np.int64)
        self._joint_row = np.ascontiguousarray(self._joint_row, dtype=np.int64)
        self._H_JG = np.ascontiguousarray(self._H_JG, dtype=float)
        self._object_ids = np.array(self._objects, dtype=np.int64)
        self._kernel = _safety_kernels().safety_rows
        self._init_self_pairs(objects)
        self._init_joint_limits(robot)

    def _init_self_pairs(self, objects) -> None:
        """The self pairs: the geometry's checked pairs whose links are not parent and child.

        Those are the pairs the judge of the closed-loop runs counts (evaluation/judge.py: the
        SRDF's enabled pairs, adjacent links left out as MoveIt does); a parent and child's
        hulls meet at their joint, so their distance is about zero in every pose.
        """
        parents = self.model.parents
        pairs = []
        for a, b in self.geometry.self_pairs:
            ja, jb = int(objects[a].parentJoint), int(objects[b].parentJoint)
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            pairs.append((a, b))
        ids = sorted({k for pair in pairs for k in pair})  # the objects of the self rows
        local = {k: i for i, k in enumerate(ids)}
        self._self_object_ids = np.array(ids, dtype=np.int64)
        self._self_pairs = np.array(
            [(local[a], local[b]) for a, b in pairs], dtype=np.int64
        ).reshape(-1, 2)
        self._self_pair_list = [(local[a], local[b]) for a, b in pairs]
        # Each self object's row of the sphere rows' joint placements; -1: fixed to the world
        # (an object on the base), whose placement is its own.
        self._self_joint_row = np.array(
            [
                -1
                if objects[k].parentJoint == 0
                else self._joint_ids.index(objects[k].parentJoint)
                for k in ids
            ],
            dtype=np.int64,
        )
        self._self_H_JG = np.ascontiguousarray(
            np.array([objects[k].placement.homogeneous for k in ids]).reshape(-1, 4, 4)
        )
        spheres = [_bounding_sphere(self.geometry.support_points(k)) for k in ids]
        self._self_c_G = np.ascontiguousarray(np.array([c for c, _ in spheres]).reshape(-1, 3))
        self._self_R = np.array([r for _, r in spheres], dtype=float)
        self._self_hulls = tuple(self.geometry.hull(k) for k in ids)
        support = np.zeros((len(ids), self.model.nv), dtype=bool)
        for row, k in enumerate(ids):
            for j in self.model.supports[int(objects[k].parentJoint)][1:]:  # not 'universe'
                joint = self.model.joints[j]
                support[row, joint.idx_v : joint.idx_v + joint.nv] = True
        self._self_support = support
        # A pair's distance below this is not a measurement (EPA failed on a deep
        # penetration): minus twice the thinner object's bounding radius [m].
        self._self_deepest = [
            -2.0 * min(self._self_R[a], self._self_R[b]) for a, b in self._self_pair_list
        ]
        # Largest distance of an object's points from its frame's origin [m]: bounds how far
        # its points move with its placement (the broad phase's motion bound).
        self._self_r_origin = np.array(
            [float(np.max(np.linalg.norm(self.geometry.support_points(k), axis=1))) for k in ids]
        ).reshape(-1)
        # Per pair, the placements [R | t] of its two objects and its distance (minus coal's
        # tolerance) when coal last measured it; -inf: never (the broad phase's memory: a pair
        # still d_i apart by that bound is not measured again; the rows do not depend on it).
        # (and, after the distance, its unit normal from a towards b: the broad phase's second
        # bound, the slab between the hulls along it)
        self._self_last = np.zeros((len(pairs), 28))
        self._self_last[:, 24] = -np.inf
        self._self_points, self._self_point_start = _stacked(
            [self.geometry.support_points(k) for k in ids] or [np.empty((0, 3))], 3
        )
        self._self_point_start = self._self_point_start[: len(ids) + 1]
        self._self_objects = np.ascontiguousarray(
            np.column_stack([self._self_c_G, self._self_R, self._self_r_origin]).reshape(-1, 5)
        )
        self._self_kernel = _safety_kernels().self_and_limit_rows
        # The polytopes' vertices and edge graphs for the compiled hull distance; other shapes
        # (no vertex graph) go to coal.
        graphs = [_vertex_graph(h) for h in self._self_hulls]
        vertices, vertex_start = _stacked(
            [g[0] if g else np.empty((0, 3)) for g in graphs] or [np.empty((0, 3))], 3
        )
        vertex_start = vertex_start[: len(graphs) + 1]
        self._self_graph = (
            vertices,
            vertex_start,
            *_joined_edges([g[1] if g else () for g in graphs], vertex_start[:-1]),
            np.array([g is not None for g in graphs], dtype=bool),
        )
        self._hull_kernel = _hull_kernels().hull_pairs
        self._self_row_kernel = _safety_kernels().self_rows
        # [d_i, gamma, d_s, coal's tolerance] of the self rows (the first three set each step).
        self._self_row_scalars = np.array([0.0, 0.0, 0.0, _SELF_TOLERANCE_M])
        # Hull against hull: coal's GJK/EPA run to 1e-10 m (their default, 1e-6, overestimates
        # a distance by up to ~1e-7 m); only the pairs the broad phase passes are measured.
        self._self_request = coal.DistanceRequest()
        self._self_request.gjk_tolerance = 1e-10
        self._self_request.epa_tolerance = 1e-10
        self._self_result = coal.DistanceResult()

    def _init_joint_limits(self, robot: RobotModel) -> None:
        """The position limits of the joint-limit rows: the robot's (its URDF's), per DoF."""
        limits = getattr(robot, 'limits', None)
        limits = limits if limits is not None else limits_from_model(self.model)
        self._q_index = joint_position_index(self.model)
        self._q_max = np.array(limits.upper_rad, dtype=float)  # +inf: no upper limit
        self._q_min = np.array(limits.lower_rad, dtype=float)  # -inf: no lower limit
        self._v_max = np.array(limits.velocity_rad_s, dtype=float)
        self._limited = bool(np.any(np.isfinite(self._q_max) | np.isfinite(self._q_min)))
        self._q_index = np.array(self._q_index, dtype=np.int64)  # (writeable: the kernel's type)
        self._zero_v = np.zeros(self.model.nv)
        # The kernel's fixed data, packed (see :func:`._safety_kernels.self_and_limit_rows`).
        K, P = len(self._self_object_ids), len(self._self_pair_list)
        self._statics = np.concatenate(
            [
                self._self_H_JG.reshape(-1),
                self._self_objects.reshape(-1),
                self._q_max,
                self._q_min,
                self._v_max,
                self._self_points.reshape(-1),
            ]
        )
        self._indices = np.concatenate(
            [
                [K, P, self.model.nv],
                self._self_joint_row,
                self._self_pairs.reshape(-1),
                self._q_index,
                self._self_point_start,
            ]
        ).astype(np.int64)
        self._scalars = np.zeros(3)

    def rows(
        self,
        data: pin.Data,
        obstacles: SphereObstacles,
        q: np.ndarray | None = None,
        v: np.ndarray | None = None,
    ) -> SafetyRows:
        """The barrier rows at the state whose kinematics ``data`` holds.

        ``data`` must hold the joint placements and joint Jacobians of the state
        (``computeJointJacobians`` or the task state's ``computeAllTerms``); it is read, not
        written. One compiled call (:func:`._safety_kernels.safety_rows`) does the broad
        phase, the exact distances of the polytopes and the rows; the pairs of other shapes
        (round primitives) that pass the broad phase are measured by coal. The self pairs
        (``config.self_collision``) pass a compiled broad phase on bounding spheres and on how
        far each pair's objects moved since it was last measured
        (:func:`._safety_kernels.self_and_limit_rows`, which also makes the joint-limit rows),
        then hull against hull: compiled GJK for hulls apart, coal for hulls in contact.

        Args:
            data: The state's kinematics (read only).
            obstacles: The spheres, at this step's time.
            q: The state's configuration (nq,), for the joint-limit rows
                (``config.joint_limits``); None: no joint-limit rows.
            v: Its joint velocity (nv,) [rad/s], or None: a joint-limit row is made when the
                joint's barrier bound is below its speed (``max(|v_i|, the URDF's velocity
                limit)``); a row no command near that speed breaks is left out.
        """
        cfg = self.config
        nv = self.model.nv
        if not self._objects:
            return _no_rows(nv)
        with_self = cfg.self_collision and len(self._self_pair_list) > 0
        # The objects' joints' placements (H_WG = H_WJ H_JG is formed in the kernel).
        oMi = data.oMi.tolist()  # (one list of copies: cheaper than indexing the vector)
        H_WJ = np.array([oMi[j].homogeneous for j in self._joint_ids])
        J = np.ascontiguousarray(data.J)  # (Pinocchio's is column-major)
        if obstacles.count:
            p_WO = _as_f8(obstacles.p_WO).reshape(-1, 3)
            v_WO = _as_f8(obstacles.v_WO).reshape(-1, 3)
            radius = _as_f8(obstacles.radius).reshape(-1)
        else:
            p_WO = v_WO = np.empty((0, 3))
            radius = np.empty(0)
        if self._hints.shape[1] != len(radius):
            self._hints = np.full((len(self._objects), len(radius)), -1, dtype=np.int64)
        A, b, d, k, j, min_d, unheld, pending = self._kernel(
            H_WJ,
            self._joint_row,
            self._H_JG,
            self._c_G,
            self._R_bound,
            self._polytope,
            *self._arrays,
            J,
            self._support,
            p_WO,
            v_WO,
            radius,
            self._hints,
            *self._plane_args,
            cfg.gain_per_s,
            cfg.margin_m,
            cfg.influence_distance_m,
        )
        if len(pending):
            A, b, d, k, j, min_d, unheld = self._with_coal_pairs(
                pending, H_WJ, J, p_WO, v_WO, radius, (A, b, d, k, j, min_d, unheld)
            )
        k = self._object_ids[k]
        with_limits = cfg.joint_limits and q is not None and self._limited
        if not (with_self or with_limits):
            return SafetyRows(A, b, d, k, j, float(min_d), unheld_m_s=float(unheld))
        return self._with_self_and_limit_rows(
            (A, b, d, k, j), (float(min_d), float(unheld)), H_WJ, J, q, v, with_self, with_limits
        )

    def _with_self_and_limit_rows(self, rows, sphere_facts, H_WJ, J, q, v, with_self, with_limits):
        """:class:`SafetyRows` of ``rows`` (sphere and plane rows) with the self and limit rows.

        ``sphere_facts``: ``(min_distance_m, unheld_m_s)`` of the sphere and plane pairs.

        One compiled call (:func:`._safety_kernels.self_and_limit_rows`) does the self pairs'
        broad phase and appends the joint-limit rows; the self pairs that pass are measured
        (:meth:`_self_rows`), their rows going between the two.
        Self rows: a pair (a, b) within the self influence distance with hull witness points
        ``p_a``, ``p_b`` and unit normal ``n`` from a towards b has ``ddot = n^T (J_b(p_b) -
        J_a(p_a)) v``; the row ``-ddot <= gamma (d - d_s)`` is ``n^T (J_a - J_b) v <= ...``.
        Joint-limit rows: ``qdot_i <= gamma (q_max_i - m - q_i)`` (row ``e_i``) and ``-qdot_i
        <= gamma (q_i - q_min_i - m)`` (row ``-e_i``), for the joints whose bound is below their
        speed reach.
        """
        cfg = self.config
        q_ = _as_f8(q) if with_limits else _NO_VECTOR
        v_ = self._zero_v if v is None else _as_f8(v)
        scalars = self._scalars
        scalars[0], scalars[1] = cfg.self_influence_distance_m, cfg.gain_per_s
        scalars[2] = cfg.joint_limit_margin_rad
        candidates, H_WG, *merged = self._self_kernel(
            H_WJ, self._statics, self._indices, self._self_last, q_, v_, scalars, with_self,
            with_limits, *rows,
        )  # fmt: skip
        min_self = np.inf
        if len(candidates):
            merged, min_self = self._self_rows(candidates, H_WG, J, merged, len(rows[1]))
        min_d, unheld = sphere_facts
        if len(merged[1]) == len(rows[1]):  # no self or joint-limit row
            return SafetyRows(*rows, min_d, None, float(min_self), unheld)
        A, b, d, k, j, partner = merged
        return SafetyRows(A, b, d, k, j, min_d, partner, float(min_self), unheld)

    def _self_rows(self, candidates, H_WG, J, rows, at):
        """``rows`` (A, b, d, object, obstacle, partner) with the candidates' self rows at ``at``.

        Hulls apart are measured by compiled GJK (:func:`._hull_kernels.hull_pairs`); coal
        measures the rest, hull against hull (touching or overlapping hulls, round primitives:
        the tight tolerance, then coal's default on a failed deep penetration). The rows, their
        insertion and the record of each measurement for the next step's broad phase are
        compiled (:func:`._safety_kernels.self_rows`). Returns ``(rows, min_self)``.
        """
        cfg = self.config
        d_i = cfg.self_influence_distance_m
        result, request, hulls = self._self_result, self._self_request, self._self_hulls
        deepest = self._self_deepest
        # Per candidate: the distance (NaN: none), the normal from a towards b, p_a, p_b.
        measured = np.empty((len(candidates), 10))
        to_coal = self._hull_kernel(
            candidates, self._self_pairs, H_WG, *self._self_graph, measured
        )
        poses = {}  # an object's coal placement, made once a step
        for i in np.flatnonzero(to_coal).tolist():
            c = int(candidates[i])
            a, b = self._self_pair_list[c]
            for k in (a, b):
                if k not in poses:
                    H = H_WG[k]
                    poses[k] = coal.Transform3s(H[:, :3], H[:, 3])
            pose_a, pose_b = poses[a], poses[b]
            result.clear()
            d = coal.distance(hulls[a], pose_a, hulls[b], pose_b, request, result)
            if not d > deepest[c]:
                # Deeper than an object is thick (or not a number): EPA failed on a deep
                # penetration (coal then returns -DBL_MAX); coal's default tolerance again.
                result.clear()
                d = coal.distance(hulls[a], pose_a, hulls[b], pose_b, _DEFAULT_REQUEST, result)
                if not d > deepest[c]:
                    d = np.nan  # no distance to linearise: measured nowhere, not a row
            row = measured[i]
            row[0] = d
            row[1:4] = result.normal  # unit, from a towards b (kept for the broad phase)
            if d < d_i:
                row[4:7] = result.getNearestPoint1()
                row[7:10] = result.getNearestPoint2()
        scalars = self._self_row_scalars
        scalars[0], scalars[1], scalars[2] = d_i, cfg.gain_per_s, cfg.self_margin_m
        *merged, _, min_self = self._self_row_kernel(
            candidates, measured, H_WG, _as_f8(J), self._self_support, self._self_pairs,
            self._self_object_ids, self._self_last, scalars, *rows, at,
        )  # fmt: skip
        return merged, min_self

    def _with_coal_pairs(self, pending, H_WJ, J, p_WO, v_WO, radius, rows):
        """``rows`` with the pairs ``pending`` (object, sphere) of non-polytopes, by coal.

        ``rows``: ``(A, b, d, object, obstacle, min_distance, unheld)`` as the kernel gives
        them; returned in the same form.

        Same rows as the kernel's (``n^T J_lin + (p x n)^T J_ang`` over the object's DoFs), in
        the same order: sphere rows by object then sphere, then the plane rows.
        """
        A, b, d, k, j, min_d, unheld = rows
        cfg = self.config
        gamma, d_s, d_i = cfg.gain_per_s, cfg.margin_m, cfg.influence_distance_m
        result, request = self._result, self._request
        new = {'A': [], 'b': [], 'd': [], 'k': [], 'j': []}
        for k_, j_ in pending.tolist():
            H = H_WJ[self._joint_row[k_]] @ self._H_JG[k_]
            sphere = self._sphere(float(radius[j_]))
            result.clear()
            d_ = coal.distance(
                self._hulls[k_],
                coal.Transform3s(H[:3, :3], H[:3, 3]),
                sphere,
                coal.Transform3s(_EYE3, p_WO[j_]),
                request,
                result,
            )
            if d_ >= d_i:
                continue
            min_d = min(min_d, d_)
            p, n = np.array(result.getNearestPoint1()), np.array(result.normal)
            row = (n @ J[:3] + np.cross(p, n) @ J[3:]) * self._support[k_]
            bound = gamma * (d_ - d_s) + n @ v_WO[j_]
            if not np.any(np.abs(row) > 1e-12):
                # No joint changes this distance: measured, not a row; broken if bound < 0.
                unheld = max(unheld, -bound)
                continue
            new['A'].append(row)
            new['b'].append(bound)
            new['d'].append(d_)
            new['k'].append(k_)
            new['j'].append(j_)
        if not new['k']:
            return A, b, d, k, j, min_d, unheld
        A = np.vstack([A, np.array(new['A']).reshape(-1, A.shape[1])])
        b = np.concatenate([b, new['b']])
        d = np.concatenate([d, new['d']])
        k = np.concatenate([k, np.array(new['k'], dtype=np.int64)])
        j = np.concatenate([j, np.array(new['j'], dtype=np.int64)])
        order = np.lexsort((j, k, j < 0))
        return A[order], b[order], d[order], k[order], j[order], min_d, unheld

    def filter_velocity(
        self,
        rows: SafetyRows,
        qdot: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        J: np.ndarray,
        null_projector: np.ndarray,
    ) -> SafetyResult:
        """The kinematic law's command filtered: ``A qdot <= b`` within ``lower <= qdot <= upper``.

        Args:
            rows: Barrier rows of the state (:meth:`rows`).
            qdot: The law's command [rad/s], shape (nv,).
            lower: The law's lower bounds on qdot [rad/s] (speed and joint limits).
            upper: Its upper bounds [rad/s].
            J: Task Jacobian (3 or 6 rows), for the cost's task weight.
            null_projector: ``I - J^+ J`` of the law, for the cost's null-space part.
        """
        if rows.count == 0:
            return _unfiltered(qdot, rows)
        return self._filtered(rows, qdot, lower, upper, J, null_projector, None)

    def filter_torque(
        self,
        rows: SafetyRows,
        tau: np.ndarray,
        torque_limit: np.ndarray,
        M: np.ndarray,
        nle: np.ndarray,
        v: np.ndarray,
        period_s: float,
        J: np.ndarray,
        null_projector: np.ndarray,
        accel_bounds: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> SafetyResult:
        """The dynamic law's command filtered, with ``v+ = v + T M^-1 (tau - N)``.

        Args:
            rows: Barrier rows of the state (:meth:`rows`).
            tau: The law's torque [N m], shape (nv,).
            torque_limit: tau_max [N m] (``|tau| <= tau_max`` is kept).
            M: Joint-space inertia M(q) [kg m^2].
            nle: Nonlinear effects N(q, v) [N m].
            v: Joint velocity [rad/s].
            period_s: Control period T [s] (the torque is held over it).
            J: Task Jacobian, as in :meth:`filter_velocity` (the cost is on the joint
                acceleration ``M^-1 dtau``).
            null_projector: ``I - J^+ J`` of the law.
            accel_bounds: The law's joint acceleration bounds ``(lo, hi)`` [rad/s^2]
                (joint limits), kept as rows on ``M^-1 (tau - N)``; None for none.
        """
        if rows.count == 0:
            return _unfiltered(tau, rows)
        dynamics = (M, nle, v, float(period_s), accel_bounds)
        return self._filtered(rows, tau, -torque_limit, torque_limit, J, null_projector, dynamics)

    def _filtered(self, rows, nominal, lower, upper, J, P, dynamics) -> SafetyResult:
        """Both filters: the QP of :func:`._safety_kernels.filter_problem`, solved by DAQP.

        ``dynamics``: None (kinematic), or ``(M, nle, v, period_s, accel_bounds)``.
        """
        kernels = _safety_kernels()
        f8 = _as_f8
        nominal_c, J_c, P_c = f8(nominal), f8(J), f8(P)
        torque = dynamics is not None
        M, nle, v, period_s, accel = (
            dynamics if torque else (_NO_MATRIX, _NO_VECTOR, _NO_VECTOR, 0.0, None)
        )
        with_accel = accel is not None
        a_lo, a_hi = (f8(accel[0]), f8(accel[1])) if with_accel else (_NO_VECTOR, _NO_VECTOR)
        lower, upper = f8(lower), f8(upper)
        status, H, f, C, hi, lo, M_inv = kernels.filter_problem(
            f8(rows.A),
            f8(rows.b),
            nominal_c,
            J_c,
            P_c,
            self.config.task_weight,
            _EPS,
            _ROW_TOLERANCE,
            lower,
            upper,
            torque,
            f8(M),
            f8(nle),
            f8(v),
            period_s,
            with_accel,
            a_lo,
            a_hi,
            _INF,
            _CERTAIN_M_S,
            _SLACK_WEIGHT,
        )
        if status == 0:
            return _unfiltered(nominal, rows)
        if status < 0:
            raise NumericalError('safety filter: the inertia matrix is not positive definite')
        m, relaxed = rows.count, status == 2
        x, infeasible = _solve(kernels, H, f, C, hi, lo, m, relaxed)
        x, worst, change, task = kernels.filter_result(
            x, nominal_c, C, hi, m, int(relaxed), lower, upper, J_c, torque, M_inv
        )
        unheld = rows.unheld_m_s > _DAQP_PRIMAL_TOLERANCE
        return SafetyResult(
            command=x,
            nominal=nominal,
            rows=rows,
            changed=True,
            infeasible=infeasible or unheld,
            max_violation_m_s=max(worst, rows.unheld_m_s) if unheld else worst,
            command_change=change,
            task_change=task,
        )

    def _sphere(self, radius_m: float) -> coal.Sphere:
        sphere = self._spheres.get(radius_m)
        if sphere is None:
            sphere = self._spheres[radius_m] = coal.Sphere(radius_m)
        return sphere


_NO_NORMAL = np.zeros(3)
_DEFAULT_REQUEST = coal.DistanceRequest()
# coal's hull-to-hull tolerance for the self pairs (their GJK/EPA run to 1e-10 m), kept off a
# recorded distance so that the broad phase's bound stays below the true distance [m].
_SELF_TOLERANCE_M = 1e-9
_NO_MATRIX, _NO_VECTOR = np.zeros((0, 0)), np.zeros(0)


def _as_f8(x) -> np.ndarray:
    """``x`` as the kernels take arrays: float64, C-contiguous, writeable (copied if not)."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        flags = x.flags
        if flags.c_contiguous and flags.writeable:
            return x
    return np.require(x, dtype=np.float64, requirements='CW')


def _bounding_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A bounding sphere of an object's support points: its box's centre and radius [m]."""
    c = 0.5 * (points.min(axis=0) + points.max(axis=0))
    return c, float(np.max(np.linalg.norm(points - c, axis=1)))


def _unfiltered(nominal: np.ndarray, rows: SafetyRows) -> SafetyResult:
    """The law's command unchanged: no row it breaks; infeasible if a pair is unheld.

    A pair no joint moves that the sphere breaks alone (``rows.unheld_m_s`` above the
    solver's tolerance) is broken by every command equally: the command stays, the step is
    reported infeasible.
    """
    if rows.unheld_m_s > _DAQP_PRIMAL_TOLERANCE:
        return SafetyResult(
            nominal, nominal, rows, infeasible=True, max_violation_m_s=rows.unheld_m_s
        )
    return SafetyResult(nominal, nominal, rows)


def _no_rows(nv: int) -> SafetyRows:
    """No pair within the influence distance."""
    return SafetyRows(
        np.empty((0, nv)), np.empty(0), np.empty(0), np.empty(0, int), np.empty(0, int), np.inf
    )


@dataclass(frozen=True)
class _Polytope:
    """A convex collision shape as the kernel measures it, in its own frame.

    Attributes:
        vertices: (V, 3) [m].
        neighbours: Each vertex's neighbours along the hull's edges.
        planes: Face planes (F, 4): unit outward normal and offset, ``n . x + o <= 0`` inside.
        triangles: The faces as triangles (T, 9), grouped by face in plane order.
        plane_of: Each triangle's face (T,), non-decreasing.
        face_vertex: A vertex of each face (F,).
    """

    vertices: np.ndarray
    neighbours: tuple[tuple[int, ...], ...]
    planes: np.ndarray
    triangles: np.ndarray
    plane_of: np.ndarray
    face_vertex: np.ndarray


def _vertex_graph(shape) -> tuple[np.ndarray, tuple[tuple[int, ...], ...]] | None:
    """A coal convex's (a mesh's hull's) or box's vertices (V, 3) [m] and edge graph.

    None for other shapes (round primitives, an inflated convex): their vertices are not the
    shape.
    """
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        vertices = np.array(list(itertools.product(*[(-x, x) for x in h])))
        # Corner i has coordinate bits (4, 2, 1): its neighbours differ in one.
        return vertices, tuple(tuple(i ^ bit for bit in (4, 2, 1)) for i in range(8))
    if isinstance(shape, coal.ConvexBase) and shape.getSweptSphereRadius() == 0.0:
        vertices = np.asarray(shape.points(), dtype=float).reshape(-1, 3)
        neighbours = tuple(tuple(int(u) for u in shape.neighbors(v)) for v in range(len(vertices)))
        return vertices, neighbours
    return None


def _polytope(shape) -> _Polytope | None:
    """A coal convex (a mesh's hull) or box as a :class:`_Polytope`; None for other shapes.

    Other shapes: round primitives, an inflated convex. The convex's own vertices, neighbours,
    normals and offsets; each face is the polygon of the vertices on its plane (coplanar
    triangles of the hull give one face), as a fan of triangles.

    Raises:
        ModelError: a face plane holds fewer than 3 vertices (not a closed convex hull).
    """
    graph = _vertex_graph(shape)
    if graph is None:
        return None
    vertices, neighbours = graph
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        normals = np.vstack([_EYE3, -_EYE3])
        offsets = -np.concatenate([h, h])
    else:
        normals = np.asarray(shape.normals(), dtype=float).reshape(-1, 3)
        offsets = np.asarray(shape.offsets(), dtype=float).reshape(-1)
    on = np.abs(vertices @ normals.T + offsets) <= _ON_FACE_M  # (V, F): vertex on plane
    counts = on.sum(axis=0)
    if len(counts) == 0 or counts.min() < 3:
        raise ModelError(
            'safety filter: a face plane of a convex collision shape holds fewer than 3 '
            f'vertices (counts {sorted(set(counts.tolist()))[:5]}): not a closed convex hull'
        )
    # Faces of 3 vertices (most of a hull's) at once: the triangle itself.
    single = np.flatnonzero(counts == 3)
    _, vertex = np.nonzero(on[:, single].T)  # by face, then by vertex: 3 a face
    index, first = np.unique(vertex.reshape(-1, 3), axis=0, return_index=True)
    single = single[first]
    planes = [np.column_stack([normals[single], offsets[single]])]
    corners = [vertices[index]]
    plane_of = [np.arange(len(single))]
    face_vertex = [index[:, 0]]
    # Polygons (coplanar triangles of the hull, a box's sides): a fan over the vertices in
    # turn around the centre, one plane per polygon.
    polygons: dict[bytes, int] = {}
    for f in np.flatnonzero(counts > 3).tolist():
        polygons.setdefault(on[:, f].tobytes(), f)
    count = len(single)
    for f in polygons.values():
        ids = np.flatnonzero(on[:, f])
        rel = vertices[ids] - vertices[ids].mean(axis=0)
        u = rel[np.argmax(np.linalg.norm(rel, axis=1))]
        ids = ids[np.argsort(np.arctan2(rel @ np.cross(normals[f], u), rel @ u))]
        pts = vertices[ids]
        fan = np.arange(1, len(pts) - 1)
        corners.append(np.stack([np.repeat(pts[:1], len(fan), axis=0), pts[fan], pts[fan + 1]], 1))
        plane_of.append(np.full(len(fan), count))
        planes.append(np.append(normals[f], offsets[f])[None, :])
        face_vertex.append(ids[:1])
        count += 1
    corners = np.concatenate(corners).reshape(-1, 3, 3)
    plane_of = np.concatenate(plane_of)
    area = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    keep = area > 1e-16  # slivers of no area (a vertex on an edge) add no point
    return _Polytope(
        vertices,
        neighbours,
        np.concatenate(planes).reshape(-1, 4),
        corners[keep].reshape(-1, 9),
        plane_of[keep].astype(np.int64),
        np.concatenate(face_vertex).astype(np.int64),
    )


def _polytope_arrays(polytopes: list[_Polytope | None]) -> tuple[np.ndarray, ...]:
    """The polytopes one after the other, as :func:`._safety_kernels.safety_rows` takes them.

    ``(vertices (3, V), adjacency (E,), adjacency_start (V + 1,), planes (4, F),
    plane_start (K + 1,), face_start (F + 1,), face_vertex (F,), triangles (T, 9),
    bounds (4, T))``, indices into the concatenated arrays; None (not a polytope) adds
    nothing.
    """
    parts = [p for p in polytopes if p is not None]
    vertex_base = np.cumsum([0] + [len(p.vertices) for p in parts])
    plane_count = [0 if p is None else len(p.planes) for p in polytopes]
    plane_start = np.zeros(len(polytopes) + 1, dtype=np.int64)
    plane_start[1:] = np.cumsum(plane_count)
    plane_base = np.cumsum([0] + [len(p.planes) for p in parts])
    adjacency, adjacency_start = _joined_edges([p.neighbours for p in parts], vertex_base[:-1])
    cat = np.concatenate

    def joined(name: str, width: int) -> np.ndarray:
        arrays = [getattr(p, name).reshape(-1, width) for p in parts]
        return cat(arrays) if arrays else np.empty((0, width))

    plane_of = cat(
        [p.plane_of + b for p, b in zip(parts, plane_base, strict=False)] + [np.empty(0, int)]
    )
    triangles = np.ascontiguousarray(joined('triangles', 9), dtype=float)
    return (
        np.ascontiguousarray(joined('vertices', 3).T, dtype=float),
        adjacency,
        adjacency_start,
        np.ascontiguousarray(joined('planes', 4).T, dtype=float),
        plane_start,
        np.searchsorted(plane_of, np.arange(plane_base[-1] + 1)).astype(np.int64),
        cat(
            [p.face_vertex + b for p, b in zip(parts, vertex_base, strict=False)]
            + [np.empty(0, int)]
        ).astype(np.int64),
        triangles,
        np.ascontiguousarray(_bounds(triangles).T),
    )


def _joined_edges(neighbours: list, vertex_base) -> tuple[np.ndarray, np.ndarray]:
    """Objects' edge graphs over their stacked vertices: ``(adjacency (E,), start (V + 1,))``.

    ``neighbours``: per object, each of its vertices' neighbours (its own vertex numbers);
    ``vertex_base``: where each object's vertices start in the stack. Vertex u's neighbours
    (stack rows) are ``adjacency[start[u]:start[u + 1]]``.
    """
    rows = [
        [u + base for u in around]
        for graph, base in zip(neighbours, vertex_base, strict=True)
        for around in graph
    ]
    start = np.zeros(len(rows) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(r) for r in rows])
    return np.array([u for r in rows for u in r], dtype=np.int64), start


def _stacked(parts: list[np.ndarray], width: int) -> tuple[np.ndarray, np.ndarray]:
    """The arrays one after the other (rows of ``width``) and where each starts, (K + 1,)."""
    start = np.zeros(len(parts) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(p) for p in parts])
    rows = np.concatenate([np.asarray(p, dtype=float).reshape(-1, width) for p in parts])
    return np.ascontiguousarray(rows.reshape(-1, width)), start


def _bounds(triangles: np.ndarray) -> np.ndarray:
    """A bounding sphere of each triangle (T, 9): its centroid and radius, (T, 4)."""
    corners = triangles.reshape(-1, 3, 3)
    centre = corners.mean(axis=1)
    radius = np.max(np.linalg.norm(corners - centre[:, None, :], axis=2), axis=1)
    return np.ascontiguousarray(np.column_stack([centre, radius]).reshape(-1, 4))


def _unit_cost(problem: tuple) -> tuple:
    """``problem`` with its cost divided by its largest diagonal entry (the same minimiser)."""
    H, f, C, hi, lo = problem
    scale = 1.0 / float(np.max(np.diag(H)))
    return H * scale, f * scale, C, hi, lo


def _law_rows_within_bounds(problem: tuple, m: int) -> tuple:
    """``problem`` with the law's rows (after the first ``m``) widened to the simple bounds.

    The least excess ``t`` shared by those rows, ``lo_r - t <= C_r x <= hi_r + t`` with x
    within its simple bounds, by DAQP; each row is then widened to hold that command (with
    DAQP's tolerance to spare), so a row the bounds let hold stays as it was and the others
    are broken no more than the bounds force. The command stays within the simple bounds.
    """
    H, f, C, hi, lo = problem
    n = len(f)
    C_law, hi_law, lo_law = C[m:], hi[n + m :], lo[n + m :]
    k = C_law.shape[0]
    H0 = np.zeros((n + 1, n + 1))
    H0[np.arange(n), np.arange(n)] = _EPS
    H0[n, n] = 1.0
    C0 = np.zeros((2 * k, n + 1))
    C0[:k, :n], C0[k:, :n] = C_law, C_law
    C0[:k, n], C0[k:, n] = -1.0, 1.0
    hi0 = np.concatenate([hi[:n], [_INF], hi_law, np.full(k, _INF)])
    lo0 = np.concatenate([lo[:n], [0.0], np.full(k, -_INF), lo_law])
    z, _, flag, _ = daqp.solve(H0, np.zeros(n + 1), C0, hi0, lo0)
    if flag != _DAQP_OK:
        raise NumericalError(
            f"safety filter: the QP solver (DAQP) failed on the law's own rows with exit "
            f'flag {flag}'
        )
    held = C_law @ np.asarray(z)[:n]
    spare = 10.0 * _DAQP_PRIMAL_TOLERANCE
    hi_w, lo_w = hi.copy(), lo.copy()
    hi_w[n + m :] = np.maximum(hi_law, held + spare)
    lo_w[n + m :] = np.minimum(lo_law, held - spare)
    return H, f, C, hi_w, lo_w


def _solve(kernels, H, f, C, hi, lo, m, relaxed) -> tuple[np.ndarray, bool]:
    """``min 1/2 x^T H x + f^T x`` s.t. ``lo <= [x; C x] <= hi``, by DAQP: (x, infeasible).

    The simple bounds on x and the rows after the first ``m`` (the law's own) stay hard. When
    the hard problem has no solution (or DAQP stops on it unfinished), two steps, the first
    one's worst excess kept by the second:

    1. the first m rows share one slack t >= 0, ``C x - t <= hi``, whose square is weighted far
       above the cost: the least worst excess ``t*`` within the bounds
       (:func:`._safety_kernels.relaxed_arrays`);
    2. the rows step 1's command holds stay hard; each row it breaks gets a slack of its own,
       ``0 <= s_r <= t*``, weighted linearly far above the cost (an exact penalty): of those, a
       row that can be held is held exactly, the others are broken no more than needed and
       never by more than ``t*`` (:func:`._safety_kernels.own_slack_arrays`). Without step 2
       one hopeless row (a sphere faster than its object can retreat) let every other row be
       broken by as much. Step 1's command is a solution of step 2, so step 2 has one (up to
       the solver's tolerance: if DAQP finds none, step 1's command is kept); slacks on the
       broken rows only (a few of tens) keep it small: with a slack on every row DAQP took
       one iteration per slack.

    When DAQP finds no solution of step 1, the problem is solved again with its cost scaled
    (:func:`_unit_cost`: DAQP misjudged a feasible step 1 with a cost diagonal of ~1e11 as
    infeasible), and if still none, the law's own rows cannot be held within the simple bounds
    (the torque law's joint-limit braking asking for more than the torque bound gives): they
    are widened first to the least excess the bounds allow (:func:`_law_rows_within_bounds`).
    The simple bounds are never broken.

    ``relaxed``: the problem given is step 1's already (the hard one is infeasible for certain,
    :func:`._safety_kernels.filter_problem`).
    """
    unfinished = False
    if relaxed:
        shared, n = (H, f, C, hi, lo), len(f) - 1
    else:
        x, _, flag, _ = daqp.solve(H, f, C, hi, lo)
        if flag == _DAQP_OK:
            return np.ascontiguousarray(x, dtype=np.float64), False
        unfinished = flag in _DAQP_UNFINISHED
        if flag != _DAQP_INFEASIBLE and not unfinished:
            raise NumericalError(
                f'safety filter: the QP solver (DAQP) failed with exit flag {flag}'
            )
        shared, n = kernels.relaxed_arrays(H, f, C, hi, lo, m, _SLACK_WEIGHT, _INF), len(f)
    x_t, _, flag, _ = daqp.solve(*shared)
    if flag == _DAQP_INFEASIBLE:
        # Step 1's slack is unbounded, so it has a solution whenever the law's own rows can be
        # held within the simple bounds. DAQP's verdict comes from the cost's scale (the
        # torque law's cost on M^-1 dtau, its diagonal up to ~1e11 on the Kinova's light
        # wrist, with the slack's weight above it): the same problem with the cost scaled to
        # a unit diagonal, the same optimum.
        shared = _unit_cost(shared)
        x_t, _, flag, _ = daqp.solve(*shared)
        if flag == _DAQP_INFEASIBLE and len(shared[3]) > len(shared[1]) + m:
            # The law's own rows cannot all be held within the simple bounds (a joint asked
            # to brake towards its limit harder than its torque allows): widen them first.
            shared = _law_rows_within_bounds(shared, m)
            x_t, _, flag, _ = daqp.solve(*shared)
    if flag != _DAQP_OK:
        raise NumericalError(
            f'safety filter: the QP solver (DAQP) failed on the relaxed rows with exit flag {flag}'
        )
    x_t = _as_f8(x_t)
    # DAQP's working set starts with every slack at zero (sense DAQP_ACTIVE | DAQP_LOWER of
    # its csrc/include/constants.h), where most end: without it DAQP adds them one at a time.
    k, *own = kernels.own_slack_arrays(
        *shared, x_t, m, _SLACK_WEIGHT, _ROW_TOLERANCE, _DAQP_ACTIVE_LOWER
    )
    if k:  # step 1's command breaks some row (else it holds them all, up to the tolerance)
        x, _, flag, _ = daqp.solve(*own)
        if flag == _DAQP_OK:
            x_t = x
    x = np.ascontiguousarray(x_t[:n], dtype=np.float64)
    if unfinished:  # infeasible only if the relaxed command still breaks a row
        return x, m > 0 and bool(np.max(C[:m] @ x - hi[n : n + m]) > _DAQP_PRIMAL_TOLERANCE)
    return x, True
