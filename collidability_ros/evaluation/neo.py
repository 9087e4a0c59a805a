"""NEO (Haviland and Corke, RA-L 2021) as an avoidance peer in the sweep's scenes.

NEO is the reactive controller a user would otherwise pick: Robotics Toolbox for Python's
``examples/neo.py``. One step is a QP in the joint velocity and a 6-D slack ``delta``,

    min  1/2 [qd; delta]^T Q [qd; delta] + c^T [qd; delta]
    s.t. J_e qd + delta = v                                   (the servo twist, end-effector frame)
         qd_i <= (q_max,i - q_i - p_s) / (p_i - p_s)           (joint velocity damper, and at
                                                                the lower limit)
         n^T J_p qd <= xi (d - d_s) / (d_i - d_s) + n^T v_O    (per link shape and sphere
                                                                within d_i)
         -qd_max <= qd <= qd_max,  -10 <= delta <= 10

with ``Q = diag(0.01 I_7, I_6 / e)`` (``e`` the pose error: NEO gives the task way through the
slack when it is far, holds it when close), ``c = [-grad of Yoshikawa's manipulability; 0]``,
``p_s = 0.05``, ``p_i = 0.9`` rad, and the collision dampers ``d_i = 0.3`` m, ``d_s = 0.05`` m,
``xi = 1`` of every Panda link shape (panda_link1 .. panda_hand, RTB's collision capsules)
against every sphere, ``n`` the unit normal from the link's nearest point to the sphere's and
``v_O`` the sphere's velocity. Solved with quadprog through qpsolvers. :func:`neo_step` is that
step as neo.py writes it (``bench/neo_peer.py`` times the same function on neo.py's own scene).

In a sweep scene (:func:`simulate_neo`, the measure label ``neo``) NEO drives the same plant as
the kinematic law (:class:`~collidability_ros.core.plant.plant.Plant` in velocity mode, the base
file's rates, the same start, the spheres through the same scripted tracker, predicted to each
tick), and its run is judged like every other: the same :class:`~collidability_ros.core.
simulation.run_result.RunResult` fields
(:func:`~collidability_ros.core.simulation.simulator.build_run_result`: the URDF meshes'
clearances, joint-limit excess, plane and self clearances), so
:func:`~collidability_ros.core.simulation.metrics.compute_metrics` applies unchanged. What the
sweep adds
to neo.py, and why:

- **The goal is the scene's path, not its end.** ``Tep(t)`` is the path point ``x_d(t)`` with
  the start orientation held (NEO tracks the full pose; this package's laws only the
  position, so NEO has 1 redundant DoF where they have 4, and its slack lets the pose give
  way), and the servo twist gets the path's velocity as feed-forward,
  ``v = p_servo(Te, Tep(t), 0.5) + [R_WE^T xdot_d; 0]``: with neo.py's gain of 0.5 1/s alone
  the end effector would lag ``|xdot_d| / 0.5`` behind (8-40 cm on the Panda's sweep paths).
- **The speed bound** is the kinematic base file's ``velocity_limit_rad_s`` (neo.py: RTB's
  ``qdlim``; the same numbers on the Panda, 2.175 and 2.61 rad/s).
- **The pose error in the slack weight** is floored at :data:`ERROR_FLOOR` (neo.py divides by
  it; tracking a path from its start, it is 0 at the first tick).
- **A failed QP** (the collision rows and the bounds cannot all hold): the arm is halted for
  that tick (zero velocity; neo.py raises) and the tick is counted (``neo_qp_failed_ticks``).

The two Panda models are the same arm: example-robot-data's ``panda`` (this package's plant and
judge, fingers locked) and RTB's ``models.Panda`` (NEO's Jacobians and collision shapes) have
the same joints in the same order (panda_joint1 .. panda_joint7; RTB's finger joints are not
driven), the same position limits and velocity bounds (equal numbers), and the same
end-effector frame: RTB's ``fkine`` ends at the hand's tool point (panda_link8, -45 deg about
z, 0.1034 m along z), example-robot-data's ``panda_hand_tcp``; their poses agree to 1e-12 m
(:func:`compare_models`, tested). What differs is the geometry: NEO avoids with RTB's
collision model, capsules of primitives (a cylinder and two end spheres per link, two on
panda_link5 and the hand), from panda_link1 to the hand (neo.py's ``start`` and ``end``: not
the fingers); the metrics judge example-robot-data's URDF collision meshes (coal, fingers
included), as for every other measure. Where a capsule does not cover a mesh, NEO
may touch with a margin the capsules report as kept.

Roboticstoolbox lives in the bench environment (``bash bench/setup_bench_env.sh`` creates
``.venv-bench``); every import of it here is inside a function, so this package never needs
it. :func:`unavailable_reason` says why NEO cannot run in this process.
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import time
from typing import Any

import numpy as np
import pinocchio as pin

from ..core.config.scenario import Scenario
from ..core.exceptions import ConfigError, NumericalError
from ..core.model.obstacles import SphereObstacles
from ..core.model.tracking import ScriptedSource
from ..core.plant.plant import Plant
from ..core.simulation.run_result import RunResult
from ..core.simulation.simulator import (
    TickRecorder,
    build_run_result,
    chain_points,
    period_ns,
    put_ellipsoid_clearances,
)

__all__ = [
    'PANDA_JOINTS',
    'SERVO_GAIN',
    'ARRIVAL_THRESHOLD',
    'JOINT_WEIGHT',
    'SLACK_BOUND',
    'JOINT_DAMPER_PS_RAD',
    'JOINT_DAMPER_PI_RAD',
    'COLLISION_DI_M',
    'COLLISION_DS_M',
    'COLLISION_XI',
    'ERROR_FLOOR',
    'NeoStep',
    'unavailable_reason',
    'neo_step',
    'joint_velocity_damper',
    'collision_dampers',
    'check_panda',
    'compare_models',
    'NeoController',
    'simulate_neo',
]

PANDA_JOINTS = tuple(f'panda_joint{i}' for i in range(1, 8))
"""The arm joints NEO drives, in order (both models)."""

SERVO_GAIN = 0.5
"""``p_servo`` gain of neo.py [1/s]."""

JOINT_WEIGHT = 0.01
"""Weight of the joint velocities in Q (neo.py's ``Y``)."""

SLACK_BOUND = 10.0
"""Bound of each slack component (neo.py)."""

JOINT_DAMPER_PS_RAD = 0.05
"""Joint velocity damper: closest approach to a limit [rad] (neo.py's ``ps``)."""

JOINT_DAMPER_PI_RAD = 0.9
"""Joint velocity damper: influence angle [rad] (neo.py's ``pi``)."""

COLLISION_DI_M = 0.3
"""Collision damper influence distance d_i [m] (neo.py)."""

COLLISION_DS_M = 0.05
"""Collision damper stopping distance d_s [m] (neo.py)."""

COLLISION_XI = 1.0
"""Collision damper gain xi (neo.py)."""

ARRIVAL_THRESHOLD = 0.01
"""``p_servo`` arrival threshold on the pose error (neo.py)."""

ERROR_FLOOR = 1e-4
"""Smallest pose error in the slack weight ``1 / e`` (the sweep's; neo.py has none)."""


@dataclass(frozen=True)
class NeoStep:
    """One NEO step.

    Attributes:
        qd: Joint velocity command [rad/s], (7,).
        slack: The task slack ``delta`` (end-effector frame; [m/s] and [rad/s]), (6,).
        arrived: ``p_servo``'s arrival flag (pose error below its threshold).
        error: neo.py's pose error ``e`` (before any floor).
        collision_rows: Active collision damper rows (link shape and sphere pairs within d_i).
    """

    qd: np.ndarray
    slack: np.ndarray
    arrived: bool
    error: float
    collision_rows: int


def unavailable_reason() -> str | None:
    """Why NEO cannot run in this process (None: it can)."""
    try:
        import qpsolvers
        import roboticstoolbox  # noqa: F401
        import spatialgeometry  # noqa: F401
        import spatialmath  # noqa: F401
    except ImportError as err:
        return f'roboticstoolbox and qpsolvers do not import here ({err})'
    if 'quadprog' not in qpsolvers.available_solvers:
        return 'qpsolvers does not see quadprog'
    return None


def neo_step(
    panda: Any,
    q: np.ndarray,
    Tep: Any,
    collisions: list,
    start: Any,
    end: Any,
    qd_limit: np.ndarray | None = None,
    v_feedforward: np.ndarray | None = None,
    error_floor: float = 0.0,
    arrival_threshold: float = ARRIVAL_THRESHOLD,
    collision_rows: str = 'rtb',
    qlim: np.ndarray | None = None,
) -> NeoStep:
    """One step of neo.py's controller from q [rad] (the collision shapes' poses already set).

    With the defaults it is neo.py's ``step()``: ``qd_limit`` None is RTB's ``qdlim``,
    ``v_feedforward`` (end-effector frame twist added to the servo twist) None is none,
    ``error_floor`` 0 divides by the raw error and ``collision_rows`` ``'rtb'`` takes the
    collision dampers from RTB's ``link_collision_damper``; ``'paper'``: from
    :func:`collision_dampers` (the paper's distance Jacobian; see there). ``qlim`` (2, n)
    [rad]: the joint velocity damper from :func:`joint_velocity_damper` on these limits (the
    same rows; RTB's own reads ``Robot.qlim``, a property that rebuilds the array per joint,
    a quarter of a sweep step), else RTB's.

    Raises:
        NumericalError: quadprog found no solution.
    """
    import qpsolvers as qp
    import roboticstoolbox as rtb

    n = 7
    Te = panda.fkine(q)
    eTep = Te.inv() * Tep
    # Spatial error (neo.py's expression, its degree factor included).
    e = float(np.sum(np.abs(np.r_[eTep.t, eTep.rpy() * np.pi / 180])))
    v, arrived = rtb.p_servo(Te, Tep, SERVO_GAIN, arrival_threshold)
    Q = np.eye(n + 6)
    Q[:n, :n] *= JOINT_WEIGHT
    Q[n:, n:] = (1 / max(e, error_floor)) * np.eye(6)
    Aeq = np.c_[panda.jacobe(q), np.eye(6)]
    beq = v.reshape((6,))
    if v_feedforward is not None:
        beq = beq + v_feedforward
    Ain = np.zeros((n + 6, n + 6))
    bin_ = np.zeros(n + 6)
    if qlim is None:
        Ain[:n, :n], bin_[:n] = panda.joint_velocity_damper(
            q, JOINT_DAMPER_PS_RAD, JOINT_DAMPER_PI_RAD, n
        )
    else:
        Ain[:n, :n], bin_[:n] = joint_velocity_damper(q, qlim, n)
    rows = 0
    if collision_rows == 'paper':
        c_Ain, c_bin = collision_dampers(panda, q, collisions, start, end)
        if len(c_bin):
            Ain = np.r_[Ain, np.c_[c_Ain, np.zeros((len(c_bin), 6))]]
            bin_ = np.r_[bin_, c_bin]
            rows = len(c_bin)
    for collision in collisions if collision_rows == 'rtb' else ():
        c_Ain, c_bin = panda.link_collision_damper(
            collision,
            q[:n],
            COLLISION_DI_M,
            COLLISION_DS_M,
            COLLISION_XI,
            start=start,
            end=end,
        )
        if c_Ain is not None and c_bin is not None:
            c_Ain = np.c_[c_Ain, np.zeros((c_Ain.shape[0], 6))]
            Ain = np.r_[Ain, c_Ain]
            bin_ = np.r_[bin_, c_bin]
            rows += c_Ain.shape[0]
    c = np.r_[-panda.jacobm(q).reshape((n,)), np.zeros(6)]
    limit = panda.qdlim[:n] if qd_limit is None else np.asarray(qd_limit, dtype=float)
    lb = -np.r_[limit, SLACK_BOUND * np.ones(6)]
    ub = np.r_[limit, SLACK_BOUND * np.ones(6)]
    x = qp.solve_qp(Q, c, Ain, bin_, Aeq, beq, lb=lb, ub=ub, solver='quadprog')
    if x is None:
        raise NumericalError('quadprog found no solution for the NEO QP')
    return NeoStep(x[:n], x[n:], bool(arrived), e, rows)


def joint_velocity_damper(q: np.ndarray, qlim: np.ndarray, n: int) -> tuple:
    """RTB's ``joint_velocity_damper(q, 0.05, 0.9, n)`` (neo.py's) on the limits qlim (2, n).

    Row i, within ``p_i`` of a limit: ``qd_i <= (q_max - q - p_s) / (p_i - p_s)`` (upper) or
    ``-qd_i <= (q - q_min - p_s) / (p_i - p_s)`` (lower; the upper one wins where both are).
    """
    ps, pi = JOINT_DAMPER_PS_RAD, JOINT_DAMPER_PI_RAD
    Ain = np.zeros((n, n))
    Bin = np.zeros(n)
    for i in range(n):
        if q[i] - qlim[0, i] <= pi:
            Bin[i] = -(((qlim[0, i] - q[i]) + ps) / (pi - ps))
            Ain[i, i] = -1
        if qlim[1, i] - q[i] <= pi:
            Bin[i] = ((qlim[1, i] - q[i]) - ps) / (pi - ps)
            Ain[i, i] = 1
    return Ain, Bin


def collision_dampers(
    panda: Any, q: np.ndarray, collisions: list, start: Any, end: Any
) -> tuple[np.ndarray, np.ndarray]:
    """NEO's collision velocity dampers with the paper's distance Jacobian, (K, 7) and (K,).

    One row per link collision shape (panda_link1 .. panda_hand of RTB's Panda) and sphere
    within d_i: ``n^T J_p(p_L) qd <= xi (d - d_s) / (d_i - d_s) + n^T v_O``, with ``d`` the
    shapes' signed distance (coal), ``p_L`` the witness point on the link, ``n`` the unit
    vector from it to the sphere's witness point and ``J_p(p_L)`` the world-frame Jacobian of
    that point (the link's ``jacob0`` moved to ``p_L``: ``v + omega x r``). That row is
    ``-d(d)/dq qd + n^T v_O`` (tested against finite differences of the distance).

    RTB 1.5.0's ``link_collision_damper`` (what neo.py calls) instead multiplies the
    world-frame ``n`` with ``jacobe`` of the shape's origin, a Jacobian in the link's own
    frame: on the Panda at ``qr`` with a sphere 0.15 m beside panda_link4 its row is
    (0, 0.304, 0, 0, 0, 0, 0) where the distance's gradient gives (-0.015, 0, 0.083, 0, 0, 0,
    0), so its dampers hold the wrong direction; the sweep uses these rows (the form of
    Haviland and Corke's paper), the timing peer (``bench/neo_peer.py``) keeps neo.py's call.
    """
    n = 7
    links, _, _ = panda.get_path(start=start, end=end)
    rows, rhs = [], []
    for link in links:
        J0 = origin = None  # the link's Jacobian, once per link with a row
        for link_col in link.collision:
            for shape in collisions:
                d, p_link, p_obstacle = link_col.closest_point(shape, COLLISION_DI_M)
                if d is None or abs(d) < 1e-12:
                    continue
                if J0 is None:
                    J0 = panda.jacob0(q, end=link)
                    origin = panda.fkine(q, end=link).t
                r = p_link - origin
                normal = (p_obstacle - p_link) / d
                # n^T (J_v + omega x r) = n^T J_v + (r x n)^T J_omega
                r_x_n = (
                    r[1] * normal[2] - r[2] * normal[1],
                    r[2] * normal[0] - r[0] * normal[2],
                    r[0] * normal[1] - r[1] * normal[0],
                )
                row = np.zeros(n)
                row[: J0.shape[1]] = normal @ J0[:3] + np.asarray(r_x_n) @ J0[3:]
                rows.append(row)
                rhs.append(
                    COLLISION_XI * (d - COLLISION_DS_M) / (COLLISION_DI_M - COLLISION_DS_M)
                    + normal @ np.asarray(shape.v[:3], dtype=float)
                )
    return np.array(rows).reshape(-1, n), np.array(rhs)


def check_panda(robot: Any) -> None:
    """Raise ConfigError unless ``robot`` (this package's model) is the Panda NEO drives."""
    names = tuple(getattr(robot, 'joint_names', ()))
    if names != PANDA_JOINTS:
        raise ConfigError(
            'sweep.measures',
            'neo',
            f"the Panda (joints {', '.join(PANDA_JOINTS)}); NEO runs on RTB's Panda only, "
            f'this base file has {", ".join(names)}',
        )


def compare_models(robot: Any, configurations: np.ndarray) -> dict[str, float]:
    """How far RTB's Panda is from this package's model ``robot`` (example-robot-data's).

    Returns the largest differences over ``configurations`` (K, 7) [rad]: of the position
    limits [rad] (``limits_rad``), of the end-effector position [m] (``position_m``) and
    rotation matrix (``rotation``), and of the end-effector frame Jacobian in the world frame
    (``jacobian``).
    """
    import roboticstoolbox as rtb

    check_panda(robot)
    panda = rtb.models.Panda()
    lower = np.asarray(robot.limits.lower_rad, dtype=float)
    upper = np.asarray(robot.limits.upper_rad, dtype=float)
    out = {
        'limits_rad': float(np.max(np.abs(panda.qlim[:, :7] - np.array([lower, upper])))),
        'velocity_rad_s': float(
            np.max(np.abs(panda.qdlim[:7] - np.asarray(robot.limits.velocity_rad_s)))
        ),
        'position_m': 0.0,
        'rotation': 0.0,
        'jacobian': 0.0,
    }
    data = robot.create_data()
    for q in np.atleast_2d(configurations):
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        pose = data.oMf[robot.ee_frame_id]
        J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        T = panda.fkine(q).A
        for name, difference in (
            ('position_m', T[:3, 3] - pose.translation),
            ('rotation', T[:3, :3] - pose.rotation),
            ('jacobian', panda.jacob0(q) - J),
        ):
            out[name] = max(out[name], float(np.max(np.abs(difference))))
    return out


@dataclass(frozen=True)
class NeoOutput:
    """One tick of :class:`NeoController` (what the run records)."""

    command: np.ndarray
    x_d: np.ndarray
    x_e: np.ndarray
    qdot_N: np.ndarray
    manipulability: float
    failed: bool
    slack_norm: float
    collision_rows: int


@functools.lru_cache(maxsize=1)
def _panda() -> Any:
    """RTB's Panda, built once per process (each step sets its q)."""
    import roboticstoolbox as rtb

    return rtb.models.Panda()


class NeoController:
    """NEO following a scenario's path (see the module docstring for what the sweep adds).

    Args:
        scenario: A kinematic-law scenario on the Panda (its trajectory, speed bound and robot).
    """

    def __init__(self, scenario: Scenario):
        cs = scenario.controller
        if cs.controller.law != 'kinematic' or scenario.plant.plant.mode != 'velocity':
            raise ConfigError(
                'neo', cs.controller.law, 'the kinematic law on a velocity-mode plant'
            )
        check_panda(cs.robot)
        self.robot = cs.robot
        self.config = cs.controller
        self.panda = _panda()
        self.qlim = np.array(self.panda.qlim[:, :7], dtype=float)
        self.link_start = self.panda.link_dict['panda_link1']
        self.link_end = self.panda.link_dict['panda_hand']
        bound = cs.controller.kinematic.velocity_limit_rad_s
        self.qd_limit = np.array(np.broadcast_to(bound, self.robot.nv), dtype=float)
        self._data = self.robot.create_data()
        self._trajectory = None
        self._R_WE_d: np.ndarray | None = None
        self._spheres: list = []

    def _shapes(self, obstacles: SphereObstacles) -> list:
        """The spheres as spatialgeometry shapes at their current centres and velocities."""
        import spatialgeometry as sg
        import spatialmath as sm

        if len(self._spheres) != obstacles.count:
            self._spheres = [sg.Sphere(radius=float(r), pose=sm.SE3()) for r in obstacles.radius]
        for shape, p, v in zip(self._spheres, obstacles.p_WO, obstacles.v_WO, strict=True):
            T = np.eye(4)
            T[:3, 3] = p
            shape.T = T
            shape.v = np.r_[v, 0.0, 0.0, 0.0]
        return self._spheres

    def step(self, t_s: float, q: np.ndarray, obstacles: SphereObstacles) -> NeoOutput:
        """One tick at ``t_s`` [s] from q [rad] (``obstacles`` predicted to ``t_s``)."""
        import spatialmath as sm

        robot, data = self.robot, self._data
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        pose = data.oMf[robot.ee_frame_id]
        x_e, R_WE = pose.translation.copy(), pose.rotation.copy()
        J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        if self._trajectory is None:
            self._trajectory = self.config.trajectory.build(x_e)
            self._R_WE_d = R_WE
        x_d, xdot_d, _ = self._trajectory.sample(t_s - self.config.trajectory.start_time_s)
        panda = self.panda
        panda.q = q
        # World poses of RTB's collision shapes for this q (what Robot.closest_point does).
        panda._update_link_tf(q)
        panda.update()
        Tep = sm.SE3.Rt(self._R_WE_d, x_d)
        feedforward = np.r_[R_WE.T @ xdot_d, 0.0, 0.0, 0.0]
        try:
            step = neo_step(
                panda,
                q,
                Tep,
                self._shapes(obstacles),
                self.link_start,
                self.link_end,
                qd_limit=self.qd_limit,
                v_feedforward=feedforward,
                error_floor=ERROR_FLOOR,
                collision_rows='paper',
                qlim=self.qlim,
            )
            qd, failed = step.qd, False
            slack, rows = float(np.linalg.norm(step.slack)), step.collision_rows
        except NumericalError:
            qd, failed, slack, rows = np.zeros(robot.nv), True, float('nan'), 0
        null = qd - np.linalg.pinv(J) @ (J @ qd)
        h = float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
        return NeoOutput(qd, x_d, x_e, null, h, failed, slack, rows)


def simulate_neo(scenario: Scenario, minimum_only: bool = False) -> tuple[RunResult, dict]:
    """Run NEO on a scenario's plant, spheres and path, as ``simulator.simulate`` does.

    The same lockstep timing (integer nanoseconds, the tracker at its own rate, the command
    held by the plant between ticks) and the same recorded series; the fields NEO has no
    counterpart for are neutral (measure 0, task and null scale 1, no damping, no pair data;
    ``infeasible`` marks the ticks whose QP failed).

    Returns:
        The run and NEO's own counts: ``neo_qp_failed_ticks``, ``neo_active_ticks`` (ticks
        with a collision damper row), ``neo_slack_norm_max`` (largest |delta|).
    """
    ps, ts = scenario.plant, scenario.tracker
    if ts.source != 'scripted':
        raise ConfigError('obstacle_tracker.source', ts.source, "'scripted' in simulation")
    plant_ns = period_ns(1.0 / ps.plant.time_step_s)
    tick_ns = plant_ns * ps.steps_per_joint_state
    tracker_ns = period_ns(ts.publish_rate_hz)
    ticks = int(round(ps.duration_s * 1e9)) // tick_ns + 1
    plant = Plant(ps.robot.model, ps.plant, ps.q0, ps.v0, ps.robot.ee_frame)
    controller = NeoController(scenario)
    source = ScriptedSource(ts.scripted, ts.noise_stddev_m, ts.noise_seed)
    robot, draw = ps.robot, ps.robot.create_data()
    n_links = len(robot.ellipsoid_frame_ids)
    rec = TickRecorder()
    radii = []
    failed = active = 0
    slack_max = 0.0
    next_sample_ns, latest = 0, None
    for k in range(ticks):
        t_ns = k * tick_ns
        while next_sample_ns <= t_ns:
            latest = source.sample(next_sample_ns * 1e-9)
            next_sample_ns += tracker_ns
        state = plant.state
        obstacles = latest.at(t_ns * 1e-9)
        start = time.perf_counter_ns()
        out = controller.step(t_ns * 1e-9, state.q, obstacles)
        step_us = (time.perf_counter_ns() - start) * 1e-3
        for _ in range(ps.steps_per_joint_state):
            after = plant.step(out.command)
        failed += out.failed
        active += out.collision_rows > 0
        if np.isfinite(out.slack_norm):
            slack_max = max(slack_max, out.slack_norm)
        chain = chain_points(robot, draw, state.q)
        H_WE = np.array([draw.oMf[i].homogeneous for i in robot.ellipsoid_frame_ids])
        radii.append(obstacles.radius)
        pairs = np.zeros((n_links, obstacles.count))
        rec.add(
            t_s=t_ns * 1e-9,
            q=ps.robot.positions(state.q),
            qdot=state.v,
            tau=after.tau_applied,
            command=out.command,
            qdot_N=out.qdot_N,
            x_d=out.x_d,
            x_e=out.x_e,
            obstacle_p_W=obstacles.p_WO,
            obstacle_v_W=obstacles.v_WO,
            measure_value=0.0,
            manipulability=out.manipulability,
            pair_region=pairs,
            pair_distance_m=pairs,
            task_scale=1.0,
            null_scale=1.0,
            damping=0.0,
            infeasible=out.failed,
            chain_W=chain,
            p_WC=H_WE[:, :3, 3].copy(),
            R_WE=H_WE[:, :3, :3].copy(),
            controller_step_us=step_us,
        )
    put_ellipsoid_clearances(rec, robot, radii)
    stats = {
        'neo_qp_failed_ticks': failed,
        'neo_active_ticks': active,
        'neo_slack_norm_max': slack_max,
    }
    return build_run_result(scenario, rec, minimum_only), stats
