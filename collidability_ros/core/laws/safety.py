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

What it does not guarantee: a sphere that approaches faster than the arm can retreat
(bounded speed or torque), a sphere the tracker sees late, and the linearisation error of
one control period (keep ``d_s`` above the distance a point moves in one period).
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import daqp
import numpy as np
import pinocchio as pin

from ..exceptions import ConfigError, ModelError, NumericalError
from ..measures.plane import PlaneParams
from ..model.geometry import RobotGeometry, geometry_of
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
]

# MoveIt Servo's status codes (moveit_servo StatusCode): what the filter did to the command.
STATUS_NONE, STATUS_DECELERATE, STATUS_HALT = 0, 4, 5

# A nominal command that breaks no row by more than this is passed through unchanged [m/s].
_ROW_TOLERANCE = 1e-9
# Regularisation of the cost (relative to the null-space weight 1).
_EPS = 1e-6
_DAQP_OK, _DAQP_INFEASIBLE = 1, -1
# Weight of the shared slack's square against the cost's largest diagonal entry.
_SLACK_WEIGHT = 1e4
_INF = 1e30  # DAQP's "no bound"
_EYE3 = np.eye(3)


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
    """

    influence_distance_m: float = 0.3
    margin_m: float = 0.02
    gain_per_s: float = 5.0
    task_weight: float = 100.0
    plane: bool = True

    def __post_init__(self) -> None:
        for name in ('influence_distance_m', 'margin_m', 'gain_per_s', 'task_weight'):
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
        if not isinstance(self.plane, bool):
            raise ConfigError('safety.plane', self.plane, 'true or false')


@dataclass(frozen=True)
class SafetyRows:
    """The barrier rows at one state, ``A v+ <= b`` on the next sample's joint velocity.

    Built by :meth:`SafetyFilter.rows`, consumed by the two filters; tests inspect them.

    Attributes:
        A: One row per constrained pair, shape (m, nv) [m/rad]: ``n^T J_p`` (a sphere) or
            ``-n^T J_p`` (the plane, ``n`` its normal).
        b: ``gamma (d - d_s) + n^T v_O`` (sphere) or ``gamma (d - d_s)`` (plane), shape (m,)
            [m/s].
        distance_m: Signed distance d of each row's pair [m], shape (m,).
        object_index: Collision object (index in the robot geometry) of each row, shape (m,).
        obstacle_index: Sphere of each row, -1 for the plane, shape (m,).
        min_distance_m: Smallest signed distance of any pair within the influence distance,
            rows or not (a pair the joints cannot move is not a row) [m]; inf when none.
    """

    A: np.ndarray
    b: np.ndarray
    distance_m: np.ndarray
    object_index: np.ndarray
    obstacle_index: np.ndarray
    min_distance_m: float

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
        infeasible: No command within the bounds holds every row; ``command`` is the one
            within the bounds whose worst row is broken least.
        max_violation_m_s: Largest excess of a row's ``n^T J_p v+`` over its bound at the
            command [m/s] (0 unless infeasible, up to the solver's tolerance).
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
        # Objects fixed to the world cannot move: no joint velocity changes their distance.
        self._objects = tuple(i for i, o in enumerate(objects) if o.parentJoint != 0)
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
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._spheres: dict[float, coal.Sphere] = {}

    def rows(self, data: pin.Data, obstacles: SphereObstacles) -> SafetyRows:
        """The barrier rows at the state whose kinematics ``data`` holds.

        ``data`` must hold the joint placements and joint Jacobians of the state
        (``computeJointJacobians`` or the task state's ``computeAllTerms``); it is read, not
        written.
        """
        cfg = self.config
        gamma, d_s, d_i = cfg.gain_per_s, cfg.margin_m, cfg.influence_distance_m
        # Object placements from the joints' (one homogeneous matrix a joint, not an SE3 a
        # object): H_WG = H_WJ H_JG with the objects' fixed placements in their joints.
        oMi = data.oMi
        H_WJ = np.array([oMi[j].homogeneous for j in self._joint_ids])
        H_WG = H_WJ[self._joint_row] @ self._H_JG
        R, t = H_WG[:, :3, :3], H_WG[:, :3, 3]
        # Per candidate pair: object k, sphere j (-1: plane), d, witness p_W, normal n_W
        # (from the robot towards the sphere; the plane's own normal for a plane row), b.
        k_of, j_of, d_of, p_of, n_of, b_of = [], [], [], [], [], []
        count = len(R)
        c_W = np.einsum('kij,kj->ki', R, self._c_G) + t if count else np.empty((0, 3))
        if obstacles.count and count:
            p_WO = np.asarray(obstacles.p_WO, dtype=float).reshape(-1, 3)
            v_WO = np.asarray(obstacles.v_WO, dtype=float).reshape(-1, 3)
            radius = np.asarray(obstacles.radius, dtype=float).reshape(-1)
            gap = np.linalg.norm(c_W[:, None, :] - p_WO[None, :, :], axis=2)
            lower = gap - self._R_bound[:, None] - radius[None, :]
            near_k, near_j = np.nonzero(lower < d_i)
            if len(near_k):
                result, request = self._result, self._request
                shapes = {}
                spheres = {}
                for k, j in zip(near_k.tolist(), near_j.tolist(), strict=True):
                    pose = shapes.get(k)
                    if pose is None:
                        pose = shapes[k] = coal.Transform3s(R[k], t[k])
                    sphere = spheres.get(j)
                    if sphere is None:
                        sphere = spheres[j] = (
                            self._sphere(float(radius[j])),
                            coal.Transform3s(_EYE3, p_WO[j]),
                        )
                    result.clear()
                    d = coal.distance(self._hulls[k], pose, sphere[0], sphere[1], request, result)
                    if d >= d_i:
                        continue
                    # (copies: coal's result arrays are views that the next query overwrites)
                    k_of.append(k)
                    j_of.append(j)
                    d_of.append(d)
                    p_of.append(np.array(result.getNearestPoint1()))
                    n_of.append(np.array(result.normal))
                if k_of:  # b = gamma (d - d_s) + n^T v_O, for the sphere rows at once
                    n = np.array(n_of)
                    v = v_WO[np.array(j_of)]
                    b_of.extend((gamma * (np.array(d_of) - d_s) + np.sum(n * v, axis=1)).tolist())
        plane = self._plane
        if plane is not None and count:
            n_P = np.asarray(plane.normal, dtype=float)
            # Broad phase: an object's bounding sphere clear of the plane by d_i is skipped.
            near = c_W @ n_P - self._R_bound - plane.offset_m < d_i
            for k in np.nonzero(near)[0].tolist():
                pts = self._points[k]
                heights = pts @ (R[k].T @ n_P)
                low = int(np.argmin(heights))
                d = float(heights[low] + n_P @ t[k]) - plane.offset_m
                if d >= d_i:
                    continue
                k_of.append(k)
                j_of.append(-1)
                d_of.append(d)
                p_of.append(R[k] @ pts[low] + t[k])
                n_of.append(-n_P)  # the row is -n_P^T J_p: the normal away from the free side
                b_of.append(gamma * (d - d_s))
        return self._assemble(data, k_of, j_of, d_of, p_of, n_of, b_of)

    def _assemble(self, data, k_of, j_of, d_of, p_of, n_of, b_of) -> SafetyRows:
        """Rows ``n^T J_p = n^T J_lin + (p x n)^T J_ang`` of the candidate pairs, in one go."""
        nv = self.model.nv
        if not k_of:
            return SafetyRows(
                np.empty((0, nv)),
                np.empty(0),
                np.empty(0),
                np.empty(0, int),
                np.empty(0, int),
                np.inf,
            )
        k = np.array(k_of)
        p = np.array(p_of, dtype=float).reshape(-1, 3)
        n = np.array(n_of, dtype=float).reshape(-1, 3)
        d = np.array(d_of, dtype=float)
        joints = np.asarray(self._joints)[k]
        J = np.empty((len(k), 6, nv))
        for joint in np.unique(joints).tolist():
            J[joints == joint] = pin.getJointJacobian(self.model, data, joint, pin.WORLD)
        # p x n, written out (np.cross costs more than the rest of this assembly).
        pxn = np.stack(
            [
                p[:, 1] * n[:, 2] - p[:, 2] * n[:, 1],
                p[:, 2] * n[:, 0] - p[:, 0] * n[:, 2],
                p[:, 0] * n[:, 1] - p[:, 1] * n[:, 0],
            ],
            axis=1,
        )
        A = np.einsum('ri,rij->rj', n, J[:, :3]) + np.einsum('ri,rij->rj', pxn, J[:, 3:])
        # A pair whose distance no joint changes cannot be constrained (only reported).
        movable = np.any(np.abs(A) > 1e-12, axis=1)
        objects = np.asarray(self._objects)[k]
        return SafetyRows(
            A[movable],
            np.array(b_of, dtype=float)[movable],
            d[movable],
            objects[movable],
            np.array(j_of, dtype=int)[movable],
            float(d.min()),
        )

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
        if rows.count == 0 or np.all(rows.A @ qdot <= rows.b + _ROW_TOLERANCE):
            return SafetyResult(qdot, qdot, rows)
        H = self._metric(J, null_projector)
        x, infeasible = _solve(H, -H @ qdot, rows.A, rows.b, lower, upper, None)
        x = np.clip(x, lower, upper)
        return self._result_of(rows, qdot, x, rows.A @ x - rows.b, J @ (x - qdot), infeasible)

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
            return SafetyResult(tau, tau, rows)
        try:
            M_inv = np.linalg.inv(M)
        except np.linalg.LinAlgError as err:
            raise NumericalError(f'safety filter: inertia matrix not invertible ({err})') from err
        M_inv = 0.5 * (M_inv + M_inv.T)
        B = period_s * rows.A @ M_inv
        c = rows.b - rows.A @ v + B @ nle
        if np.all(B @ tau <= c + _ROW_TOLERANCE):
            return SafetyResult(tau, tau, rows)
        H = M_inv @ self._metric(J, null_projector) @ M_inv
        H = 0.5 * (H + H.T)
        extra = None
        if accel_bounds is not None:
            a_lo, a_hi = accel_bounds
            extra = (M_inv, a_lo + M_inv @ nle, a_hi + M_inv @ nle)
        x, infeasible = _solve(H, -H @ tau, B, c, -torque_limit, torque_limit, extra)
        x = np.clip(x, -torque_limit, torque_limit)
        return self._result_of(rows, tau, x, B @ x - c, J @ (M_inv @ (x - tau)), infeasible)

    def _metric(self, J: np.ndarray, null_projector: np.ndarray) -> np.ndarray:
        """``w_t J^T J + P^T P + eps I``: the task-weighted norm of a change."""
        nv = null_projector.shape[0]
        P = null_projector
        H = self.config.task_weight * (J.T @ J) + P.T @ P + _EPS * np.eye(nv)
        return 0.5 * (H + H.T)

    def _sphere(self, radius_m: float) -> coal.Sphere:
        sphere = self._spheres.get(radius_m)
        if sphere is None:
            sphere = self._spheres[radius_m] = coal.Sphere(radius_m)
        return sphere

    @staticmethod
    def _result_of(rows, nominal, x, excess, task_delta, infeasible) -> SafetyResult:
        return SafetyResult(
            command=x,
            nominal=nominal,
            rows=rows,
            changed=True,
            infeasible=infeasible,
            max_violation_m_s=float(max(0.0, np.max(excess))),
            command_change=float(np.linalg.norm(x - nominal)),
            task_change=float(np.linalg.norm(task_delta)),
        )


def _solve(H, f, A, b, lower, upper, extra) -> tuple[np.ndarray, bool]:
    """``min 1/2 x^T H x + f^T x`` s.t. ``A x <= b`` and the bounds, by DAQP: (x, infeasible).

    ``lower <= x <= upper`` are simple bounds, ``extra`` adds rows ``lo <= E x <= hi``; both
    stay hard. When the hard problem has no solution the rows share one slack t >= 0,
    ``A x - t <= b``, whose square is weighted far above the cost: the command within the
    bounds whose worst row is broken least.
    """
    n, m = len(f), len(b)
    rows, row_lo, row_hi = A, np.full(m, -_INF), b
    if extra is not None:
        E, lo, hi = extra
        rows = np.vstack([A, E])
        row_lo, row_hi = np.concatenate([row_lo, lo]), np.concatenate([b, hi])
    blower = np.ascontiguousarray(np.concatenate([lower, row_lo]), dtype=float)
    bupper = np.ascontiguousarray(np.concatenate([upper, row_hi]), dtype=float)
    x, _, flag, _ = daqp.solve(
        np.ascontiguousarray(H, dtype=float),
        np.ascontiguousarray(f, dtype=float),
        np.ascontiguousarray(rows, dtype=float),
        bupper,
        blower,
    )
    if flag == _DAQP_OK:
        return np.asarray(x, dtype=float), False
    if flag != _DAQP_INFEASIBLE:
        raise NumericalError(f'safety filter: the QP solver (DAQP) failed with exit flag {flag}')
    # The relaxed problem over [x; t]: t last, bounded below by 0.
    H_t = np.zeros((n + 1, n + 1))
    H_t[:n, :n] = H
    H_t[n, n] = _SLACK_WEIGHT * max(1.0, float(np.max(np.abs(np.diag(H)))))
    rows_t = np.zeros((len(row_lo), n + 1))
    rows_t[:, :n] = rows
    rows_t[:m, n] = -1.0
    x, _, flag, _ = daqp.solve(
        H_t,
        np.append(f, 0.0),
        rows_t,
        np.concatenate([upper, [_INF], row_hi]),
        np.concatenate([lower, [0.0], row_lo]),
    )
    if flag != _DAQP_OK:
        raise NumericalError(
            f'safety filter: the QP solver (DAQP) failed on the relaxed rows with exit flag {flag}'
        )
    return np.asarray(x[:n], dtype=float), True
