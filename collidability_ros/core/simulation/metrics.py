"""Summary numbers of a run, from its time series alone."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..laws.safety import STATUS_HALT, STATUS_NONE
from .run_result import RunResult

__all__ = ['RunMetrics', 'compute_metrics']


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (``metrics.json``).

    Ratios are taken from what the controller commanded, before any clipping by the plant, so
    that the plant cannot hide a violation. Integrals are sums over control ticks times the
    control period.

    Attributes:
        max_joint_speed_ratio: max over time and joints of ``|qdot_i| / qdot_max_i`` (the
            command for the kinematic law, the measured velocity for the dynamic law).
        max_joint_torque_ratio: max of ``|tau_i| / tau_max_i`` of the command (dynamic law;
            NaN for the kinematic law).
        max_tracking_error_m: max of ``|x_d - x_e|`` [m].
        min_clearance_m: Smallest distance between the robot's own collision geometry (the
            URDF's meshes and primitives, coal) and an obstacle over the run [m]; the link
            ellipsoids' when the run has no geometry.
        collided: ``min_clearance_m <= 0``.
        nullspace_speed_integral: ``int |qdot_N| dt`` [rad].
        joint_speed_integral: ``int |qdot| dt`` [rad].
        torque_norm_integral: ``int |tau| dt`` [N m s].
        min_task_scale: Smallest primary-task scale.
        controller_step_us_median: Median wall time of a controller step [us].
        min_ellipsoid_clearance_m: Smallest exact link-ellipsoid to obstacle distance [m]
            (what the controller's ellipsoids kept; NaN pairs, not resolved, left out).
        min_self_clearance_m: Smallest distance between checked pairs of collision objects
            (the SRDF's enabled pairs, else non-adjacent links) [m]; NaN without geometry.
        self_collided: ``min_self_clearance_m <= 0``.
        max_joint_limit_excess_rad: Largest excess of a joint position over its limits [rad
            or m]; must be 0; NaN without limits.
        min_plane_clearance_m: Smallest distance of a moving collision object to the keep-out
            plane [m]; NaN without a plane.
        plant_clamp_steps: Control ticks at which the plant clamped the command: a commanded
            velocity (kinematic law) or torque (dynamic law) beyond the plant's bound, or a
            velocity sitting on the plant's bound (dynamic law).
        min_clearance_after_start_m: Per obstacle, ``(name, smallest robot clearance over
            t > 0)`` [m]; in ``as_dict`` as ``min_clearance_after_start_m.<name>``.
        safety_active_ticks: Ticks at which the safety filter changed the command (0 without
            the filter).
        safety_infeasible_ticks: Ticks at which no command within the bounds held every row
            of the filter (0 without the filter).
        safety_max_task_change: Largest cost of the filter's change to the task (``|J dqdot|``
            [m/s] or ``|J M^-1 dtau|`` [m/s^2]); NaN without the filter.
    """

    max_joint_speed_ratio: float
    max_joint_torque_ratio: float
    max_tracking_error_m: float
    min_clearance_m: float
    collided: bool
    nullspace_speed_integral: float
    joint_speed_integral: float
    torque_norm_integral: float
    min_task_scale: float
    controller_step_us_median: float
    min_ellipsoid_clearance_m: float = float('nan')
    min_self_clearance_m: float = float('nan')
    self_collided: bool = False
    max_joint_limit_excess_rad: float = float('nan')
    min_plane_clearance_m: float = float('nan')
    plant_clamp_steps: int = 0
    min_clearance_after_start_m: tuple[tuple[str, float], ...] = ()
    safety_active_ticks: int = 0
    safety_infeasible_ticks: int = 0
    safety_max_task_change: float = float('nan')

    def as_dict(self) -> dict:
        """Plain JSON-serialisable values (per-obstacle values as ``<metric>.<name>``)."""
        out = {}
        for k, v in asdict(self).items():
            if isinstance(v, tuple):
                out.update((f'{k}.{name}', float(value)) for name, value in v)
            elif isinstance(v, bool | np.bool_):
                out[k] = bool(v)
            else:
                out[k] = float(v)
        return out


def _integral(x: np.ndarray, dt: float) -> float:
    return float(np.sum(np.linalg.norm(x, axis=1)) * dt)


def _nanmin(x: np.ndarray) -> float:
    """Smallest finite value, or NaN when there is none."""
    x = np.asarray(x, dtype=float)
    finite = x[np.isfinite(x)] if x.size else x
    return float(np.min(finite)) if finite.size else float('nan')


def _plant_clamp_steps(result: RunResult) -> int:
    """Ticks at which the plant clamped what the controller sent (see RunMetrics)."""
    info = result.info
    clamped = np.zeros(result.ticks, dtype=bool)
    v_max = np.asarray(info.plant_velocity_limit_rad_s, dtype=float)
    tau_max = np.asarray(info.plant_torque_limit_nm, dtype=float)
    if info.law == 'kinematic' and v_max.size:
        clamped |= np.any(np.abs(result.command) > v_max, axis=1)
    if info.law == 'dynamic':
        if tau_max.size:
            clamped |= np.any(np.abs(result.command) > tau_max, axis=1)
        if v_max.size:
            # A clamped integrated velocity shows as a velocity exactly on the bound.
            clamped |= np.any(np.abs(result.qdot) >= v_max * (1.0 - 1e-12), axis=1)
    return int(np.count_nonzero(clamped))


def compute_metrics(result: RunResult) -> RunMetrics:
    """Metrics of a run."""
    info = result.info
    dt = info.control_period_s
    speed = result.command if info.law == 'kinematic' else result.qdot
    speed_ratio = float(np.max(np.abs(speed) / np.asarray(info.velocity_limit_rad_s)))
    if info.law == 'dynamic':
        torque_ratio = float(np.max(np.abs(result.command) / np.asarray(info.torque_limit_nm)))
    else:
        torque_ratio = float('nan')
    clearance = result.clearance_m
    # NaN: a pair whose clearance was not resolved (it cannot hold the minimum).
    min_ellipsoid = float(np.nanmin(clearance)) if clearance.size else float('inf')
    robot = result.robot_clearance_m
    min_clearance = _nanmin(robot) if robot.size else min_ellipsoid
    after_start = []
    if robot.size:
        later = result.t_s > 0.0
        for j, name in enumerate(result.info.obstacle_names):
            after_start.append((name, _nanmin(robot[later, j])))
    min_self = _nanmin(result.self_clearance_m)
    excess = result.joint_limit_excess_rad
    steps = result.controller_step_us
    return RunMetrics(
        max_joint_speed_ratio=speed_ratio,
        max_joint_torque_ratio=torque_ratio,
        max_tracking_error_m=float(np.max(np.linalg.norm(result.x_d - result.x_e, axis=1))),
        min_clearance_m=min_clearance,
        collided=min_clearance <= 0.0,
        nullspace_speed_integral=_integral(result.qdot_N, dt),
        joint_speed_integral=_integral(result.qdot, dt),
        torque_norm_integral=_integral(result.tau, dt),
        min_task_scale=float(np.min(result.task_scale)),
        controller_step_us_median=float(np.median(steps)) if steps.size else float('nan'),
        min_ellipsoid_clearance_m=min_ellipsoid,
        min_self_clearance_m=min_self,
        self_collided=bool(min_self <= 0.0),
        max_joint_limit_excess_rad=float(np.max(excess)) if excess.size else float('nan'),
        min_plane_clearance_m=_nanmin(result.plane_clearance_m),
        plant_clamp_steps=_plant_clamp_steps(result),
        min_clearance_after_start_m=tuple(after_start),
        **_safety_metrics(result),
    )


def _safety_metrics(result: RunResult) -> dict:
    status = result.safety_status
    if not status.size:
        return {}
    return {
        'safety_active_ticks': int(np.count_nonzero(status != STATUS_NONE)),
        'safety_infeasible_ticks': int(np.count_nonzero(status == STATUS_HALT)),
        'safety_max_task_change': float(np.max(result.safety_task_change)),
    }
