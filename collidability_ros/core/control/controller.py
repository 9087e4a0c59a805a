"""The redundancy controller: measure, manipulability and a bounded law, composed per step.

One step at time t from the joint state (q, v) and the obstacle states:

1. end-effector task state (J, Jdot, and M, N for the dynamic law);
2. the desired motion ``x_d(t), xdot_d(t), xddot_d(t)``;
3. the obstacle-avoidance measure (collidability or conventional) and its gradient, with
   ``qdot_d = J^+ xdot_d`` as the collidability measure's predicted motion;
4. ``g = alpha_measure grad C + alpha_manipulability grad H`` (+ ``alpha_plane grad P`` and
   ``alpha_self_collision grad S`` when the keep-out plane and self-collision terms are on);
5. ``gdot`` by a backward difference of g over the last control period (0 on the first step);
6. the velocity-bounded kinematic law or the torque-bounded dynamic law;
7. with ``safety`` configured, the safety filter (:mod:`.safety`) on the law's command: the
   closest command within the law's bounds that keeps the robot's collision geometry clear.

The controller's only state is what step 5 needs (the previous g and its time), so a step
depends on the previous one only through ``gdot``; :meth:`RedundancyController.reset` clears it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..commands.trajectory import BangBangLine, ConstantVelocityLine, EndEffectorTrajectory
from ..exceptions import ConfigError
from ..laws.dynamic_law import (
    DynamicCommand,
    DynamicLawConfig,
    dynamic_step,
    gravity_compensation_with_damping,
)
from ..laws.kinematic_law import KinematicCommand, KinematicLawConfig, kinematic_step
from ..laws.pseudoinverse import damped_pseudoinverse
from ..laws.safety import SafetyConfig, SafetyFilter, SafetyResult
from ..laws.task import TaskState, compute_task_state, orientation_error, pose_task
from ..measures.collidability import (
    CollidabilityParams,
    MeasureResult,
    collidability,
    primary_motion,
)
from ..measures.conventional import ConventionalParams, conventional
from ..measures.manipulability import manipulability
from ..measures.plane import PlaneParams, PlaneTermResult, plane_term
from ..measures.self_collision import SelfCollisionParams, SelfCollisionResult, self_collision_term
from ..model.limits import (
    JointLimitConfig,
    acceleration_bounds,
    joint_position_index,
    joint_range_gradient,
    limits_from_model,
    velocity_bounds,
)
from ..model.obstacles import SphereObstacles
from ..model.robot import RobotModel

__all__ = [
    'TrajectorySpec',
    'ControllerConfig',
    'ControllerOutput',
    'RedundancyController',
]

LAWS = ('kinematic', 'dynamic')
MEASURES = ('collidability', 'conventional', 'none')


@dataclass(frozen=True)
class TrajectorySpec:
    """The desired end-effector motion, before its start point is known.

    Attributes:
        kind: ``'constant_velocity'`` (``vector`` is the velocity [m/s]) or ``'bang_bang'``
            (``vector`` is the acceleration of the first half [m/s^2]).
        vector: Velocity or acceleration in W, shape (3,).
        duration_s: Motion time [s].
        start_time_s: Time at which the motion starts [s].
        start_p_WE: Start point in W [m]; ``None``: where the end effector is at the first step.
    """

    kind: str
    vector: tuple[float, float, float]
    duration_s: float
    start_time_s: float = 0.0
    start_p_WE: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ('constant_velocity', 'bang_bang'):
            raise ConfigError('trajectory.kind', self.kind, "'constant_velocity' or 'bang_bang'")

    def build(self, start_p_WE: np.ndarray) -> EndEffectorTrajectory:
        """The trajectory starting at ``start_p_WE`` (unless the spec fixes its start)."""
        start = tuple(self.start_p_WE if self.start_p_WE is not None else start_p_WE)
        if self.kind == 'constant_velocity':
            return ConstantVelocityLine(start, self.vector, self.duration_s)
        magnitude = float(np.linalg.norm(self.vector))
        return BangBangLine(start, self.vector, magnitude, self.duration_s)


@dataclass(frozen=True)
class ControllerConfig:
    """Configuration of the redundancy controller.

    Attributes:
        law: ``'kinematic'`` (commands qdot [rad/s]) or ``'dynamic'`` (commands tau [N m]).
        measure: ``'collidability'``, ``'conventional'`` or ``'none'``.
        alpha_measure: alpha_1, gain on grad C (negative descends C) [rad^2/s per measure unit].
        alpha_manipulability: alpha_2, gain on grad H (positive ascends H).
        control_period_s: Control period [s].
        trajectory: The desired end-effector motion.
        kinematic: Kinematic-law parameters (needed when ``law == 'kinematic'``).
        dynamic: Dynamic-law parameters (needed when ``law == 'dynamic'``).
        collidability: Collidability-measure parameters.
        conventional: Conventional-measure parameters.
        safe_damping_nm_s_per_rad: Damping of the safe torque command [N m s/rad].
        plane: Keep-out half-space term (:mod:`.plane`), or None for none.
        alpha_plane: Gain on grad P in g (< 0 descends P: links away from the plane).
        self_collision: Self-collision term (:mod:`.self_collision`), or None for none.
        alpha_self_collision: Gain on grad S in g (< 0 descends S: links apart).
        joint_limits: How the laws bound the command by the joint position limits
            (:mod:`.limits`; the limits are ``robot.limits``).
        alpha_joint_limits: Gain on the joint-range gradient in g (> 0 towards mid-range;
            0: no term) [rad/s].
        orientation: Track the full pose (6-D task: the orientation error through the log
            map, :func:`.task.pose_task`) instead of the paper's 3-D position task; the
            desired orientation is the trajectory's ``R_WE_d`` if it has one (live pose goals),
            else the orientation at the first step (held). The measure, manipulability and
            the null-space terms are unchanged; the null space shrinks by 3.
        safety: The safety filter after the law (:mod:`.safety`), or None for none (the
            paper's laws as published).
    """

    law: str
    measure: str
    alpha_measure: float
    alpha_manipulability: float
    control_period_s: float
    trajectory: TrajectorySpec
    kinematic: KinematicLawConfig | None = None
    dynamic: DynamicLawConfig | None = None
    collidability: CollidabilityParams = field(default_factory=CollidabilityParams)
    conventional: ConventionalParams = field(default_factory=ConventionalParams)
    safe_damping_nm_s_per_rad: float = 20.0
    plane: PlaneParams | None = None
    alpha_plane: float = 0.0
    self_collision: SelfCollisionParams | None = None
    alpha_self_collision: float = 0.0
    joint_limits: JointLimitConfig = field(default_factory=JointLimitConfig)
    alpha_joint_limits: float = 0.0
    orientation: bool = False
    safety: SafetyConfig | None = None

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ConfigError('law', self.law, ' or '.join(LAWS))
        if self.measure not in MEASURES:
            raise ConfigError('measure', self.measure, ', '.join(MEASURES))
        if self.law == 'kinematic' and self.kinematic is None:
            raise ConfigError('kinematic', None, 'kinematic-law parameters for law kinematic')
        if self.law == 'dynamic' and self.dynamic is None:
            raise ConfigError('dynamic', None, 'dynamic-law parameters for law dynamic')
        if not (np.isfinite(self.control_period_s) and self.control_period_s > 0.0):
            raise ConfigError('control_period_s', self.control_period_s, 'a number > 0 [s]')
        if not np.isfinite(self.alpha_joint_limits):
            raise ConfigError('alpha_joint_limits', self.alpha_joint_limits, 'a finite number')


@dataclass(frozen=True)
class ControllerOutput:
    """Everything one controller step computed (the recorder and the tests read it).

    Attributes:
        t_s: Control time [s].
        command: qdot [rad/s] (kinematic) or tau [N m] (dynamic), shape (n,).
        law: The law's full result.
        measure: Obstacle measure (value, gradient, per-pair details).
        manipulability: H and its gradient.
        g: Null-space vector ``alpha_1 grad C + alpha_2 grad H``, shape (n,).
        gdot: Its backward-difference derivative, shape (n,).
        x_d, xdot_d, xddot_d: Desired end-effector motion at t [m, m/s, m/s^2].
        x_e: End-effector position [m].
        qdot_N: Null-space joint velocity: applied part of the command (kinematic) or
            ``(I - J^+ J) v`` of the measured velocity (dynamic) [rad/s].
        plane: The keep-out plane term (None when not configured).
        self_collision: The self-collision term (None when not configured).
        safety: What the safety filter did (None when it is off); ``command`` is its output,
            ``law`` keeps the law's own command.
    """

    t_s: float
    command: np.ndarray
    law: KinematicCommand | DynamicCommand
    measure: MeasureResult
    manipulability: MeasureResult
    g: np.ndarray
    gdot: np.ndarray
    x_d: np.ndarray
    xdot_d: np.ndarray
    xddot_d: np.ndarray
    x_e: np.ndarray
    qdot_N: np.ndarray
    plane: PlaneTermResult | None = None
    self_collision: SelfCollisionResult | None = None
    safety: SafetyResult | None = None

    @property
    def task_scale(self) -> float:
        """Scale of the primary task in [0, 1]."""
        return self.law.task_scale

    @property
    def null_scale(self) -> float:
        """Scale of the null-space term (Sat) in [0, 1]."""
        return self.law.null_scale

    @property
    def damping(self) -> float:
        """Damping of the pseudoinverse."""
        return self.law.damping

    @property
    def saturated_joints(self) -> tuple[int, ...]:
        """Joints whose command (or, dynamic law, acceleration) sits on a bound."""
        return self.law.saturated_joints

    @property
    def sns_joints(self) -> tuple[int, ...]:
        """Joints SNS removed from the task (kinematic law with saturation 'sns')."""
        return tuple(getattr(self.law, 'sns_joints', ()))

    @property
    def infeasible(self) -> bool:
        """The unscalable part alone broke a bound (bias torque, or a joint past its limit)."""
        return bool(getattr(self.law, 'infeasible', False))


class RedundancyController:
    """Runs one law with one measure on a robot model (see the module docstring).

    Args:
        robot: Robot model with link ellipsoids (the controller owns its ``pin.Data``).
        config: Controller configuration.
    """

    def __init__(self, robot: RobotModel, config: ControllerConfig):
        self.robot = robot
        self.config = config
        self._data = robot.create_data()
        self._trajectory: EndEffectorTrajectory | None = None
        self._R_WE_hold: np.ndarray | None = None  # orientation task: held orientation
        self._g_prev: np.ndarray | None = None
        self._t_prev = 0.0
        # Joint limits per velocity DoF and where each DoF's coordinate sits in q.
        limits = getattr(robot, 'limits', None)
        self._limits = limits if limits is not None else limits_from_model(robot.model)
        self._q_index = joint_position_index(robot.model)
        self._safety = None
        if config.safety is not None:
            self._safety = SafetyFilter(robot, config.safety, config.plane)

    def reset(self) -> None:
        """Forget the trajectory start and the gdot history (e.g. after a hand-over)."""
        self._trajectory = None
        self._R_WE_hold = None
        self._g_prev = None

    @property
    def safety_filter(self) -> SafetyFilter | None:
        """The safety filter, None when ``config.safety`` is None.

        Its ``config`` may be replaced between steps (live tuning); the rest is fixed at
        construction.
        """
        return self._safety

    @property
    def trajectory(self) -> EndEffectorTrajectory | None:
        """The desired trajectory, once anchored by the first step."""
        return self._trajectory

    def step(
        self, t_s: float, q: np.ndarray, v: np.ndarray, obstacles: SphereObstacles
    ) -> ControllerOutput:
        """One control step at time ``t_s`` [s] (obstacles are predicted to ``t_s``)."""
        cfg, robot, data = self.config, self.robot, self._data
        dynamic = cfg.law == 'dynamic'
        task = compute_task_state(robot.model, data, q, v, robot.ee_frame_id, dynamic)
        if self._trajectory is None:
            self._trajectory = cfg.trajectory.build(task.p_WE)
        x_d, xdot_d, xddot_d = self._trajectory.sample(t_s - cfg.trajectory.start_time_s)

        kin = robot.ellipsoid_kinematics(data, task.q, update=False)
        J_ang = task.J_ang
        law_cfg = cfg.dynamic if dynamic else cfg.kinematic
        pinv = damped_pseudoinverse(task.J, law_cfg.singular_value_threshold, law_cfg.max_damping)
        obstacles_t = obstacles.at(t_s)  # predicted to this step
        measure = self._measure(task, J_ang, kin, obstacles_t, xdot_d, pinv.damping)
        manip = manipulability(task.J, J_ang)
        g = cfg.alpha_measure * measure.gradient + cfg.alpha_manipulability * manip.gradient
        theta = task.q[self._q_index]  # joint coordinates of the limited joints [rad]
        if cfg.alpha_joint_limits != 0.0:
            g = g + cfg.alpha_joint_limits * joint_range_gradient(self._limits, theta)
        plane = self_coll = None
        if cfg.plane is not None:  # (g is this step's own array: added to in place)
            plane = plane_term(kin, cfg.plane)
            g += cfg.alpha_plane * plane.gradient
        if cfg.self_collision is not None:
            self_coll = self_collision_term(kin, cfg.self_collision)
            g += cfg.alpha_self_collision * self_coll.gradient
        gdot = self._gdot(t_s, g)

        jl, dt = cfg.joint_limits, cfg.control_period_s
        law_task, law_x = task, (x_d, xdot_d, xddot_d)
        if cfg.orientation:
            law_task, law_x, pinv = self._pose_task(task, x_d, xdot_d, xddot_d, law_cfg)
        x_d_law, xdot_d_law, xddot_d_law = law_x
        safety = None
        if dynamic:
            bounds = None
            if jl.enabled:
                bounds = acceleration_bounds(self._limits, theta, task.v, dt, jl)
            law = dynamic_step(
                cfg.dynamic, law_task, x_d_law, xdot_d_law, xddot_d_law, g, gdot, pinv, bounds
            )
            command, qdot_N = law.tau, law.qdot_N
            if self._safety is not None:
                safety = self._safety.filter_torque(
                    self._safety.rows(data, obstacles_t, task.q, task.v),
                    command,
                    cfg.dynamic.torque_limit,
                    task.M,
                    task.nle,
                    task.v,
                    dt,
                    law_task.J,
                    pinv.null_projector,
                    bounds,
                )
                command = safety.command
        else:
            bounds = None
            if jl.enabled:
                bounds = velocity_bounds(self._limits, theta, cfg.kinematic.velocity_limit, dt, jl)
            law = kinematic_step(cfg.kinematic, law_task, x_d_law, xdot_d_law, g, pinv, bounds)
            command, qdot_N = law.qdot, law.qdot_N_applied
            if self._safety is not None:
                v_max = cfg.kinematic.velocity_limit
                lower, upper = (-v_max, v_max) if bounds is None else bounds
                safety = self._safety.filter_velocity(
                    self._safety.rows(data, obstacles_t, task.q, task.v),
                    command,
                    lower,
                    upper,
                    law_task.J,
                    pinv.null_projector,
                )
                command = safety.command
                if safety.changed:  # the null-space motion actually applied
                    qdot_N = pinv.null_projector @ command
        return ControllerOutput(
            t_s,
            command,
            law,
            measure,
            manip,
            g,
            gdot,
            x_d,
            xdot_d,
            xddot_d,
            task.p_WE,
            qdot_N,
            plane,
            self_coll,
            safety,
        )

    def _pose_task(self, task, x_d, xdot_d, xddot_d, law_cfg):
        """The 6-D task, its desired vectors and J^+ (orientation task; see ``orientation``)."""
        if self._R_WE_hold is None:
            self._R_WE_hold = task.R_WE.copy()
        R_d = getattr(self._trajectory, 'R_WE_d', None)
        R_d = self._R_WE_hold if R_d is None else R_d
        law_task = pose_task(task)
        zero = np.zeros(3)
        # Feed-forward of a turning goal (a shaped angular twist) [rad/s, in W]; else at rest.
        omega_d = getattr(self._trajectory, 'omega_WE_d', None)
        law_x = (
            np.concatenate([x_d, orientation_error(task.R_WE, R_d)]),
            np.concatenate([xdot_d, zero if omega_d is None else omega_d]),
            np.concatenate([xddot_d, zero]),
        )
        pinv = damped_pseudoinverse(
            law_task.J, law_cfg.singular_value_threshold, law_cfg.max_damping
        )
        return law_task, law_x, pinv

    def safe_command(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero velocity (kinematic law), or gravity compensation with damping (dynamic)."""
        if self.config.law == 'kinematic':
            return np.zeros(self.robot.nv)
        safe = gravity_compensation_with_damping(
            self.robot.model,
            self._data,
            q,
            v,
            self.config.safe_damping_nm_s_per_rad,
            self.config.dynamic.torque_limit,
        )
        return safe.tau

    def _measure(self, task: TaskState, J_ang, kin, obstacles, xdot_d, damping) -> MeasureResult:
        cfg = self.config
        if cfg.measure == 'conventional':
            return conventional(kin, obstacles, cfg.conventional)
        if cfg.measure == 'none':
            return MeasureResult(0.0, np.zeros(self.robot.nv))
        exact = cfg.collidability.gradient == 'exact'
        motion = primary_motion(task.J, J_ang, xdot_d, damping, with_derivative=exact)
        return collidability(kin, obstacles, motion, cfg.collidability)

    def _gdot(self, t_s: float, g: np.ndarray) -> np.ndarray:
        if self._g_prev is None or t_s <= self._t_prev:
            gdot = np.zeros_like(g)
        else:
            gdot = (g - self._g_prev) / (t_s - self._t_prev)
        self._g_prev, self._t_prev = g, t_s
        return gdot
