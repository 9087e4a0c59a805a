"""The time series of one run, as the simulator, the recorder's report and the plots share it.

Every array is sampled at the control ticks (index k, time ``t_s[k]``). The plant state is the
one the controller saw at that tick; the command is what the controller sent, before any
clipping by the plant.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

__all__ = ['RunInfo', 'RunResult']


@dataclass(frozen=True)
class RunInfo:
    """What a run was: law, measure, names and bounds.

    Attributes:
        name: Scenario name.
        law: ``'kinematic'`` or ``'dynamic'``.
        measure: ``'collidability'`` or ``'conventional'``.
        joint_names: Joint names in model order.
        link_names: Link ellipsoid names, in the order of the L axis.
        obstacle_names: Obstacle names, in the order of the N axis.
        velocity_limit_rad_s: Joint velocity bound per joint [rad/s].
        torque_limit_nm: Joint torque bound per joint [N m] (empty for the kinematic law).
        control_period_s: Control period [s].
        plant_velocity_limit_rad_s: The plant's velocity clamp per joint [rad/s] (empty: none).
        plant_torque_limit_nm: The plant's torque clamp per joint [N m] (torque mode; empty:
            none or velocity mode).
    """

    name: str
    law: str
    measure: str
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    obstacle_names: tuple[str, ...]
    velocity_limit_rad_s: tuple[float, ...]
    torque_limit_nm: tuple[float, ...]
    control_period_s: float
    plant_velocity_limit_rad_s: tuple[float, ...] = ()
    plant_torque_limit_nm: tuple[float, ...] = ()


@dataclass(frozen=True)
class RunResult:
    """Time series of a run (T control ticks, n joints, L links, N obstacles).

    Attributes:
        info: What the run was.
        t_s: Time of each tick [s], (T,).
        q: Joint positions [rad], (T, n).
        qdot: Joint velocities [rad/s], (T, n).
        tau: Joint torques applied by the plant [N m], (T, n) (the joint-space torque that
            produced the motion; for the velocity-mode plant, the inverse-dynamics torque).
        command: Controller command before plant clipping: qdot [rad/s] or tau [N m], (T, n).
        qdot_N: Null-space joint velocity ``(I - J^+ J) qdot`` [rad/s], (T, n).
        x_d: Desired end-effector position [m], (T, 3).
        x_e: Actual end-effector position [m], (T, 3).
        obstacle_p_W: Obstacle centres [m], (T, N, 3).
        obstacle_v_W: Obstacle velocities [m/s], (T, N, 3).
        obstacle_radius_m: Obstacle radii [m], (N,).
        measure_value: Value of the active measure, (T,).
        manipulability: H = sqrt(det(J J^T)), (T,).
        pair_region: Collidability region per pair (``Region`` codes), (T, L, N).
        pair_distance_m: Predicted distance per pair [m], (T, L, N).
        clearance_m: Exact minimum distance per pair (coal) [m], (T, L, N).
        task_scale: Primary-task scale in [0, 1], (T,).
        null_scale: Null-space scale (Sat) in [0, 1], (T,).
        damping: Damping of the pseudoinverse, (T,).
        infeasible: The bias torque alone exceeded a bound, (T,).
        chain_W: Joint origins and end effector, world [m], (T, K, 3) (for drawing).
        p_WC: Link ellipsoid centres [m], (T, L, 3).
        R_WE: Link ellipsoid axes, (T, L, 3, 3).
        semi_axes_m: Link ellipsoid semi-axes (a, b) [m], (L, 2).
        controller_step_us: Wall time of each controller step [us], (T,).
        robot_clearance_m: Smallest distance between the robot's collision geometry (the
            URDF's meshes and primitives) and each obstacle [m], (T, N); NaN at ticks where it
            was not resolved, its minimum (and its minimum over t > 0) being exact over every
            tick (:func:`~.geometry.clearance_series`); empty without geometry.
        self_clearance_m: Smallest distance between checked pairs of collision objects [m],
            (T,); NaN where not evaluated; empty without geometry.
        plane_clearance_m: Smallest distance of a moving collision object to the keep-out
            plane [m], (T,); empty without a plane or geometry.
        joint_limit_excess_rad: Largest excess of a joint position over its limits [rad or
            m], (T,) (0 inside the limits); empty without limits.
        safety_status: What the safety filter did at each tick, MoveIt Servo's codes (0
            unchanged, 4 slowed for a collision, 5 halted: no command within the bounds held
            every row), (T,); empty without the filter.
        safety_min_distance_m: Smallest signed distance of a pair the filter saw within its
            influence distance (the hulls of the collision geometry) [m], (T,) (inf: none);
            empty without the filter.
        safety_task_change: How much of the task the filter's change cost at each tick
            (``|J dqdot|`` [m/s] or ``|J M^-1 dtau|`` [m/s^2]), (T,); empty without the filter.
    """

    info: RunInfo
    t_s: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    command: np.ndarray
    qdot_N: np.ndarray
    x_d: np.ndarray
    x_e: np.ndarray
    obstacle_p_W: np.ndarray
    obstacle_v_W: np.ndarray
    obstacle_radius_m: np.ndarray
    measure_value: np.ndarray
    manipulability: np.ndarray
    pair_region: np.ndarray
    pair_distance_m: np.ndarray
    clearance_m: np.ndarray
    task_scale: np.ndarray
    null_scale: np.ndarray
    damping: np.ndarray
    infeasible: np.ndarray
    chain_W: np.ndarray
    p_WC: np.ndarray
    R_WE: np.ndarray
    semi_axes_m: np.ndarray
    controller_step_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    robot_clearance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    self_clearance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plane_clearance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_limit_excess_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    safety_status: np.ndarray = field(default_factory=lambda: np.zeros(0))
    safety_min_distance_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    safety_task_change: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def ticks(self) -> int:
        """Number of control ticks T."""
        return len(self.t_s)

    def save(self, path: str | Path) -> None:
        """Write the arrays and the info to a compressed ``.npz`` file."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != 'info'}
        info = {f.name: getattr(self.info, f.name) for f in fields(self.info)}
        np.savez_compressed(path, **arrays, info=np.array(repr(info)))

    @classmethod
    def load(cls, path: str | Path) -> RunResult:
        """Read a file written by :meth:`save`."""
        import ast

        with np.load(path) as npz:
            info = RunInfo(**ast.literal_eval(str(npz['info'])))
            # Fields added later have defaults: files written before them still load.
            names = [f.name for f in fields(cls) if f.name != 'info' and f.name in npz.files]
            arrays = {name: npz[name] for name in names}
        return cls(info=info, **arrays)
